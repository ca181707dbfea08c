"""
The hardware bridge against the device emulator.

Real processes, a real UDP or serial (pty) link.
"""

import gc
import math
import os
import re
import socket
import threading
import time

from diagnostic_msgs.msg import DiagnosticStatus
import pytest
from scara_hardware.bridge_settings import brake_law, default_parameters
from scara_hardware.testing import (
    diagnostics,
    Driver as SharedDriver,
    free_udp_port,
    TEST_BRIDGE,
    wait_for,
)
from scara_model import load_model
from std_msgs.msg import Bool
from vsfuzzy_ros.joint_state import make_joint_state, stamp_to_ns
from vsfuzzy_ros.processes import NodeGroup, NodeSpec
from vsfuzzy_ros.testing import fresh_domain_ids

pytestmark = pytest.mark.e2e
MODEL = load_model()
EMULATOR = ('scara_fake_hardware', 'device_emulator')  # (package, executable)
BRIDGE = ('scara_hardware', 'hardware_bridge')
NAMES = MODEL.joint_names


class Driver(SharedDriver):
    """The shared test node, and a velocity servo."""

    def servo(self, target, gain, samples: int) -> None:
        """Act as a velocity servo: tau = gain (target - w) [N m] for ``samples`` samples."""
        gc.disable()
        try:
            for _ in range(samples):
                n = len(self.states)
                deadline = time.monotonic() + 10.0
                while len(self.states) == n:
                    self.executor.spin_once(timeout_sec=0.1)
                    assert time.monotonic() < deadline, 'no joint_states for 10 s'
                w = self.states[-1].velocity
                tau = [k * (t - v) for k, t, v in zip(gain, target, w)]
                self.cmd.publish(make_joint_state(NAMES, self.states[-1].header.stamp, effort=tau))
        finally:
            gc.enable()


def bridge_group(tmp_path, port, *, emulator_args=(), bridge=None):
    domain = next(fresh_domain_ids())
    specs = [
        NodeSpec(
            'emulator',
            'scara_fake_hardware',
            'device_emulator',
            {},
            ('--udp', f'127.0.0.1:{port}', *emulator_args),
        ),
        NodeSpec(
            'bridge',
            'scara_hardware',
            'hardware_bridge',
            {'port': port, **TEST_BRIDGE, **(bridge or {})},
        ),
    ]
    return NodeGroup(specs, domain_id=domain, log_dir=tmp_path), domain


def effort(msg):
    return tuple(round(e, 3) for e in msg.effort)


def diagnostic(d, predicate, timeout: float = 10.0) -> dict:
    """Return the values of the first /diagnostics from now on that satisfy ``predicate``."""
    d.diag.clear()
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        d.executor.spin_once(timeout_sec=0.05)
        for msg in d.diag:
            values = {kv.key: kv.value for kv in msg.status[0].values}
            if predicate(values):
                return values
        d.diag.clear()
    raise AssertionError(f'no matching /diagnostics within {timeout} s')


PARAMS = default_parameters()
STANDSTILL = PARAMS['standstill_speed']  # rad/s
LAW = brake_law(PARAMS, MODEL)


def brake_samples_bound(velocity) -> int:
    """
    Return the samples a controlled stop from ``velocity`` [rad/s] may take, derived from the law.

    Per joint: at the saturated deceleration a down to a tc, then exponential with the time
    constant tc down to the standstill speed s: (w - a tc) / a + tc ln(min(w, a tc) / s); the
    slowest joint counts.  Times 1.5 for the sample's delay in the loop (with it the linear
    range decays as a double root, not exp(-T / tc)), plus 3 samples: the stop's command reaching
    the board, the standstill sample's 0 V reaching it, one sample of this host's jitter.
    Friction only shortens it; these slow test motions never reach the torque limits.
    """
    tc, worst = LAW.time_constant, 0.0
    for w, a in zip(map(abs, velocity), LAW.deceleration):
        saturated = max(w - a * tc, 0.0) / a
        linear = tc * math.log(max(min(w, a * tc) / STANDSTILL, 1.0))
        worst = max(worst, saturated + linear)
    return math.ceil(1.5 * worst / MODEL.sample_time) + 3


def check_stop(states, stop_stamp: int, commanded) -> dict:
    """
    Check a stop that began at the sample stamped ``stop_stamp`` [ns] (the bridge's own figure).

    * it takes effect within 2 samples: the output is no longer ``commanded`` at most 2 samples
      after the stop's (the stop's command reaches the board by the next tick, or one later when
      this host is slow);
    * while any joint is faster than the standstill speed the output brakes: not zero, and its
      power against the previous sample's velocity (what the bridge computed it from) <= 0;
    * 0 V within 2 samples of the first sample at standstill, and never before, and from then on;
    * all of it within :func:`brake_samples_bound` of the speed at the stop.

    Returns the figures: samples to the first braking output, samples to 0 V, the bound.
    """
    stamps = [stamp_to_ns(m.header.stamp) for m in states]
    i0 = stamps.index(stop_stamp)
    after = states[i0:]
    i_b = next(i for i, m in enumerate(after) if i > 0 and effort(m) != approx(commanded))
    i_z = next(i for i, m in enumerate(after) if i > 0 and effort(m) == (0.0, 0.0))
    still = [all(abs(v) <= STANDSTILL for v in m.velocity) for m in after]
    first_still = still.index(True)
    bound = brake_samples_bound(after[0].velocity)
    figures = {'to_brake': i_b, 'to_zero': i_z, 'bound': bound, 'first_still': first_still}
    assert i_b <= 2, figures
    assert 1 <= i_z - first_still <= 2 or (first_still == 0 and i_z <= 2), figures
    braking = after[i_b:i_z]
    for prev, m in zip(after[i_b - 1 :], braking):  # noqa: E203 (ruff format's slice spacing)
        assert effort(m) != (0.0, 0.0), figures
        assert sum(t * v for t, v in zip(m.effort, prev.velocity)) <= 0.01, (figures, m, prev)
    assert all(effort(m) == (0.0, 0.0) for m in after[i_z:]), figures
    assert i_z <= bound, figures
    return figures


