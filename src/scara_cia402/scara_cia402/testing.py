"""
Helpers of the CiA 402 tests (installed): a udp_multicast bus of the test's own, an SDO probe.

:func:`canopen_group` puts emulated drives and the bridge with backend ``canopen`` on a bus of
the test's own (its port from the test's ROS domain id); :class:`SdoProbe` reads a drive's objects
by SDO as any tool on the bus would.
"""

from __future__ import annotations

from scara_hardware.testing import TEST_BRIDGE

from .bus import default_eds, udp_bus_port, UDP_MULTICAST_GROUP as CAN_GROUP

__all__ = ['CAN_GROUP', 'can_bus_port', 'canopen_group', 'SdoProbe']


def can_bus_port(domain: int) -> int:
    """Return the UDP port of the emulated bus of a test's ROS domain ``domain``."""
    return udp_bus_port(domain, 'test')


def canopen_group(tmp_path, *, emulators=(('emulator', ()),), bridge=None, domain=None):
    """Emulator process(es) and the bridge with backend canopen on a bus of this test's own."""
    from vsfuzzy_ros.processes import NodeGroup, NodeSpec
    from vsfuzzy_ros.testing import fresh_domain_ids

    domain = next(fresh_domain_ids()) if domain is None else domain
    port = udp_bus_port(domain, 'test')
    bus = ('--can-interface', 'udp_multicast', '--can-channel', CAN_GROUP, '--can-port', str(port))
    specs = [
        NodeSpec(name, 'scara_fake_hardware', 'cia402_emulator', {}, (*bus, *args))
        for name, args in emulators
    ]
    if bridge is not False:
        specs.append(
            NodeSpec(
                'bridge',
                'scara_hardware',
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
