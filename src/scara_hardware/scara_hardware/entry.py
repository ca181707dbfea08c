"""
Console scripts of scara_hardware: the signals handled before the node's imports.

See vsfuzzy_ros.entry.
"""

from vsfuzzy_ros.entry import node_entry

__all__ = ['hardware_bridge']

hardware_bridge = node_entry('scara_hardware.bridge')
