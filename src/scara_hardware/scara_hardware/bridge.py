"""
The hardware bridge: the real arm's drives behind the simulator's topics.

    ros2 run scara_sim hardware_bridge [--ros-args -p transport:=serial -p serial_port:=...]
    ros2 run scara_sim hardware_bridge --ros-args -p backend:=canopen -p can_channel:=can0

Two backends, the same topics, services, diagnostics and drive rules: ``link`` (the project's I/O
board, protocol v3) and ``canopen`` (CiA 402 servo drives in cyclic synchronous torque:
``cia402/``).

Publishes ``joint_states`` at the board's rate and ``/diagnostics``; subscribes
``joint_commands`` and ``~/estop`` (std_msgs/Bool, true latches); services ``~/enable``
(std_srvs/SetBool) and ``~/reset`` (std_srvs/Trigger).  Only I/O, parameters, services and
diagnostics live here; every decision is pure: :class:`~scara_sim.safety.DriveSafety` and
:class:`~scara_sim.drive.Drive` (safety rules, conversions), ``link/`` (protocol v3, its thread,
the key), ``cia402/`` (the CANopen master, its thread), ``bridge_settings.py`` (parameters:
limits, watchdog, timeouts and the diagnostics
period live, validated as a set; the rest read-only).
"""

from __future__ import annotations

import os
import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from scara_model import load_model
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_srvs.srv import SetBool, Trigger
from vsfuzzy_params import ParameterError
from vsfuzzy_params.realtime import (
    apply_process_settings,
    apply_thread_settings,
    check_thread_settings,
    LatenessCounter,
    RealtimeError,
    RealtimeSettings,
)
from vsfuzzy_ros import qos
from vsfuzzy_ros.diagnostics import diagnostic_array
from vsfuzzy_ros.joint_state import CommandInput, make_joint_state, ns_to_stamp, stamp_to_ns
from vsfuzzy_ros.node import run, StartupError
from vsfuzzy_ros.params import declare_parameters, LiveParameters

from .bridge_settings import brake_law, default_parameters, drive_limits, SPECS
from .drive import Drive, DriveIO
from .link.client import LinkClient
from .link.keys import resolve_secret
from .link.protocol import HelloReply, Status
from .link.transport import LinkError, transport_factory
from .safety import BRAKE, DriveSafety

THROTTLE_S = 2.0


def _shared_config(name: str) -> str:
    from ament_index_python.packages import get_package_share_directory

    return os.path.join(get_package_share_directory('scara_sim'), 'config', name)


def default_eds() -> str:
    """Return the emulator's EDS file (share/scara_sim/config/scara_drive.eds)."""
    return _shared_config('scara_drive.eds')


def default_bus_file() -> str:
    """Return the shipped bus description (share/scara_sim/config/canopen_bus.yaml)."""
    return _shared_config('canopen_bus.yaml')


