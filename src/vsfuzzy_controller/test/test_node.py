"""The controller node in-process: lock-step pairing, real-time ages, bad input, parameters."""

import math

import pytest
from rclpy.parameter import Parameter
from scara_model import IntervalNodes, load_model
from vsfuzzy_controller.node import ControllerNode
from vsfuzzy_controller.pairing import InputRejected, interval_nodes
from vsfuzzy_ros.joint_state import make_joint_state
from vsfuzzy_ros.node import StartupError
from vsfuzzy_ros.testing import parameters, rclpy_on_fresh_domain

NAMES = load_model().joint_names
NS = 5_000_000
# The law's torque for a reference 0.01 rad above a reading of 0 on the base joint: the unbiased
# reading (on by default) takes the arm at the middle of its count, q/2 above the reading.
Q1 = load_model().joints[0].radians_per_count
TAU_0_01 = 145.0 * (0.01 - Q1 / 2) / 0.30


ros = pytest.fixture(scope='module', autouse=True)(rclpy_on_fresh_domain)


class Captured:
    def __init__(self, node):
        self.commands, self.states = [], []
        node.pub_cmd.publish = self.commands.append
        node.pub_state.publish = self.states.append


def make_node(**params):
    node = ControllerNode(parameter_overrides=parameters(**params))
    return node, Captured(node)


def state(k, pos=(0.0, 0.0), vel=(0.0, 0.0), names=NAMES):
    return make_joint_state(names, k * NS, pos, vel)


def ref(k, pos=(0.01, 0.02), vel=(0.0, 0.0), names=NAMES):
    return make_joint_state(names, k * NS, pos, vel)


def test_lockstep_pairs_by_stamp_in_any_arrival_order():
    node, out = make_node()
    node._on_reference(ref(0))
    assert out.commands == []  # waits for the state of sample 0
    node._on_state(state(0))
    node._on_state(state(1))  # state first this time
    assert len(out.commands) == 1
    node._on_reference(ref(1, pos=(0.02, 0.0)))
    assert [c.header.stamp.nanosec for c in out.commands] == [0, NS]
    # Each command is the law applied to the pair of its own sample.
    assert out.commands[0].effort[0] == pytest.approx(TAU_0_01)
    assert out.states[1].joints[0].reference_position == 0.02
    assert out.states[1].header.stamp.nanosec == NS
    assert out.states[0].controller == 'vsfuzzy' and out.states[0].compute_time > 0
    node.destroy_node()


def test_no_sample_is_answered_twice_or_with_a_wrong_reference():
    node, out = make_node()
    for k in range(5):
        node._on_reference(ref(k, pos=(0.001 * k, 0.0)))
    for k in (0, 1, 2, 3, 4):
        node._on_state(state(k))
    node._on_reference(ref(2))  # a late duplicate: stamp going back
    stamps = [c.header.stamp.nanosec for c in out.commands]
    assert stamps == [0, NS, 2 * NS, 3 * NS, 4 * NS]
    assert [s.joints[0].reference_position for s in out.states] == pytest.approx(
        [0.001 * k for k in range(5)]
    )
    assert node.rejected == 1
    node.destroy_node()


@pytest.mark.parametrize(
    'bad, reason',
    [
        (lambda: state(0, pos=(math.nan, 0.0)), 'non-finite'),
        (lambda: state(0, vel=(0.0, math.inf)), 'non-finite'),
        (lambda: state(0, names=('a', 'b')), 'do not match'),
        (lambda: state(0, names=tuple(reversed(NAMES))), 'do not match'),
        (lambda: make_joint_state(NAMES, 0, (0.0,), (0.0, 0.0)), 'position has 1 values'),
    ],
)
def test_malformed_state_gets_zero_torque_and_is_counted(bad, reason, caplog):
    node, out = make_node()
    node._on_reference(ref(0))
    node._on_state(bad())
    assert node.rejected == 1
    assert len(out.commands) == 1 and list(out.commands[0].effort) == [0.0, 0.0]
    assert out.commands[0].header.stamp.nanosec == 0
    # Valid data again: the law answers normally (and has restarted from scratch).
    node._on_reference(ref(1))
    node._on_state(state(1))
    assert out.commands[-1].effort[0] == pytest.approx(TAU_0_01)
    node.destroy_node()


