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
    import rclpy
    from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
    from sensor_msgs.msg import JointState
    from std_srvs.srv import SetBool
    rclpy.init()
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
    rclpy.spin(node)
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
    proc.wait(timeout=10)


def ros2(env, *args, timeout=60):
    # The list verbs report what discovery found in --spin-time: a loaded host needs longer than
    # the default second (ros2cli without its daemon has the same trait).
    spin = ('--spin-time', '3') if 'list' in args else ()
    return subprocess.run(
        [str(executable_path('vsfuzzy_ros', 'ros2cli')), *args, *spin],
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
