"""The controller node with online identification: model_estimates over DDS, reset, parameters."""

import time

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from scara_model import load_model
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from vsfuzzy_controller.node import ControllerNode
from vsfuzzy_msgs.msg import JointAcceleration, ModelEstimates
from vsfuzzy_ros import qos
from vsfuzzy_ros.joint_state import make_joint_state
from vsfuzzy_ros.node import StartupError
from vsfuzzy_ros.testing import parameters, rclpy_on_fresh_domain

NAMES = load_model().joint_names
NS = 5_000_000
IDENTIFY = {
    'controller': 'pid',
    'feedforward.mode': 'model',
    'feedforward.interval': 'mid_sample',  # this peer publishes joint_reference_acceleration
    'identification.mode': 'payload',
}

ros = pytest.fixture(scope='module', autouse=True)(rclpy_on_fresh_domain)


class Peer:
    """The planner's and the arm's side of the graph, over DDS, and a model_estimates reader."""

    def __init__(self, controller: ControllerNode) -> None:
        self.node = rclpy.create_node('identification_peer')
        self.estimates: list[ModelEstimates] = []
        self.commands: list[JointState] = []
        pub = self.node.create_publisher
        self.states = pub(JointState, 'joint_states', qos.STREAM)
        self.refs = pub(JointState, 'joint_reference', qos.STREAM)
        self.accs = pub(JointAcceleration, 'joint_reference_acceleration', qos.STREAM)
        self.node.create_subscription(
            ModelEstimates, 'model_estimates', self.estimates.append, qos.CONTROL
        )
        self.node.create_subscription(
            JointState, 'joint_commands', self.commands.append, qos.CONTROL
        )
        self.reset = self.node.create_client(Trigger, '/controller/reset_estimates')
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(controller)
        self.executor.add_node(self.node)
        self.spin_until(
            lambda: all(p.get_subscription_count() for p in (self.states, self.refs, self.accs))
            and self.reset.service_is_ready()
            and controller.pub_estimates.get_subscription_count(),
            'the controller and the peer to match',
        )

    def spin_until(self, condition, what: str, timeout: float = 20.0) -> None:
        deadline = time.monotonic() + timeout
        while not condition():
            assert time.monotonic() < deadline, f'timed out waiting for {what}'
            self.executor.spin_once(timeout_sec=0.01)

    def sample(self, k: int, theta, omega) -> None:
        """Publish sample k: reference, its acceleration, and the arm's state (all at k T)."""
        self.refs.publish(make_joint_state(NAMES, k * NS, theta, omega))
        acc = JointAcceleration(name=list(NAMES), acceleration=[2.0, -3.0])
        acc.header.stamp.sec, acc.header.stamp.nanosec = divmod(k * NS, 1_000_000_000)
        self.accs.publish(acc)
        self.states.publish(make_joint_state(NAMES, k * NS, theta, omega))
        self.spin_until(lambda: len(self.estimates) > k, f'the estimates of sample {k}')

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def test_estimates_are_published_every_sample_over_dds_and_reset_on_request():
    controller = ControllerNode(parameter_overrides=parameters(**IDENTIFY))
    peer = Peer(controller)
    try:
        for k in range(5):  # at rest: published, not updating
            peer.sample(k, (0.3, 1.0), (0.0, 0.0))
        first = peer.estimates[0]
        assert first.mode == 'payload'
        assert list(first.name) == ['payload_mass', 'payload_inertia']
        assert list(first.value) == [0.0, 0.0] and list(first.nominal) == [0.0, 0.0]
        assert list(first.covariance) == pytest.approx([25.0, 0.0, 0.0, 0.0025])  # (5, 0.05)^2
        assert not any(e.updating for e in peer.estimates) and peer.estimates[-1].updates == 0
        stamps = [e.header.stamp.nanosec for e in peer.estimates]
        assert stamps == [k * NS for k in range(5)]  # the sample each answers
        for k in range(5, 60):  # both joints moving, accelerating: the estimates update
            t = (k - 5) * 0.005
            theta = (0.3 + 0.5 * t + 1.0 * t * t, 1.0 + 0.5 * t - 1.5 * t * t)
            peer.sample(k, theta, (0.5 + 2.0 * t, 0.5 - 3.0 * t))
        moved = peer.estimates[-1]
        assert moved.updates > 20 and any(e.updating for e in peer.estimates[5:])
        assert list(moved.covariance) != list(first.covariance)
        peer.spin_until(lambda: len(peer.commands) == 60, 'every sample answered')

        future = peer.reset.call_async(Trigger.Request())
        peer.spin_until(future.done, 'the reset service')
        assert future.result().success and 'payload_mass = 0' in future.result().message
        peer.sample(60, theta, (0.0, 0.0))  # the arm stopped: nothing updates after the reset
        after = peer.estimates[-1]
        assert list(after.value) == [0.0, 0.0] and after.updates == 0
        assert list(after.covariance) == pytest.approx([25.0, 0.0, 0.0, 0.0025])
    finally:
        peer.close()
        controller.destroy_node()


def test_identification_parameters_take_effect_or_are_refused_at_runtime():
    node = ControllerNode(parameter_overrides=parameters(**IDENTIFY))
    ident = node.identification
    assert node.set_parameters([Parameter('identification.forgetting', value=0.99)])[0].successful
    assert ident.settings.forgetting == 0.99
    res = node.set_parameters([Parameter('identification.forgetting', value=0.5)])[0]
    assert not res.successful and 'identification.forgetting' in res.reason
    res = node.set_parameters([Parameter('identification.mode', value='payload_friction')])[0]
    assert not res.successful and 'cannot change while running' in res.reason
    res = node.set_parameters(
        [Parameter('identification.initial_std', value=[1.0, 0.01, 1.0, 1.0, 1.0, 1.0])]
    )[0]
    assert res.successful
    assert np.array_equal(ident.covariance, np.diag([1.0, 1e-4]))  # restarted there
    assert node.set_parameters([Parameter('identification.max_payload_mass', value=2.0)])[
        0
    ].successful
    assert ident.upper[0] == 2.0
    res = node.set_parameters([Parameter('identification.min_speed', value=0.05)])[0]
    assert not res.successful and 'feedforward.coulomb_band' in res.reason  # 0.05 < 2 x 0.05
    ident.raw[0] = 3.76  # as if identified: the new bound applies to what the feedforward uses
    assert node.set_parameters([Parameter('identification.max_payload_mass', value=1.5)])[
        0
    ].successful
    assert ident.estimates[0] == 1.5
    assert node.law.feedforward.params.p1 == pytest.approx(0.123 + 0.08 * 1.5)
    node.destroy_node()


def test_identification_without_the_feedforward_refuses_to_start():
    with pytest.raises(StartupError, match='needs feedforward.mode: model'):
        ControllerNode(parameter_overrides=parameters(**{'identification.mode': 'payload'}))
    plain = ControllerNode(parameter_overrides=parameters(controller='pid'))
    assert plain.identification is None
    assert plain.count_publishers('model_estimates') == 0
    plain.destroy_node()


def test_identification_with_the_model_observer_refuses_to_start():
    """The observer predicts from the model being identified: the estimates would fit it."""
    with pytest.raises(StartupError, match='fitted to themselves'):
        ControllerNode(parameter_overrides=parameters(**IDENTIFY, **{'observer.mode': 'model'}))
