"""``scripts/ros2 node list`` and ``node info`` against a real sim and controller."""

import subprocess
import time

import pytest
from vsfuzzy_ros.processes import executable_path, NodeGroup, NodeSpec
from vsfuzzy_ros.testing import fresh_domain_ids

pytestmark = pytest.mark.e2e


def ros2(env, *args):
    # The default discovery time (no --spin-time): what a user types.
    return subprocess.run(
        [str(executable_path('vsfuzzy_ros', 'ros2cli')), *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )


@pytest.fixture(scope='module')
def graph():
    specs = [
        NodeSpec('sim', 'scara_sim', 'sim', {'startup_timeout': 120.0}),
        NodeSpec('controller', 'vsfuzzy_controller', 'controller'),
    ]
    with NodeGroup(specs, domain_id=next(fresh_domain_ids())) as group:
        # Each node's first log line comes after its rclpy node exists: from then on discovery
        # must find it, whatever the verb's timing.
        deadline = time.monotonic() + 60.0
        while not all(_started(group[n].log()) for n in ('sim', 'controller')):
            assert time.monotonic() < deadline, group['sim'].tail() + group['controller'].tail()
            time.sleep(0.1)
        yield group


def _started(log: str) -> bool:
    return '[sim]: ' in log or '[controller]: ' in log


def test_node_list_names_a_running_sim_and_controller(graph):
    res = ros2(graph.env, 'node', 'list')
    assert res.returncode == 0, res.stderr
    assert set(res.stdout.split()) >= {'/sim', '/controller'}, res.stdout


def test_node_info_lists_what_each_node_publishes_and_serves(graph):
    sim = ros2(graph.env, 'node', 'info', '/sim')
    assert sim.returncode == 0, sim.stderr
    lines = sim.stdout.splitlines()
    assert lines[0] == '/sim'
    subs = lines.index('  Subscribers:')
    pubs = lines.index('  Publishers:')
    servers = lines.index('  Service Servers:')
    assert '    /joint_commands: sensor_msgs/msg/JointState' in lines[subs:pubs]
    assert '    /joint_states: sensor_msgs/msg/JointState' in lines[pubs:servers]
    assert '    /sim/reset: vsfuzzy_msgs/srv/ResetSim' in lines[servers:]
    controller = ros2(graph.env, 'node', 'info', 'controller')
    assert '    /joint_commands: sensor_msgs/msg/JointState' in controller.stdout
    missing = ros2(graph.env, 'node', 'info', '/nobody')
    assert missing.returncode == 1 and "Unable to find node '/nobody'" in missing.stderr