def approx(torque):
    return pytest.approx(torque, abs=0.01)


WATCHDOG_WINDOW_S = 10 * MODEL.sample_time  # watchdog_samples 10 (the watchdog test's)


def stall_seen(answered, before: dict, after: dict, window: float) -> str:
    """
    Return the stall that explains an early watchdog trip ('' when none is seen).

    ``answered``: the Driver's (stamp answered, sent) pairs [ns] of the attempt; ``before`` /
    ``after``: the bridge's /diagnostics values before the attempt and at the trip.  Seen: an
    answer that went out ``window`` [s] or more after its sample, two answered samples more than
    ``window`` apart (this process stalled and answered only the newest), or the bridge's STATUS
    frames later than ``window`` during the attempt (its link thread stalled).
    """
    lags = [(sent - stamp) * 1e-9 for stamp, sent in answered]
    gaps = [(b[0] - a[0]) * 1e-9 for a, b in zip(answered, answered[1:])]
    late = float(after['max_lateness_ms']) * 1e-3
    if lags and max(lags) >= window:
        return f'an answer {max(lags) * 1e3:.0f} ms after its sample'
    if gaps and max(gaps) > window:
        return f'answered samples {max(gaps) * 1e3:.0f} ms apart'
    if late >= window and late > float(before['max_lateness_ms']) * 1e-3:
        return f'the bridge got a STATUS frame {late * 1e3:.0f} ms late'
    return ''


def test_starts_disabled_then_drives_and_the_watchdog_stops_within_two_samples(tmp_path):
    port = free_udp_port()
    group, domain = bridge_group(
        tmp_path, port, bridge={'watchdog_samples': 10, 'diagnostics_period': 0.1}
    )
    with group:
        d = Driver(domain)
        try:
            d.wait_states(20)
            assert all(effort(m) == (0.0, 0.0) for m in d.states)  # starts at 0 V
            d.answer((5.0, 0.5), 20)
            assert effort(d.states[-1]) == (0.0, 0.0)  # disabled: commands ignored
            # The watchdog trips at the 11th sample after the last one answered.  It trips
            # earlier only when an answer came more than 10 samples (50 ms) late: a stall of this
            # host (20-30 ms every 0.5 s here, more under load), which is the watchdog working.
            # An early trip is retried only when the test sees that cause — its own answers 50 ms
            # or more behind their sample, or the bridge's STATUS frames 50 ms late — and counted;
            # an early trip without it fails at once.
            retries = []
            while True:
                assert d.reset().success
                before = diagnostic(d, lambda v: True)
                d.answered.clear()
                assert d.enable().success
                d.answer((5.0, 0.5), 15)
                last = stamp_to_ns(d.states[-1].header.stamp)  # the last sample answered
                values = diagnostic(d, lambda v: 'watchdog' in v['faults'])
                stop = int(values['stop_stamp_ns'])
                d.wait_states(brake_samples_bound((10.0, 10.0)) + 5)
                stamps = [stamp_to_ns(m.header.stamp) for m in d.states]
                k_last, k_stop = stamps.index(last), stamps.index(stop)
                if k_stop - k_last == 11:
                    break
                cause = stall_seen(d.answered, before, values, WATCHDOG_WINDOW_S)
                assert k_stop - k_last < 11 and cause and len(retries) < 3, (
                    k_stop - k_last, cause, retries
                )
                retries.append(cause)
            print('watchdog stop:', check_stop(d.states, stop, (5.0, 0.5)), 'retries:', retries)
            values = diagnostic(d, lambda v: v['output_mode'] == 'off')
            assert 'command watchdog' in values['faults'] and int(values['watchdog_trips']) >= 1
            assert int(values['brakes']) >= 1 and values['brake_timeouts'] == '0', values
            assert d.diag[-1].status[0].level == DiagnosticStatus.ERROR
            refused = d.enable()
            assert not refused.success and 'watchdog' in refused.message
            assert d.reset().success
            assert d.enable().success
        finally:
            d.close()


def test_late_answers_are_stale_and_trip_the_watchdog(tmp_path):
    """A controller that answers every sample, but 3 samples late (stamped so): never fresh."""
    port = free_udp_port()
    group, domain = bridge_group(
        tmp_path, port, bridge={'diagnostics_period': 0.1, 'command_age_samples': 2}
    )
    with group:
        d = Driver(domain)
        try:
            d.wait_states(10)
            assert d.enable().success
            d.answer((0.0, 0.0), 10)  # armed (fresh, or stale: both arm it)
            for _ in range(40):
                n = len(d.states)
                while len(d.states) == n:
                    d.executor.spin_once(timeout_sec=0.1)
                d.cmd.publish(make_joint_state(NAMES, d.states[-4].header.stamp, effort=(0, 0)))
            values = diagnostic(d, lambda v: 'watchdog' in v['faults'])
        finally:
            d.close()
    # command_age_samples 2: a 3-sample-old answer is stale; watchdog_samples 20 after the last
    # fresh one it trips, whatever keeps arriving.
    assert int(values['stale_commands']) >= 20 and 'at most 2 samples old' in values['faults']


