"""
The hardware bridge: the real arm's drives behind the simulator's topics.

    ros2 run scara_hardware hardware_bridge [--ros-args --params-file FILE -p NAME:=VALUE ...]

Publishes ``joint_states`` at the drives' rate and ``/diagnostics``; subscribes
``joint_commands`` and ``~/estop`` (std_msgs/Bool, true latches); services ``~/enable``
(std_srvs/SetBool) and ``~/reset`` (std_srvs/Trigger).  Only I/O, parameters, services and
diagnostics live here; every decision is pure: :class:`~scara_hardware.safety.DriveSafety` and
:class:`~scara_hardware.drive.Drive` (safety rules, torque limits, the brake),
``bridge_settings.py`` (parameters: limits, watchdog, timeouts and the diagnostics period live,
validated as a set; the rest read-only).  The bus to the drives is one object of the interface
in :mod:`scara_hardware.interface`, found by name in the registry (:mod:`.backends`); this node
never asks which (docs/hardware.md: the buses and their parameters).
"""

from __future__ import annotations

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
    check_thread_settings,
    RealtimeError,
    RealtimeSettings,
)
from vsfuzzy_ros import qos
from vsfuzzy_ros.diagnostics import diagnostic_array
from vsfuzzy_ros.joint_state import CommandInput, make_joint_state, ns_to_stamp, stamp_to_ns
from vsfuzzy_ros.node import run, StartupError
from vsfuzzy_ros.params import declare_parameters, LiveParameters

from . import backends
from .bridge_settings import brake_law, default_parameters, drive_limits, SPECS
from .drive import Drive
from .interface import BusEvents, JointSample
from .safety import BRAKE, DriveSafety

THROTTLE_S = 2.0


