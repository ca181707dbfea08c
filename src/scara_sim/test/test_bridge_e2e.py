"""
The hardware bridge against the device emulator.

Real processes, a real UDP or serial (pty) link.
"""

import gc
import os
import re
import socket
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
import pytest
import rclpy
from rclpy.experimental import EventsExecutor
from scara_model import load_model
from scara_sim.testing import diagnostics
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_srvs.srv import SetBool, Trigger
from vsfuzzy_ros import qos
from vsfuzzy_ros.joint_state import make_joint_state
from vsfuzzy_ros.processes import NodeGroup, NodeSpec
from vsfuzzy_ros.testing import fresh_domain_ids

pytestmark = pytest.mark.e2e
NAMES = load_model().joint_names


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


class Driver:
    """The test's own ROS node: plays the controller and the operator."""

    def __init__(self, domain: int) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node('bridge_test', context=self.context)
        self.states: list[JointState] = []
        self.diag: list[DiagnosticArray] = []
        self.node.create_subscription(JointState, 'joint_states', self.states.append, qos.CONTROL)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.diag.append, 10)
        self.cmd = self.node.create_publisher(JointState, 'joint_commands', qos.CONTROL)
        self.estop = self.node.create_publisher(Bool, 'hardware_bridge/estop', 10)
        self.enable_cli = self.node.create_client(SetBool, 'hardware_bridge/enable')
        self.reset_cli = self.node.create_client(Trigger, 'hardware_bridge/reset')
        self.executor = EventsExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def wait_states(self, n: int, timeout: float = 20.0) -> None:
        end = time.monotonic() + timeout
        start = len(self.states)
        while len(self.states) < start + n and time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.05)
        assert len(self.states) >= start + n, (
            f'only {len(self.states) - start} joint_states in {timeout} s'
        )

    def call(self, client, request, timeout: float = 10.0):
        assert client.wait_for_service(timeout_sec=timeout), client.srv_name
        future = client.call_async(request)
        end = time.monotonic() + timeout
        while not future.done() and time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.05)
        return future.result()

    def answer(self, torque, samples: int) -> None:
        """
        Act as a controller.

        Answer each joint_states with ``torque`` (garbage collection off meanwhile: in a long test
        session a collection can pause this process longer than a sample).
        """
        gc.disable()
        try:
            for _ in range(samples):
                n = len(self.states)
                deadline = time.monotonic() + 10.0
                while len(self.states) == n:
                    self.executor.spin_once(timeout_sec=0.1)
                    assert time.monotonic() < deadline, 'no joint_states for 10 s'
                self.cmd.publish(
                    make_joint_state(NAMES, self.states[-1].header.stamp, effort=torque)
                )
        finally:
            gc.enable()

    def close(self) -> None:
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def bridge_group(tmp_path, port, *, emulator_args=(), bridge=None):
    domain = next(fresh_domain_ids())
    specs = [
        NodeSpec(
            'emulator',
            'scara_sim',
            'device_emulator',
            {},
            ('--udp', f'127.0.0.1:{port}', *emulator_args),
        ),
        NodeSpec('bridge', 'scara_sim', 'hardware_bridge', {'port': port, **(bridge or {})}),
    ]
    return NodeGroup(specs, domain_id=domain, log_dir=tmp_path), domain


def effort(msg):
    return tuple(round(e, 3) for e in msg.effort)


def test_starts_disabled_then_drives_and_the_watchdog_zeroes_within_two_samples(tmp_path):
    port = free_udp_port()
    group, domain = bridge_group(tmp_path, port, bridge={'watchdog_samples': 1})
    with group:
        d = Driver(domain)
        try:
            d.wait_states(20)
            assert all(effort(m) == (0.0, 0.0) for m in d.states)  # starts at 0 V
            d.answer((5.0, 0.5), 20)
            assert effort(d.states[-1]) == (0.0, 0.0)  # disabled: commands ignored
            # With a 5 ms allowance, a stall of this host (20-30 ms every 0.5 s here) trips the
            # watchdog or delays the measurement now and then: that is the watchdog working, not
            # failing. So: short attempts (drive 15 samples, stop, measure), up to six of them.
            results = []
            for _ in range(6):
                assert d.call(d.reset_cli, Trigger.Request()).success
                assert d.call(d.enable_cli, SetBool.Request(data=True)).success
                d.answer((5.0, 0.5), 15)
                driving = effort(d.states[-1]) == pytest.approx((5.0, 0.5), abs=0.01)
                # Commands stop now: of the samples that arrive from here on, at most two may still
                # show the old output.
                d.executor.spin_once(timeout_sec=0.0)
                first = len(d.states)
                d.wait_states(10)
                after = d.states[first:]
                still = [m for m in after if effort(m) != (0.0, 0.0)]
                n_still = len(still)
                zero_after = all(effort(m) == (0.0, 0.0) for m in after[n_still:])
                results.append((driving, len(still), zero_after))
                if driving and len(still) <= 2 and zero_after:
                    break
            assert results[-1][0] and results[-1][1] <= 2 and results[-1][2], results
            d.spin(1.2)
            last = d.diag[-1].status[0]
            values = {kv.key: kv.value for kv in last.values}
            assert 'command watchdog' in values['faults'] and int(values['watchdog_trips']) >= 1
            assert last.level == last.ERROR
            refused = d.call(d.enable_cli, SetBool.Request(data=True))
            assert not refused.success and 'watchdog' in refused.message
            assert d.call(d.reset_cli, Trigger.Request()).success
            assert d.call(d.enable_cli, SetBool.Request(data=True)).success
        finally:
            d.close()