def test_a_controller_frozen_at_the_paths_peak_speed_is_braked_within_0_2_rad(tmp_path):
    """
    The test's controller holds the joints at the shipped paths' peak speeds, then stops dead.

    A velocity servo (tau = K (w_target - w)) brings the joints to (1.6, 2.1) rad/s, then no
    answer at all: the board keeps the last torque, the watchdog (20 samples) latches, the bridge
    brakes.  After the sample the fault was detected at no joint moves more than 0.2 rad (issue
    27); the law's bound at that speed is about 0.08 rad (test_drive.py).
    """
    target, gain = (1.6, 2.1), (60.0, 5.0)  # rad/s; N m s/rad: time constants ~30 and 20 ms
    port = free_udp_port()
    group, domain = bridge_group(tmp_path, port, bridge={'diagnostics_period': 0.1})
    with group:
        d = Driver(domain)
        try:
            d.wait_states(10)
            assert d.enable().success
            d.servo(target, gain, 80)
            speed = tuple(d.states[-1].velocity)
            values = diagnostic(d, lambda v: 'watchdog' in v['faults'])
            stop = int(values['stop_stamp_ns'])
            d.wait_states(brake_samples_bound((10.0, 10.0)) + 5)
            values = diagnostic(d, lambda v: v['output_mode'] == 'off')
        finally:
            d.close()
    stamps = [stamp_to_ns(m.header.stamp) for m in d.states]
    at = stamps.index(stop)
    start = d.states[at].position
    beyond = [max(abs(m.position[j] - start[j]) for m in d.states[at:]) for j in (0, 1)]
    print(
        f'frozen at {speed} rad/s, {d.states[at].velocity} at the fault: {beyond} rad beyond it,'
        f' braked {values["brake_samples"]} samples'
    )
    assert all(abs(w - t) < 0.2 for w, t in zip(speed, target)), speed  # the case it is about
    assert int(values['brakes']) == 1 and values['brake_timeouts'] == '0', values
    assert max(beyond) <= 0.2, beyond


def test_a_bridge_stopped_while_the_arm_moves_brakes_it_before_it_exits(tmp_path):
    """SIGINT to the bridge at 1.6 / 2.1 rad/s: its last samples are at standstill, then 0 V."""
    port = free_udp_port()
    group, domain = bridge_group(tmp_path, port)
    with group:
        d = Driver(domain)
        try:
            d.wait_states(10)
            assert d.enable().success
            d.servo((1.6, 2.1), (60.0, 5.0), 80)
            moving = tuple(d.states[-1].velocity)
            first = len(d.states)
            stopper = threading.Thread(target=group['bridge'].stop)
            stopper.start()
            while stopper.is_alive():
                d.executor.spin_once(timeout_sec=0.01)
            stopper.join()
            d.spin(0.2)  # joint_states still on their way
        finally:
            d.close()
        log = group['bridge'].log()
    after = d.states[first:]
    # The brake begins where the output's power against the motion turns negative (before: the
    # servo's last torque, held by the board while the SIGINT reaches the bridge).
    braking = next(
        i
        for i, (prev, m) in enumerate(zip(after, after[1:]), 1)
        if sum(t * v for t, v in zip(m.effort, prev.velocity)) < 0.0
    )
    print(
        f'stopped at {moving} rad/s: braking from sample {braking} of {len(after)} to the exit, '
        f'last {after[-1].velocity} rad/s'
    )
    assert min(moving) > 1.0 and 'bridge stopped' in log
    assert all(abs(v) <= STANDSTILL for v in after[-1].velocity), after[-1]  # still, then 0 V
    assert len(after) - braking <= brake_samples_bound(moving), (braking, len(after))


def test_disable_and_estop_brake_within_two_samples_then_give_zero_output(tmp_path):
    port = free_udp_port()
    group, domain = bridge_group(tmp_path, port, bridge={'diagnostics_period': 0.1})
    with group:
        d = Driver(domain)
        try:
            d.wait_states(10)
            assert d.enable().success
            d.answer((-4.0, 0.3), 40)
            assert effort(d.states[-1]) == approx((-4.0, 0.3))
            assert d.enable(False).success
            values = diagnostic(d, lambda v: v['enabled'] == 'False')
            d.answer((-4.0, 0.3), brake_samples_bound((10.0, 10.0)) + 5)  # commands keep coming
            disabled = check_stop(d.states, int(values['stop_stamp_ns']), (-4.0, 0.3))
            assert d.enable().success
            d.answer((-4.0, 0.3), 20)
            assert effort(d.states[-1]) == approx((-4.0, 0.3))
            published = stamp_to_ns(d.states[-1].header.stamp)
            d.estop.publish(Bool(data=True))
            d.answer((-4.0, 0.3), 3)
            values = diagnostic(d, lambda v: v['estop'] == 'True')
            d.answer((-4.0, 0.3), brake_samples_bound((10.0, 10.0)) + 5)
            stop = int(values['stop_stamp_ns'])
            estop = check_stop(d.states, stop, (-4.0, 0.3))
            # From the e-stop to its effect, as the CANopen twin bounds it: the commanded torque
            # is gone within 3 samples of the first sample after the e-stop (one to reach the
            # bridge over DDS, the stop's command reaching the board by its next tick, the
            # sample that reports it).
            stamps = [stamp_to_ns(m.header.stamp) for m in d.states]
            late = stamps.index(stop) + estop['to_brake'] - (stamps.index(published) + 1)
            delivery = (stop - published) / 1e6
            print(f'disable: {disabled}; e-stop: {estop}, reached the bridge in {delivery} ms, '
                  f'in effect {late} samples after the first sample after it')
            assert 0 <= late <= 3, (late, estop, delivery)
            res = d.enable()
            assert not res.success and 'emergency stop' in res.message  # latched
            assert 'emergency stop' in d.reset().message
            assert d.enable().success
        finally:
            d.close()
        bridge_log = group['bridge'].log()
    assert 'EMERGENCY STOP: braking to standstill' in bridge_log


