"""
The hardware bridge: the real arm's I/O board behind the simulator's topics.

    ros2 run scara_sim hardware_bridge \
        [--ros-args -p transport:=serial -p serial_port:=/dev/ttyUSB0]

Publishes ``joint_states`` at the board's rate (counters -> rad with offsets, signs and 32-bit
wrap-around; velocities in rad/s; the torque the board applied as effort) and ``/diagnostics``;
subscribes ``joint_commands`` (torque -> volts, clamped to the drives' input range and to the
motors' torque limits).

The link is protocol v2 (``link/protocol.py``): an authenticated session with the arm's secret from
``key_file`` (default: the per-user default key, created owner-only on first use).  Without a
usable key the outputs cannot be enabled unless ``allow_unauthenticated`` is set.  The safety rules
(start disabled, e-stop, command watchdog, position and speed limits, 0 V on any fault and on link
loss) are :class:`~scara_sim.safety.DriveSafety`; this node only adapts them to topics and
services: ``~/enable`` (std_srvs/SetBool), ``~/estop`` (std_msgs/Bool, true latches), ``~/reset``
(std_srvs/Trigger).  Limits, watchdog, timeouts and the diagnostics period are live parameters
(validated as a set; limits the arm is already outside are refused); the rest are read-only.
"""

from __future__ import annotations

import os

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from scara_model import load_model
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_srvs.srv import SetBool, Trigger
from vsfuzzy_params import packaged_parameters, ParameterError, ParamSpec, validate
from vsfuzzy_ros import qos
from vsfuzzy_ros.joint_state import (
    JointStateError,
    make_joint_state,
    ns_to_stamp,
    parse_joint_state,
)
from vsfuzzy_ros.node import run, StartupError
from vsfuzzy_ros.params import declare_parameters

from .link.client import LinkClient
from .link.counters import BoardClock, CounterUnwrapper
from .link.keys import KeyFileError, load_key, load_or_create_default
from .link.protocol import dac_to_volts, HelloReply, Status, volts_to_dac
from .link.transport import LinkError, open_transport, resolve_udp
from .safety import DriveLimits, DriveSafety

THROTTLE_S = 2.0

SPECS = (
    ParamSpec(
        'transport', 'string', 'Link to the board', choices=('udp', 'serial'), read_only=True
    ),
    ParamSpec('address', 'string', "UDP: the board's address (name or IPv4)", read_only=True),
    ParamSpec('port', 'int', "UDP: the board's port", lo=1, hi=65535, read_only=True),
    ParamSpec('local_port', 'int', 'UDP: our port (0 = any)', lo=0, hi=65535, read_only=True),
    ParamSpec('serial_port', 'string', 'Serial: the device', read_only=True),
    ParamSpec('baud', 'int', 'Serial: baud rate', lo=1200, hi=12_000_000, read_only=True),
    ParamSpec(
        'key_file',
        'string',
        "The arm's link secret (owner-only file); empty: the default key "
        '($VSFUZZY_BOARD_KEY or ~/.config/vsfuzzy/board.key, created on first use)',
        read_only=True,
    ),
    ParamSpec(
        'allow_unauthenticated',
        'bool',
        'Allow enabling the outputs over a link without a key '
        '(anybody who reaches the board could then drive the arm)',
        read_only=True,
    ),
    ParamSpec(
        'counts_per_rev',
        'double_array',
        'Resolver counts per revolution, per joint',
        lo=1.0,
        hi=1e9,
        length=2,
        read_only=True,
    ),
    ParamSpec(
        'volts_per_newton_metre',
        'double_array',
        'Drive gain per joint [V/(N m)]',
        lo=0.0,
        hi=100.0,
        length=2,
        lo_exclusive=True,
        read_only=True,
    ),
    ParamSpec(
        'offsets',
        'double_array',
        'Angle added after the count conversion, per joint [rad]',
        lo=-10.0,
        hi=10.0,
        length=2,
        read_only=True,
    ),
    ParamSpec(
        'signs',
        'double_array',
        'Counter direction per joint (+1 / -1)',
        lo=-1.0,
        hi=1.0,
        length=2,
        read_only=True,
    ),
    ParamSpec(
        'position_lower',
        'double_array',
        'Lower position limits [rad]',
        lo=-20.0,
        hi=20.0,
        length=2,
    ),
    ParamSpec(
        'position_upper',
        'double_array',
        'Upper position limits [rad]',
        lo=-20.0,
        hi=20.0,
        length=2,
    ),
    ParamSpec(
        'speed_limits',
        'double_array',
        'Speed limits [rad/s]',
        lo=0.0,
        hi=100.0,
        length=2,
        lo_exclusive=True,
    ),
    ParamSpec(
        'watchdog_samples',
        'int',
        'Board samples without a fresh command (while enabled) before '
        'the outputs go to 0 V with a latched fault',
        lo=1,
        hi=1000,
    ),
    ParamSpec(
        'link_timeout',
        'double',
        'Time without a status frame before the link counts as lost [s]',
        lo=0.0,
        hi=60.0,
        lo_exclusive=True,
    ),
    ParamSpec(
        'reconnect_max_backoff',
        'double',
        'Longest wait between reconnection attempts [s]',
        lo=0.05,
        hi=600.0,
    ),
    ParamSpec(
        'publish_clock',
        'bool',
        "Publish /clock from the board's sample time, so the planner and "
        'the controller can run lock-step with the board (board-synchronous)',
        read_only=True,
    ),
    ParamSpec('diagnostics_period', 'double', 'Period of /diagnostics [s]', lo=0.05, hi=60.0),
)