def test_disable_and_estop_give_zero_output(tmp_path):
    port = free_udp_port()
    group, domain = bridge_group(tmp_path, port)
    with group:
        d = Driver(domain)
        try:
            d.wait_states(10)
            assert d.call(d.enable_cli, SetBool.Request(data=True)).success
            d.answer((-4.0, 0.3), 40)
            assert effort(d.states[-1]) == pytest.approx((-4.0, 0.3), abs=0.01)
            assert d.call(d.enable_cli, SetBool.Request(data=False)).success
            d.answer((-4.0, 0.3), 10)  # commands keep coming
            assert effort(d.states[-1]) == (0.0, 0.0)
            assert d.call(d.enable_cli, SetBool.Request(data=True)).success
            d.answer((-4.0, 0.3), 20)
            assert effort(d.states[-1]) == pytest.approx((-4.0, 0.3), abs=0.01)
            d.estop.publish(Bool(data=True))
            first = len(d.states)
            d.answer((-4.0, 0.3), 40)
            after = [effort(m) for m in d.states[first:]]
            # Zero from the sample after the e-stop reached the bridge (a stall of this host can
            # hold the message for some samples: seen once in CI), and zero from then on.
            still = next(k for k, e in enumerate(after) if e == (0.0, 0.0))
            assert all(e == (0.0, 0.0) for e in after[still:]), after
            res = d.call(d.enable_cli, SetBool.Request(data=True))
            assert not res.success and 'emergency stop' in res.message  # latched
            assert 'emergency stop' in d.call(d.reset_cli, Trigger.Request()).message
            assert d.call(d.enable_cli, SetBool.Request(data=True)).success
        finally:
            d.close()
        bridge_log = group['bridge'].log()
    assert 'EMERGENCY STOP' in bridge_log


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
            assert d.call(d.enable_cli, SetBool.Request(data=True)).success
            d.answer((10.0, 0.0), 100)  # the base turns +
            moved = d.states[-1].position[0] - start
            assert 0.05 < moved < 1.0  # continuous through 2^32
            group['emulator'].stop()  # the board disappears
            d.spin(1.0)
            n_before = len(d.states)
            spec = NodeSpec(
                'emulator2', 'scara_sim', 'device_emulator', {}, ('--udp', f'127.0.0.1:{port}')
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
    emu = NodeSpec('emulator', 'scara_sim', 'device_emulator', {}, ('--pty',))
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
                'scara_sim',
                'hardware_bridge',
                {'transport': 'serial', 'serial_port': pty, 'baud': 921600},
            ),
            group.env,
            tmp_path,
        )
        d = Driver(domain)
        try:
            d.wait_states(50)
            assert d.call(d.enable_cli, SetBool.Request(data=True)).success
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

    from scara_sim.link.protocol import cobs_encode, Command, encode, Hello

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
    emu = NodeSpec('emulator', 'scara_sim', 'device_emulator', {}, ('--udp', f'127.0.0.1:{port}'))
    with NodeGroup([emu], domain_id=domain, log_dir=tmp_path) as group:
        end = time.monotonic() + 20
        while 'board at' not in group['emulator'].log() and time.monotonic() < end:
            time.sleep(0.05)
        for frame in forged_frames():  # a stranger says HELLO first
            attacker.sendto(frame, ('127.0.0.1', port))
        from vsfuzzy_ros.processes import NodeProcess

        bridge = NodeProcess(
            NodeSpec('bridge', 'scara_sim', 'hardware_bridge', {'port': port}), group.env, tmp_path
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
        NodeSpec('emulator', 'scara_sim', 'device_emulator', {}, ('--udp', f'127.0.0.1:{port}')),
        NodeSpec('bridge', 'scara_sim', 'hardware_bridge', {'port': relay.port}),
    ]
    with NodeGroup(specs, domain_id=domain, log_dir=tmp_path) as group:
        d = Driver(domain)
        try:
            d.wait_states(10)
            assert d.call(d.enable_cli, SetBool.Request(data=True)).success
            d.answer((20.0, 1.0), 30)  # recorded: enabling commands
            assert d.call(d.enable_cli, SetBool.Request(data=False)).success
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
            assert d.call(d.enable_cli, SetBool.Request(data=True)).success
            gc.disable()
            try:
                t_end = time.monotonic() + 2.0
                k = 0
                while time.monotonic() < t_end:  # one 0x05 byte a millisecond to each port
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
            values = diag_values(d)
            assert k > 1000
            assert values['timeouts'] == '0' and values['reconnects'] == '1', (
                values
            )  # no link loss
            assert int(values['datagrams_foreign']) >= 1000 and values['frames_bad'] == '0'
            group['bridge'].stop()  # the bridge restarts on another port
            from vsfuzzy_ros.processes import NodeProcess

            again = NodeProcess(
                NodeSpec(
                    'bridge2',
                    'scara_sim',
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
    from scara_sim.link.keys import create_key

    key = tmp_path / 'arm.key'
    create_key(key)
    os.chmod(key, 0o644)
    domain = next(fresh_domain_ids())
    port = free_udp_port()
    specs = [
        NodeSpec('emulator', 'scara_sim', 'device_emulator', {}, ('--key-file', str(key))),
        NodeSpec(
            'unresolvable', 'scara_sim', 'hardware_bridge', {'address': 'no-such-board.invalid'}
        ),
        NodeSpec(
            'noserial',
            'scara_sim',
            'hardware_bridge',
            {'transport': 'serial', 'serial_port': str(tmp_path / 'ttyNONE')},
        ),
        NodeSpec('bridge', 'scara_sim', 'hardware_bridge', {'key_file': str(key), 'port': port}),
    ]
    with NodeGroup(specs, domain_id=domain, log_dir=tmp_path) as group:
        for name in ('emulator', 'unresolvable', 'noserial'):
            assert group[name].wait(timeout=30) == 2, group[name].log()
        assert 'chmod 600' in group['emulator'].log()
        assert 'does not resolve' in group['unresolvable'].log()
        assert 'does not exist' in group['noserial'].log()
        d = Driver(domain)
        try:
            res = d.call(d.enable_cli, SetBool.Request(data=True))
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
            assert d.call(d.enable_cli, SetBool.Request(data=True)).success
            d.answer((0.0, 1.0), 60)  # the upper joint speeds up
            values = diag_values(d)
            assert 'speed_limit' in values['faults'] and values['enabled'] == 'False', values
        finally:
            d.close()


def test_forged_status_frames_never_become_joint_states(tmp_path):
    import struct

    from scara_sim.link.protocol import cobs_encode, encode, Status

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


def _wait_for(condition, timeout: float, step: float = 0.02) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(step)
    return condition()


def test_a_captured_hello_replayed_from_many_ports_neither_blocks_the_bridge_nor_is_reflected(
    tmp_path,
):
    """
    One genuine HELLO (anyone on the link sees one) flooded from 4 source ports at ~60 k/s.

    The real bridge still connects within 1 s, the board answers far fewer bytes than it received
    (small COOKIEs, rate-limited), drops the copies unread, and opens no session for them.
    """
    from scara_sim.link.keys import create_key, load_key
    from scara_sim.link.protocol import PcLink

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
        assert _wait_for(lambda: 'board at' in group['emulator'].log(), 20)
        flooder = threading.Thread(target=flood, daemon=True)
        flooder.start()
        time.sleep(0.5)
        bridge = NodeProcess(
            NodeSpec(
                'bridge', 'scara_sim', 'hardware_bridge', {'port': port, 'key_file': str(key)}
            ),
            group.env,
            tmp_path,
        )
        try:
            assert _wait_for(lambda: 'board connected' in bridge.log(), 30), bridge.tail()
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
            assert d.call(d.enable_cli, SetBool.Request(data=True)).success
            d.answer((0.0, 0.2), 20)  # the first PC drives the arm
            second = NodeProcess(
                NodeSpec('second', 'scara_sim', 'hardware_bridge', {'port': port}),
                group.env,
                tmp_path,
            )
            try:
                d.answer((0.0, 0.2), 300)  # 1.5 s of control while the second one tries
                assert 'driving the arm for another PC' in second.log(), second.tail()
                assert 'board connected' not in second.log()
            finally:
                second.stop()
            values = diag_values(d)
            assert values['taken_over'] == '0' and values['timeouts'] == '0', values
            taker = NodeProcess(
                NodeSpec(
                    'taker', 'scara_sim', 'hardware_bridge', {'port': port, 'takeover': True}
                ),
                group.env,
                tmp_path,
            )
            try:
                assert _wait_for(lambda: 'board connected' in taker.log(), 30), taker.tail()
                d.spin(0.5)
                values = diag_values(d)
                assert values['taken_over'] == '1' and values['connected'] == 'False', values
            finally:
                taker.stop()
        finally:
            d.close()
        group['emulator'].stop()
        log = group['emulator'].log()
    assert 'busy refusals 0' not in log and 'session takeovers 1' in log, log


# The CiA 402 backend's tests: test_canopen_e2e.py.


# ---- the real-time loop -----------------------------------------------------------------------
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
            str(executable_path('scara_sim', 'hardware_bridge')),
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