def test_counters_wrap_and_the_link_comes_back_after_the_emulator_restarts(tmp_path):
    port = free_udp_port()
    near_wrap = 2**32 - 200  # the base counter wraps as soon as the arm moves +
    group, domain = bridge_group(
        tmp_path, port, emulator_args=('--counter-offset', str(near_wrap), '0')
    )
    with group:
        d = Driver(domain)
        try:
            d.wait_states(10)
            start = d.states[-1].position[0]
            assert d.enable().success
            d.answer((10.0, 0.0), 100)  # the base turns +
            moved = d.states[-1].position[0] - start
            assert 0.05 < moved < 1.0  # continuous through 2^32
            group['emulator'].stop()  # the board disappears
            d.spin(1.0)
            n_before = len(d.states)
            spec = NodeSpec(
                'emulator2', *EMULATOR, {}, ('--udp', f'127.0.0.1:{port}')
            )
            from vsfuzzy_ros.processes import NodeProcess

            again = NodeProcess(spec, group.env, tmp_path)
            try:
                d.wait_states(20, timeout=30)  # it reconnected
                assert len(d.states) > n_before
                d.spin(1.2)
                values = {kv.key: kv.value for kv in d.diag[-1].status[0].values}
                assert int(values['timeouts']) >= 1 and int(values['reconnects']) >= 2
                assert (
                    values['connected'] == 'True' and values['enabled'] == 'False'
                )  # re-enable by hand
                # Latched while enabled: the link loss, or (when stopping the emulator took longer
                # than the watchdog's 100 ms) the watchdog first.
                assert (
                    'link lost while enabled' in values['faults'] or 'watchdog' in values['faults']
                )
            finally:
                again.stop()
        finally:
            d.close()


def test_a_stalled_board_host_costs_one_reconnect_and_no_bad_frame(tmp_path):
    """
    The emulator's process is stopped for 0.5 s (a stall of its host, as CI machines have).

    The bridge's link times out (0.25 s) and re-opens; the board, resuming, still sends a STATUS of
    the old session before it reads the new handshakes and answers the HELLOs retried meanwhile:
    all of that is genuine and late, counted stale, not bad, and one handshake takes over.
    """
    import signal

    port = free_udp_port()
    group, domain = bridge_group(tmp_path, port)
    with group:
        d = Driver(domain)
        try:
            d.wait_states(20)
            emulator = group['emulator'].proc
            os.kill(emulator.pid, signal.SIGSTOP)
            try:
                time.sleep(0.5)
            finally:
                os.kill(emulator.pid, signal.SIGCONT)
            d.wait_states(20, timeout=10)
            values = diag_values(d)  # the next diagnostics
        finally:
            d.close()
        group['emulator'].stop()
        log = group['emulator'].log()
    assert (values['timeouts'], values['reconnects'], values['connected']) == ('1', '2', 'True')
    assert values['frames_bad'] == '0' and int(values['frames_stale']) >= 1, values
    assert 'rejected {}' in log and 'session takeovers 1,' in log, log[-1000:]


def test_serial_link_over_a_pseudo_terminal(tmp_path):
    domain = next(fresh_domain_ids())
    emu = NodeSpec('emulator', *EMULATOR, {}, ('--pty',))
    with NodeGroup([emu], domain_id=domain, log_dir=tmp_path) as group:
        end = time.monotonic() + 20
        while (
            not re.search(r'serial port (\S+)', group['emulator'].log()) and time.monotonic() < end
        ):
            time.sleep(0.05)
        pty = re.search(r'serial port (\S+)', group['emulator'].log()).group(1)
        from vsfuzzy_ros.processes import NodeProcess

        bridge = NodeProcess(
            NodeSpec(
                'bridge',
                'scara_hardware',
                'hardware_bridge',
                {'transport': 'serial', 'serial_port': pty, 'baud': 921600},
            ),
            group.env,
            tmp_path,
        )
        d = Driver(domain)
        try:
            d.wait_states(50)
            assert d.enable().success
            d.answer((0.0, 0.4), 40)
            assert effort(d.states[-1]) == pytest.approx((0.0, 0.4), abs=0.01)
            d.spin(1.2)
            values = {kv.key: kv.value for kv in d.diag[-1].status[0].values}
            # The round trip depends on the host's load: measured (a number), not bounded.
            assert int(values['frames_good']) > 50 and float(values['rtt_median_ms']) > 0
        finally:
            d.close()
            bridge.stop()