def test_malformed_reference_never_produces_a_command():
    node, out = make_node()
    node._on_reference(ref(0, pos=(math.nan, 0.0)))
    node._on_reference(ref(1, names=('x', 'y')))
    node._on_state(state(0))
    assert node.rejected == 2 and out.commands == []
    node.destroy_node()


def test_stamps_going_back_are_rejected():
    node, out = make_node()
    node._on_reference(ref(5))
    node._on_state(state(5))
    node._on_state(state(4))
    assert node.rejected == 1 and len(out.commands) == 1
    node.destroy_node()


def test_realtime_uses_the_freshest_reference_and_refuses_old_ones():
    node, out = make_node(timing='realtime', max_reference_age=0.012)
    node._on_state(state(0))
    assert list(out.commands[-1].effort) == [0.0, 0.0]  # no reference yet
    node._on_reference(ref(1, pos=(0.01, 0.0)))
    node._on_reference(ref(2, pos=(0.02, 0.0)))
    node._on_state(state(3))
    assert out.states[-1].joints[0].reference_position == 0.02  # freshest
    node._on_state(state(5))  # 15 ms old: refused
    assert list(out.commands[-1].effort) == [0.0, 0.0]
    assert out.commands[-1].header.stamp.nanosec == 5 * NS
    node.destroy_node()


def test_parameters_are_validated_at_runtime():
    node, _ = make_node()
    res = node.set_parameters([Parameter('scaling.error', value=[0.3, -1.0])])[0]
    assert not res.successful and 'scaling.error' in res.reason
    res = node.set_parameters([Parameter('controller', value='pid')])[0]
    assert not res.successful and 'cannot change while running' in res.reason
    res = node.set_parameters([Parameter('switching.threshold', value=[1e-4, 1e-4])])[0]
    assert res.successful
    assert node.law.axes[0].threshold == 1e-4
    node.destroy_node()


def test_invalid_parameters_refuse_to_start():
    with pytest.raises(StartupError, match="'controller'.*not one of"):
        ControllerNode(parameter_overrides=[Parameter('controller', value='lqr')])
    with pytest.raises(
        StartupError, match="'switching.max_steady_state_error': expected 2 values"
    ):
        ControllerNode(
            parameter_overrides=[Parameter('switching.max_steady_state_error', value=[0.1])]
        )


@pytest.mark.parametrize('topic', ['joint_states', 'joint_reference'])
def test_one_future_stamped_message_does_not_disable_the_lockstep_controller(topic):
    node, out = make_node()
    node._on_reference(ref(0))
    node._on_state(state(0))
    bogus = make_joint_state(
        NAMES, 2_000_000_000 * 1_000_000_000, (0.0, 0.0), (0.0, 0.0)
    )  # sec = 2e9
    (node._on_state if topic == 'joint_states' else node._on_reference)(bogus)
    assert node.rejected == 1
    for k in range(1, 51):  # every one of the next 50 good samples answered
        node._on_reference(ref(k))
        node._on_state(state(k))
    assert [c.header.stamp.nanosec + c.header.stamp.sec * 10**9 for c in out.commands] == [
        k * NS for k in range(51)
    ]
    node.destroy_node()


@pytest.mark.parametrize('law', ['vsfuzzy', 'pid'])
def test_absurd_but_finite_inputs_are_rejected_with_zero_torque_and_later_torques_stay_finite(law):
    node, out = make_node(controller=law, **{'pid.anti_windup': 'back_calculation'})
    node._on_reference(ref(0))
    node._on_state(state(0, pos=(1.7e308, 0.0)))  # a state no resolver produces
    assert out.commands[-1].effort.tolist() == [0.0, 0.0] and node.rejected == 1
    node._on_reference(ref(1, pos=(100.0, 0.0)))  # a reference outside the joint limits
    node._on_state(state(1))
    assert out.commands[-1].effort.tolist() == [0.0, 0.0] and node.rejected == 2
    node._on_state(state(2, vel=(1e6, 0.0)))  # faster than any motor
    assert node.rejected == 3
    for k in range(3, 20):
        node._on_reference(ref(k))
        node._on_state(state(k))
    assert len(out.commands) >= 18
    assert all(math.isfinite(e) for c in out.commands for e in c.effort)
    assert abs(out.commands[-1].effort[0]) > 0.0
    node.destroy_node()