class HardwareBridge(Node):
    def __init__(self, **node_options) -> None:
        super().__init__('hardware_bridge', **node_options)
        self.model = load_model()
        self.names = self.model.joint_names
        try:
            p = declare_parameters(self, SPECS, default_parameters())
            limits = drive_limits(p)
        except (ParameterError, ValueError) as exc:
            raise StartupError(str(exc)) from exc
        self.canopen = p['backend'] == 'canopen'
        try:
            self.realtime = RealtimeSettings.from_parameters(p)
            check_thread_settings(self.realtime)  # refused now, not silently in the loop
        except (ValueError, RealtimeError) as exc:
            raise StartupError(str(exc)) from exc
        self.realtime_applied: list[str] = []
        if self.canopen:
            problem, note = '', ''  # CAN has no authentication: the bus is the trust boundary
        else:
            secret, problem, note = resolve_secret(p['key_file'], p['allow_unauthenticated'])
        if note:
            (self.get_logger().error if problem else self.get_logger().warning)(note)
        self.safety = DriveSafety(
            limits, self.names, authenticated=not problem, unauthenticated_reason=problem
        )
        self.commands = CommandInput(self, self.names)
        self.pub_states = self.create_publisher(JointState, 'joint_states', qos.STREAM)
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.pub_clock = (
            self.create_publisher(Clock, '/clock', qos.STREAM) if p['publish_clock'] else None
        )
        self.create_subscription(JointState, 'joint_commands', self._on_command, qos.CONTROL)
        self.create_subscription(Bool, '~/estop', self._on_estop, 10)
        self.create_service(SetBool, '~/enable', self._on_enable)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.live = LiveParameters(
            self, SPECS, p, check=self._check_parameters, apply=self._apply_parameters
        )
        self.status_gaps = LatenessCounter(threshold=0.5e-3)  # link: STATUS later than a period
        self._last_status = None
        if self.canopen:
            self._start_canopen(p)
        else:
            self._start_link(p, secret)
        try:
            self.realtime_applied += apply_process_settings(self.realtime)
        except RealtimeError as exc:
            self.client.stop()
            raise StartupError(str(exc)) from exc
        self._diag_timer = self.create_timer(p['diagnostics_period'], self._publish_diagnostics)
        self.client.start()
        self.get_logger().info(
            f'hardware bridge over {p["backend"] if self.canopen else p["transport"]} '
            f'({self.where}), {"NOT " if problem else ""}'
            f'{"" if self.canopen else "authenticated: "}outputs DISABLED until ~/enable'
            + (f'; real-time: {self.realtime}' if self.realtime.active else '')
        )

    def _start_link(self, p, secret) -> None:
        try:
            opener, self.where = transport_factory(p)
        except LinkError as exc:
            raise StartupError(str(exc)) from exc
        self.client = LinkClient(
            opener,
            secret,
            link_timeout=p['link_timeout'],
            max_backoff=p['reconnect_max_backoff'],
            on_status=self._on_status,
            on_reply=self._on_hello,
            on_lost=self._on_lost,
            on_error=self._log_error,
            takeover=p['takeover'],
        )
        self.client.on_thread_start = self._realtime_thread
        self.lock = self.client.lock
        io = DriveIO.from_parameters(p, self.model)
        # The board has no brake of its own: a controlled stop is this law's torque.
        self.drive = Drive(self.safety, io, self.client.send_command, brake_law(p, self.model))

    def _start_canopen(self, p) -> None:
        from .cia402.bus import apply_overrides, BusError, load_bus, load_object_dictionary
        from .cia402.master import CanopenBackend, CanopenIO

        path = p['bus_file'] or default_bus_file()
        try:
            bus = apply_overrides(load_bus(path), p, default_eds())
            unwatched = p['allow_unwatched_drives']
            checked = [
                load_object_dictionary(d.eds, d.node_id, allow_unwatched=unwatched)
                for d in bus.drives
            ]
        except BusError as exc:
            raise StartupError(str(exc)) from None
        for _, warning in checked:
            if warning:
                self.get_logger().warning(warning + ' (accepted: allow_unwatched_drives)')
        self.client = CanopenBackend(
            bus,
            [od for od, _ in checked],
            counts_per_rev=[int(c) for c in p['counts_per_rev']],
            signs=[int(x) for x in p['signs']],
            offsets=list(p['offsets']),
            torque_limits=self.model.torque_limits,
            sample_time=self.model.sample_time,
            allow_unwatched=unwatched,
            sync_hold=p['sync_hold'],
            realtime=self.realtime,
            clock_ns=lambda: self.get_clock().now().nanoseconds,
            on_sample=self._on_status,
            on_up=self._on_drives_up,
            on_lost=self._on_lost,
            on_fault=self._on_drive_fault,
            on_error=self._log_error,
            want=self._want,
        )
        self.where = self.client.where
        self.lock = self.client.lock
        self.drive = Drive(
            self.safety, CanopenIO(self.client, self.model.torque_limits), self.client.send_command
        )

    def _realtime_thread(self) -> None:
        try:
            self.realtime_applied += apply_thread_settings(self.realtime)
        except RealtimeError as exc:  # checked at start-up: only a changed limit gets here
            self._log_error(f'real-time settings: {exc}')

    def _want(self) -> str:
        """
        Return what the CiA 402 drives should do now (the backend asks, lock held).

        The output mode's 'torque': enabled.  'brake' (a controlled stop), or 'off' after an
        e-stop or a fault: quick stop — each enabled drive brakes on its own ramp (0x605A,
        0x6085) to SWITCH ON DISABLED, never a coast; a drive that has no torque goes straight
        there.  'off' otherwise (disabled, no drives): shutdown, an enabled drive quick-stopped
        first by the backend.
        """
        mode = self.safety.output_mode
        if mode == 'torque':
            return 'enabled'
        if mode == 'brake' or self.safety.estop or self.safety.faults:
            return 'quick_stop'
        return 'disabled'

    def _on_drives_up(self) -> None:
        self.get_logger().info(f'drives configured ({self.where}), operational')

    def _on_drive_fault(self, kind: str, text: str) -> None:
        if self.drive.latch(kind, text):
            self._log_fault(kind)

    def _check_parameters(self, candidate, changed) -> None:
        with self.lock:
            self.safety.check_limits(drive_limits(candidate))

    def _apply_parameters(self, values, changed) -> None:
        with self.lock:
            self.safety.configure(drive_limits(values))
            self.client.link_timeout = values['link_timeout']
            self.client.max_backoff = values['reconnect_max_backoff']
        self._diag_timer.timer_period_ns = int(values['diagnostics_period'] * 1e9)
        self._diag_timer.reset()  # the new period from now, not after the old one ran out

    # ---- link callbacks (link thread, lock held) ----------------------------------------------
    def _log_error(self, text: str) -> None:
        self.get_logger().error(text, throttle_duration_sec=THROTTLE_S)
        if text.startswith('internal error') and self.drive.latch('internal', text):
            self._log_fault('internal')

    def _on_hello(self, msg: HelloReply) -> None:
        problem = self.drive.io.check_board(msg)
        if problem:
            self.get_logger().error(problem, throttle_duration_sec=5.0)
        self.get_logger().info(
            f'board v{msg.major}.{msg.minor} at {msg.rate_hz} Hz, session {msg.session:#010x}'
        )

    def _on_lost(self, why: str) -> None:
        what = 'the drives' if self.canopen else 'link to the board'
        self.get_logger().error(f'{what} lost ({why}): outputs disabled, reconnecting')
        self.safety.link_lost(why)

    def _on_status(self, st: Status, now: float) -> None:
        arrival = time.monotonic()
        if self._last_status is not None and not self.canopen:
            self.status_gaps.record(arrival - self._last_status - self.model.sample_time)
        self._last_status = arrival
        s = self.drive.on_status(st, self.get_clock().now().nanoseconds)
        if s.first and not self.canopen:
            ms = self.client.handshake_time * 1e3
            self.get_logger().info(f'board connected (handshake {ms:.1f} ms)')
        if self.pub_clock is not None:
            self.pub_clock.publish(Clock(clock=ns_to_stamp(s.stamp)))
        self.pub_states.publish(
            make_joint_state(self.names, s.stamp, s.position, s.velocity, s.applied)
        )
        for kind in s.faults:
            self._log_fault(kind)

    def _log_fault(self, kind: str) -> None:
        first = self.safety.faults[kind].first
        stop = 'braking to standstill, then 0 V' if self.safety.braking else 'outputs to 0 V'
        self.get_logger().error(f'FAULT (latched until ~/reset; {stop}): {first}')

    # ---- topics, services, diagnostics --------------------------------------------------------
    def _on_command(self, msg: JointState) -> None:
        tau = self.commands.torques(msg)
        if tau is not None:
            stamp = stamp_to_ns(msg.header.stamp)
            with self.lock:  # judged by the stamp of the sample it answers
                fresh = self.drive.command(tau, stamp)
            if fresh and self.canopen:
                self.client.command_answered(stamp)

    def _on_enable(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        with self.lock:
            response.success, response.message = self.drive.enable(request.data)
        if response.success and request.data:
            self.get_logger().info('outputs ENABLED')
        return response

    def _on_estop(self, msg: Bool) -> None:
        with self.lock:
            new = msg.data and self.drive.estop()
        if new:
            stop = 'braking to standstill, then 0 V' if self.safety.braking else 'outputs to 0 V'
            self.get_logger().error(f'EMERGENCY STOP: {stop}, latched until ~/reset')

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        with self.lock:
            response.success, response.message = True, self.safety.reset()
            if self.canopen:
                self.client.request_reset()  # the drives' own faults too
        return response

    def _publish_diagnostics(self) -> None:
        with self.lock:
            values = {
                **self.safety.figures(),
                'rejected_commands': self.commands.rejected,
                **self.client.figures(),
            }
            thread = values.pop('realtime', 'off')  # the CANopen thread's own
            if not self.canopen:
                values.update(self.status_gaps.figures())
            applied = self.realtime_applied + ([] if thread == 'off' else [thread])
            values['realtime'] = ', '.join(applied) or 'off'
            level, message = self.safety.summary()
        stamp = self.get_clock().now().to_msg()
        name = 'hardware_bridge: ' + ('CiA 402 drives' if self.canopen else 'link and drives')
        self.pub_diag.publish(diagnostic_array(stamp, name, self.where, level, message, values))

    def _stop_under_control(self) -> None:
        """Shutdown while the arm moves: a controlled stop first, within ``brake_timeout``."""
        with self.lock:
            self.drive.enable(False)  # brakes while moving; the link thread sends every sample
            bound = self.safety.limits.brake_samples * self.model.sample_time + 0.1
        end = time.monotonic() + bound
        while time.monotonic() < end:
            with self.lock:
                if self.safety.output_mode != BRAKE:
                    return
            time.sleep(self.model.sample_time)  # a sample: the link thread decides meanwhile

    def close(self) -> None:
        """Shutdown: a controlled stop if the arm moves, then 0 V and disabled, whatever state."""
        self._stop_under_control()
        self.client.stop()
        with self.lock:
            self.drive.shutdown()
            self.client.close()
        c = self.client.counts
        if self.canopen:
            self.get_logger().info(
                f'bridge stopped: {c["samples"]} samples of {c["syncs"]} SYNCs, incomplete '
                f'{c["incomplete_samples"]}, bad frames {c["bad_frames"]}, EMCY {c["emcy"]}, '
                f'watchdog trips {self.safety.totals["watchdog"]}'
            )
            return
        self.get_logger().info(
            f'bridge stopped: {c["status"]} status frames, bad {self.client.link.bad}, '
            f'timeouts {c["timeouts"]}, watchdog trips {self.safety.totals["watchdog"]}'
        )


def main(args=None) -> int:
    return run(
        HardwareBridge,
        args,
        name='hardware_bridge',
        specs=SPECS,
        defaults=default_parameters,
        command='ros2 run scara_sim hardware_bridge',
    )


if __name__ == '__main__':
    raise SystemExit(main())