# ---- attacks on the link (protocol v2): real UDP, real processes
# ------------------------------------


def forged_frames():
    """
    Return what a stranger without the key can send.

    V2 frames MAC'd with a wrong key, a v1 COMMAND (the old protocol had no MAC), and garbage.
    """
    import struct

    from scara_board_link.protocol import cobs_encode, Command, encode, Hello

    wrong = b'not the secret of this arm'
    v1 = struct.pack('<BBH', 1, 3, 7) + struct.pack('<hhB', 32767, 32767, 1) + b'\x00\x00'
    return [
        encode(Command(k, (32767, 32767), True, s), wrong) for k in range(1, 5) for s in (0, 1)
    ] + [
        encode(Hello(1, bytes(16)), wrong),
        cobs_encode(v1) + b'\x00',
        b'\x05' * 40 + b'\x00',
        b'\x05',
    ]


def emulator_rejections(log: str) -> dict:
    import ast

    m = re.search(r'rejected (\{.*?\})', log)
    return ast.literal_eval(m.group(1)) if m else {}


def diag_values(d):
    d.spin(1.2)
    return {kv.key: kv.value for kv in d.diag[-1].status[0].values}


def test_forged_frames_and_a_strangers_hello_first_never_move_a_disabled_arm(tmp_path):
    port = free_udp_port()
    attacker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    domain = next(fresh_domain_ids())
    emu = NodeSpec('emulator', *EMULATOR, {}, ('--udp', f'127.0.0.1:{port}'))
    with NodeGroup([emu], domain_id=domain, log_dir=tmp_path) as group:
        end = time.monotonic() + 20
        while 'board at' not in group['emulator'].log() and time.monotonic() < end:
            time.sleep(0.05)
        for frame in forged_frames():  # a stranger says HELLO first
            attacker.sendto(frame, ('127.0.0.1', port))
        from vsfuzzy_ros.processes import NodeProcess

        bridge = NodeProcess(
            NodeSpec('bridge', *BRIDGE, {'port': port}), group.env, tmp_path
        )
        d = Driver(domain)
        try:
            d.wait_states(20)  # the real bridge connected all the same
            start = d.states[-1].position
            frames = forged_frames()
            t_end = time.monotonic() + 1.0  # 1 s of forged commands at ~1 kHz
            while time.monotonic() < t_end:
                for frame in frames:
                    attacker.sendto(frame, ('127.0.0.1', port))
                d.executor.spin_once(timeout_sec=0.001)
            d.wait_states(10)
            assert all(effort(m) == (0.0, 0.0) for m in d.states)  # never any torque
            assert d.states[-1].position[0] == pytest.approx(start[0], abs=1e-9)
            values = diag_values(d)
            assert values['reconnects'] == '1' and values['timeouts'] == '0'
        finally:
            d.close()
            bridge.stop()
        group['emulator'].stop()
        rejected = emulator_rejections(group['emulator'].log())
    # Forged COMMANDs fail at the session or the MAC check, v1 frames at the version, garbage at
    # the framing.
    assert sum(rejected.values()) >= 1000 and rejected.get('version', 0) >= 100, rejected
    assert rejected.get('mac', 0) >= 100 and rejected.get('session', 0) >= 100, rejected


class Relay(threading.Thread):
    """
    A UDP relay between the bridge and the board that records what the bridge sends.

    The captured frames an attacker on the wire would replay (from the bridge's own address).
    """

    def __init__(self, board_port: int) -> None:
        super().__init__(daemon=True)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(('127.0.0.1', 0))
        self.port = self.sock.getsockname()[1]
        self.board = ('127.0.0.1', board_port)
        self.bridge = None
        self.recorded: list[bytes] = []
        self.running = True

    def run(self) -> None:
        import select

        while self.running:
            if not select.select([self.sock], [], [], 0.05)[0]:
                continue
            data, addr = self.sock.recvfrom(2048)
            if addr == self.board:
                if self.bridge:
                    self.sock.sendto(data, self.bridge)
            else:
                self.bridge = addr
                self.recorded.append(data)
                self.sock.sendto(data, self.board)

    def replay(self) -> int:
        for data in list(self.recorded):
            self.sock.sendto(data, self.board)
        return len(self.recorded)


def test_replayed_frames_from_the_bridges_own_address_are_rejected(tmp_path):
    port = free_udp_port()
    relay = Relay(port)
    relay.start()
    domain = next(fresh_domain_ids())
    specs = [
        NodeSpec('emulator', *EMULATOR, {}, ('--udp', f'127.0.0.1:{port}')),
        NodeSpec('bridge', *BRIDGE, {'port': relay.port}),
    ]
    with NodeGroup(specs, domain_id=domain, log_dir=tmp_path) as group:
        d = Driver(domain)
        try:
            d.wait_states(10)
            assert d.enable().success
            d.answer((20.0, 1.0), 30)  # recorded: enabling commands
            assert d.enable(False).success
            end = time.monotonic() + 10.0  # let it coast to rest
            while time.monotonic() < end and not (
                len(d.states) > 20
                and all(m.velocity[0] == 0.0 and m.velocity[1] == 0.0 for m in d.states[-20:])
            ):
                d.wait_states(5)
            still = d.states[-1].position
            replayed = 0
            for _ in range(5):
                replayed += relay.replay()  # every captured frame, again and again
                d.spin(0.05)
            d.wait_states(10)
            assert all(effort(m) == (0.0, 0.0) for m in d.states[-10:])
            assert list(d.states[-1].position) == list(still)  # at rest, and it stays there
            values = diag_values(d)
            assert values['connected'] == 'True' and values['timeouts'] == '0'
        finally:
            d.close()
            relay.running = False
        group['emulator'].stop()
        rejected = emulator_rejections(group['emulator'].log())
    # (The board reads what its socket buffer kept of the bursts; every one it read was refused.)
    assert rejected.get('replay', 0) >= 200 and 'took over' not in group['emulator'].log(), (
        rejected,
        replayed,
    )