def test_a_republished_sample_is_answered_again_with_the_same_command():
    node, out = make_node()
    node._on_reference(ref(0))
    node._on_state(state(0))
    node._on_state(state(0))  # the sim re-published sample 0 (a lost command)
    assert len(out.commands) == 2 and out.commands[0] is out.commands[1]
    assert node.duplicates == 1 and node.rejected == 0
    node.destroy_node()


def test_an_unknown_parameter_is_a_startup_error_naming_the_nearest():
    with pytest.raises(StartupError, match="did you mean 'pairing_window'"):
        make_node(pairing_windo=10)


def test_new_runtime_parameters_take_effect_or_are_refused():
    node, out = make_node()
    assert node.set_parameters([Parameter('switching.mode', value='soft')])[0].successful
    assert node.law.soft
    assert node.set_parameters([Parameter('plausibility.position_margin', value=0.0)])[
        0
    ].successful
    node._on_reference(ref(0))
    node._on_state(state(0, pos=(3.2, 0.0)))  # beyond the limit, now without a margin
    assert node.rejected == 1 and out.commands[-1].effort.tolist() == [0.0, 0.0]
    for name, value in (
        ('switching.mode', 'fuzzy'),
        ('shape.error', 0.3),
        ('switching.soft.rate_full', [1.0, 1.0]),
    ):  # full above zero: refused
        assert not node.set_parameters([Parameter(name, value=value)])[0].successful, name
    node.destroy_node()


def test_streams_are_published_with_a_history_a_stalled_recorder_can_catch_up_from():
    node, _ = make_node()
    assert [p.qos_profile.depth for p in (node.pub_cmd, node.pub_state)] == [1000, 1000]
    node.destroy_node()


def test_real_time_timing_counts_late_answers_and_refuses_a_cpu_it_may_not_use():
    """The real-time settings: refused at start-up with the reason; late answers counted."""
    with pytest.raises(StartupError, match=r'realtime.cpus: CPU\(s\) \[4000\]'):
        make_node(**{'realtime.cpus': '4000'})
    node, out = make_node(timing='realtime')
    now = node.get_clock().now().nanoseconds
    node._on_reference(ref(0))
    node._answer(state(0).header.stamp, now - 20 * NS, (0.0, 0.0), (0.0, 0.0), ref_tuple())
    # On time: a deadline a second ahead of the clock (a loaded host may take more than the
    # 2.5 ms threshold between reading the clock and the answer).
    ahead = node.get_clock().now().nanoseconds + 200 * NS
    node._answer(state(0).header.stamp, ahead, (0.0, 0.0), (0.0, 0.0), ref_tuple())
    figures = node.latency.figures()
    assert figures['cycles'] == 2 and figures['late_cycles'] == 1
    assert figures['max_lateness_ms'] >= 100.0
    node.destroy_node()


def ref_tuple():
    return ((0.0, 0.0), (0.0, 0.0), 0)


def interval_message(k, nodes, names=None, duration=0.005):
    from vsfuzzy_msgs.msg import ReferenceInterval

    msg = ReferenceInterval(name=list(names or NAMES), duration=duration)
    msg.header.stamp.nanosec = k * 5_000_000
    msg.time = list(nodes.time)
    msg.weight = list(nodes.weight)
    msg.position = [x for p in nodes.position for x in p]
    msg.velocity = [x for p in nodes.velocity for x in p]
    msg.acceleration = [x for p in nodes.acceleration for x in p]
    return msg


NODES = IntervalNodes(
    (0.001, 0.004),
    (0.5, 0.5),
    ((0.01, 0.02), (0.011, 0.021)),
    ((0.3, 0.4), (0.31, 0.41)),
    ((40.0, -20.0), (-40.0, 25.0)),
)


