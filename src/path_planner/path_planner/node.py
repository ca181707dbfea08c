"""
The planner node: a validated path streamed as joint references, one per sample.

    ros2 run path_planner planner [--ros-args -p path:=hexagon -p v_max:=0.4 ...]

Publishes ``joint_reference`` (sensor_msgs/JointState: theta_d, theta_dot_d) and, with the same
stamp, ``joint_reference_acceleration`` (vsfuzzy_msgs/JointAcceleration: the mean desired
acceleration over the sample, for the controller's feedforward), ``reference_interval``
(vsfuzzy_msgs/ReferenceInterval, the same stamp: the desired trajectory inside the sample's hold
interval as quadrature nodes, for the feedforward's mean over it),
``cartesian_reference`` (geometry_msgs/PointStamped), ``planned_path`` (nav_msgs/Path, transient
local, before streaming starts) and ``planner_status`` (vsfuzzy_msgs/PlannerStatus, transient
local).  Services ``~/start`` and ``~/stop`` (std_srvs/Trigger).

Lock-step: each /clock tick gets the reference of that sample, stamped with the tick, so the
controller can pair it with the joint_states of the same sample.  Real time: a 200 Hz wall timer.
Before the start and after the end the reference holds the first / last pose.  An invalid path is
logged with the reason and the node exits with code 2 — nothing is published but the FAILED status.
"""

from __future__ import annotations

import time

from geometry_msgs.msg import PointStamped, PoseStamped
from nav_msgs.msg import Path
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from scara_model import forward_kinematics, load_model
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from vsfuzzy_msgs.msg import JointAcceleration, PlannerStatus, ReferenceInterval
from vsfuzzy_params import ParameterError
from vsfuzzy_ros import qos
from vsfuzzy_ros.joint_state import (
    JointStateError,
    make_joint_state,
    ns_to_stamp,
    parse_joint_state,
    stamp_to_ns,
)
from vsfuzzy_ros.node import request_exit, run, StartupError
from vsfuzzy_ros.params import declare_parameters, LiveParameters

from .settings import default_parameters, plan_from_parameters, SPECS
from .trajectory import hold_interval, IntervalCache, PathError, Reference

STATUS_EVERY = 100  # samples between progress updates on planner_status
MAX_PATH_POSES = 20_000  # poses in planned_path at most