def test_garbage_at_1khz_breaks_no_frame_and_a_restarted_bridge_takes_over_within_1s(tmp_path):
    port, bridge_port, new_port = free_udp_port(), free_udp_port(), free_udp_port()
    group, domain = bridge_group(tmp_path, port, bridge={'local_port': bridge_port})
    noise = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    with group:
        d = Driver(domain)
        try:
            d.wait_states(10)
            assert d.enable().success
            gc.disable()
            try:
                # 2000 garbage datagrams to each port, one a millisecond (a loaded host sends
                # them slower: the rate is printed, the count held to; 20 s at most).
                t0 = time.monotonic()
                t_end = t0 + 20.0
                k = 0
                while k < 2000 and time.monotonic() < t_end:  # one 0x05 byte to each port
                    noise.sendto(b'\x05', ('127.0.0.1', port))
                    noise.sendto(b'\x05', ('127.0.0.1', bridge_port))
                    k += 1
                    n = len(d.states)
                    d.executor.spin_once(timeout_sec=0.001)
                    if len(d.states) > n:
                        d.cmd.publish(
                            make_joint_state(NAMES, d.states[-1].header.stamp, effort=(0.0, 0.2))
                        )
            finally:
                gc.enable()
            took = time.monotonic() - t0
            print(f'{k} garbage datagrams to each port in {took:.2f} s ({k / took:.0f} /s)')
            values = diag_values(d)
            assert k == 2000, f'only {k} garbage datagrams in {took:.1f} s'
            assert values['timeouts'] == '0' and values['reconnects'] == '1', (
                values
            )  # no link loss
            assert int(values['datagrams_foreign']) >= 1000 and values['frames_bad'] == '0'
            group['bridge'].stop()  # the bridge restarts on another port
            from vsfuzzy_ros.processes import NodeProcess

            again = NodeProcess(
                NodeSpec(
                    'bridge2',
                    'scara_hardware',
                    'hardware_bridge',
                    {'port': port, 'local_port': new_port},
                ),
                group.env,
                tmp_path,
            )
            try:
                end = time.monotonic() + 30
                while 'board connected' not in again.log() and time.monotonic() < end:
                    time.sleep(0.05)
                m = re.search(r'board connected \(handshake ([0-9.]+) ms\)', again.log())
                assert m, again.tail()
                assert float(m.group(1)) < 1000.0  # took the session over within 1 s
                print(f'restarted bridge: handshake {m.group(1)} ms')
            finally:
                again.stop()
        finally:
            d.close()
        group['emulator'].stop()
        log = group['emulator'].log()
    assert f"('127.0.0.1', {new_port}) took over" in log and 'session takeovers 1' in log


def test_keys_others_can_read_are_refused_and_bad_addresses_exit_2(tmp_path):
    from scara_board_link.keys import create_key

    key = tmp_path / 'arm.key'
    create_key(key)
    os.chmod(key, 0o644)
    domain = next(fresh_domain_ids())
    port = free_udp_port()
    specs = [
        NodeSpec('emulator', *EMULATOR, {}, ('--key-file', str(key))),
        NodeSpec(
            'unresolvable', *BRIDGE, {'address': 'no-such-board.invalid'}
        ),
        NodeSpec(
            'noserial',
            'scara_hardware',
            'hardware_bridge',
            {'transport': 'serial', 'serial_port': str(tmp_path / 'ttyNONE')},
        ),
        NodeSpec('bridge', *BRIDGE, {'key_file': str(key), 'port': port}),
    ]
    with NodeGroup(specs, domain_id=domain, log_dir=tmp_path) as group:
        for name in ('emulator', 'unresolvable', 'noserial'):
            assert group[name].wait(timeout=30) == 2, group[name].log()
        assert 'chmod 600' in group['emulator'].log()
        assert 'does not resolve' in group['unresolvable'].log()
        assert 'does not exist' in group['noserial'].log()
        d = Driver(domain)
        try:
            res = d.enable()
            assert (
                not res.success
                and 'not authenticated' in res.message
                and 'chmod 600' in res.message
            )
        finally:
            d.close()


def set_bridge_parameters(d, *params):
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    client = AsyncParameterClient(d.node, 'hardware_bridge')
    assert client.wait_for_services(timeout_sec=10.0)
    future = client.set_parameters([Parameter(n, value=v) for n, v in params])
    end = time.monotonic() + 10.0
    while not future.done() and time.monotonic() < end:
        d.executor.spin_once(timeout_sec=0.05)
    return future.result().results


