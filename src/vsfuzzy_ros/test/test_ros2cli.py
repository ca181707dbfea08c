"""The ros2 fallback CLI against a real node in another process: output shapes and exit codes."""

import os
import subprocess
import sys
import textwrap

import pytest
from vsfuzzy_ros.processes import executable_path
from vsfuzzy_ros.testing import fresh_domain_ids

pytestmark = pytest.mark.e2e

# A node with what the docs touch: a topic at 100 Hz, a described parameter with a range and a
# check, and a SetBool service.
PEER = textwrap.dedent("""
    import signal
    import rclpy
    from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import JointState
    from std_srvs.srv import SetBool
    # Its own SIGTERM handler: rclpy's shuts the context down under a spinning executor.
    stop = []
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGTERM, lambda *_: stop.append(True))
    node = rclpy.create_node('peer')
    node.declare_parameter('gain', 0.5, ParameterDescriptor(
        description='a gain [N m/rad]',
        floating_point_range=[FloatingPointRange(from_value=0.0, to_value=10.0)]))
    def check(params):
        for p in params:
            if p.name == 'gain' and p.value > 5.0:
                return SetParametersResult(successful=False, reason='gain above 5 refused')
        return SetParametersResult(successful=True)
    node.add_on_set_parameters_callback(check)
    pub = node.create_publisher(JointState, 'joint_states', 10)
    enabled = []
    def enable(request, response):
        enabled.append(request.data)
        response.success, response.message = True, f'enabled {request.data}'
        return response
    node.create_service(SetBool, 'peer/enable', enable)
    node.create_timer(0.01, lambda: pub.publish(JointState(name=['a'], position=[1.25])))
    print('up', flush=True)
    while not stop:
        rclpy.spin_once(node, timeout_sec=0.1)
    node.destroy_node()
    rclpy.shutdown()
""")


@pytest.fixture(scope='module')
def peer():
    domain = next(fresh_domain_ids())
    env = {
        **os.environ,
        'ROS_DOMAIN_ID': str(domain),
        'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
    }
    proc = subprocess.Popen(
        [sys.executable, '-c', PEER], env=env, stdout=subprocess.PIPE, text=True
    )
    assert proc.stdout.readline().strip() == 'up'
    yield env
    proc.terminate()
    assert proc.wait(timeout=10) == 0


