"""Every node stops cleanly (exit code 0, within seconds) on SIGINT and on SIGTERM."""

import os
import signal
import time

import pytest
from vsfuzzy_ros.processes import NodeGroup, NodeSpec
from vsfuzzy_ros.testing import fresh_domain_ids

pytestmark = pytest.mark.e2e

NODES = [
    NodeSpec('sim', 'scara_sim', 'sim', {}),
    NodeSpec('controller', 'vsfuzzy_controller', 'controller', {}),
    NodeSpec('planner', 'path_planner', 'planner', {}),
]


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_nodes_stop_cleanly(tmp_path, sig):
    specs = NODES + [
        NodeSpec('recorder', 'vsfuzzy_experiments', 'record', {}, ('-o', str(tmp_path / 'bag')))
    ]
    with NodeGroup(specs, domain_id=next(fresh_domain_ids()), log_dir=tmp_path / 'logs') as group:
        time.sleep(3.0)  # up and running (the sim runs lock-step)
        for proc in group.procs.values():
            assert proc.returncode is None, proc.tail()
            os.killpg(proc.proc.pid, sig)
        t0 = time.monotonic()
        codes = {name: proc.wait(timeout=15) for name, proc in group.procs.items()}
        elapsed = time.monotonic() - t0
        tails = {name: proc.tail(8) for name, proc in group.procs.items() if codes[name] != 0}
    assert codes == {name: 0 for name in codes}, (codes, tails)
    assert elapsed < 10.0
    assert (tmp_path / 'bag' / 'metadata.yaml').exists()  # the recorder closed its bag
