"""The planner node: streaming by stamp, hold before and after, services, invalid paths."""

from path_planner.node import PlannerNode
import pytest
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger
from vsfuzzy_msgs.msg import PlannerStatus
from vsfuzzy_ros.node import StartupError
from vsfuzzy_ros.processes import NodeGroup, NodeSpec
from vsfuzzy_ros.testing import fresh_domain_ids, parameters, rclpy_on_fresh_domain

NS = 5_000_000


ros = pytest.fixture(scope='module', autouse=True)(rclpy_on_fresh_domain)


def planner(**params):
    node = PlannerNode(parameter_overrides=parameters(**params))
    refs, status = [], []
    node.pub_ref.publish = refs.append
    node.pub_xy.publish = lambda m: None
    node.pub_status.publish = status.append
    return node, refs, status


def test_reference_for_each_tick_carries_its_stamp():
    node, refs, _ = planner(path='square')
    for k in range(5):
        node._stream(1_000_000_000 + k * NS)  # the ticks of a sim that started at t = 1 s
    assert [r.header.stamp.nanosec for r in refs] == [k * NS for k in range(5)]
    assert [r.header.stamp.sec for r in refs] == [1] * 5
    for k, r in enumerate(refs):
        assert list(r.position) == pytest.approx(node.ref.theta[k].tolist())
        assert list(r.velocity) == pytest.approx(node.ref.omega[k].tolist())
    node.destroy_node()


def test_holds_before_start_and_after_the_end_and_reports_done():
    node, refs, status = planner(path='hexagon', autostart=False, end_hold=0.0)
    node._stream(0)
    assert list(refs[-1].position) == pytest.approx(node.ref.theta[0].tolist())
    assert list(refs[-1].velocity) == [0.0, 0.0]
    assert node._on_start(Trigger.Request(), Trigger.Response()).success
    n = node.ref.samples
    for k in range(1, n + 5):
        node._stream(k * NS)
    assert status[-1].state == PlannerStatus.STATE_DONE
    assert list(refs[-1].position) == pytest.approx(node.ref.theta[-1].tolist())
    assert list(refs[-1].velocity) == [0.0, 0.0]
    node.destroy_node()


def test_stop_holds_the_current_pose():
    node, refs, status = planner(path='square')
    for k in range(100):
        node._stream(k * NS)
    res = node._on_stop(Trigger.Request(), Trigger.Response())
    assert res.success and 'sample 99' in res.message
    node._stream(100 * NS)
    node._stream(101 * NS)
    assert list(refs[-1].position) == pytest.approx(node.ref.theta[99].tolist())
    assert status[-1].state == PlannerStatus.STATE_IDLE
    node.destroy_node()


def test_exit_when_done_requests_exit_zero():
    node, refs, _ = planner(path='hexagon', exit_when_done=True, v_max=0.4, end_hold=0.0)
    for k in range(node.ref.samples):
        node._stream(k * NS)
    assert node._vsfuzzy_exit[0] == 0
    node.destroy_node()


def test_invalid_path_refuses_to_start():
    with pytest.raises(StartupError, match='invalid path: .*beyond the outer reach'):
        PlannerNode(parameter_overrides=[Parameter('centre', value=[0.55, 0.0])])
    with pytest.raises(StartupError, match="'vertices' needs x0, y0"):
        PlannerNode(
            parameter_overrides=[
                Parameter('path', value='vertices'),
                Parameter('vertices', value=[0.3, 0.0, 0.4]),
            ]
        )


@pytest.mark.e2e
def test_invalid_path_exits_with_code_2_and_publishes_nothing_but_failed(tmp_path):
    spec = NodeSpec('planner', 'path_planner', 'planner', {'path': 'square', 'v_max': 9.0})
    with NodeGroup([spec], domain_id=next(fresh_domain_ids()), log_dir=tmp_path) as group:
        assert group['planner'].wait(timeout=30) == 2
        log = group['planner'].log()
    assert 'cannot start: invalid path' in log and 'above its limit' in log


def test_runtime_path_parameters_replan_from_the_held_pose_or_are_refused():
    node, refs, status = planner(path='square', autostart=False)
    first = node.ref
    assert not node.set_parameters([Parameter('v_max', value=-1.0)])[0].successful
    assert not node.set_parameters([Parameter('v_max', value=9.0)])[
        0
    ].successful  # beyond the motors
    assert node.ref is first
    assert node.set_parameters(
        [Parameter('path', value='hexagon'), Parameter('v_max', value=0.4)]
    )[0].successful
    assert node.ref is not first and node.ref.name == 'hexagon'
    # The new path starts where the arm is held (an approach from the square's first vertex).
    assert node.ref.theta[0].tolist() == pytest.approx(first.theta[0].tolist(), abs=1e-9)
    assert status[-1].state == PlannerStatus.STATE_IDLE and 'replanned' in status[-1].message
    node._on_start(Trigger.Request(), Trigger.Response())
    res = node.set_parameters([Parameter('v_max', value=0.1)])[0]
    assert not res.successful and 'stop' in res.reason  # running
    assert node.set_parameters([Parameter('exit_when_done', value=True)])[0].successful
    assert not node.set_parameters([Parameter('autostart', value=True)])[0].successful  # read-only
    node.destroy_node()


