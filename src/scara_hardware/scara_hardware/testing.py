"""
Helpers of the hardware bridge's tests (installed, so every test file uses the same ones).

:class:`Driver` is a test's own ROS node playing the controller and the operator of a bridge;
:func:`wait_for` polls a condition, :func:`free_udp_port` finds a port for a board.  The CANopen
helpers (a bus of the test's own, an SDO probe) are in :mod:`scara_cia402.testing`.
"""

from __future__ import annotations

import gc
import socket
import time

__all__ = [
    'TEST_BRIDGE',
    'Driver',
    'diagnostics',
    'free_udp_port',
    'near',
    'stamp_ns',
    'wait_for',
]

# A test's Driver is a Python process beside other tests (and CPU hogs): its answers can be 10-50
# ms late, beyond the default command_age_samples (2, tested on its own): here a command stays
# fresh for 20 samples (100 ms), so the rules under test see the Driver's torques.
TEST_BRIDGE = {'command_age_samples': 20}


def free_udp_port() -> int:
    """Return a UDP port of 127.0.0.1 that nothing holds now (the kernel's choice)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def wait_for(condition, timeout: float, step: float = 0.01) -> bool:
    """Poll ``condition`` until it is true (True) or ``timeout`` [s] ran out (False)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(step)
    return bool(condition())


class Driver:
    """The test's own ROS node: plays the controller and the operator of a hardware bridge."""

    def __init__(self, domain: int) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.experimental import EventsExecutor
        from scara_model import load_model
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Bool
        from std_srvs.srv import SetBool, Trigger
        from vsfuzzy_ros import qos

        self.names = load_model().joint_names
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node('bridge_test', context=self.context)
        self.states: list = []
        self.diag: list = []
        self.answered: list[tuple[int, int]] = []  # (stamp answered, sent) [ns]: see answer
        self.node.create_subscription(JointState, 'joint_states', self.states.append, qos.CONTROL)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.diag.append, 10)
        self.cmd = self.node.create_publisher(JointState, 'joint_commands', qos.CONTROL)
        self.estop = self.node.create_publisher(Bool, 'hardware_bridge/estop', 10)
        self.enable_cli = self.node.create_client(SetBool, 'hardware_bridge/enable')
        self.reset_cli = self.node.create_client(Trigger, 'hardware_bridge/reset')
        self.executor = EventsExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def spin_until(self, condition, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if condition():
                return True
            self.executor.spin_once(timeout_sec=0.01)
        return bool(condition())

    def wait_states(self, n: int, timeout: float = 20.0) -> None:
        start = len(self.states)
        assert self.spin_until(lambda: len(self.states) >= start + n, timeout), (
            f'only {len(self.states) - start} joint_states in {timeout} s'
        )

    def call(self, client, request, timeout: float = 10.0, answer=None):
        """Call a service; meanwhile answer every joint_states with ``answer`` [N m] if given."""
        assert client.wait_for_service(timeout_sec=timeout), client.srv_name
        future = client.call_async(request)
        seen = len(self.states)

        def done() -> bool:
            nonlocal seen
            if answer is not None and len(self.states) > seen:
                seen = len(self.states)
                self._publish(answer)
                self.answered.append((stamp_ns(self.states[-1]), time.time_ns()))
            return future.done()

        self.spin_until(done, timeout)
        return future.result()

    def enable(self, on: bool = True, answer=(0.0, 0.0)):
        """
        Call ``~/enable``, answering the samples meanwhile (the watchdog is armed at the enable).

        ``answer=None``: no answers (a test of the watchdog itself).
        """
        from std_srvs.srv import SetBool

        return self.call(self.enable_cli, SetBool.Request(data=on), answer=answer)

    def _publish(self, torque) -> None:
        from vsfuzzy_ros.joint_state import make_joint_state

        self.cmd.publish(make_joint_state(self.names, self.states[-1].header.stamp, effort=torque))

    def reset(self):
        from std_srvs.srv import Trigger

        return self.call(self.reset_cli, Trigger.Request())

    def answer(self, torque, samples: int) -> None:
        """
        Act as a controller: answer each joint_states with ``torque``.

        Each answer is noted in :attr:`answered` as (the stamp answered [ns], this host's clock
        when it went out [ns]): a test tells its own stall from the bridge's by them.  (Garbage
        collection off meanwhile: in a long test session a collection can pause this process
        longer than a sample.)
        """
        gc.disable()
        try:
            for _ in range(samples):
                n = len(self.states)
                assert self.spin_until(lambda: len(self.states) > n, 10.0), 'no joint_states 10 s'
                self._publish(torque)
                self.answered.append((stamp_ns(self.states[-1]), time.time_ns()))
        finally:
            gc.enable()

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)
        self.context.destroy()  # the participant leaves the domain now, not at garbage collection


def stamp_ns(msg) -> int:
    """Return a message's header stamp [ns]."""
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def diagnostics(d: Driver, torque=None, timeout: float = 5.0) -> dict:
    """Return the next /diagnostics values, answering the samples with ``torque`` meanwhile."""
    d.diag.clear()
    end = time.monotonic() + timeout
    while not d.diag and time.monotonic() < end:
        if torque is None:
            d.executor.spin_once(timeout_sec=0.05)
        else:
            d.answer(torque, 1)
    assert d.diag, 'no /diagnostics'
    return {kv.key: kv.value for kv in d.diag[-1].status[0].values}


def near(effort, torque, tol=(0.05, 0.004)) -> bool:
    """Whether an applied torque is within a per mille of the rated (0.05 / 0.0033 N m)."""
    return all(abs(e - t) <= tol[j] for j, (e, t) in enumerate(zip(effort, torque)))
