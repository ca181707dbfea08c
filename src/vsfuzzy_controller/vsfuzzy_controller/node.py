"""
The controller node: joint_states + joint_reference in, joint_commands + controller_state out.

    ros2 run vsfuzzy_controller controller [--ros-args -p controller:=fuzzy_pd ...]

Lock-step timing pairs a joint_states and a joint_reference carrying the same stamp (the sample)
and answers with a joint_commands of that stamp; nothing is answered twice or paired with the wrong
sample, so a simulated run is deterministic.  Real-time timing answers each joint_states with the
freshest reference, refusing one older than ``max_reference_age``.

With ``identification.mode`` payload or payload_friction (and the model's feedforward) the law
identifies the model online and the node publishes the estimates on ``model_estimates``
(vsfuzzy_msgs/ModelEstimates) with every answered sample; ``~/reset_estimates``
(std_srvs/Trigger) returns them to the nominal values.

A malformed message (wrong names or lengths, NaN / inf, a stamp going back) is rejected, counted
and logged (throttled); the sample it belongs to is answered with zero torque when its stamp is
known, and the law restarts from scratch when valid data returns.

Each reading passes the reading stage (:mod:`.reading`: the resolver's semantics, the unbiased
reading, the optional model observer) before the law.  With feedforward and
``feedforward.interval: mean`` each reference is paired with its ``reference_interval`` (lock-step:
it waits for it; real time: a sample without one falls back to the mid-sample torque, counted and
logged).
"""

from __future__ import annotations

import math
import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from scara_model import load_model
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from vsfuzzy_msgs.msg import (
    ControllerState,
    JointAcceleration,
    JointControlState,
    ModelEstimates,
    ReferenceInterval,
)
from vsfuzzy_params import ParameterError
from vsfuzzy_params.realtime import (
    apply_realtime,
    LatenessCounter,
    RealtimeError,
    RealtimeSettings,
)
from vsfuzzy_ros import qos
from vsfuzzy_ros.diagnostics import diagnostic_array
from vsfuzzy_ros.joint_state import (
    JointStateError,
    make_joint_state,
    parse_joint_state,
    stamp_to_ns,
)
from vsfuzzy_ros.node import run, StartupError
from vsfuzzy_ros.params import declare_parameters, LiveParameters

from .controllers import FuzzyController, PidController
from .feedforward import WithFeedforward
from .identification_specs import identification_settings
from .pairing import (
    AccelerationMatcher,
    DUPLICATE,
    InputRejected,
    interval_nodes,
    LockstepPairing,
    MAX_ACCELERATION,
    RecentByStamp,
    ReferenceBuffer,
)
from .settings import (
    build_controller,
    build_reading,
    default_parameters,
    fuzzy_axes,
    input_guard,
    pid_gains,
    RUNTIME_FIXED,
    SPECS,
    stiffening_settings,
)
from .stiffening import feedback_law, stiffening_of

THROTTLE_S = 2.0
# Real time: a longer gap is treated as 10 samples (the law restarts after a rejection anyway).
MAX_DT_SAMPLES = 10
# Lock-step feedforward: this many references waiting for their partner message is worth a warning.
WAITING_WARN = 20


