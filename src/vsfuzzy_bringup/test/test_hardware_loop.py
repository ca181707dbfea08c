"""
Closed loop in real time through the hardware bridge and the device emulator.

Planner, controller, bridge, emulator and recorder as separate processes, a UDP link between the
bridge and the emulator.
"""

import os
import re
import signal
import socket
import subprocess
import sys
import threading

import numpy as np
import pytest
from scara_cia402.bus import UDP_MULTICAST_GROUP
from scara_hardware.testing import free_udp_port
from scara_model import load_model
from vsfuzzy_analysis.metrics import compute_metrics
from vsfuzzy_bringup.hardware import BridgeStopped, run_on_hardware
from vsfuzzy_ros.testing import fresh_domain_ids
from vsfuzzy_scenarios.in_process import run_in_process
from vsfuzzy_scenarios.scenario import Scenario

pytestmark = pytest.mark.e2e


def measured(run, model):
    run.theta_true = None  # the board reports counters only: compare measured with measured
    metrics = compute_metrics(run, model)
    assert metrics.ise_mm2s is not None, f'{run.name}: no Cartesian reference in the bag'
    return metrics


@pytest.fixture(scope='module')
def model():
    return load_model()


@pytest.fixture(scope='module')
def simulated_ise(model):
    return measured(run_in_process(Scenario.load('square_200'), model), model).ise_mm2s


def hardware_run(tmp_path, model, *emulator_args, timing='board'):
    """
    Return (metrics, the bridge's last diagnostics, the emulator's log) of a square_200 run.

    Metrics are None when the bridge stopped the arm mid-run (the run raised BridgeStopped).
    """
    bag = tmp_path / f'bag{len(list(tmp_path.iterdir()))}'
    try:
        run, diag = run_on_hardware(
            Scenario.load('square_200'),
            model,
            bag,
            domain_id=next(fresh_domain_ids()),
            board=('127.0.0.1', free_udp_port()),
            emulator_args=emulator_args,
            timing=timing,
        )
        metrics = measured(run, model)
    except BridgeStopped as exc:
        metrics, diag = None, exc.values
    emulator_log = (bag.parent / f'{bag.name}.logs' / 'emulator.log').read_text()
    return metrics, diag, emulator_log


def valid(diag) -> bool:
    """
    Tell whether an attempt counts.

    It does unless a stall of this host (>= 100 ms, seen here now and then) tripped the bridge's
    watchdog (the run stops then, and says so); the trip itself is the bridge doing its job.
    """
    return diag['watchdog_trips'] == '0' and diag['faults'] == ''


def test_square_through_the_bridge_tracks_like_the_simulator(tmp_path, model, simulated_ise):
    """
    Board-synchronous.

    (the bridge publishes /clock from the board, planner and controller run lock-step on it):
    within 25 % of the simulator.  This host is not real-time (a bare Python loop here is 20-30 ms
    late every 0.5 s, sometimes 100 ms), so up to three runs, all reported.
    """
    seen = []
    for _ in range(3):
        m, diag, _ = hardware_run(tmp_path, model)
        seen.append((m and round(m.ise_mm2s, 2), diag['watchdog_trips']))
        if not valid(diag):
            continue
        assert int(diag['frames_good']) > 1000 and diag['frames_bad'] == '0', diag
        assert float(diag['rtt_median_ms']) > 0, diag  # load-dependent: measured, not bounded
        assert m.final_cart_error_mm < 1.0
        if abs(m.ise_mm2s - simulated_ise) <= 0.25 * simulated_ise:
            return
    pytest.fail(
        f'ISE through the bridge (ISE, watchdog trips) {seen}, simulator {simulated_ise:.2f} '
        'mm^2 s: '
        'none within 25 %'
    )


def test_square_over_canopen_tracks_like_the_simulator(tmp_path, model, simulated_ise):
    """
    Drive CiA 402 drives over CANopen (the strict emulator, udp_multicast between processes).

    Board-synchronous, the bridge making SYNC (a SYNC waits up to one period for the last
    sample's command: ``sync_hold``), so the run is the simulator's but for the RPDO taking
    effect at the next SYNC (one sample later: 26.47 -> 25.55 mm^2 s in-process) and the late
    answers beyond one period.  Measured (scripts/bench --only canopen): 26.6-26.9 quiet,
    25.3-28.4 beside two CPU hogs, against the simulator's 26.47: within 10 %, no incomplete
    sample.  A second attempt only when a fault the bridge names stopped the first.
    """
    attempts = []
    for _ in range(2):
        try:
            run, diag = run_on_hardware(
                Scenario.load('square_200'),
                model,
                tmp_path / f'can{len(attempts)}',
                domain_id=next(fresh_domain_ids()),
                emulator_args=(),
                can=('udp_multicast', UDP_MULTICAST_GROUP),
            )
        except (BridgeStopped, RuntimeError) as exc:  # a fault, named: counted, reported
            attempts.append(str(exc))
            continue
        can = measured(run, model)
        print(f'CANopen ISE {can.ise_mm2s:.2f}, simulator {simulated_ise:.2f} mm^2 s; {diag}')
        assert int(diag['can_samples']) > 1000 and diag['can_bad_frames'] == '0', diag
        assert diag['can_incomplete_samples'] == '0' and valid(diag), diag
        assert abs(can.ise_mm2s - simulated_ise) <= 0.10 * simulated_ise, (
            can.ise_mm2s,
            simulated_ise,
            attempts,
        )
        return
    pytest.fail(f'every attempt stopped by a fault: {attempts}')


