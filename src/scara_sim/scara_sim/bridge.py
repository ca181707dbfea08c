"""The hardware bridge: the real arm's I/O board behind the simulator's topics.

    ros2 run scara_sim hardware_bridge [--ros-args -p transport:=serial -p serial_port:=/dev/ttyUSB0]

Publishes ``joint_states`` at the board's rate (counters -> rad with offsets, signs and 32-bit
wrap-around; velocities in rad/s; the torque the board applied as effort) and ``/diagnostics``;
subscribes ``joint_commands`` (torque -> volts, clamped to +-10 V and to the motors' torque limits).

Safety, as a motor driver has it:
* starts disabled with 0 V; ``~/enable`` (std_srvs/SetBool) enables or disables the outputs;
* ``~/estop`` (std_msgs/Bool, true) latches an emergency stop until ``~/reset`` (std_srvs/Trigger);
* command watchdog: enabled, commands flowing, then none for ``watchdog_samples`` board samples ->
  0 V and a latched fault (it arms with the first command after ~/enable);
* a position or speed beyond its limit -> 0 V and a latched fault;
* 0 V on shutdown, on any fault and whenever the link is lost (the board's own watchdog does the same);
* link: CRC errors and timeouts counted; reconnection with exponential back-off (HELLO until the board
  answers); round-trip latency from the command sequence number the board echoes.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_srvs.srv import SetBool, Trigger

from scara_model import load_model
from vsfuzzy_ros import qos
from vsfuzzy_ros.joint_state import JointStateError, make_joint_state, ns_to_stamp, parse_joint_state
from vsfuzzy_ros.node import StartupError, run
from vsfuzzy_ros.params import ParamSpec, ParameterError, declare_parameters, packaged_parameters

from .link.counters import BoardClock, CounterUnwrapper
from .link.protocol import Command, FrameDecoder, Hello, HelloReply, Status, dac_to_volts, encode, volts_to_dac
from .link.transport import LinkError, open_transport

SPECS = (
    ParamSpec('transport', 'string', 'Link to the board', choices=('udp', 'serial'), read_only=True),
    ParamSpec('address', 'string', 'UDP: the board\'s address', read_only=True),
    ParamSpec('port', 'int', 'UDP: the board\'s port', lo=1, hi=65535, read_only=True),
    ParamSpec('local_port', 'int', 'UDP: our port (0 = any)', lo=0, hi=65535, read_only=True),
    ParamSpec('serial_port', 'string', 'Serial: the device', read_only=True),
    ParamSpec('baud', 'int', 'Serial: baud rate', lo=1200, hi=12_000_000, read_only=True),
    ParamSpec('counts_per_rev', 'double_array', 'Resolver counts per revolution, per joint', lo=1.0,
              hi=1e9, length=2, read_only=True),
    ParamSpec('volts_per_newton_metre', 'double_array', 'Drive gain per joint [V/(N m)]', lo=0.0, hi=100.0,
              length=2, lo_exclusive=True, read_only=True),
    ParamSpec('offsets', 'double_array', 'Angle added after the count conversion, per joint [rad]',
              lo=-10.0, hi=10.0, length=2, read_only=True),
    ParamSpec('signs', 'double_array', 'Counter direction per joint (+1 / -1)', lo=-1.0, hi=1.0, length=2,
              read_only=True),
    ParamSpec('position_lower', 'double_array', 'Lower position limits [rad]', lo=-20.0, hi=20.0, length=2),
    ParamSpec('position_upper', 'double_array', 'Upper position limits [rad]', lo=-20.0, hi=20.0, length=2),
    ParamSpec('speed_limits', 'double_array', 'Speed limits [rad/s]', lo=0.0, hi=100.0, length=2,
              lo_exclusive=True),
    ParamSpec('watchdog_samples', 'int', 'Board samples without a fresh command (while enabled) before '
              'the outputs go to 0 V with a latched fault', lo=1, hi=1000),
    ParamSpec('link_timeout', 'double', 'Time without a status frame before the link counts as lost [s]',
              lo=0.0, hi=60.0, lo_exclusive=True),
    ParamSpec('reconnect_max_backoff', 'double', 'Longest wait between reconnection attempts [s]',
              lo=0.05, hi=600.0),
    ParamSpec('publish_clock', 'bool', 'Publish /clock from the board\'s sample time, so the planner and '
              'the controller can run lock-step with the board (board-synchronous)', read_only=True),
    ParamSpec('diagnostics_period', 'double', 'Period of /diagnostics [s]', lo=0.05, hi=60.0),
)


def default_parameters() -> dict:
    return packaged_parameters('scara_sim', 'bridge.yaml')


class HardwareBridge(Node):

    def __init__(self, **node_options) -> None:
        super().__init__('hardware_bridge', **node_options)
        self.model = load_model()
        self.names = self.model.joint_names
        try:
            self.p = declare_parameters(self, SPECS, default_parameters())
            if any(s not in (-1.0, 1.0) for s in self.p['signs']):
                raise ParameterError('signs', 'each sign must be +1 or -1')
            if any(lo >= hi for lo, hi in zip(self.p['position_lower'], self.p['position_upper'])):
                raise ParameterError('position_lower', 'each lower limit must be below its upper limit')
        except ParameterError as exc:
            raise StartupError(str(exc)) from exc
        self.counters = [CounterUnwrapper(int(self.p['counts_per_rev'][j]), int(self.p['signs'][j]),
                                          self.p['offsets'][j]) for j in (0, 1)]
        self.clock_map = BoardClock()
        self.pub_states = self.create_publisher(JointState, 'joint_states', qos.CONTROL)
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.pub_clock = self.create_publisher(Clock, '/clock', qos.CLOCK) if self.p['publish_clock'] else None
        self.create_subscription(JointState, 'joint_commands', self._on_command, qos.CONTROL)
        self.create_subscription(Bool, '~/estop', self._on_estop, 10)
        self.create_service(SetBool, '~/enable', self._on_enable)
        self.create_service(Trigger, '~/reset', self._on_reset)

        self.transport = None
        self.decoder = FrameDecoder()
        self.connected = False
        self.enabled = False
        self.armed = False                          # the command watchdog runs once commands came
        self.estop = False
        self.faults: list[str] = []                 # latched, cleared by ~/reset
        self.torque = (0.0, 0.0)                    # the last valid command
        self.samples_since_command = 10 ** 9
        self.seq = 0
        self.sent_at: dict[int, float] = {}
        self.rtt = deque(maxlen=500)
        self.counts = dict(status=0, timeouts=0, reconnects=0, watchdog_trips=0, rejected_commands=0,
                           board_faults=0)
        self.last_status = 0.0
        self.backoff = 0.05
        self.next_attempt = 0.0
        # The link is served by a thread that blocks on the transport (no busy polling); callbacks
        # of the executor (commands, services, e-stop) take the same lock.
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._reader = threading.Thread(target=self._read_loop, name='board-link', daemon=True)
        self._reader.start()
        self.create_timer(self.p['diagnostics_period'], self._publish_diagnostics)
        self.get_logger().info(f"hardware bridge over {self.p['transport']}: outputs DISABLED until "
                               '~/enable is called')

    # ---- link ---------------------------------------------------------------------------------
    def _connect(self, now: float) -> None:
        if now < self.next_attempt:
            return
        self.next_attempt = now + self.backoff
        self.backoff = min(self.backoff * 2.0, self.p['reconnect_max_backoff'])
        try:
            if self.transport is None:
                self.transport = open_transport(self.p['transport'], address=self.p['address'],
                                                port=self.p['port'], local_port=self.p['local_port'],
                                                serial_port=self.p['serial_port'], baud=self.p['baud'])
            self._send(Hello(self._next_seq()))
        except LinkError as exc:
            self.get_logger().warning(f'board not reachable: {exc}; next attempt in {self.backoff:.2f} s',
                                      throttle_duration_sec=5.0)
            self._drop_transport()

    def _drop_transport(self) -> None:
        if self.transport is not None:
            try:
                self.transport.close()
            except OSError:
                pass
        self.transport = None

    def _next_seq(self) -> int:
        self.seq = (self.seq + 1) & 0xFFFF
        return self.seq

    def _send(self, msg) -> None:
        self.transport.send(encode(msg))

    def _read_loop(self) -> None:
        while not self._stop.is_set():
            with self._lock:
                now = time.monotonic()
                if self.transport is None or (not self.connected and now >= self.next_attempt):
                    self._connect(now)
                transport = self.transport
            if transport is None:
                self._stop.wait(0.01)
                continue
            try:
                data = transport.recv(0.01)        # blocks until bytes arrive or 10 ms pass
            except (LinkError, ValueError, OSError) as exc:
                with self._lock:
                    if transport is self.transport:
                        self._link_lost(f'read failed: {exc}')
                        self._drop_transport()
                continue
            with self._lock:
                try:
                    self._handle_incoming(data)
                except Exception as exc:                # noqa: BLE001 - a driver thread must not die
                    if not rclpy.ok():
                        break                           # shutting down: close() zeroes the outputs
                    self.get_logger().error(f'link thread: {type(exc).__name__}: {exc}',
                                            throttle_duration_sec=2.0)
                    self._latch(f'internal error in the link thread: {exc}')

    def _handle_incoming(self, data: bytes) -> None:
        now = time.monotonic()
        for msg in self.decoder.feed(data) if data else ():
            if isinstance(msg, Status):
                self._on_status(msg, now)
            elif isinstance(msg, HelloReply):
                self._on_hello(msg)
        if self.connected and now - self.last_status > self.p['link_timeout']:
            self.counts['timeouts'] += 1
            self._link_lost(f"no status for {self.p['link_timeout'] * 1e3:.0f} ms")

    def _on_hello(self, msg: HelloReply) -> None:
        want = tuple(int(c) for c in self.p['counts_per_rev'])
        if msg.counts_per_rev != want:
            self.get_logger().error(f'the board reports {msg.counts_per_rev} counts per rev, configured '
                                    f'{want}: check counts_per_rev', throttle_duration_sec=5.0)
        self.get_logger().info(f'board v{msg.major}.{msg.minor} at {msg.rate_hz} Hz')

    def _link_lost(self, why: str) -> None:
        if self.connected:
            self.get_logger().error(f'link to the board lost ({why}): outputs disabled, reconnecting')
            if self.enabled:
                self._latch('link lost while enabled')
        self.connected = False
        self.enabled = False
        self.backoff = 0.05
        self.next_attempt = 0.0

    # ---- status -> joint_states ---------------------------------------------------------------
    def _on_status(self, st: Status, now: float) -> None:
        if not self.connected:
            self.connected = True
            self.counts['reconnects'] += 1
            for c in self.counters:
                c.reset()
            self.clock_map.reset()
            self.get_logger().info('board connected')
        self.last_status = now
        self.counts['status'] += 1
        if st.faults:
            self.counts['board_faults'] += 1
        sent = self.sent_at.pop(st.last_command_seq, None)
        if sent is not None:
            self.rtt.append(now - sent)
        pos = [self.counters[j].update(st.counter[j]) for j in (0, 1)]
        vel = [self.counters[j].velocity(st.velocity[j]) for j in (0, 1)]
        applied = [dac_to_volts(st.applied_dac[j]) / self.p['volts_per_newton_metre'][j] for j in (0, 1)]
        # Stamped with the board's sample time (mapped to this clock), not with our receive time.
        stamp = self.clock_map.stamp_ns(st.board_time_us, self.get_clock().now().nanoseconds)
        if self.pub_clock is not None:
            self.pub_clock.publish(Clock(clock=ns_to_stamp(stamp)))
        self.pub_states.publish(make_joint_state(self.names, stamp, pos, vel, applied))
        for j in (0, 1):
            if not self.p['position_lower'][j] <= pos[j] <= self.p['position_upper'][j]:
                self._latch(f'{self.names[j]} at {pos[j]:.4f} rad is outside its position limits')
            if abs(vel[j]) > self.p['speed_limits'][j]:
                self._latch(f'{self.names[j]} at {vel[j]:.2f} rad/s is above its speed limit')
        self.samples_since_command += 1
        # Armed by the first command after ~/enable: enabling before the controller runs is no fault
        # (the outputs stay at 0 V until a command arrives).
        if self.enabled and self.armed and self.samples_since_command > self.p['watchdog_samples']:
            self.counts['watchdog_trips'] += 1
            self._latch(f"command watchdog: no joint_commands for {self.p['watchdog_samples']} samples")
        if not self._output_allowed():
            self._command((0.0, 0.0))

    # ---- commands -----------------------------------------------------------------------------
    def _output_allowed(self) -> bool:
        return self.enabled and self.connected and not self.estop and not self.faults

    def _command(self, torque) -> None:
        """Send a COMMAND: the torque when outputs are allowed, else 0 V with enable off."""
        if self.transport is None:
            return
        allowed = self._output_allowed()
        dac = (0, 0)
        if allowed:
            dac = tuple(volts_to_dac(self.model.saturate_torque(j, torque[j]) * self.p['volts_per_newton_metre'][j])
                        for j in (0, 1))
        seq = self._next_seq()
        self.sent_at[seq] = time.monotonic()
        if len(self.sent_at) > 1000:
            self.sent_at.pop(next(iter(self.sent_at)))
        try:
            self._send(Command(seq, dac, allowed))
        except LinkError as exc:
            self._link_lost(f'write failed: {exc}')
            self._drop_transport()

    def _on_command(self, msg: JointState) -> None:
        with self._lock:
            self._handle_command(msg)

    def _handle_command(self, msg: JointState) -> None:
        try:
            tau = parse_joint_state(msg, self.names, position=False, velocity=False, effort=True)[3]
        except JointStateError as exc:
            self.counts['rejected_commands'] += 1
            self.get_logger().warning(f'rejected joint_commands: {exc}', throttle_duration_sec=2.0)
            return
        self.torque = tau
        self.samples_since_command = 0
        if self.enabled:
            self.armed = True
        if self._output_allowed():
            self._command(tau)

    def _latch(self, why: str) -> None:
        if why not in self.faults:
            self.faults.append(why)
            self.get_logger().error(f'FAULT (latched, outputs to 0 V until ~/reset): {why}')
        self.enabled = False
        self._command((0.0, 0.0))

    # ---- services and topics ------------------------------------------------------------------
    def _on_enable(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        with self._lock:
            return self._enable(request, response)

    def _enable(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        if not request.data:
            self.enabled = False
            self._command((0.0, 0.0))
            response.success, response.message = True, 'outputs disabled (0 V)'
            return response
        blockers = (['emergency stop latched'] if self.estop else []) + self.faults
        if not self.connected:
            blockers.append('no link to the board')
        if blockers:
            response.success = False
            response.message = 'cannot enable: ' + '; '.join(blockers) + ' (call ~/reset first)'
            return response
        self.enabled = True
        self.armed = False
        self.samples_since_command = 0
        response.success, response.message = True, 'outputs enabled (the command watchdog arms with the first command)'
        self.get_logger().info('outputs ENABLED')
        return response

    def _on_estop(self, msg: Bool) -> None:
        with self._lock:
            self._estop(msg)

    def _estop(self, msg: Bool) -> None:
        if msg.data and not self.estop:
            self.estop = True
            self.enabled = False
            self._command((0.0, 0.0))
            self.get_logger().error('EMERGENCY STOP: outputs to 0 V, latched until ~/reset')

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        with self._lock:
            return self._reset(response)

    def _reset(self, response: Trigger.Response) -> Trigger.Response:
        cleared = (['emergency stop'] if self.estop else []) + self.faults
        self.estop = False
        self.faults = []
        response.success = True
        response.message = ('cleared: ' + '; '.join(cleared) if cleared else 'nothing latched') + \
            '; outputs stay disabled until ~/enable'
        return response

    def _publish_diagnostics(self) -> None:
        with self._lock:
            self._diagnostics()

    def _diagnostics(self) -> None:
        rtt = sorted(self.rtt)
        med = rtt[len(rtt) // 2] * 1e3 if rtt else math.nan
        p99 = rtt[min(len(rtt) - 1, int(0.99 * len(rtt)))] * 1e3 if rtt else math.nan
        level = DiagnosticStatus.OK
        if self.faults or self.estop:
            level = DiagnosticStatus.ERROR
        elif not self.connected:
            level = DiagnosticStatus.WARN
        values = {'connected': self.connected, 'enabled': self.enabled, 'estop': self.estop,
                  'faults': '; '.join(self.faults), 'frames_good': self.decoder.good,
                  'frames_bad': self.decoder.bad, 'last_frame_error': self.decoder.last_error,
                  'rtt_median_ms': f'{med:.3f}', 'rtt_p99_ms': f'{p99:.3f}', **self.counts}
        status = DiagnosticStatus(level=level, name='hardware_bridge: link and drives',
                                  hardware_id=f"{self.p['transport']}", message=(
                                      'fault' if level == DiagnosticStatus.ERROR else
                                      'link lost' if not self.connected else
                                      'enabled' if self.enabled else 'disabled'),
                                  values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(msg)

    def close(self) -> None:
        """Shutdown: outputs to 0 V and disabled, whatever state we are in."""
        self._stop.set()
        self._reader.join(timeout=2.0)
        self.enabled = False
        for _ in range(3):
            self._command((0.0, 0.0))
        self._drop_transport()
        self.get_logger().info(f"bridge stopped: {self.counts['status']} status frames, bad "
                               f"{self.decoder.bad}, timeouts {self.counts['timeouts']}, watchdog trips "
                               f"{self.counts['watchdog_trips']}")


def main(args=None) -> int:
    return run(HardwareBridge, args, name='hardware_bridge')


if __name__ == '__main__':
    raise SystemExit(main())
