"""Every node stops cleanly (exit code 0, within seconds, no Traceback) on a signal, any time."""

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


# What each node logs once it runs.
RUNNING = {
    'sim': 'controller connected',
    'controller': 'controller, ',
    'planner': 'planned ',
    'recorder': 'recording to ',
}


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_nodes_stop_cleanly(tmp_path, sig):
    specs = NODES + [
        NodeSpec('recorder', 'vsfuzzy_experiments', 'record', {}, ('-o', str(tmp_path / 'bag')))
    ]
    with NodeGroup(specs, domain_id=next(fresh_domain_ids()), log_dir=tmp_path / 'logs') as group:
        # Up and running: each node has said so (the sim has its controller, the recorder its
        # topics), whatever the load.
        assert wait_until(lambda: all(m in group[n].log() for n, m in RUNNING.items()), 60.0), {
            n: group[n].tail(3) for n in RUNNING
        }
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


SIGHUP_CAUGHT = 1 << (signal.SIGHUP - 1)  # /proc/PID/status SigCgt bit of SIGHUP


def owns_signals(pid: int) -> bool:
    """
    Return True once the node's console script (vsfuzzy_ros.entry) handles the signals.

    Python by itself catches SIGINT but not SIGHUP: a caught SIGHUP is the entry point's handler.
    """
    try:
        with open(f'/proc/{pid}/status') as status:
            for line in status:
                if line.startswith('SigCgt:'):
                    return bool(int(line.split()[1], 16) & SIGHUP_CAUGHT)
    except OSError:
        return False
    return False


def wait_until(condition, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > end:
            return False
        time.sleep(0.005)
    return True


# When the signal comes, counted from the moment the entry point owns the signals: at once (the
# imports: rclpy, numpy, the node's modules), a little later (rclpy.init, the node's parameters
# being declared; on this host about 0.2-1 s after the entry), and once the node has logged its
# first line (constructed: the first spins).
MOMENTS = [
    (signal.SIGINT, 0.0),
    (signal.SIGTERM, 0.0),
    (signal.SIGINT, 0.25),
    (signal.SIGTERM, 0.6),
    (signal.SIGHUP, 0.4),
    (signal.SIGINT, 'logged'),
    (signal.SIGTERM, 'logged'),
]


@pytest.mark.parametrize(
    'sig, moment', MOMENTS, ids=[f'{s.name}-{m}' for s, m in MOMENTS]
)
def test_a_signal_during_start_up_ends_every_node_with_0_and_no_traceback(tmp_path, sig, moment):
    specs = NODES + [
        NodeSpec('recorder', 'vsfuzzy_experiments', 'record', {}, ('-o', str(tmp_path / 'bag')))
    ]
    with NodeGroup(specs, domain_id=next(fresh_domain_ids()), log_dir=tmp_path / 'logs') as group:
        procs = group.procs.values()
        assert wait_until(lambda: all(owns_signals(p.proc.pid) for p in procs), 30.0)
        if moment == 'logged':
            assert wait_until(lambda: all('[INFO]' in p.log() for p in procs), 30.0)
        else:
            time.sleep(moment)  # the moment under test, not a synchronisation
        for proc in procs:
            os.kill(proc.proc.pid, sig)
        codes = {name: proc.wait(timeout=15) for name, proc in group.procs.items()}
        logs = {name: proc.log() for name, proc in group.procs.items()}
    assert codes == {name: 0 for name in codes}, (codes, logs)
    assert not [name for name, log in logs.items() if 'Traceback' in log], logs