def test_one_percent_dropped_frames_complete_without_a_watchdog_trip(
    tmp_path, model, simulated_ise
):
    seen = []
    for _ in range(3):
        m, diag, log = hardware_run(tmp_path, model, '--drop', '0.01')
        sent, dropped = (
            int(x) for x in re.search(r'frames sent (\d+), dropped (\d+)', log).groups()
        )
        seen.append((m and round(m.ise_mm2s, 2), diag['watchdog_trips']))
        if m is None:
            continue  # stopped by the bridge: the counts are of a part of the run
        assert 0.004 < dropped / (sent + dropped) < 0.02  # the faults really were injected
        if valid(diag) and m.final_cart_error_mm < 1.0 and m.ise_mm2s < 1.25 * simulated_ise:
            return
    pytest.fail(
        f'with 1 % dropped frames (ISE, watchdog trips) {seen}, simulator {simulated_ise:.2f}'
    )


def test_wall_clock_real_time_through_the_bridge(tmp_path, model, simulated_ise):
    """
    Planner and controller on the wall clock (reference lookahead and interpolation).

    Host stalls reach the arm in this timing (ISE 22-90 mm^2 s over runs here, the real-time
    simulator 28-35), so only completion is held to: no fault, the arm at the end pose, ISE below
    4x the simulator's (a broken loop gives 1e3x and more).
    """
    seen = []
    for _ in range(3):
        m, diag, _ = hardware_run(tmp_path, model, timing='realtime')
        if m is None:
            seen.append(('stopped', diag['faults'][:80]))
            continue
        seen.append(
            (round(m.ise_mm2s, 2), diag['watchdog_trips'], round(m.final_cart_error_mm, 3))
        )
        if valid(diag) and m.final_cart_error_mm < 1.0 and m.ise_mm2s < 4.0 * simulated_ise:
            return
    pytest.fail(
        f'wall-clock real time through the bridge (ISE, trips, final mm) {seen}, '
        f'simulator {simulated_ise:.2f}'
    )


def test_a_run_whose_emulator_cannot_start_stops_before_any_bridge_starts(tmp_path, model):
    """
    A board address another run's emulator holds: the new emulator cannot bind.

    The run stops with that reason; its bridge was never started, so it could not pair with the
    other run's board (and would not: each emulated run has a key of its own).
    """
    import time

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as other_board:
        other_board.bind(('127.0.0.1', 0))
        port = other_board.getsockname()[1]
        t0 = time.monotonic()
        with pytest.raises(RuntimeError, match='the device emulator did not start') as err:
            run_on_hardware(
                Scenario.load('square_200'),
                model,
                tmp_path / 'bag',
                domain_id=next(fresh_domain_ids()),
                board=('127.0.0.1', port),
            )
        assert 'Address already in use' in str(err.value)
        assert time.monotonic() - t0 < 30
        other_board.settimeout(0.5)
        with pytest.raises(socket.timeout):
            other_board.recvfrom(2048)  # no bridge ever said HELLO to the other board
    logs = tmp_path / 'bag.logs'
    assert not (logs / 'bridge.log').exists()


# ---- a starved controller: the bridge stops the arm under control -------------------------------
STOP_S, RUN_S = 0.15, 0.15  # the controller stopped for 150 ms, then running for 150 ms, again
EXCURSION_RAD = 0.2  # issue 27: no joint more than this beyond where the fault was detected


def child_running(fragment: str) -> int | None:
    """Return the pid of this process's child whose command line holds ``fragment``."""
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            with open(f'/proc/{entry}/stat') as f:
                ppid = int(f.read().rsplit(')', 1)[1].split()[1])
            with open(f'/proc/{entry}/cmdline', 'rb') as f:
                cmdline = f.read().decode(errors='replace')
        except (OSError, ValueError, IndexError):
            continue
        if ppid == os.getpid() and fragment in cmdline:
            return int(entry)
    return None


