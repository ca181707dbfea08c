"""
Closed loop in real time through the hardware bridge and the device emulator.

Planner, controller, bridge, emulator and recorder as separate processes, a UDP link between the
bridge and the emulator.
"""

import re
import socket

import pytest
from scara_model import load_model
from vsfuzzy_experiments.experiment import run_in_process, run_on_hardware, Scenario
from vsfuzzy_experiments.metrics import compute_metrics
from vsfuzzy_ros.testing import fresh_domain_ids

pytestmark = pytest.mark.e2e


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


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
    bag = tmp_path / f'bag{len(list(tmp_path.iterdir()))}'
    run, diag = run_on_hardware(
        Scenario.load('square_200'),
        model,
        bag,
        domain_id=next(fresh_domain_ids()),
        board=('127.0.0.1', free_udp_port()),
        emulator_args=emulator_args,
        timing=timing,
    )
    emulator_log = (bag.parent / f'{bag.name}.logs' / 'emulator.log').read_text()
    return measured(run, model), diag, emulator_log


def valid(diag) -> bool:
    """
    Tell whether an attempt counts.

    It does unless a stall of this host (>= 100 ms, seen here now and then) tripped the bridge's
    watchdog; the trip itself is the bridge doing its job.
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
        seen.append((round(m.ise_mm2s, 2), diag['watchdog_trips']))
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


def test_square_over_canopen_tracks_like_the_board_link(tmp_path, model):
    """
    Drive CiA 402 drives over CANopen (udp_multicast between processes), the bridge making SYNC.

    The ISE within 15 % of the board link's, both through the bridge and board-synchronous; no
    incomplete sample.  Up to three pairs (this host is not real-time), all reported.
    """
    seen = []
    for _ in range(3):
        link, link_diag, _ = hardware_run(tmp_path, model)
        bag = tmp_path / f'can{len(seen)}'
        run, diag = run_on_hardware(
            Scenario.load('square_200'),
            model,
            bag,
            domain_id=next(fresh_domain_ids()),
            emulator_args=(),
            can=('udp_multicast', '239.74.163.2'),
        )
        can = measured(run, model)
        seen.append(
            (round(link.ise_mm2s, 2), round(can.ise_mm2s, 2), diag['can_incomplete_samples'])
        )
        if not (valid(diag) and valid(link_diag)):
            continue
        assert int(diag['can_samples']) > 1000 and diag['can_bad_frames'] == '0', diag
        if (
            abs(can.ise_mm2s - link.ise_mm2s) <= 0.15 * link.ise_mm2s
            and diag['can_incomplete_samples'] == '0'
        ):
            return
    pytest.fail(f'(link ISE, CANopen ISE, incomplete samples) {seen}: none within 15 % and whole')


def test_one_percent_dropped_frames_complete_without_a_watchdog_trip(
    tmp_path, model, simulated_ise
):
    seen = []
    for _ in range(3):
        m, diag, log = hardware_run(tmp_path, model, '--drop', '0.01')
        sent, dropped = (
            int(x) for x in re.search(r'frames sent (\d+), dropped (\d+)', log).groups()
        )
        assert 0.004 < dropped / (sent + dropped) < 0.02  # the faults really were injected
        seen.append((round(m.ise_mm2s, 2), diag['watchdog_trips']))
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