@pytest.mark.parametrize(
    'change, reason',
    [
        ({'weight': [0.5, 0.6]}, 'sum to 1'),
        ({'weight': [1.5, -0.5]}, 'sum to 1'),
        ({'time': [0.001]}, 'weights and 1 times'),
        ({'position': [0.01, 0.02, 0.011]}, '3 position values'),
        ({'velocity': [0.3, float('nan'), 0.31, 0.41]}, 'non-finite'),
        ({'acceleration': [1e6, 0.0, 0.0, 0.0]}, 'beyond'),
        ({'duration': 0.004}, 'not the sample time'),
        ({'time': [0.001, 0.006]}, 'outside'),
        ({'position': [0.01, 0.02, 99.0, 0.021]}, 'outside its limits'),
        ({'name': ['a', 'b']}, 'joints'),
    ],
)
def test_a_malformed_interval_is_rejected_counted_and_never_reaches_the_law(change, reason):
    node, out = make_node(**{'feedforward.mode': 'model'})
    msg = interval_message(0, NODES)
    for key, value in change.items():
        setattr(msg, key, value)
    fields = ('name', 'duration', 'time', 'weight', 'position', 'velocity', 'acceleration')
    with pytest.raises(InputRejected, match=reason):
        interval_nodes(
            *(getattr(msg, f) for f in fields),
            joint_names=NAMES,
            sample_time=0.005,
            guard=node.guard,
        )
    node._on_interval(msg)
    assert node.rejected == 1
    node._on_reference(ref(0, pos=(0.01, 0.02)))
    node._on_state(state(0))
    assert out.commands == []  # the sample still waits for a valid interval
    node._on_interval(interval_message(0, NODES))
    assert len(out.commands) == 1
    node.destroy_node()


def test_lockstep_pairs_a_reference_with_its_interval_in_either_order():
    node, out = make_node(**{'feedforward.mode': 'model'})
    fields = ('name', 'duration', 'time', 'weight', 'position', 'velocity', 'acceleration')
    msg = interval_message(0, NODES)
    parsed = interval_nodes(
        *(getattr(msg, f) for f in fields), joint_names=NAMES, sample_time=0.005, guard=node.guard
    )
    assert parsed == NODES
    node._on_interval(interval_message(0, NODES))
    node._on_reference(ref(0, pos=(0.01, 0.02)))
    node._on_state(state(0))
    node._on_reference(ref(1, pos=(0.01, 0.02)))
    node._on_state(state(1))
    assert len(out.commands) == 1  # sample 1 waits for its interval
    node._on_interval(interval_message(1, NODES))
    assert [c.header.stamp.nanosec for c in out.commands] == [0, 5_000_000]
    node.destroy_node()


def test_real_time_without_an_interval_falls_back_to_the_mid_sample_torque_counted():
    node, out = make_node(**{'feedforward.mode': 'model', 'timing': 'realtime'})
    now = node.get_clock().now().nanoseconds
    node._on_reference(make_joint_state(NAMES, now, (0.01, 0.02), (0.0, 0.0)))
    node._on_state(make_joint_state(NAMES, now, (0.01, 0.02), (0.0, 0.0)))
    assert len(out.commands) == 1 and node.missing_intervals == 1
    node.destroy_node()


def test_the_stiffening_set_at_runtime_takes_effect_beyond_its_band_and_a_bad_one_is_refused():
    (node, out), (plain, out_plain) = make_node(), make_node()
    for n in (node, plain):
        n._on_reference(ref(0))
        n._on_state(state(0))
    assert out.commands[-1].effort[0] == pytest.approx(TAU_0_01)  # off by default
    assert node.set_parameters([Parameter('stiffening.kp', value=[1000.0, 0.0])])[0].successful
    for n in (node, plain):
        n._on_reference(ref(1))
        n._on_state(state(1))
    beyond = 0.01 - Q1 / 2 - 0.001  # the default band, 1 mrad
    added = out.commands[-1].effort[0] - out_plain.commands[-1].effort[0]
    assert added == pytest.approx(1000.0 * beyond)
    assert out.commands[-1].effort[1] == out_plain.commands[-1].effort[1]  # its kp is 0
    for name, value in (('stiffening.kp', [-1.0, 0.0]), ('stiffening.band', [0.0, 0.001])):
        assert not node.set_parameters([Parameter(name, value=value)])[0].successful, name
    node.destroy_node()
    plain.destroy_node()
