"""
The simulator node: the SCARA of the paper behind joint_states / joint_commands.

    ros2 run scara_sim sim [--ros-args -p timing:=realtime -p payload_mass:=3.76 ...]

Publishes ``joint_states`` (measured: resolver-quantised positions, reported velocities, applied
torque as effort), ``~/true_joint_states`` (the true state, for analysis), ``tool_position``
(geometry_msgs/PointStamped, true tip position) and, in lock-step, ``/clock``.  Subscribes
``joint_commands`` (effort = torque) and ``disturbance`` (vsfuzzy_msgs/TipDisturbance); serves
``~/reset`` (vsfuzzy_msgs/srv/ResetSim) and, in lock-step, ``~/start`` (std_srvs/Trigger).

Lock-step: sample k is published, then the plant waits for the command stamped k, integrates 5 ms
and publishes k+1 — deterministic, as fast as the graph allows; a late command is waited for
(the sample published again after ``republish_timeout``), never replaced.  The first sample goes
out only once ``min_state_subscribers`` readers of joint_states and ``min_clock_subscribers`` of
/clock have *matched* this node's writers (discovered is not enough: a writer sends a sample only
to the readers it has matched), a controller's joint_commands writer has matched this node's
reader, and, with ``autostart: false``, ``~/start`` was called (the experiment runner calls it
once every node of the run has matched every other); without a command for ``command_timeout``
seconds the run ends with exit code 1.  Real time: a 200 Hz wall-clock timer applies the latest
command.  A command counts for the sample it answers (its header stamp): one answering a sample
more than ``watchdog_samples`` samples before the newest is stale (counted, never applied), and a
sample without a fresh command runs with zero torque, reported, as a drive's watchdog would.
That is all the stop the simulator models: no brake, the arm coasts against its friction (the
hardware bridge brakes under control: scara_hardware.safety).
"""

from __future__ import annotations

import time

from geometry_msgs.msg import PointStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from scara_hardware.watchdog import CommandWatchdog, RecentSamples
from scara_model import load_model, Payload
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from vsfuzzy_msgs.msg import TipDisturbance
from vsfuzzy_msgs.srv import ResetSim
from vsfuzzy_params import ParameterError
from vsfuzzy_ros import qos
from vsfuzzy_ros.joint_state import (
    CommandInput,
    make_joint_state,
    ns_to_stamp,
    stamp_to_ns,
)
from vsfuzzy_ros.node import request_exit, run, StartupError
from vsfuzzy_ros.params import declare_parameters, LiveParameters

from .lockstep import APPLY, Lockstep, REPUBLISH, STALE, TIMED_OUT
from .plant import TipForce
from .settings import (
    build_plant,
    check_disturbance,
    check_reset,
    default_parameters,
    DISTURBANCE_FRAMES,
    RUNTIME_FIXED,
    sim_config,
    SPECS,
)

THROTTLE_S = 2.0


