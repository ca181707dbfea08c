"""
The simulator node in-process.

(lock-step stepping, bad commands, watchdog, reset, disturbance) and as a process (start-up and
command timeouts).
"""

import math
import time
import types

import pytest
from rclpy.parameter import Parameter
from rclpy.qos import ReliabilityPolicy
from scara_model import load_model
from scara_sim.node import SimNode
from vsfuzzy_msgs.msg import TipDisturbance
from vsfuzzy_msgs.srv import ResetSim
from vsfuzzy_ros.joint_state import make_joint_state
from vsfuzzy_ros.node import StartupError
from vsfuzzy_ros.processes import NodeGroup, NodeSpec
from vsfuzzy_ros.testing import fresh_domain_ids, parameters, rclpy_on_fresh_domain

MODEL = load_model()
NAMES = MODEL.joint_names
NS = 5_000_000


ros = pytest.fixture(scope='module', autouse=True)(rclpy_on_fresh_domain)


class Captured:
    def __init__(self, node):
        self.states, self.clock, self.true = [], [], []
        node.pub_states.publish = self.states.append
        node.pub_clock.publish = self.clock.append
        node.pub_true.publish = self.true.append


def started(**params):
    node = SimNode(parameter_overrides=parameters(**params))
    out = Captured(node)
    node.started = True
    node._publish_sample(0)
    return node, out


def command(k, effort=(0.0, 0.0), names=NAMES):
    return make_joint_state(names, k * NS, effort=effort)


def test_lockstep_steps_once_per_matching_command():
    node, out = started(quantise=False)
    assert len(out.states) == 1 and out.clock[0].clock.nanosec == 0
    node._on_command(command(0, (10.0, 1.0)))
    node._on_command(command(0, (10.0, 1.0)))  # a duplicate (a repeated answer): ignored
    node._on_command(command(5, (10.0, 1.0)))  # a future sample: ignored, stale
    assert node.plant.sample == 1 and node.steps.stale == 1 and node.steps.repeated == 1
    assert [s.header.stamp.nanosec for s in out.states] == [0, NS]
    assert list(out.states[1].effort) == [10.0, 1.0]  # applied torque reported as effort
    assert out.true[1].position[0] > 0.0
    node.destroy_node()


def test_without_autostart_sample_0_waits_for_start_and_for_matched_peers():
    from std_srvs.srv import Trigger

    node = SimNode(parameter_overrides=parameters(autostart=False))
    out = Captured(node)
    connected = [True]
    node._connected = lambda: connected[0]  # matched peers, as the graph would report them
    node._supervise()
    assert not node.started and out.states == []  # connected, but ~/start not called
    connected[0] = False
    assert node._on_start(None, Trigger.Response()).success
    node._supervise()
    assert not node.started and out.states == []  # asked, but not every peer matched yet
    connected[0] = True
    node._supervise()
    assert node.started and [s.header.stamp.nanosec for s in out.states] == [0]
    assert not node._on_start(None, Trigger.Response()).success  # running already
    node.destroy_node()


class Warnings:
    """A logger that keeps what it is told to warn (the node's rejections)."""

    def __init__(self) -> None:
        self.lines: list[str] = []

    def warning(self, text: str, **_throttle) -> None:
        self.lines.append(text)


@pytest.mark.parametrize(
    'bad, reason',
    [
        (command(0, (math.nan, 0.0)), 'effort holds a non-finite value (nan)'),
        (command(0, (0.0, math.inf)), 'effort holds a non-finite value (inf)'),
        (command(0, (1.0,)), 'effort has 1 values, expected 2'),
        (
            command(0, (1.0, 1.0), names=('x', 'y')),
            "joint names ['x', 'y'] do not match ['base_joint', 'upper_joint']",
        ),
    ],
    ids=['nan', 'inf', 'length', 'names'],
)
def test_malformed_command_applies_zero_torque_and_counts(bad, reason):
    node, out = started(quantise=False)
    log = Warnings()
    node.commands.node = types.SimpleNamespace(get_logger=lambda: log)
    node._on_command(bad)
    assert node.commands.rejected == 1 and node.plant.sample == 1
    assert node.plant.applied == (0.0, 0.0) and node.plant.theta == (0.0, 0.0)
    assert log.lines == [
        f'rejected joint_commands (1 so far): {reason}; (0.0, 0.0) N m instead'
    ], log.lines
    node.destroy_node()