def model_parameters(model) -> dict:
    """Return the arm's drive parameters as the model gives them (a real arm overrides them)."""
    return {
        'counts_per_rev': [int(j.counts_per_rev) for j in model.joints],
        'volts_per_newton_metre': [model.volts_per_newton_metre(j) for j in range(2)],
        'position_lower': [j.position_limits[0] for j in model.joints],
        'position_upper': [j.position_limits[1] for j in model.joints],
        'speed_limits': list(model.speed_limits),
    }


def default_parameters() -> dict:
    """Return the bridge's defaults: the drive values derived from the model, then bridge.yaml."""
    return {**model_parameters(load_model()), **packaged_parameters('scara_sim', 'bridge.yaml')}


def drive_limits(p) -> DriveLimits:
    """Return the safety limits a parameter set describes (ValueError naming the problem)."""
    if any(s not in (-1.0, 1.0) for s in p['signs']):
        raise ValueError("parameter 'signs': each sign must be +1 or -1")
    try:
        return DriveLimits(
            tuple(p['position_lower']),
            tuple(p['position_upper']),
            tuple(p['speed_limits']),
            p['watchdog_samples'],
        )
    except ValueError as exc:
        raise ValueError(f"parameters 'position_lower' / 'position_upper': {exc}") from None


class HardwareBridge(Node):
    def __init__(self, **node_options) -> None:
        super().__init__('hardware_bridge', **node_options)
        self.model = load_model()
        self.names = self.model.joint_names
        try:
            self.p = declare_parameters(self, SPECS, default_parameters())
            limits = drive_limits(self.p)
        except (ParameterError, ValueError) as exc:
            raise StartupError(str(exc)) from exc
        secret, key_problem = self._secret()
        self.safety = DriveSafety(
            limits, self.names, authenticated=not key_problem, unauthenticated_reason=key_problem
        )
        self.counters = [
            CounterUnwrapper(
                int(self.p['counts_per_rev'][j]), int(self.p['signs'][j]), self.p['offsets'][j]
            )
            for j in (0, 1)
        ]
        self.clock_map = BoardClock()
        self.full_scale = self.model.volts_full_scale
        self.rejected_commands = 0
        self.pub_states = self.create_publisher(JointState, 'joint_states', qos.CONTROL)
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.pub_clock = (
            self.create_publisher(Clock, '/clock', qos.CLOCK) if self.p['publish_clock'] else None
        )
        self.create_subscription(JointState, 'joint_commands', self._on_command, qos.CONTROL)
        self.create_subscription(Bool, '~/estop', self._on_estop, 10)
        self.create_service(SetBool, '~/enable', self._on_enable)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.add_on_set_parameters_callback(self._check_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.client = LinkClient(
            self._transport_factory(),
            secret,
            link_timeout=self.p['link_timeout'],
            max_backoff=self.p['reconnect_max_backoff'],
            on_status=self._on_status,
            on_reply=self._on_hello,
            on_lost=self._on_lost,
            on_error=self._log_error,
        )
        self.lock = self.client.lock
        self._diag_timer = self.create_timer(
            self.p['diagnostics_period'], self._publish_diagnostics
        )
        self.client.start()
        self.get_logger().info(
            f'hardware bridge over {self.p["transport"]} ({self.where}), '
            f'{"authenticated" if not key_problem else "NOT authenticated"}: outputs '
            'DISABLED until ~/enable is called'
        )

    def _secret(self) -> tuple[bytes, str]:
        """(secret, '' or why the link is not authenticated)."""
        try:
            if self.p['key_file']:
                return load_key(self.p['key_file']), ''
            key, path, created = load_or_create_default()
            if created:
                self.get_logger().warning(
                    f'created a new default link key {path} (owner-only); the '
                    'device emulator uses the same one'
                )
            return key, ''
        except KeyFileError as exc:
            if not self.p['allow_unauthenticated']:
                self.get_logger().error(
                    f'{exc}: the outputs cannot be enabled (fix the key, or set '
                    'allow_unauthenticated:=true to run without one)'
                )
                return b'', f'{exc}; set key_file, or allow_unauthenticated:=true'
            self.get_logger().warning(
                f'{exc}: running UNAUTHENTICATED (allow_unauthenticated is set)'
            )
            return b'', ''

    def _transport_factory(self):
        if self.p['transport'] == 'udp':
            try:
                address = resolve_udp(self.p['address'], self.p['port'])
            except LinkError as exc:
                raise StartupError(str(exc)) from exc
            self.where = f'{address[0]}:{address[1]}'
            return lambda: open_transport('udp', address=address, local_port=self.p['local_port'])
        if not os.path.exists(self.p['serial_port']):
            raise StartupError(
                f'serial port {self.p["serial_port"]} does not exist (parameter serial_port)'
            )
        self.where = self.p['serial_port']
        return lambda: open_transport(
            'serial', serial_port=self.p['serial_port'], baud=self.p['baud']
        )

    # ---- parameters ---------------------------------------------------------------------------
    def _check_parameters(self, params) -> SetParametersResult:
        try:
            candidate = validate(SPECS, {**self.p, **{p.name: p.value for p in params}})
            with self.lock:
                self.safety.check_limits(drive_limits(candidate))
        except (ParameterError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params) -> None:
        with self.lock:
            self.p = validate(SPECS, {**self.p, **{p.name: p.value for p in params}})
            self.safety.configure(drive_limits(self.p))
            self.client.link_timeout = self.p['link_timeout']
            self.client.max_backoff = self.p['reconnect_max_backoff']
        if any(p.name == 'diagnostics_period' for p in params):
            self._diag_timer.cancel()
            self._diag_timer = self.create_timer(
                self.p['diagnostics_period'], self._publish_diagnostics
            )
        self.get_logger().info('parameters updated: ' + ', '.join(p.name for p in params))

    # ---- link callbacks (link thread, lock held)
    # ----------------------------------------------------
    def _log_error(self, text: str) -> None:
        self.get_logger().error(text, throttle_duration_sec=THROTTLE_S)
        if text.startswith('internal error'):
            self._latch('internal', text)

    def _on_hello(self, msg: HelloReply) -> None:
        want = tuple(int(c) for c in self.p['counts_per_rev'])
        if msg.counts_per_rev != want:
            self.get_logger().error(
                f'the board reports {msg.counts_per_rev} counts per rev, configured '
                f'{want}: check counts_per_rev',
                throttle_duration_sec=5.0,
            )
        self.get_logger().info(
            f'board v{msg.major}.{msg.minor} at {msg.rate_hz} Hz, session {msg.session:#010x}'
        )

    def _on_lost(self, why: str) -> None:
        self.get_logger().error(f'link to the board lost ({why}): outputs disabled, reconnecting')
        self.safety.link_lost(why)

    def _on_status(self, st: Status, now: float) -> None:
        if not self.safety.connected:
            self.safety.link_up()
            for c in self.counters:
                c.reset()
            self.clock_map.reset()
            self.get_logger().info(
                f'board connected (handshake {self.client.handshake_time * 1e3:.1f} ms)'
            )
        pos = [self.counters[j].update(st.counter[j]) for j in (0, 1)]
        vel = [self.counters[j].velocity(st.velocity[j]) for j in (0, 1)]
        applied = [
            dac_to_volts(st.applied_dac[j], self.full_scale) / self.p['volts_per_newton_metre'][j]
            for j in (0, 1)
        ]
        # Stamped with the board's sample time (mapped to this clock), not with our receive time.
        stamp = self.clock_map.stamp_ns(st.board_time_us, self.get_clock().now().nanoseconds)
        if self.pub_clock is not None:
            self.pub_clock.publish(Clock(clock=ns_to_stamp(stamp)))
        self.pub_states.publish(make_joint_state(self.names, stamp, pos, vel, applied))
        for kind in self.safety.on_sample(pos, vel):
            self._log_fault(kind)
        if not self.safety.output_allowed:
            self._send((0.0, 0.0))

    # ---- commands -----------------------------------------------------------------------------
    def _send(self, torque) -> None:
        """Return a COMMAND: the torque when outputs are allowed, else 0 V with enable off."""
        allowed = self.safety.output_allowed
        dac = (0, 0)
        if allowed:
            dac = tuple(
                volts_to_dac(
                    self.model.saturate_torque(j, torque[j]) * self.p['volts_per_newton_metre'][j],
                    self.full_scale,
                )
                for j in (0, 1)
            )
        self.client.send_command(dac, allowed)

    def _on_command(self, msg: JointState) -> None:
        try:
            tau = parse_joint_state(msg, self.names, position=False, velocity=False, effort=True)[
                3
            ]
        except JointStateError as exc:
            self.rejected_commands += 1
            self.get_logger().warning(
                f'rejected joint_commands ({self.rejected_commands} so far): {exc}',
                throttle_duration_sec=THROTTLE_S,
            )
            return
        with self.lock:
            self.safety.on_command()
            if self.safety.output_allowed:
                self._send(tau)

    def _latch(self, kind: str, why: str) -> None:
        if self.safety.latch(kind, why):
            self._log_fault(kind)
        self._send((0.0, 0.0))

    def _log_fault(self, kind: str) -> None:
        self.get_logger().error(
            f'FAULT (latched, outputs to 0 V until ~/reset): {self.safety.faults[kind].first}'
        )

    # ---- services and topics ------------------------------------------------------------------
    def _on_enable(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        with self.lock:
            response.success, response.message = self.safety.request_enable(request.data)
            if not self.safety.output_allowed:
                self._send((0.0, 0.0))
        if response.success and request.data:
            self.get_logger().info('outputs ENABLED')
        return response

    def _on_estop(self, msg: Bool) -> None:
        if not msg.data:
            return
        with self.lock:
            new = self.safety.request_estop()
            self._send((0.0, 0.0))
        if new:
            self.get_logger().error('EMERGENCY STOP: outputs to 0 V, latched until ~/reset')

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        with self.lock:
            response.success, response.message = True, self.safety.reset()
        return response

    def _publish_diagnostics(self) -> None:
        with self.lock:
            s = self.safety
            values = {
                'connected': s.connected,
                'enabled': s.enabled,
                'estop': s.estop,
                'authenticated': s.authenticated,
                'faults': s.fault_text(),
                **{f'trips_{k}': v for k, v in sorted(s.totals.items())},
                'watchdog_trips': s.totals['watchdog'],
                'rejected_commands': self.rejected_commands,
                **self.client.figures(),
            }
        level = DiagnosticStatus.OK
        if s.faults or s.estop or not s.authenticated:
            level = DiagnosticStatus.ERROR
        elif not s.connected:
            level = DiagnosticStatus.WARN
        status = DiagnosticStatus(
            level=level,
            name='hardware_bridge: link and drives',
            hardware_id=self.where,
            message=(
                'fault'
                if s.faults or s.estop
                else 'not authenticated'
                if not s.authenticated
                else 'link lost'
                if not s.connected
                else 'enabled'
                if s.enabled
                else 'disabled'
            ),
            values=[KeyValue(key=k, value=str(v)[:200]) for k, v in values.items()],
        )
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(msg)

    def close(self) -> None:
        """Shutdown: outputs to 0 V and disabled, whatever state we are in."""
        self.client.stop()
        with self.lock:
            self.safety.enabled = False
            for _ in range(3):
                self._send((0.0, 0.0))
            self.client.close()
        c = self.client.counts
        self.get_logger().info(
            f'bridge stopped: {c["status"]} status frames, bad {self.client.link.bad}, '
            f'timeouts {c["timeouts"]}, watchdog trips {self.safety.totals["watchdog"]}'
        )


def main(args=None) -> int:
    return run(HardwareBridge, args, name='hardware_bridge')


if __name__ == '__main__':
    raise SystemExit(main())