class Starver(threading.Thread):
    """
    Stops the run's controller process (SIGSTOP) for STOP_S, lets it run RUN_S, ``cycles`` times.

    It begins when :attr:`started` is set (the runner's ``on_start``: the path under way).
    """

    def __init__(self, cycles: int = 4) -> None:
        super().__init__(daemon=True)
        self.started, self.done = threading.Event(), threading.Event()
        self.cycles, self.stops, self.problem = cycles, 0, ''

    def run(self) -> None:
        if not self.started.wait(120.0) or self.done.is_set():
            self.problem = 'the path never started'
            return
        pid = child_running('vsfuzzy_controller/controller')
        if pid is None:
            self.problem = 'no controller process'
            return
        try:
            while self.stops < self.cycles and not self.done.is_set():
                os.kill(pid, signal.SIGSTOP)
                self.stops += 1
                try:
                    self.done.wait(STOP_S)  # the fault injected: its duration, not a wait
                finally:
                    os.kill(pid, signal.SIGCONT)
                self.done.wait(RUN_S)
        except ProcessLookupError:
            pass  # the run ended and took the controller with it


def joint_topics(bag):
    """Return {topic: [(stamp ns, position)]} of joint_states and joint_reference (mcap reader)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out = {'/joint_states': [], '/joint_reference': []}
    for path in sorted(bag.glob('*.mcap')):
        with path.open('rb') as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for _, channel, _, msg in reader.iter_decoded_messages(topics=list(out)):
                stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
                out[channel.topic].append((stamp, tuple(msg.position)))
    return {topic: sorted(rows) for topic, rows in out.items()}


def excursion_after_stop(bag, stop_stamp: int) -> tuple[list[float], list[float] | None]:
    """
    Return per joint the largest |theta - theta(stop)| and |theta - theta_ref(stop)| [rad].

    After the sample the bridge detected the fault at (its ``stop_stamp_ns``), over every later
    joint_states of the bag; theta_ref(stop) is the newest reference at or before that sample
    (None when the recorder has none: under load it can match the planner late).
    """
    topics = joint_topics(bag)
    states = topics['/joint_states']
    stamps = [s for s, _ in states]
    at = stamps.index(stop_stamp)
    start = np.array(states[at][1])
    refs = [p for s, p in topics['/joint_reference'] if s <= stop_stamp]
    later = np.array([p for _, p in states[at:]])
    assert len(later) > 40, f'only {len(later)} samples after the stop: the stop is not recorded'
    beyond = [float(v) for v in np.abs(later - start).max(axis=0)]
    if not refs:
        return beyond, None
    return beyond, [float(v) for v in np.abs(later - np.array(refs[-1])).max(axis=0)]


def starved_run(tmp_path, model, n: int):
    """Return (the BridgeStopped, excursions) of a square_200 run with its controller starved."""
    bag = tmp_path / f'starved{n}'
    starver = Starver()
    starver.start()
    try:
        with pytest.raises(BridgeStopped) as stopped:
            run_on_hardware(
                Scenario.load('square_200'),
                model,
                bag,
                domain_id=next(fresh_domain_ids()),
                board=('127.0.0.1', free_udp_port()),
                emulator_args=(),
                on_start=starver.started.set,
            )
    finally:
        starver.done.set()
        starver.join(timeout=10.0)
    # Zero stops: this host's load starved the controller first (its answers too late from the
    # enable on) — the same fault, counted in the figures.
    assert not starver.problem, starver.problem
    values = stopped.value.values
    return stopped.value, starver.stops, excursion_after_stop(bag, int(values['stop_stamp_ns']))


def test_a_starved_controller_is_stopped_under_control_within_0_2_rad(tmp_path, model):
    """
    Issue 27's case: the controller SIGSTOPped for 150 ms every 300 ms, two CPU hogs beside.

    Board-synchronous square_200.  Its answers stop for 30 samples, more than the bridge's
    watchdog_samples (20): the watchdog latches, the bridge brakes to standstill, then 0 V, and
    the run ends (BridgeStopped: exit 1 in the CLI) with the reason in one line.  After the
    sample the fault was detected at, no joint moves more than 0.2 rad (the path's 1.05 rad/s
    peak brakes in under 0.05 rad: test_drive.py), nor more than 0.2 rad from its reference
    there (when the bag has it: under load the recorder can match the planner late; at least
    one run must).  Three runs, every figure printed.
    """
    hogs = [subprocess.Popen([sys.executable, '-c', 'while True: pass']) for _ in range(2)]
    figures = []
    try:
        for n in range(3):
            stopped, stops, (beyond, from_ref) = starved_run(tmp_path, model, n)
            message = str(stopped)
            figures.append((np.round(beyond, 4), from_ref and np.round(from_ref, 4), message))
            print(
                f'starved run {n} ({stops} SIGSTOPs): beyond the fault {figures[-1][0]} rad, '
                f'from the reference there {figures[-1][1]} rad: {message}'
            )
            assert '\n' not in message and 'the hardware bridge stopped the arm' in message
            assert 'watchdog' in message, message
            assert max(beyond) <= EXCURSION_RAD, figures
            assert from_ref is None or max(from_ref) <= EXCURSION_RAD, figures
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()
    assert any(f[1] is not None for f in figures), 'no run recorded its reference'