def test_torque_is_saturated():
    node, out = started()
    node._on_command(command(0, (500.0, -80.0)))
    assert node.plant.applied == (147.0, -9.8)
    node.destroy_node()


def test_realtime_watchdog_zeroes_stale_commands():
    node = SimNode(
        parameter_overrides=[
            Parameter('timing', value='realtime'),
            Parameter('watchdog_samples', value=2),
        ]
    )
    node.pub_states.publish = lambda m: None
    t0 = node._last_stamp  # sample 1, published at start

    def answer(stamp, tau=(20.0, 2.0)):
        node._on_command(make_joint_state(NAMES, stamp, effort=tau))

    answer(t0)
    applied = []
    for _ in range(4):  # each tick runs a sample, then publishes the next (wall-clock stamps)
        node._realtime_tick()
        applied.append(node.plant.applied)
    # Run after sample 1, 2, 3 (the answer is 0, 1, 2 samples old): applied; after 4: zero.
    assert applied == [(20.0, 2.0)] * 3 + [(0.0, 0.0)] and node.watchdog.trips == 1
    # A late answer that keeps arriving (for sample 1 again, or for a sample never published),
    # or one after the newest sample, is stale: it brings no torque back.
    answer(t0)
    answer(t0 + 1)
    answer(node._last_stamp + 1)
    node._realtime_tick()
    assert node.plant.applied == (0.0, 0.0) and node.stale_commands == 3
    answer(node._last_stamp, (5.0, 1.0))  # fresh: applied again
    node._realtime_tick()
    assert node.plant.applied == (5.0, 1.0)
    node.destroy_node()


def test_reset_service_and_disturbance():
    node, out = started(quantise=False)
    res = node._on_reset(
        ResetSim.Request(position=[0.5, 1.0], payload_mass=3.76, payload_inertia=0.012),
        ResetSim.Response(),
    )
    assert res.success and node.plant.theta == (0.5, 1.0) and node.plant.payload.mass == 3.76
    bad = node._on_reset(ResetSim.Request(position=[math.nan, 0.0]), ResetSim.Response())
    assert not bad.success and 'finite' in bad.message
    bad = node._on_reset(ResetSim.Request(payload_mass=-1.0), ResetSim.Response())
    assert not bad.success and 'mass' in bad.message
    msg = TipDisturbance(frame=TipDisturbance.FRAME_LINK, duration=0.02)
    msg.force.y = 100.0
    node._on_disturbance(msg)
    assert len(node.plant.disturbances) == 1 and node.plant.disturbances[0].frame == 'link'
    node._on_disturbance(TipDisturbance(duration=-1.0))
    assert len(node.plant.disturbances) == 1  # rejected
    node.destroy_node()


def test_invalid_parameters_refuse_to_start():
    with pytest.raises(StartupError, match="'sub_steps'.*out of range"):
        SimNode(parameter_overrides=[Parameter('sub_steps', value=0)])
    with pytest.raises(StartupError, match="'initial_position': expected 2 values"):
        SimNode(parameter_overrides=[Parameter('initial_position', value=[0.0])])


@pytest.mark.e2e
def test_no_controller_ends_with_a_clear_error(tmp_path):
    spec = NodeSpec('sim', 'scara_sim', 'sim', {'startup_timeout': 1.0})
    with NodeGroup([spec], domain_id=next(fresh_domain_ids()), log_dir=tmp_path) as group:
        assert group['sim'].wait(timeout=30) == 1
        log = group['sim'].log()
    assert (
        'no controller appeared within startup_timeout' in log
        and 'joint_commands writers matched 0' in log
    )


