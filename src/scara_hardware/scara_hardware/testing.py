"""
Helpers of the hardware bridge's tests (installed, so every test file uses the same ones).

:class:`Driver` is a test's own ROS node playing the controller and the operator; the CANopen
helpers put emulated drives and the bridge on a ``udp_multicast`` bus of the test's own and read
a drive's objects by SDO as any tool on the bus would.
"""

from __future__ import annotations

import gc
import time

__all__ = [
    'CAN_GROUP',
    'TEST_BRIDGE',
    'Driver',
    'canopen_group',
    'can_bus_port',
    'diagnostics',
    'near',
    'SdoProbe',
    'wait_for',
]

# python-can's udp_multicast bus: one bus per UDP port; the group every test uses.
CAN_GROUP = '239.74.163.2'
CAN_TEST_PORT_BASE = 46000  # + the test's domain id (the runner's runs use 45000 + id)
# A test's Driver is a Python process beside other tests (and CPU hogs): its answers can be 10-50
# ms late, beyond the default command_age_samples (2, tested on its own): here a command stays
# fresh for 20 samples (100 ms), so the rules under test see the Driver's torques.
TEST_BRIDGE = {'command_age_samples': 20}


def can_bus_port(domain: int) -> int:
    return CAN_TEST_PORT_BASE + domain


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

        (Garbage collection off meanwhile: in a long test session a collection can pause this
        process longer than a sample.)
        """
        gc.disable()
        try:
            for _ in range(samples):
                n = len(self.states)
                assert self.spin_until(lambda: len(self.states) > n, 10.0), 'no joint_states 10 s'
                self._publish(torque)
        finally:
            gc.enable()

    def close(self) -> None:
        import rclpy

        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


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


def canopen_group(tmp_path, *, emulators=(('emulator', ()),), bridge=None, domain=None):
    """Emulator process(es) and the bridge with backend canopen on a bus of this test's own."""
    from vsfuzzy_ros.processes import NodeGroup, NodeSpec
    from vsfuzzy_ros.testing import fresh_domain_ids

    domain = next(fresh_domain_ids()) if domain is None else domain
    port = can_bus_port(domain)
    bus = ('--can-interface', 'udp_multicast', '--can-channel', CAN_GROUP, '--can-port', str(port))
    specs = [
        NodeSpec(name, 'scara_sim', 'device_emulator', {}, ('--canopen', *bus, *args))
        for name, args in emulators
    ]
    if bridge is not False:
        specs.append(
            NodeSpec(
                'bridge',
                'scara_sim',
                'hardware_bridge',
                {
                    'backend': 'canopen',
                    **TEST_BRIDGE,
                    'can_interface': 'udp_multicast',
                    'can_channel': CAN_GROUP,
                    'can_port': port,
                    **(bridge or {}),
                },
            )
        )
    return NodeGroup(specs, domain_id=domain, log_dir=tmp_path), domain, port


class SdoProbe:
    """A node of the test's own on a udp_multicast bus: reads drives' objects by SDO."""

    def __init__(self, port: int, node_ids=(1, 2)) -> None:
        import canopen
        from scara_sim.bridge import default_eds

        self.network = canopen.Network()
        self.network.connect(interface='udp_multicast', channel=CAN_GROUP, port=port)
        self.nodes = {i: self.network.add_node(i, default_eds()) for i in node_ids}

    def read(self, node_id: int, index: int, sub: int | None = None) -> int:
        obj = self.nodes[node_id].sdo[index]
        return int((obj[sub] if sub is not None else obj).raw)

    def power(self, node_id: int) -> tuple[int, int]:
        """(statusword, torque actual value [per mille]) of a drive."""
        return self.read(node_id, 0x6041), self.read(node_id, 0x6077)

    def close(self) -> None:
        self.network.disconnect()