def test_runtime_parameters_are_applied_as_a_set_or_refused(tmp_path):
    port = free_udp_port()
    group, domain = bridge_group(tmp_path, port, emulator_args=('--initial', '0.5', '0.5'))
    with group:
        d = Driver(domain)
        try:
            d.wait_states(10)
            # Limits the arm (at 0.5 rad) is already outside, a negative speed limit, a read-only
            # parameter: refused, with the reason.
            res = set_bridge_parameters(d, ('position_upper', [0.1, 0.1]))
            assert not res[0].successful and 'outside the new limits' in res[0].reason
            res = set_bridge_parameters(d, ('speed_limits', [-1.0, 1.0]))
            assert not res[0].successful and 'below the range' in res[0].reason
            res = set_bridge_parameters(d, ('key_file', str(tmp_path / 'other.key')))
            assert not res[0].successful
            # A valid set takes effect: the arm is now beyond the new (inner) speed limit when it
            # moves.
            res = set_bridge_parameters(
                d, ('speed_limits', [0.05, 0.05]), ('watchdog_samples', 50)
            )
            assert all(r.successful for r in res)
            # The diagnostics period changes on the running timer (1 s -> 0.1 s).
            assert set_bridge_parameters(d, ('diagnostics_period', 0.1))[0].successful
            d.spin(0.3)
            before = len(d.diag)
            d.spin(1.0)
            assert len(d.diag) - before >= 6, len(d.diag) - before
            assert d.enable().success
            d.answer((0.0, 1.0), 60)  # the upper joint speeds up
            values = diag_values(d)
            assert 'speed_limit' in values['faults'] and values['enabled'] == 'False', values
        finally:
            d.close()


def test_forged_status_frames_never_become_joint_states(tmp_path):
    import struct

    from scara_board_link.protocol import cobs_encode, encode, Status

    port, bridge_port = free_udp_port(), free_udp_port()
    group, domain = bridge_group(tmp_path, port, bridge={'local_port': bridge_port})
    attacker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    forged = [
        encode(
            Status(k, (12_345_678, 9_999), (0, 0), 5000 * k, 0, 0, (0, 0), s),
            b'wrong key of the attacker',
        )
        for k in range(1, 20)
        for s in range(3)
    ]
    v1 = (
        struct.pack('<BBH', 1, 4, 1)
        + struct.pack('<IIiiIHHhh', 12_345_678, 0, 0, 0, 0, 0, 0, 0, 0)
        + b'\x00\x00'
    )
    forged.append(cobs_encode(v1) + b'\x00')
    with group:
        d = Driver(domain)
        try:
            d.wait_states(10)
            for _ in range(20):
                for frame in forged:
                    attacker.sendto(frame, ('127.0.0.1', bridge_port))
                d.spin(0.01)
            d.wait_states(20)
            assert all(
                abs(p) < 0.01 for m in d.states for p in m.position
            )  # only the real board's
            values = diag_values(d)
            assert (
                int(values['datagrams_foreign']) >= 20 * len(forged) and values['timeouts'] == '0'
            )
        finally:
            d.close()


# ---- protocol v3: cookies, no reflection, one owner per arm ------------------------------------


def test_a_captured_hello_replayed_from_many_ports_neither_blocks_the_bridge_nor_is_reflected(
    tmp_path,
):
    """
    One genuine HELLO (anyone on the link sees one) flooded from 4 source ports at ~60 k/s.

    The real bridge still connects within 1 s, the board answers far fewer bytes than it received
    (small COOKIEs, rate-limited), drops the copies unread, and opens no session for them.
    """
    from scara_board_link.keys import create_key, load_key
    from scara_board_link.protocol import PcLink

    key = tmp_path / 'arm.key'
    create_key(key)
    port = free_udp_port()
    captured = PcLink(load_key(key)).hello()  # what a listener on the link captured
    group, domain = bridge_group(
        tmp_path, port, emulator_args=('--key-file', str(key)), bridge={'key_file': str(key)}
    )
    # The bridge is started below, once the flood runs.
    group.specs = [s for s in group.specs if s.name == 'emulator']
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(4)]
    sent = [0]
    stop = threading.Event()

    def flood():  # ~60 000 datagrams/s (what the attack that blocked the link sent), bounded
        t0 = time.monotonic()
        end = t0 + 15.0
        while not stop.is_set() and time.monotonic() < end:
            for _ in range(150):
                for s in socks:
                    s.sendto(captured, ('127.0.0.1', port))
                    sent[0] += 1
            ahead = t0 + sent[0] / 60_000 - time.monotonic()
            if ahead > 0:
                time.sleep(ahead)

    from vsfuzzy_ros.processes import NodeProcess

    with group:
        assert wait_for(lambda: 'board at' in group['emulator'].log(), 20)
        flooder = threading.Thread(target=flood, daemon=True)
        flooder.start()
        time.sleep(0.5)
        bridge = NodeProcess(
            NodeSpec(
                'bridge', *BRIDGE, {'port': port, 'key_file': str(key)}
            ),
            group.env,
            tmp_path,
        )
        try:
            assert wait_for(lambda: 'board connected' in bridge.log(), 30), bridge.tail()
            m = re.search(r'board connected \(handshake ([0-9.]+) ms\)', bridge.log())
            stop.set()
            flooder.join()
            assert float(m.group(1)) < 1000.0, m.group(0)
            print(f'handshake under the flood: {m.group(1)} ms, {sent[0]} HELLOs replayed')
        finally:
            stop.set()
            bridge.stop()
        group['emulator'].stop()
        log = group['emulator'].log()
    cookies = int(re.search(r'cookies (\d+)', log).group(1))
    dropped = int(re.search(r'replays dropped (\d+)', log).group(1))
    answered_bytes = cookies * 64  # a COOKIE is 64 bytes on the wire, the HELLO 80
    assert sent[0] > 10_000 and dropped > sent[0] / 4, (sent, dropped)
    assert answered_bytes < sent[0] * len(captured) / 100, (cookies, sent)
    assert 'session takeovers 0' in log  # no replay opened a session