def ros2(env, *args, timeout=60):
    # The default discovery (no --spin-time): what a user types.
    return subprocess.run(
        [str(executable_path('vsfuzzy_ros', 'ros2cli')), *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def test_node_and_topic_verbs(peer):
    assert '/peer' in ros2(peer, 'node', 'list').stdout.split()
    topics = ros2(peer, 'topic', 'list', '-t').stdout
    assert '/joint_states [sensor_msgs/msg/JointState]' in topics
    info = ros2(peer, 'topic', 'info', '/joint_states').stdout
    assert 'Type: sensor_msgs/msg/JointState' in info and 'Publisher count: 1' in info
    echo = ros2(peer, 'topic', 'echo', '/joint_states', '--once')
    assert echo.returncode == 0 and 'position:\n- 1.25' in echo.stdout and '---' in echo.stdout
    hz = ros2(peer, 'topic', 'hz', '/joint_states', '--duration', '2.5')
    rate = float(hz.stdout.split('average rate: ')[1].split()[0])
    assert 50 < rate < 200, hz.stdout
    missing = ros2(peer, 'topic', 'info', '/nothing')
    assert missing.returncode == 1 and "Unknown topic '/nothing'" in missing.stderr


def test_service_call_takes_a_yaml_request(peer):
    res = ros2(peer, 'service', 'call', '/peer/enable', 'std_srvs/srv/SetBool', '{data: true}')
    assert res.returncode == 0, res.stderr
    assert 'SetBool_Request(data=True)' in res.stdout and "message='enabled True'" in res.stdout
    bad = ros2(peer, 'service', 'call', '/peer/enable', 'std_srvs/srv/SetBool', '{dta: true}')
    assert bad.returncode == 1 and "has no field 'dta'" in bad.stderr
    assert '/peer/enable' in ros2(peer, 'service', 'list').stdout.split()


def test_param_verbs_apply_refuse_and_describe(peer):
    assert 'gain' in ros2(peer, 'param', 'list', '/peer').stdout
    assert ros2(peer, 'param', 'get', '/peer', 'gain').stdout.strip() == 'Double value is: 0.5'
    ok = ros2(peer, 'param', 'set', '/peer', 'gain', '2.0')
    assert ok.returncode == 0 and ok.stdout.strip() == 'Set parameter successful'
    assert ros2(peer, 'param', 'get', '/peer', 'gain').stdout.strip() == 'Double value is: 2.0'
    refused = ros2(peer, 'param', 'set', '/peer', 'gain', '7.0')
    assert refused.returncode == 1 and 'gain above 5 refused' in refused.stdout
    described = ros2(peer, 'param', 'describe', '/peer', 'gain').stdout
    assert 'Type: double' in described and 'Description: a gain [N m/rad]' in described
    assert 'Max value: 10.0' in described
    gone = ros2(peer, 'param', 'get', '/nobody', 'gain', '--timeout', '1')
    assert gone.returncode == 1 and 'Node not found' in gone.stderr


def test_verbs_it_does_not_have_say_so_and_exit_2(peer):
    for verb in ('bag', 'launch', 'interface'):
        res = ros2(peer, verb, 'list')
        assert res.returncode == 2 and 'is not provided here' in res.stderr, res.stderr
    assert ros2(peer, 'topic', 'pub').returncode == 2  # argparse: invalid choice


def test_a_running_node_is_seen_within_the_announcement_period_the_lists_wait_for(peer):
    # The lists' wait rests on this: a fresh participant sees a node that was already running
    # within ANNOUNCE_PERIOD + MARGIN of its start (at once, or at the node's next announcement).
    import time

    import rclpy
    from vsfuzzy_ros.ros2cli import ANNOUNCE_PERIOD, MARGIN

    firsts = []
    for _ in range(5):
        started = time.monotonic()
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=int(peer['ROS_DOMAIN_ID']))
        node = rclpy.create_node('_probe', context=context)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        try:
            while 'peer' not in node.get_node_names():
                assert time.monotonic() - started < 2 * (ANNOUNCE_PERIOD + MARGIN), firsts
                executor.spin_once(timeout_sec=0.02)
            firsts.append(time.monotonic() - started)
        finally:
            executor.shutdown()
            node.destroy_node()
            context.try_shutdown()
    print('first sight of /peer [s]:', ', '.join(f'{t:.2f}' for t in firsts))
    assert max(firsts) < ANNOUNCE_PERIOD + MARGIN, firsts


def test_the_lists_wait_for_the_period_for_names_and_for_quiet(capsys, monkeypatch):
    import time

    from vsfuzzy_ros import ros2cli

    monkeypatch.setattr(ros2cli, 'ANNOUNCE_PERIOD', 0.6)  # shorter, for a quicker test
    monkeypatch.setattr(ros2cli, 'MARGIN', 0.3)

    class Scripted(ros2cli.Graph):
        # The graph's waiting logic on a script of (from s, state) instead of DDS.
        def __init__(self, script, spin_time=None):
            self.started, self.spin_time, self.script = time.monotonic(), spin_time, script
            self.rclpy = type('Ok', (), {'ok': staticmethod(lambda: True)})

        def spin(self, seconds):
            time.sleep(seconds)

        def _state(self):
            now = time.monotonic() - self.started
            return [state for at, state in self.script if at <= now][-1]

    def listed_after(script, spin_time=None, wait=3.0):
        graph = Scripted(script, spin_time)
        graph.complete(wait=wait)
        return time.monotonic() - graph.started

    floor = ros2cli.ANNOUNCE_PERIOD + ros2cli.MARGIN
    named, unnamed = ((('/a',), (), ()), 0), ((('/a',), (), ()), 2)
    # Nothing changes: listed at the floor, not before.
    assert floor <= listed_after([(0.0, named)]) < floor + 1.0  # generous: a loaded host
    # A participant discovered but not named at the floor: listed once it is, after QUIET.
    took = listed_after([(0.0, named), (floor - 0.2, unnamed), (floor + 0.6, named)])
    assert floor + 0.6 + ros2cli.QUIET <= took < floor + 1.6 + ros2cli.QUIET
    assert capsys.readouterr().err == ''
    # Never named: listed at the wait, and said so.
    assert floor + 1.0 <= listed_after([(0.0, unnamed)], wait=floor + 1.0) < floor + 2.0
    assert '2 endpoint(s) of participants whose nodes were not named' in capsys.readouterr().err
    # --spin-time 0.2: the user's choice of floor; names and quiet still hold.
    assert max(0.2, ros2cli.QUIET) <= listed_after([(0.0, named)], spin_time=0.2) < 1.5