def test_a_joint_move_too_fast_for_the_motors_is_refused_however_short():
    from path_planner.settings import plan_from_parameters
    from path_planner.trajectory import PathError
    from scara_model import load_model

    model = load_model()
    for move_time in (0.001, 0.004, 0.05):  # shorter than a sample, and not
        with pytest.raises(PathError) as err:
            plan_from_parameters(
                {'path': 'joint', 'joint.goal': [1.0, 1.0], 'joint.move_time': move_time}, model
            )
        assert err.value.kind in ('speed', 'acceleration') and 'at least' in str(err.value)
    plan_from_parameters(
        {'path': 'joint', 'joint.goal': [1.0, 1.0], 'joint.move_time': 1.5}, model
    )


@pytest.mark.e2e
def test_the_realtime_planner_ends_on_sigint_without_a_traceback(tmp_path):
    import os
    import re
    import signal
    import time

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from vsfuzzy_ros import qos

    # Interrupted mid-stream, at different moments: after the 1st, 20th and 200th reference
    # this test's own subscriber received (a condition, not a sleep).
    for k, wanted in enumerate((1, 20, 200)):
        spec = NodeSpec('planner', 'path_planner', 'planner', {'timing': 'realtime'})
        domain = next(fresh_domain_ids())
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=domain)
        listener = rclpy.create_node('sigint_listener', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(listener)
        got = []
        listener.create_subscription(JointState, 'joint_reference', got.append, qos.STREAM)
        try:
            with NodeGroup([spec], domain_id=domain, log_dir=tmp_path / str(k)) as group:
                deadline = time.monotonic() + 60
                while len(got) < wanted:
                    assert time.monotonic() < deadline, group['planner'].tail()
                    executor.spin_once(timeout_sec=0.05)
                os.killpg(group['planner'].proc.pid, signal.SIGINT)
                assert group['planner'].wait(timeout=20) == 0
                log = group['planner'].log()
        finally:
            executor.shutdown()
            listener.destroy_node()
            context.try_shutdown()
        assert 'Traceback' not in log and 'FATAL' not in log and 'context is invalid' not in log, (
            log
        )
        streamed = re.search(r'streamed (\d+) references', log)
        assert streamed and int(streamed.group(1)) >= len(got), log


def test_a_long_path_plans_and_its_path_message_stays_bounded():
    node, refs, status = planner(path='square', repeat=200, autostart=False)
    msg = node._path_message(node.ref)
    assert node.ref.samples > 200_000 and len(msg.poses) <= 20_000
    last = msg.poses[-1].pose.position
    assert (last.x, last.y) == pytest.approx(tuple(node.ref.xy[-1]))
    node.destroy_node()


def test_streams_are_published_with_a_history_a_stalled_recorder_can_catch_up_from():
    node = PlannerNode(parameter_overrides=parameters(path='square'))
    assert [p.qos_profile.depth for p in (node.pub_ref, node.pub_xy)] == [1000, 1000]
    node.destroy_node()


def test_each_reference_has_its_hold_interval_with_the_same_stamp():
    node, refs, _ = planner(path='square', autostart=False)
    intervals = []
    node.pub_interval.publish = intervals.append
    node._stream(7 * NS)  # not running: the held pose, at rest
    assert list(intervals[0].position) == pytest.approx(list(refs[0].position))
    assert list(intervals[0].weight) == [1.0] and set(intervals[0].velocity) == {0.0}
    node.running = True
    for k in range(300):
        node._stream(1_000_000_000 + k * NS)
    assert [i.header.stamp for i in intervals] == [r.header.stamp for r in refs]
    cache_nodes = [node.ref.intervals(0, 300).nodes(k) for k in range(300)]
    for msg, nodes in zip(intervals[1:], cache_nodes):
        assert list(msg.weight) == list(nodes.weight) and msg.duration == 0.005
        assert list(msg.acceleration) == [a for pair in nodes.acceleration for a in pair]
        assert list(msg.name) == list(refs[0].name)
    assert max(len(m.weight) for m in intervals) == 6  # a blend's end inside an interval
    node.destroy_node()