class SimNode(Node):
    def __init__(self, **node_options) -> None:
        super().__init__('sim', **node_options)
        self.model = load_model()
        self.names = self.model.joint_names
        try:
            self.values = declare_parameters(self, SPECS, default_parameters())
            self.plant = build_plant(self.values, self.model)
        except (ParameterError, ValueError) as exc:
            raise StartupError(str(exc)) from exc
        self.live = LiveParameters(
            self,
            SPECS,
            self.values,
            apply=self._apply_parameters,
            fixed={name: f"'{name}' cannot change while running" for name in RUNTIME_FIXED},
        )
        self.lockstep = self.values['timing'] == 'lockstep'
        self.ns_per_sample = int(round(self.model.sample_time * 1e9))

        self.pub_states = self.create_publisher(JointState, 'joint_states', qos.STREAM)
        self.pub_true = self.create_publisher(JointState, '~/true_joint_states', qos.STREAM)
        self.pub_tool = self.create_publisher(PointStamped, 'tool_position', qos.STREAM)
        self.pub_clock = (
            self.create_publisher(Clock, '/clock', qos.STREAM) if self.lockstep else None
        )
        self.sub_cmd = self.create_subscription(
            JointState, 'joint_commands', self._on_command, qos.CONTROL
        )
        self.create_subscription(TipDisturbance, 'disturbance', self._on_disturbance, qos.CONTROL)
        self.create_service(ResetSim, '~/reset', self._on_reset)

        self.commands = CommandInput(self, self.names, fallback=(0.0, 0.0))  # malformed: 0 N m
        self.rejected_inputs = 0  # refused resets and disturbances
        self.started = False
        # Lock-step: the awaited sample, stale / repeated commands, republishing (pure).
        self.steps = Lockstep(self.values['command_timeout'], self.values['republish_timeout'])
        # Real time: the latest command and the drives' watchdog (the bridge's type).
        self.latest_tau = (0.0, 0.0)
        self.watchdog = CommandWatchdog(self.values['watchdog_samples'])
        self.recent = RecentSamples(self.values['watchdog_samples'] + 1)  # the samples published
        self.stale_commands = 0  # real time: answers to samples too old (or never published)
        self.t_created = time.monotonic()
        self.t_start = 0.0
        self._t_ready: float | None = None
        self._t_progress = 0.0
        self.t_end: float | None = None  # wall time the run ended (its duration was reached)

        if self.lockstep:
            self.start_requested = self.values['autostart']
            self.create_service(Trigger, '~/start', self._on_start)
            self.create_timer(0.05, self._supervise)
            self.get_logger().info(
                'lock-step: waiting for a controller on joint_commands / joint_states'
                + (
                    f' and {self.values["min_clock_subscribers"]} /clock subscriber(s)'
                    if self.values['min_clock_subscribers']
                    else ''
                )
                + ('' if self.start_requested else ', and for ~/start')
            )
        else:
            self.t_start = time.monotonic()
            self.started = True
            self.create_timer(self.model.sample_time, self._realtime_tick)
            self._publish_sample(self.get_clock().now().nanoseconds)
            self.get_logger().info('real time: 200 Hz on the wall clock')

    # ---- parameters ---------------------------------------------------------------------------
    def _apply_parameters(self, values, changed) -> None:
        self.values = values
        # Options and payload act from the next sample, the motion carrying on (friction constants
        # and inertia terms recomputed); initial_position is the pose of the next ~/reset.
        self.plant.configure(
            sim_config(self.values),
            Payload(self.values['payload_mass'], self.values['payload_inertia']),
        )
        self.steps.command_timeout = self.values['command_timeout']
        self.steps.republish_timeout = self.values['republish_timeout']
        self.watchdog.configure(self.values['watchdog_samples'])
        self.recent.resize(self.values['watchdog_samples'] + 1)

    # ---- lock-step ----------------------------------------------------------------------------
    def _connected(self) -> bool:
        """Lock-step: every reader and writer sample 0 needs has matched this node's endpoints."""
        clock = self.pub_clock.get_subscription_count() if self.pub_clock is not None else 0
        return (
            self.pub_states.get_subscription_count() >= self.values['min_state_subscribers']
            and self.sub_cmd.get_publisher_count() >= 1
            and clock >= self.values['min_clock_subscribers']
        )

    def _on_start(self, _request, response):
        if not self.lockstep or self.started:
            response.success = False
            response.message = 'running already' if self.started else 'real time starts by itself'
            return response
        self.start_requested = True
        response.success = True
        response.message = 'sample 0 goes out once the controller is connected'
        return response

    def _supervise(self) -> None:
        now = time.monotonic()
        if not self.started:
            ready = self.start_requested and self._connected()
            if ready and self._t_ready is None:
                self._t_ready = now
            if ready and now - self._t_ready >= self.values['start_delay']:
                self.started = True
                self.t_start = now
                self.get_logger().info('controller connected: starting at sample 0')
                self._publish_sample(0)
            elif now - self.t_created > self.values['startup_timeout']:
                request_exit(
                    self,
                    1,
                    f'no controller appeared within startup_timeout '
                    f'({self.values["startup_timeout"]} s): joint_states readers matched '
                    f'{self.pub_states.get_subscription_count()}, joint_commands writers matched '
                    f'{self.sub_cmd.get_publisher_count()}, /clock readers matched '
                    f'{self.pub_clock.get_subscription_count()}'
                    + ('' if self.start_requested else '; ~/start was not called'),
                )
            return
        action = self.steps.supervise(now)
        if action == TIMED_OUT:
            request_exit(
                self,
                1,
                f'no command for sample {self.steps.waiting_for // self.ns_per_sample} '
                f'within command_timeout ({self.values["command_timeout"]} s): has the '
                'controller died?' + self._summary(),
            )
        elif action == REPUBLISH:
            # Lost on the way (the sample, the reference, or the command): ask again.  Everybody
            # answers a repeated sample exactly as the first time, so the run stays deterministic.
            self.get_logger().info(
                f'sample {self.steps.waiting_for // self.ns_per_sample} published again '
                f'({self.steps.republished} so far): no command after '
                f'{self.values["republish_timeout"] * 1e3:.0f} ms',
                throttle_duration_sec=THROTTLE_S,
            )
            self._publish_sample(self.steps.waiting_for, again=True)

    def _on_command(self, msg: JointState) -> None:
        stamp = stamp_to_ns(msg.header.stamp)
        tau = self.commands.torques(msg)
        if not self.lockstep:
            self._take_realtime_command(stamp, tau)
            return
        verdict = self.steps.on_command(stamp)
        if verdict == STALE:
            self.get_logger().warning(
                f'ignored a command for stamp {stamp} ns while waiting for '
                f'{self.steps.waiting_for} ns ({self.steps.stale} so far)',
                throttle_duration_sec=THROTTLE_S,
            )
        if verdict != APPLY:
            return
        self.plant.step(tau)
        if self._finished():
            return
        rate = self.values['max_rate']
        if rate > 0.0:  # paced for a person watching: the results are the same at any rate
            wait = self.t_start + self.plant.time / rate - time.monotonic()
            if wait > 0.0:
                time.sleep(wait)
        self._publish_sample(self.plant.sample * self.ns_per_sample)

    def _finished(self) -> bool:
        """Return True (and exit requested) once the configured duration has been simulated."""
        interval = self.values['progress_interval']
        if interval > 0.0:
            now = time.monotonic()
            if now - self._t_progress >= interval:
                self._t_progress = now
                self.get_logger().info(f'simulated {self.plant.time:.3f} s' + self._summary())
        duration = self.values['duration']
        if duration > 0.0 and self.plant.time >= duration - 1e-12:
            self.t_end = time.monotonic()
            request_exit(self, 0, f'simulated {self.plant.time:.3f} s' + self._summary())
            return True
        return False

    # ---- real time ----------------------------------------------------------------------------
    def _take_realtime_command(self, stamp: int, tau) -> None:
        """Keep a command by the age of the sample it answers; a stale or early one is missing."""
        age = self.recent.age(stamp)
        if age is None or age < 0 or age > self.values['watchdog_samples']:
            self.stale_commands += 1
            self.get_logger().warning(
                f'stale joint_commands for stamp {stamp} ns (more than '
                f'{self.values["watchdog_samples"]} samples old, or no sample published then; '
                f'{self.stale_commands} so far): ignored',
                throttle_duration_sec=THROTTLE_S,
            )
            return
        answered = self.recent.count - age
        if not self.watchdog.armed or answered >= self.watchdog.last_command:
            self.latest_tau = tau  # an older answer arriving after a newer one changes nothing
            self.watchdog.command(answered)

    def _realtime_tick(self) -> None:
        change = self.watchdog.check(self.recent.count)
        if change == 'expired':
            self.get_logger().warning(
                'command watchdog: no fresh joint_commands within '
                f'{self.values["watchdog_samples"]} samples, zero torque'
            )
        elif change == 'recovered':
            self.get_logger().info('command watchdog: fresh commands again')
        self.plant.step((0.0, 0.0) if self.watchdog.expired else self.latest_tau)
        if self._finished():
            return
        self._publish_sample(self.get_clock().now().nanoseconds)

    # ---- output -------------------------------------------------------------------------------
    def _publish_sample(self, stamp_ns: int, again: bool = False) -> None:
        stamp = ns_to_stamp(stamp_ns)
        if self.pub_clock is not None:
            self.pub_clock.publish(Clock(clock=stamp))
        pos, vel = self.plant.measure()
        applied = self.plant.applied
        self.pub_states.publish(make_joint_state(self.names, stamp, pos, vel, applied))
        self.pub_true.publish(
            make_joint_state(self.names, stamp, self.plant.theta, self.plant.omega, applied)
        )
        x, y = self.plant.tool_position()
        tool = PointStamped()
        tool.header.stamp = stamp
        tool.header.frame_id = 'base_link'
        tool.point.x, tool.point.y = x, y
        self.pub_tool.publish(tool)
        self._last_stamp = stamp_ns
        if self.lockstep:
            self.steps.published(stamp_ns, time.monotonic(), again=again)
        else:
            self.recent.add(stamp_ns)

    # ---- inputs besides commands ----------------------------------------------------------------
    def _on_disturbance(self, msg: TipDisturbance) -> None:
        start = stamp_to_ns(msg.header.stamp) * 1e-9 if self.lockstep else 0.0
        if start == 0.0:
            start = self.plant.time
        try:
            frame = DISTURBANCE_FRAMES.get(msg.frame)
            if frame is None:
                raise ValueError(
                    f'unknown frame {msg.frame} (FRAME_BASE {TipDisturbance.FRAME_BASE} or '
                    f'FRAME_LINK {TipDisturbance.FRAME_LINK})'
                )
            force = check_disturbance(
                TipForce(start, msg.duration, msg.force.x, msg.force.y, frame)
            )
        except ValueError as exc:
            self.rejected_inputs += 1
            self.get_logger().warning(
                f'rejected disturbance ({self.rejected_inputs} inputs so far): {exc}',
                throttle_duration_sec=THROTTLE_S,
            )
            return
        self.plant.add_disturbance(force)
        self.get_logger().info(
            f'tip force ({force.fx:.1f}, {force.fy:.1f}) N in the {frame} frame '
            f'for {force.duration * 1e3:.0f} ms from t = {force.start:.3f} s'
        )

    def _on_reset(
        self, request: ResetSim.Request, response: ResetSim.Response
    ) -> ResetSim.Response:
        pose = list(request.position) or list(self.values['initial_position'])
        try:
            pose, payload = check_reset(
                self.model, pose, request.payload_mass, request.payload_inertia
            )
            self.plant.reset(pose, payload, keep_time=True)
        except ValueError as exc:
            self.rejected_inputs += 1
            response.success, response.message = False, f'refused: {exc}'
            self.get_logger().warning(
                f'sim/reset {response.message}', throttle_duration_sec=THROTTLE_S
            )
            return response
        response.success = True
        response.message = (
            f'at rest at ({pose[0]:.4f}, {pose[1]:.4f}) rad, payload '
            f'{payload.mass} kg / {payload.inertia} kg m^2, from the next sample'
        )
        self.get_logger().info('reset: ' + response.message)
        return response

    # ---- end ----------------------------------------------------------------------------------
    def _summary(self) -> str:
        end = self.t_end if self.t_end is not None else time.monotonic()
        wall = end - self.t_start if self.started else 0.0
        rtf = self.plant.time / wall if wall > 0 else 0.0
        return (
            f'; {self.plant.sample} samples, real-time factor {rtf:.2f}, rejected commands '
            f'{self.commands.rejected}, stale {self.steps.stale + self.stale_commands}, '
            f'republished {self.steps.republished}, watchdog trips {self.watchdog.trips}'
        )

    def close(self) -> None:
        self.get_logger().info('sim stopped' + self._summary())


def main(args=None) -> int:
    return run(
        SimNode,
        args,
        name='sim',
        specs=SPECS,
        defaults=default_parameters,
        command='ros2 run scara_sim sim',
    )


if __name__ == '__main__':
    raise SystemExit(main())