class PlannerNode(Node):
    def __init__(self, **node_options) -> None:
        super().__init__('planner', **node_options)
        self.model = load_model()
        self.names = self.model.joint_names
        self.ns_per_sample = int(round(self.model.sample_time * 1e9))
        self.pub_status = self.create_publisher(PlannerStatus, 'planner_status', qos.LATCHED)
        try:
            self.values = declare_parameters(self, SPECS, default_parameters())
        except ParameterError as exc:
            raise StartupError(str(exc)) from exc
        self.lockstep = self.values['timing'] == 'lockstep'
        self._replanned: Reference | None = None
        self.live = LiveParameters(
            self, SPECS, self.values, check=self._check_parameters, apply=self._apply_parameters
        )
        self.pub_ref = self.create_publisher(JointState, 'joint_reference', qos.STREAM)
        self.pub_acc = self.create_publisher(
            JointAcceleration, 'joint_reference_acceleration', qos.STREAM
        )
        self.pub_interval = self.create_publisher(
            ReferenceInterval, 'reference_interval', qos.STREAM
        )
        self.pub_xy = self.create_publisher(PointStamped, 'cartesian_reference', qos.STREAM)
        self.pub_path = self.create_publisher(Path, 'planned_path', qos.LATCHED)
        self.create_service(Trigger, '~/start', self._on_start)
        self.create_service(Trigger, '~/stop', self._on_stop)

        self.ref: Reference | None = None
        self._intervals: IntervalCache | None = None  # the nodes of self.ref's intervals
        self.running = False
        self.start_ns: int | None = None  # stamp of the first sample of the run
        self.hold_index = 0  # the row held while not running
        self.state = PlannerStatus.STATE_IDLE
        self.last_index = 0
        self.streamed = 0
        self.cpu_time = 0.0
        self._clock_sub = None
        if self.values['start_from_joint_states']:
            self._js_sub = self.create_subscription(
                JointState, 'joint_states', self._on_first_state, qos.CONTROL
            )
            self.get_logger().info(
                "waiting for the first joint_states to plan from the arm's pose"
            )
        else:
            self._plan(None, None)
        if self.lockstep:
            # Listen to /clock only once the controller listens to us: the first tick must not
            # produce a reference nobody receives.
            self._ready_timer = self.create_timer(0.02, self._connect_clock)
        else:
            self.create_timer(self.model.sample_time, self._realtime_tick)

    # ---- planning -----------------------------------------------------------------------------
    def _plan(self, start_xy, start_theta) -> None:
        try:
            self.ref = plan_from_parameters(self.values, self.model, start_xy, start_theta)
        except (PathError, ParameterError) as exc:
            self._status(PlannerStatus.STATE_FAILED, str(exc))
            raise StartupError(f'invalid path: {exc}') from exc
        self.pub_path.publish(self._path_message(self.ref))
        self.running = self.values['autostart']
        self._status(
            PlannerStatus.STATE_RUNNING if self.running else PlannerStatus.STATE_IDLE,
            f'{self.ref.name}: {self.ref.samples} samples, {self.ref.duration:.3f} s',
        )
        self.get_logger().info(
            f'planned {self.ref.name}: {self.ref.samples} samples, '
            f'{self.ref.duration:.3f} s, v_max {self.values["v_max"]} m/s'
            + ('' if self.running else '; waiting for ~/start')
        )

    # ---- runtime parameters: a new path is planned (from the pose held now) or the change refused
    # --
    def _check_parameters(self, candidate, changed) -> None:
        if set(changed) <= {'exit_when_done'}:
            return
        if self.running:
            raise ValueError(
                'the path is running: call ~/stop first, then change the path parameters'
            )
        if self.ref is None:
            raise ValueError('no path planned yet (waiting for joint_states)')
        held = tuple(float(v) for v in self.ref.theta[self.hold_index])
        x, y = forward_kinematics(self.model, held[0], held[1])
        self._replanned = plan_from_parameters(candidate, self.model, (float(x), float(y)), held)

    def _apply_parameters(self, values, changed) -> None:
        self.values = values
        if self._replanned is not None:
            self.ref, self._replanned = self._replanned, None
            self.hold_index = 0  # the new path starts where the arm is held
            self.start_ns = None
            self.pub_path.publish(self._path_message(self.ref))
            self._status(
                PlannerStatus.STATE_IDLE,
                f'replanned {self.ref.name}: {self.ref.samples} samples; waiting for ~/start',
            )

    def _on_first_state(self, msg: JointState) -> None:
        if self.ref is not None:
            return
        try:
            _, pos, _, _ = parse_joint_state(msg, self.names, velocity=False)
        except JointStateError as exc:
            self.get_logger().warning(
                f'joint_states unusable for planning: {exc}', throttle_duration_sec=2.0
            )
            return
        x, y = forward_kinematics(self.model, pos[0], pos[1])
        try:
            self._plan((float(x), float(y)), pos)
        except StartupError as exc:
            request_exit(self, 2, str(exc))
            return
        self.destroy_subscription(self._js_sub)

    def _path_message(self, ref: Reference) -> Path:
        """
        Return the planned path, one pose per sample up to MAX_PATH_POSES.

        A long path is thinned evenly, its last sample kept, so a 600-lap square stays a
        message of a few MB.
        """
        msg = Path()
        msg.header.frame_id = 'base_link'
        poses = []
        step = max(1, -(-ref.samples // MAX_PATH_POSES))
        rows = list(range(0, ref.samples, step)) + (
            [ref.samples - 1] if (ref.samples - 1) % step else []
        )
        for t, (x, y) in zip(ref.t[rows], ref.xy[rows]):
            p = PoseStamped()
            p.header.frame_id = 'base_link'
            p.header.stamp = ns_to_stamp(int(round(t * 1e9)))
            p.pose.position.x, p.pose.position.y = float(x), float(y)
            p.pose.orientation.w = 1.0
            poses.append(p)
        msg.poses = poses
        return msg

    # ---- streaming ----------------------------------------------------------------------------
    def _connect_clock(self) -> None:
        # Matched, not only discovered: a reference goes only to the readers its writer matched.
        if self.pub_ref.get_subscription_count() >= self.values['min_reference_subscribers']:
            self._clock_sub = self.create_subscription(Clock, '/clock', self._on_clock, qos.CLOCK)
            self._ready_timer.cancel()
            self.get_logger().info('controller connected: following /clock')

    def _on_clock(self, msg: Clock) -> None:
        self._stream(stamp_to_ns(msg.clock))

    def _realtime_tick(self) -> None:
        self._stream(self.get_clock().now().nanoseconds + int(self.values['lookahead'] * 1e9))

    def _stream(self, stamp_ns: int) -> None:
        ref = self.ref
        if ref is None:
            return
        t0 = time.process_time()
        if self.running:
            if self.start_ns is None:
                self.start_ns = stamp_ns
            k = (stamp_ns - self.start_ns + self.ns_per_sample // 2) // self.ns_per_sample
            index = min(max(int(k), 0), ref.samples - 1)
            moving = True
        else:
            index = self.hold_index
            moving = False
        stamp = ns_to_stamp(stamp_ns)
        velocity = ref.omega[index] if moving else (0.0, 0.0)
        self.pub_ref.publish(make_joint_state(self.names, stamp, ref.theta[index], velocity))
        acc = JointAcceleration(name=list(self.names))
        acc.header.stamp = stamp
        acc.acceleration = [float(a) for a in ref.alpha[index]] if moving else [0.0, 0.0]
        self.pub_acc.publish(acc)
        self.pub_interval.publish(self._interval_message(stamp, index, moving))
        point = PointStamped()
        point.header.stamp = stamp
        point.header.frame_id = 'base_link'
        point.point.x, point.point.y = float(ref.xy[index, 0]), float(ref.xy[index, 1])
        self.pub_xy.publish(point)
        self.last_index = index
        self.streamed += 1
        self.cpu_time += time.process_time() - t0
        if moving and index == ref.samples - 1:
            self.running = False
            self.hold_index = index
            self._status(PlannerStatus.STATE_DONE, f'{ref.name} complete')
            self.get_logger().info(f'{ref.name} complete after {ref.samples} samples')
            if self.values['exit_when_done']:
                request_exit(self, 0)
        elif moving and index % STATUS_EVERY == 0:
            self._status(PlannerStatus.STATE_RUNNING, '')

    def _interval_message(self, stamp, index: int, moving: bool) -> ReferenceInterval:
        """Return sample ``index``'s hold interval (a pose held at rest while not running)."""
        ref = self.ref
        if not moving:
            nodes = hold_interval(ref.theta[index], ref.sample_time)
        else:
            if self._intervals is None or self._intervals.ref is not ref:
                self._intervals = IntervalCache(ref)
            nodes = self._intervals.nodes(index)
        msg = ReferenceInterval(name=list(self.names), duration=float(ref.sample_time))
        msg.header.stamp = stamp
        msg.time = list(nodes.time)
        msg.weight = list(nodes.weight)
        msg.position = [x for pair in nodes.position for x in pair]
        msg.velocity = [x for pair in nodes.velocity for x in pair]
        msg.acceleration = [x for pair in nodes.acceleration for x in pair]
        return msg

    # ---- services and status ------------------------------------------------------------------
    def _on_start(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        if self.ref is None:
            response.success, response.message = False, 'no valid path planned'
            return response
        self.running = True
        self.start_ns = None
        self._status(PlannerStatus.STATE_RUNNING, 'started')
        response.success, response.message = True, f'{self.ref.name} started from its first sample'
        return response

    def _on_stop(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        was_running = self.running
        self.running = False
        self.hold_index = self.last_index
        self._status(PlannerStatus.STATE_IDLE, 'stopped')
        response.success = True
        response.message = (
            f'stopped at sample {self.last_index}, holding that pose'
            if was_running
            else 'was not running'
        )
        return response

    def _status(self, state: int, message: str) -> None:
        self.state = state
        ref = self.ref
        msg = PlannerStatus(
            state=state,
            path_name=ref.name if ref else self.values.get('path', ''),
            sample=self.last_index,
            total_samples=ref.samples if ref else 0,
            duration=ref.duration if ref else 0.0,
            message=message,
        )
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub_status.publish(msg)

    def close(self) -> None:
        if self.streamed:
            self.get_logger().info(
                f'streamed {self.streamed} references, '
                f'{self.cpu_time / self.streamed * 1e6:.1f} us CPU each'
            )


def main(args=None) -> int:
    return run(
        PlannerNode,
        args,
        name='planner',
        specs=SPECS,
        defaults=default_parameters,
        command='ros2 run path_planner planner',
    )


if __name__ == '__main__':
    raise SystemExit(main())