def test_a_second_pc_is_refused_while_the_first_drives_the_arm_and_takes_it_only_when_asked(
    tmp_path,
):
    """
    Two bridges with the arm's key on one board: the second is answered BUSY and never connects.

    With ``takeover`` it takes the arm, and the first says it was taken over (diagnostics and a
    dropped link), never carrying on as if nothing happened.
    """
    from vsfuzzy_ros.processes import NodeProcess

    port = free_udp_port()
    group, domain = bridge_group(tmp_path, port)
    with group:
        d = Driver(domain)
        try:
            d.wait_states(20)
            assert d.enable().success
            d.answer((0.0, 0.2), 20)  # the first PC drives the arm
            second = NodeProcess(
                NodeSpec('second', *BRIDGE, {'port': port}),
                group.env,
                tmp_path,
            )
            try:
                # Control goes on while the second one starts and tries (a condition, not a
                # time: a process start on a loaded host takes seconds).
                end = time.monotonic() + 30.0
                while 'driving the arm for another PC' not in second.log():
                    assert time.monotonic() < end, second.tail()
                    d.answer((0.0, 0.2), 20)
                d.answer((0.0, 0.2), 100)  # and a while after its refusal
                assert 'board connected' not in second.log()
            finally:
                second.stop()
            values = diag_values(d)
            assert values['taken_over'] == '0' and values['timeouts'] == '0', values
            taker = NodeProcess(
                NodeSpec(
                    'taker', *BRIDGE, {'port': port, 'takeover': True}
                ),
                group.env,
                tmp_path,
            )
            try:
                assert wait_for(lambda: 'board connected' in taker.log(), 30), taker.tail()
                # The first bridge's next diagnostics after it heard of the takeover (a
                # condition: on a loaded host that message can come a second or more late).
                values = diagnostic(d, lambda v: v['taken_over'] == '1', 30.0)
                assert values['connected'] == 'False', values
            finally:
                taker.stop()
        finally:
            d.close()
        group['emulator'].stop()
        log = group['emulator'].log()
    assert 'busy refusals 0' not in log and 'session takeovers 1' in log, log


# The CiA 402 backend's tests: test_canopen_e2e.py.


# ---- the real-time loop -----------------------------------------------------------------------
def _fifo_80_permitted() -> bool:
    """Whether a process of this user may take SCHED_FIFO 80 (root, CAP_SYS_NICE, rtprio >= 80)."""
    import subprocess
    import sys

    probe = 'import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(80))'
    return subprocess.run([sys.executable, '-c', probe], capture_output=True).returncode == 0


# What the bridge does without the permission is the next test's (refused, exit 2, the reason).
@pytest.mark.skipif(
    not _fifo_80_permitted(), reason='SCHED_FIFO 80 needs CAP_SYS_NICE or an rtprio limit >= 80'
)
def test_the_real_time_settings_apply_and_are_reported(tmp_path):
    port = free_udp_port()
    settings = {
        'realtime.priority': 80,
        'realtime.lock_memory': True,
        'realtime.freeze_gc': True,
    }
    group, domain = bridge_group(tmp_path, port, bridge=settings)
    with group:
        d = Driver(domain)
        try:
            d.wait_states(10)
            values = diagnostics(d)
            assert set(values['realtime'].split(', ')) == {
                'SCHED_FIFO 80',
                'memory locked',
                'garbage collector frozen',
            }, values['realtime']
            assert int(values['cycles']) > 0 and 'late_cycles' in values
        finally:
            d.close()


@pytest.mark.parametrize(
    'parameter, expected',
    [
        ('realtime.priority:=80', 'needs CAP_SYS_NICE or an rtprio limit >= 80'),
        ("realtime.cpus:='4000'", 'CPU(s) [4000] are not available'),  # a string, as ROS reads
    ],
)
def test_a_real_time_setting_not_permitted_stops_the_bridge_with_the_reason(parameter, expected):
    """Refused at start-up, exit 2, never ignored (a process without CAP_SYS_NICE, rtprio 0)."""
    import shutil
    import subprocess

    from vsfuzzy_ros.processes import executable_path

    if not shutil.which('setpriv') or not shutil.which('prlimit'):
        pytest.skip('util-linux setpriv and prlimit')
    res = subprocess.run(
        [
            'prlimit',
            '--rtprio=0',
            'setpriv',
            '--bounding-set=-sys_nice',
            '--inh-caps=-sys_nice',
            str(executable_path('scara_hardware', 'hardware_bridge')),
            '--ros-args',
            '-p',
            parameter,
        ],
        capture_output=True,
        text=True,
        timeout=60,
        env={**os.environ, 'ROS_DOMAIN_ID': str(next(fresh_domain_ids()))},
    )
    assert res.returncode == 2, res.stderr + res.stdout
    assert expected in res.stderr + res.stdout, res.stderr + res.stdout