@pytest.mark.e2e
def test_a_dead_controller_ends_the_run_after_the_command_timeout(tmp_path):
    specs = [
        NodeSpec('controller', 'vsfuzzy_controller', 'controller', {}),
        NodeSpec('planner', 'path_planner', 'planner', {}),
        NodeSpec('sim', 'scara_sim', 'sim', {'command_timeout': 1.0}),
    ]
    with NodeGroup(specs, domain_id=next(fresh_domain_ids()), log_dir=tmp_path) as group:
        import time

        deadline = time.monotonic() + 30
        while 'starting at sample 0' not in group['sim'].log() and time.monotonic() < deadline:
            time.sleep(0.05)
        group['controller'].stop()  # the controller dies mid-run
        assert group['sim'].wait(timeout=30) == 1
        log = group['sim'].log()
    assert 'within command_timeout' in log and 'has the controller died?' in log


def test_absurd_resets_and_disturbances_are_refused_and_counted():
    node, out = started(quantise=False)
    for req in (
        ResetSim.Request(position=[1e300, 0.0]),
        ResetSim.Request(position=[0.0, 3.0]),
        ResetSim.Request(payload_mass=1e300),
        ResetSim.Request(payload_inertia=-1.0),
    ):
        res = node._on_reset(req, ResetSim.Response())
        assert not res.success and res.message.startswith('refused'), res.message
    for fy, frame in (
        (1e5, TipDisturbance.FRAME_LINK),
        (1e8, TipDisturbance.FRAME_BASE),
        (10.0, 7),
    ):
        msg = TipDisturbance(frame=frame, duration=0.02)
        msg.force.y = fy
        node._on_disturbance(msg)
    assert node.plant.disturbances == [] and node.rejected_inputs == 7
    node._on_command(command(0, (0.0, 0.0)))  # and the sim carries on
    assert len(out.states) == 2
    node.destroy_node()


def test_runtime_parameters_take_effect_at_the_next_sample_or_are_refused():
    node, out = started(quantise=False)
    node._on_command(command(0, (2.0, 0.0)))  # 2 N m < T1 = 3.2 N m: the base sticks
    assert node.plant.omega[0] == 0.0
    assert node.set_parameters([Parameter('coulomb_friction', value=False)])[0].successful
    node._on_command(command(1, (2.0, 0.0)))  # no stiction any more: it moves at once
    assert node.plant.omega[0] > 0.0
    assert node.set_parameters([Parameter('payload_mass', value=3.76)])[0].successful
    assert node.plant.payload.mass == 3.76
    # Pacing for a person watching: real time from the next sample on (the sample after 15 ms of
    # sim time goes out no earlier than 15 ms after the start).
    assert node.set_parameters([Parameter('max_rate', value=1.0)])[0].successful
    node.t_start = t0 = time.monotonic()  # as if the run had started now
    node._on_command(command(2, (0.0, 0.0)))
    assert time.monotonic() - t0 >= node.plant.time - 1e-4 >= 0.0149
    for name, value in (
        ('timing', 'realtime'),
        ('payload_mass', -3.0),
        ('disturbance.duration', 1.0),
        ('max_rate', -1.0),
        ('max_rate', 1e300),
    ):
        assert not node.set_parameters([Parameter(name, value=value)])[0].successful, name
    node.destroy_node()


def test_streams_are_published_with_a_history_a_stalled_recorder_can_catch_up_from():
    node = SimNode(parameter_overrides=parameters())
    pubs = (node.pub_states, node.pub_true, node.pub_tool, node.pub_clock)
    assert [p.qos_profile.depth for p in pubs] == [1000] * 4
    assert all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in pubs)
    node.destroy_node()
