"""
Two "hosts" (network namespaces joined by a veth pair).

Sim + recorder on one, planner + controller on the other, over real UDP; then the same with 2 % of
the datagrams lost both ways.
"""

import pytest
from scara_model import load_model
from vsfuzzy_analysis.metrics import compute_metrics
from vsfuzzy_bringup.netns import namespaces_available, TwoHosts
from vsfuzzy_bringup.runner import run_over_dds
from vsfuzzy_ros.testing import fresh_domain_ids
from vsfuzzy_scenarios.in_process import run_in_process
from vsfuzzy_scenarios.scenario import Scenario

pytestmark = [
    pytest.mark.e2e,
    pytest.mark.skipif(
        bool(namespaces_available(loss=True)), reason=namespaces_available(loss=True) or 'ok'
    ),
]
MODEL = load_model()


def placement(hosts):
    return {
        'sim': hosts.a.prefix,
        'recorder': hosts.a.prefix,
        'planner': hosts.b.prefix,
        'controller': hosts.b.prefix,
    }


@pytest.mark.parametrize('loss', [0.0, 2.0])
def test_lockstep_square_across_two_hosts_is_bit_identical_even_with_packet_loss(tmp_path, loss):
    scenario = Scenario.load('square_200')
    expected = compute_metrics(run_in_process(scenario, MODEL), MODEL).ise_mm2s
    with TwoHosts(loss_percent=loss, tag=f'{int(loss)}t') as hosts:
        run = run_over_dds(
            scenario,
            MODEL,
            tmp_path / 'bag',
            domain_id=next(fresh_domain_ids()),
            discovery='subnet',
            prefixes=placement(hosts),
            timeout=240,
        )
        dropped = hosts.a.dropped() + hosts.b.dropped() if loss else 0
    ise = compute_metrics(run, MODEL).ise_mm2s
    print(
        f'loss {loss} %: ISE {ise!r} (in-process {expected!r}), real-time factor '
        f'{run.real_time_factor}, '
        f'datagrams dropped {dropped}, samples published again {run.republished}'
    )
    assert ise == expected
    if loss:
        assert dropped > 50  # the loss really hit the DDS traffic (not shared memory)
