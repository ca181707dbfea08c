"""
Console scripts of scara_sim: the signals handled before the node's imports.

See vsfuzzy_ros.entry.
"""

from vsfuzzy_ros.entry import node_entry

__all__ = ['sim']

sim = node_entry('scara_sim.node')
