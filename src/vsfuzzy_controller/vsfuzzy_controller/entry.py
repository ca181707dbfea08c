"""
Console scripts of vsfuzzy_controller: the signals handled before the node's imports.

See vsfuzzy_ros.entry.
"""

from vsfuzzy_ros.entry import node_entry

__all__ = ['controller']

controller = node_entry('vsfuzzy_controller.node')
