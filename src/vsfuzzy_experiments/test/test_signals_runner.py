"""
A runner that gets a signal mid-run ends whole: no process of it remains, its bag is closed.

``scripts/experiment`` as a user starts it (a real process tree: the runner and its four nodes),
then SIGTERM, SIGHUP, SIGINT or SIGKILL to the runner.  Its processes are found by a marker in
their environment (every node inherits the runner's), so a node that escaped its process group is
found too.  Then a new run on the same domain exits 0 and computes what the in-process loop
computes (no leftover hears it, or is heard).
"""

import os
from pathlib import Path
import signal
import subprocess
import time
import uuid

import numpy as np
import pytest
from scara_model import load_model
from vsfuzzy_analysis.runs import load_bag
from vsfuzzy_ros.domains import lease_domain
from vsfuzzy_scenarios.in_process import run_in_process
from vsfuzzy_scenarios.scenario import Scenario

pytestmark = pytest.mark.e2e

ROOT = Path(__file__).resolve().parents[3]
SCENARIO = 'joint_move'  # 3.5 s of path: the shortest run of every node
BOUND_S = 5.0  # the bound: no process of the run left 5 s after the signal
STARTED_S = 120.0  # s for set-up, start and discovery of a run on a loaded host


def processes_with(marker: str) -> list[int]:
    """Return the pids of the processes whose environment holds ``marker``."""
    pids = []
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            if marker.encode() in (entry / 'environ').read_bytes():
                pids.append(int(entry.name))
        except OSError:  # ended meanwhile, or not ours to read
            continue
    return pids


def described(pids: list[int]) -> list[str]:
    """Return each pid with its command line and state (what a failure names)."""
    out = []
    for pid in pids:
        try:
            cmd = (Path('/proc') / str(pid) / 'cmdline').read_bytes().replace(b'\0', b' ')
            state = (Path('/proc') / str(pid) / 'stat').read_text().split(') ')[1][0]
        except OSError:
            continue
        out.append(f'{pid} [{state}] {cmd.decode(errors="replace")[:160]}')
    return out


def wait_for(condition, timeout: float, poll: float = 0.02) -> bool:
    end = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > end:
            return False
        time.sleep(poll)
    return True


def start_runner(out: Path, domain: int, marker: str) -> tuple[subprocess.Popen, Path]:
    env = dict(os.environ, VSFUZZY_DOMAIN=str(domain), VSFUZZY_RUN_MARKER=marker)
    log = out.with_suffix('.stderr')
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(log, 'wb') as stderr:
        proc = subprocess.Popen(
            [str(ROOT / 'scripts' / 'experiment'), SCENARIO, '--out', str(out)],
            stdout=subprocess.DEVNULL,
            stderr=stderr,
            env=env,
            start_new_session=True,
        )
    return proc, log


def free_domain() -> int:
    with lease_domain(seed=os.getpid() ^ time.time_ns()) as lease:
        return lease.id


def start_on_a_free_domain(out: Path, marker: str) -> tuple[subprocess.Popen, Path, int]:
    """
    Start a runner on a domain free a moment ago; again on another if it was taken meanwhile.

    Between the free id's check and the runner's own lease another test process (a second colcon
    lane) may lease it: the runner then refuses at once ("in use by another run"), a cause this
    detects and counts, never a reason to judge a later try only.
    """
    for attempt in range(1, 4):
        domain = free_domain()
        runner, log = start_runner(out, domain, marker)
        wait_for(lambda: runner.poll() is not None or b's planned' in log.read_bytes(), STARTED_S)
        if runner.poll() is None or b'is in use by another run' not in log.read_bytes():
            if attempt > 1:
                print(f'domain taken before the runner leased it: {attempt - 1} time(s)')
            return runner, log, domain
    raise AssertionError(
        f'three free domains taken before the runner leased each: {log.read_text()}'
    )


@pytest.mark.parametrize(
    'sig',
    [signal.SIGTERM, signal.SIGHUP, signal.SIGINT, signal.SIGKILL],
    ids=['SIGTERM', 'SIGHUP', 'SIGINT', 'SIGKILL'],
)
def test_a_signalled_runner_leaves_no_process_and_the_next_run_is_exact(tmp_path, sig):
    marker = f'vsfuzzy-signal-test-{uuid.uuid4().hex}'
    runner, log, domain = start_on_a_free_domain(tmp_path / 'first', marker)
    try:
        # Mid-run: the planner streams (the runner prints the planned time), all four nodes up.
        assert wait_for(lambda: b's planned' in log.read_bytes(), STARTED_S), log.read_text()
        nodes = set(processes_with(marker)) - {runner.pid}
        assert len(nodes) == 4, (nodes, log.read_text())
        t0 = time.monotonic()
        runner.send_signal(sig)
        code = runner.wait(timeout=BOUND_S + 5.0)
        gone = wait_for(lambda: not processes_with(marker), BOUND_S + 5.0)
        elapsed = time.monotonic() - t0
        left = described(processes_with(marker))
    finally:
        for pid in processes_with(marker):  # a failed test leaves nothing either
            os.kill(pid, signal.SIGKILL)
    print(f'{sig.name}: runner exit {code}, its processes gone after {elapsed:.2f} s')
    assert gone and elapsed < BOUND_S, (elapsed, left, log.read_text())
    assert code == (-sig if sig == signal.SIGKILL else 128 + sig), log.read_text()
    if sig != signal.SIGKILL:
        assert f'interrupted ({sig.name})' in log.read_text()
    # The recorder closed its bag (on the runner's SIGTERM, or on the one its parent's death sent).
    bags = list((tmp_path / 'first').glob(f'{SCENARIO}*/{SCENARIO}*/metadata.yaml'))
    assert len(bags) == 1, list((tmp_path / 'first').rglob('*'))

    second, log2 = start_runner(tmp_path / 'second', domain, marker)
    assert second.wait(timeout=STARTED_S + 120.0) == 0, log2.read_text()
    (bag,) = [
        p.parent for p in (tmp_path / 'second').glob(f'{SCENARIO}*/{SCENARIO}*/metadata.yaml')
    ]
    model = load_model()
    dds = load_bag(bag, sample_time=model.sample_time)
    scenario = Scenario.load(SCENARIO)
    scenario.name = f'{SCENARIO}_{scenario.controller_name}'
    local = run_in_process(scenario, model)
    assert np.array_equal(dds.theta_true, local.theta_true)
    assert np.array_equal(dds.torque, local.torque)
