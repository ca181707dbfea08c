"""The project's messages are built, importable, and cross between two processes over DDS."""

import os
import subprocess
import sys
import textwrap
import time

import pytest
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from vsfuzzy_msgs.msg import ControllerState, JointControlState, PlannerStatus, TipDisturbance
from vsfuzzy_msgs.srv import ResetSim

PUBLISHER = textwrap.dedent("""
    import sys, time, rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from vsfuzzy_msgs.msg import ControllerState, JointControlState
    rclpy.init()
    node = rclpy.create_node('msgs_publisher')
    pub = node.create_publisher(ControllerState, 'controller_state',
                                QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    deadline = time.monotonic() + 20
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        time.sleep(0.01)
    for k in range(20):
        msg = ControllerState(controller='vsfuzzy', compute_time=1e-6 * k, rejected_inputs=k)
        msg.header.stamp.sec, msg.header.stamp.nanosec = k, 5_000_000
        msg.joints = [JointControlState(name='base_joint', mode=JointControlState.MODE_PID,
                                        error=0.001 * k, error_integral=-1e-5, saturated=True),
                      JointControlState(name='upper_joint', mode=JointControlState.MODE_PD,
                                        torque=-9.8)]
        pub.publish(msg)
        time.sleep(0.005)
    time.sleep(1.0)
    node.destroy_node()
    rclpy.shutdown()
""")


def test_constants_and_fields():
    assert (JointControlState.MODE_PD, JointControlState.MODE_PID) == (0, 1)
    assert PlannerStatus.STATE_DONE == 2
    j = JointControlState()
    for field in (
        'reference_position',
        'reference_velocity',
        'measured_position',
        'measured_velocity',
        'error',
        'error_rate',
        'error_integral',
        'scaled_error',
        'scaled_error_rate',
        'scaled_error_integral',
        'output',
        'torque',
        'saturated',
    ):
        assert hasattr(j, field)
    assert hasattr(TipDisturbance(), 'duration')
    assert hasattr(ResetSim.Request(), 'payload_mass')


def test_controller_state_crosses_processes():
    received = []
    rclpy.init()
    try:
        node = rclpy.create_node('msgs_subscriber')
        node.create_subscription(
            ControllerState,
            'controller_state',
            received.append,
            QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE),
        )
        proc = subprocess.Popen([sys.executable, '-c', PUBLISHER], env=os.environ.copy())
        try:
            deadline = time.monotonic() + 30
            while len(received) < 20 and time.monotonic() < deadline:
                rclpy.spin_once(node, timeout_sec=0.05)
            assert proc.wait(timeout=30) == 0
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        node.destroy_node()
    finally:
        rclpy.shutdown()
    assert [m.rejected_inputs for m in received] == list(range(20))
    last = received[-1]
    assert last.header.stamp.sec == 19 and last.controller == 'vsfuzzy'
    assert last.joints[0].mode == JointControlState.MODE_PID and last.joints[0].saturated
    assert last.joints[0].error == pytest.approx(0.019)
    assert last.joints[1].name == 'upper_joint' and last.joints[1].torque == -9.8