class ControllerNode(Node):
    def __init__(self, **node_options) -> None:
        super().__init__('controller', **node_options)
        self.model = load_model()
        self.names = self.model.joint_names
        self._build_law()
        self._apply_realtime()
        self.live = LiveParameters(
            self,
            SPECS,
            self.values,
            check=self._check_parameters,
            apply=self._apply_parameters,
            fixed={
                name: f"parameter '{name}' cannot change while running (a new law would not be "
                'bumpless): restart the node with the new value'
                for name in RUNTIME_FIXED
            },
        )
        self._connect()
        self._create_bookkeeping()
        self.get_logger().info(
            f'{self.law.name} controller, {self.values["timing"]} timing, '
            f'surface {self.values["surface"]}, T = {self.model.sample_time * 1e3:.1f} ms'
        )

    def _build_law(self) -> None:
        """Declare the parameters, build the law and the reading stage; bad ones: no start."""
        try:
            self.values = declare_parameters(self, SPECS, default_parameters())
            self.law = build_controller(self.values, self.model)
            self.reading = build_reading(self.values, self.model)
        except ParameterError as exc:
            raise StartupError(str(exc)) from exc
        self.lockstep = self.values['timing'] == 'lockstep'

    def _apply_realtime(self) -> None:
        """Apply the real-time settings to this thread; real time: the lateness on /diagnostics."""
        try:  # the executor's thread is this one: scheduling, affinity, memory, collector
            self.realtime = RealtimeSettings.from_parameters(self.values)
            self.realtime_applied = apply_realtime(self.realtime)
        except (ValueError, RealtimeError) as exc:
            raise StartupError(str(exc)) from exc
        # Real time: how late each sample is answered after its stamp (a cycle is late beyond
        # half a sample); reported on /diagnostics.
        self.latency = LatenessCounter(threshold=0.5 * self.model.sample_time)
        self.pub_diag = None
        if not self.lockstep:
            self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
            self.create_timer(1.0, self._publish_diagnostics)

    def _connect(self) -> None:
        """Create the publishers and the subscriptions the law needs (feedforward, estimates)."""
        self.pub_cmd = self.create_publisher(JointState, 'joint_commands', qos.STREAM)
        self.pub_state = self.create_publisher(ControllerState, 'controller_state', qos.STREAM)
        self.create_subscription(JointState, 'joint_states', self._on_state, qos.CONTROL)
        self.create_subscription(JointState, 'joint_reference', self._on_reference, qos.CONTROL)
        self.feedforward = isinstance(self.law, WithFeedforward)
        # The interval mean pairs each reference with its reference_interval; the mid-sample torque
        # with its acceleration (real time: both, the acceleration being the fall-back).
        self.interval_mean = self.feedforward and self.law.feedforward.interval == 'mean'
        if self.feedforward and not (self.lockstep and self.interval_mean):
            self.create_subscription(
                JointAcceleration,
                'joint_reference_acceleration',
                self._on_acceleration,
                qos.CONTROL,
            )
        if self.interval_mean:
            self.create_subscription(
                ReferenceInterval, 'reference_interval', self._on_interval, qos.CONTROL
            )
        self.identification = getattr(self.law, 'identification', None)
        if self.identification is not None:
            self._start_identification()

    def _create_bookkeeping(self) -> None:
        """Create the pairing buffers, the input guard and the counters, all empty."""
        self.ns_per_sample = int(round(self.model.sample_time * 1e9))
        self.pairing = LockstepPairing(self.values['pairing_window'], self.ns_per_sample)
        self.references = ReferenceBuffer()
        self.matcher = AccelerationMatcher(self.values['pairing_window'])
        self.accelerations = RecentByStamp()
        self.intervals = RecentByStamp()
        self.guard = input_guard(self.values, self.model)
        self._window_ns = self.values['pairing_window'] * self.ns_per_sample
        self.last_state_stamp = -1
        self.rejected = 0
        self.answered = 0
        self.duplicates = 0
        self.missing_accelerations = 0
        self.missing_intervals = 0  # real time: samples answered with the mid-sample torque
        self._fallbacks_logged = 0
        self._law_fresh = True
        self._last_answered = 0
        self._last_command: JointState | None = None

    # ---- identification -----------------------------------------------------------------------
    def _start_identification(self) -> None:
        """model_estimates every sample and ~/reset_estimates (identification.mode not none)."""
        self.pub_estimates = self.create_publisher(ModelEstimates, 'model_estimates', qos.STREAM)
        self.create_service(Trigger, '~/reset_estimates', self._on_reset_estimates)

    def _on_reset_estimates(self, _request, response):
        self.law.reset_estimates()
        ident = self.identification
        response.success = True
        response.message = 'estimates back to the nominal ' + ', '.join(
            f'{n} = {v:g}' for n, v in zip(ident.names, ident.nominal)
        )
        self.get_logger().info(response.message)
        return response

    def _estimates_message(self, stamp_msg) -> ModelEstimates:
        ident = self.identification
        msg = ModelEstimates(
            mode=self.values['identification.mode'],
            name=list(ident.names),
            value=ident.estimates.tolist(),
            nominal=ident.nominal.tolist(),
            covariance=ident.covariance.ravel().tolist(),
            updating=ident.updating,
            updates=ident.updates,
        )
        msg.header.stamp = stamp_msg
        return msg

    # ---- parameters ---------------------------------------------------------------------------
    def _check_parameters(self, candidate, changed) -> None:
        fuzzy_axes(candidate)
        pid_gains(candidate)
        input_guard(candidate, self.model)
        identification_settings(candidate)
        stiffening_settings(candidate)

    def _apply_parameters(self, values, changed) -> None:
        self.values = values
        self.pairing.window = self.values['pairing_window']
        self.matcher.window = self.values['pairing_window']
        self._window_ns = self.values['pairing_window'] * self.ns_per_sample
        self.guard = input_guard(self.values, self.model)
        # Scaling, thresholds and gains act from the next sample; the law keeps its state (errors
        # and integrals are in physical units), so the change is bumpless.
        stiffening_of(self.law).configure_stiffening(stiffening_settings(self.values))
        law = feedback_law(self.law)
        if isinstance(law, FuzzyController):
            law.configure(
                axes=fuzzy_axes(self.values),
                error_rate_source=self.values['error_rate_source'],
                switching_mode=self.values['switching.mode'],
            )
        elif isinstance(law, PidController):
            law.configure(
                gains=pid_gains(self.values),
                derivative=self.values['pid.derivative'],
                anti_windup=self.values['pid.anti_windup'],
            )
        if self.identification is not None:  # from the next sample; the estimates kept
            self.law.configure_identification(identification_settings(self.values))

    # ---- input --------------------------------------------------------------------------------
    def _reject(self, what: str, reason: str, stamp_ns: int | None) -> None:
        self.rejected += 1
        self.get_logger().warning(
            f'rejected {what} ({self.rejected} so far): {reason}', throttle_duration_sec=THROTTLE_S
        )
        self._law_fresh = True
        if what == 'joint_states' and stamp_ns is not None:
            self._publish_zero(stamp_ns)

    def _parse(self, msg: JointState, what: str):
        """(stamp, position, velocity), or None when rejected (counted, logged)."""
        stamp = stamp_to_ns(msg.header.stamp)
        try:
            _, pos, vel, _ = parse_joint_state(msg, self.names)
            (self.guard.check_state if what == 'joint_states' else self.guard.check_reference)(
                pos, vel
            )
        except (JointStateError, InputRejected) as exc:
            self._reject(what, str(exc), stamp if self._plausible_stamp(stamp) else None)
            return None
        return stamp, pos, vel

    def _plausible_stamp(self, stamp: int) -> bool:
        """Worth a zero-torque answer: a stamp a partner may wait for (never one far ahead)."""
        if self.lockstep:
            last = self.pairing.last_answered
            return last is None or last < stamp <= last + self.pairing.window * self.ns_per_sample
        return abs(stamp - self.get_clock().now().nanoseconds) <= self._window_ns

    def _on_state(self, msg: JointState) -> None:
        parsed = self._parse(msg, 'joint_states')
        if parsed is None:
            return
        stamp, pos, vel = parsed
        if self.lockstep:
            try:
                pair = self.pairing.add_state(stamp, (pos, vel, msg.header.stamp))
            except InputRejected as exc:
                self._reject('joint_states', str(exc), None)
                return
            if pair == DUPLICATE:
                self.duplicates += 1  # a re-published sample: the same answer again
                if self._last_command is not None:
                    self.pub_cmd.publish(self._last_command)
            elif pair is not None:
                self._answer(pair.state[2], stamp, pos, vel, pair.reference)
            return
        if (
            stamp <= self.last_state_stamp
            or stamp > self.get_clock().now().nanoseconds + self._window_ns
        ):
            self._reject(
                'joint_states',
                f'stamp {stamp} ns is not after the last one ({self.last_state_stamp} '
                'ns) or ahead of this clock by more than the pairing window',
                None,
            )
            return
        self.last_state_stamp = stamp
        ref = self.references.at(
            stamp, self.values['max_reference_age'], self.values['reference_interpolation']
        )
        if ref is None:
            newest = self.references.newest
            self._reject(
                'joint_reference',
                'no reference yet'
                if newest is None
                else f'the freshest reference is {(stamp - newest[2]) * 1e-6:.1f} ms old '
                f'(max_reference_age {self.values["max_reference_age"] * 1e3:.1f} ms)',
                None,
            )
            self._publish_zero(stamp)
            return
        self._answer(msg.header.stamp, stamp, pos, vel, ref)

    def _on_reference(self, msg: JointState) -> None:
        parsed = self._parse(msg, 'joint_reference')
        if parsed is None:
            return
        stamp, pos, vel = parsed
        try:
            if not self.lockstep:
                if stamp > self.get_clock().now().nanoseconds + self._window_ns:
                    raise InputRejected(
                        f'joint_reference stamp {stamp} ns is ahead of this clock by more '
                        'than the pairing window'
                    )
                self.references.add(stamp, pos, vel)
                return
            ref = (pos, vel, stamp)
            if self.feedforward:
                if stamp == self.pairing.last_answered:
                    return  # a re-published reference of the answered sample
                ref = self.matcher.reference(stamp, ref)
                if ref is None:  # waiting for its interval or acceleration
                    if len(self.matcher.references) > WAITING_WARN:
                        self.get_logger().warning(
                            f'{len(self.matcher.references)} references wait for their '
                            + ('reference_interval' if self.interval_mean else 'acceleration')
                            + ': is the planner publishing it? (feedforward.interval: '
                            'mid_sample needs joint_reference_acceleration only)',
                            throttle_duration_sec=THROTTLE_S,
                        )
                    return
            self._pair_reference(stamp, ref)
        except InputRejected as exc:
            self._reject('joint_reference', str(exc), None)

    def _on_acceleration(self, msg: JointAcceleration) -> None:
        stamp = stamp_to_ns(msg.header.stamp)
        acc = tuple(msg.acceleration)
        if len(acc) != 2 or not all(math.isfinite(a) and abs(a) < MAX_ACCELERATION for a in acc):
            self._reject(
                'joint_reference_acceleration',
                f'{len(acc)} values, expected 2 finite ones below {MAX_ACCELERATION:g} rad/s^2',
                None,
            )
            return
        if not self.lockstep:
            self.accelerations.add(stamp, acc)
            return
        if stamp == self.pairing.last_answered:
            return
        ref = self.matcher.acceleration(stamp, acc)
        if ref is not None:
            try:
                self._pair_reference(stamp, ref)
            except InputRejected as exc:
                self._reject('joint_reference', str(exc), None)

    def _on_interval(self, msg: ReferenceInterval) -> None:
        stamp = stamp_to_ns(msg.header.stamp)
        try:
            nodes = interval_nodes(
                msg.name,
                msg.duration,
                msg.time,
                msg.weight,
                msg.position,
                msg.velocity,
                msg.acceleration,
                joint_names=self.names,
                sample_time=self.model.sample_time,
                guard=self.guard,
            )
        except InputRejected as exc:
            self._reject('reference_interval', str(exc), None)
            return
        if not self.lockstep:
            self.intervals.add(stamp, nodes)
            return
        if stamp == self.pairing.last_answered:
            return
        ref = self.matcher.acceleration(stamp, nodes)  # the matcher's partner: the interval
        if ref is not None:
            try:
                self._pair_reference(stamp, ref)
            except InputRejected as exc:
                self._reject('joint_reference', str(exc), None)

    def _pair_reference(self, stamp: int, ref: tuple) -> None:
        pair = self.pairing.add_reference(stamp, ref)
        if pair is not None:
            state = pair.state
            self._answer(state[2], stamp, state[0], state[1], pair.reference)

    # ---- output -------------------------------------------------------------------------------
    def _answer(self, stamp_msg, stamp_ns: int, pos, vel, ref) -> None:
        dt = None
        if self._law_fresh:
            self.law.reset()
            self.reading.reset()
            self._law_fresh = False
        elif not self.lockstep or stamp_ns - self._last_answered != self.ns_per_sample:
            # The interval since the last answered state when it is not one sample (real time, or a
            # lost sample of a board-synchronous run: 2 T).  One sample exactly uses the nominal T,
            # so a lock-step simulation stays bit-for-bit deterministic.
            dt = min(
                max((stamp_ns - self._last_answered) / 1e9, 0.2 * self.model.sample_time),
                MAX_DT_SAMPLES * self.model.sample_time,
            )
        self._last_answered = stamp_ns
        t0 = time.perf_counter()
        est_pos, est_vel = self.reading.estimate(pos, vel, dt)
        if self.feedforward:
            tau = self._feedforward_step(est_pos, est_vel, ref, dt)
        else:
            tau = self.law.step(est_pos, est_vel, ref[0], ref[1], dt)
        self.reading.commanded(tau)
        compute = time.perf_counter() - t0
        if self.reading.fallbacks != self._fallbacks_logged:
            self._fallbacks_logged = self.reading.fallbacks
            self.get_logger().warning(
                f'observer: a reading the model did not predict ({self.reading.fallbacks} '
                'so far): the unbiased reading used instead',
                throttle_duration_sec=THROTTLE_S,
            )
        self._last_command = make_joint_state(self.names, stamp_msg, effort=tau)
        self.pub_cmd.publish(self._last_command)
        self.answered += 1
        if not self.lockstep:
            self.latency.record((self.get_clock().now().nanoseconds - stamp_ns) * 1e-9)
        # The controller's view: the position and velocity the law used (the reading stage's).
        self.pub_state.publish(
            self._state_message(stamp_msg, est_pos, est_vel, ref, tau, compute)
        )
        if self.identification is not None:
            self.pub_estimates.publish(self._estimates_message(stamp_msg))

    def _feedforward_step(self, pos, vel, ref, dt):
        """Return the law's step with the sample's interval nodes or its acceleration."""
        partner = ref[3] if len(ref) > 3 else None  # lock-step: joined by the matcher
        if self.interval_mean:
            nodes = partner if self.lockstep else self.intervals.at(ref[2], self.ns_per_sample)
            if nodes is not None:
                return self.law.step(pos, vel, ref[0], ref[1], dt, interval=nodes)
            # Real time, no interval for this reference: the mid-sample torque (counted, logged).
            self.missing_intervals += 1
            self.get_logger().warning(
                f'no reference_interval for the reference at {ref[2]} ns '
                f'({self.missing_intervals} so far): the mid-sample feedforward instead',
                throttle_duration_sec=THROTTLE_S,
            )
            partner = None
        acc = partner if partner is not None else self.accelerations.at(ref[2])
        # Real time, no acceleration received yet for this reference: none assumed (counted).
        if acc is None:
            self.missing_accelerations += 1
            acc = (0.0, 0.0)
        return self.law.step(pos, vel, ref[0], ref[1], dt, acc)

    def _publish_diagnostics(self) -> None:
        figures = self.latency.figures()
        values = {
            'answered': self.answered,
            'missing_intervals': self.missing_intervals,
            'observer_fallbacks': self.reading.fallbacks,
            'stiffening_engagements': ', '.join(map(str, stiffening_of(self.law).engagements)),
            'late_cycles': figures['late_cycles'],
            'max_latency_ms': figures['max_lateness_ms'],
            'realtime': ', '.join(self.realtime_applied) or 'off',
        }
        level = 'warn' if figures['late_cycles'] else 'ok'
        message = f'{figures["late_cycles"]} late of {self.answered}'
        stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(
            diagnostic_array(
                stamp, 'controller: real-time loop', self.law.name, level, message, values
            )
        )

    def _publish_zero(self, stamp_ns: int) -> None:
        self.pub_cmd.publish(make_joint_state(self.names, stamp_ns, effort=(0.0, 0.0)))

    def _state_message(self, stamp_msg, pos, vel, ref, tau, compute: float) -> ControllerState:
        msg = ControllerState(
            controller=self.law.name, compute_time=compute, rejected_inputs=self.rejected
        )
        msg.header.stamp = stamp_msg
        joints = []
        for i, d in enumerate(self.law.diagnostics):
            joints.append(
                JointControlState(
                    name=self.names[i],
                    mode=d.mode,
                    steady_state_membership=d.membership,
                    reference_position=ref[0][i],
                    reference_velocity=ref[1][i],
                    measured_position=pos[i],
                    measured_velocity=vel[i],
                    error=d.error,
                    error_rate=d.error_rate,
                    error_integral=d.error_integral,
                    scaled_error=d.scaled_error,
                    scaled_error_rate=d.scaled_error_rate,
                    scaled_error_integral=d.scaled_error_integral,
                    output=d.output,
                    torque=tau[i],  # the command: feedback and feedforward
                    saturated=d.saturated,
                )
            )
        msg.joints = joints
        return msg


def main(args=None) -> int:
    return run(
        ControllerNode,
        args,
        name='controller',
        specs=SPECS,
        defaults=default_parameters,
        command='ros2 run vsfuzzy_controller controller',
    )


if __name__ == '__main__':
    raise SystemExit(main())