class HardwareBridge(Node):
    def __init__(self, **node_options) -> None:
        super().__init__('hardware_bridge', **node_options)
        self.model = load_model()
        self.names = self.model.joint_names
        p = self._bridge_parameters()
        self.realtime_applied: list[str] = []
        self.io = self._open_bus(p)
        self.lock = self.io.lock
        self.safety = DriveSafety(
            drive_limits(p),
            self.names,
            authenticated=not self.io.unauthenticated,
            unauthenticated_reason=self.io.unauthenticated,
        )
        brake = None if self.io.brakes_itself else brake_law(p, self.model)
        self.drive = Drive(self.safety, self.io.command, self.model.torque_limits, brake)
        self._connect_topics(p)
        self.live = LiveParameters(
            self, SPECS, p, check=self._check_parameters, apply=self._apply_parameters
        )
        try:
            self.realtime_applied += apply_process_settings(self.realtime)
        except RealtimeError as exc:
            raise StartupError(str(exc)) from exc
        self._diag_timer = self.create_timer(p['diagnostics_period'], self._publish_diagnostics)
        self.io.start()
        self.get_logger().info(
            f'hardware bridge over {self.io.describe()}: outputs DISABLED until ~/enable'
            + (f'; real-time: {self.realtime}' if self.realtime.active else '')
        )

    # ---- start-up ------------------------------------------------------------------------------
    def _bridge_parameters(self) -> dict:
        """Declare and validate the parameters (the real-time ones checked now, not in a loop)."""
        try:
            p = declare_parameters(self, SPECS, default_parameters())
            drive_limits(p)
            self.realtime = RealtimeSettings.from_parameters(p)
            check_thread_settings(self.realtime)
        except (ParameterError, ValueError, RealtimeError) as exc:
            raise StartupError(str(exc)) from exc
        return p

    def _open_bus(self, p):
        """Return the bus the parameters name, its events bound to this node."""
        log = self.get_logger()
        events = BusEvents(
            sample=self._on_sample,
            up=log.info,
            lost=self._on_lost,
            fault=self._on_fault,
            info=log.info,
            warning=log.warning,
            error=lambda text: log.error(text, throttle_duration_sec=THROTTLE_S),
            want=self._want,
        )
        try:
            return backends.load(p['backend']).from_parameters(
                p, self.model, events, self.realtime, lambda: self.get_clock().now().nanoseconds
            )
        except ValueError as exc:
            raise StartupError(str(exc)) from None

    def _connect_topics(self, p) -> None:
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

    def _check_parameters(self, candidate, changed) -> None:
        with self.lock:
            self.safety.check_limits(drive_limits(candidate))

    def _apply_parameters(self, values, changed) -> None:
        with self.lock:
            self.safety.configure(drive_limits(values))
            self.io.configure(values)
        self._diag_timer.timer_period_ns = int(values['diagnostics_period'] * 1e9)
        self._diag_timer.reset()  # the new period from now, not after the old one ran out

    # ---- the drives' events (the bus thread, lock held) --------------------------------------
    def _want(self) -> str:
        """
        Return what drives with a state machine should do now (the bus asks, lock held).

        The output mode's 'torque': enabled.  'brake' (a controlled stop), or 'off' after an
        e-stop or a fault: quick stop — each enabled drive brakes on its own ramp to SWITCH ON
        DISABLED, never a coast; a drive that has no torque goes straight there.  'off' otherwise
        (disabled, no drives): disabled, an enabled drive quick-stopped first.
        """
        mode = self.safety.output_mode
        if mode == 'torque':
            return 'enabled'
        if mode == 'brake' or self.safety.estop or self.safety.faults:
            return 'quick_stop'
        return 'disabled'

    def _on_fault(self, kind: str, text: str) -> None:
        if self.drive.latch(kind, text):
            self._log_fault(kind)

    def _on_lost(self, what: str, why: str) -> None:
        self.get_logger().error(f'{what} lost ({why}): outputs disabled, reconnecting')
        self.safety.link_lost(why)

    def _on_sample(self, sample: JointSample) -> None:
        judged = self.drive.on_sample(sample)
        if self.pub_clock is not None:
            self.pub_clock.publish(Clock(clock=ns_to_stamp(sample.stamp)))
        self.pub_states.publish(
            make_joint_state(
                self.names, sample.stamp, sample.position, sample.velocity, sample.applied
            )
        )
        for kind in judged.faults:
            self._log_fault(kind)

    def _log_fault(self, kind: str) -> None:
        first = self.safety.faults[kind].first
        self.get_logger().error(f'FAULT (latched until ~/reset; {self._stop_kind()}): {first}')

    def _stop_kind(self) -> str:
        return 'braking to standstill, then 0 V' if self.safety.braking else 'outputs to 0 V'

    # ---- topics, services, diagnostics --------------------------------------------------------
    def _on_command(self, msg: JointState) -> None:
        tau = self.commands.torques(msg)
        if tau is not None:
            stamp = stamp_to_ns(msg.header.stamp)
            with self.lock:  # judged by the stamp of the sample it answers
                if self.drive.command(tau, stamp):
                    self.io.answered(stamp)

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
            self.get_logger().error(f'EMERGENCY STOP: {self._stop_kind()}, latched until ~/reset')

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        with self.lock:
            response.success, response.message = True, self.safety.reset()
            self.io.reset()  # the drives' own faults too
        return response

    def _publish_diagnostics(self) -> None:
        with self.lock:
            values = {
                **self.safety.figures(),
                'rejected_commands': self.commands.rejected,
                **self.io.diagnostics(),
            }
            thread = values.pop('realtime', 'off')  # the bus thread's own
            applied = self.realtime_applied + ([] if thread == 'off' else [thread])
            values['realtime'] = ', '.join(applied) or 'off'
            level, message = self.safety.summary()
        stamp = self.get_clock().now().to_msg()
        name = 'hardware_bridge: ' + self.io.title
        self.pub_diag.publish(diagnostic_array(stamp, name, self.io.where, level, message, values))

    def _stop_under_control(self) -> None:
        """Shutdown while the arm moves: a controlled stop first, within ``brake_timeout``."""
        with self.lock:
            self.drive.enable(False)  # brakes while moving; the bus thread sends every sample
            bound = self.safety.limits.brake_samples * self.model.sample_time + 0.1
        end = time.monotonic() + bound
        while time.monotonic() < end:
            with self.lock:
                if self.safety.output_mode != BRAKE:
                    return
            time.sleep(self.model.sample_time)  # a sample: the bus thread decides meanwhile

    def close(self) -> None:
        """Shutdown: a controlled stop if the arm moves, then 0 V and disabled, whatever state."""
        self._stop_under_control()
        self.io.stop()
        with self.lock:
            self.drive.shutdown()
            self.io.close()
        self.get_logger().info(
            f'bridge stopped: {self.io.summary()}, watchdog trips {self.safety.totals["watchdog"]}'
        )


def main(args=None) -> int:
    return run(
        HardwareBridge,
        args,
        name='hardware_bridge',
        specs=SPECS,
        defaults=default_parameters,
        command='ros2 run scara_hardware hardware_bridge',
    )


if __name__ == '__main__':
    raise SystemExit(main())
