"""
Console scripts of path_planner: the signals handled before the node's imports.

See vsfuzzy_ros.entry.
"""

from vsfuzzy_ros.entry import node_entry

__all__ = ['planner']

planner = node_entry('path_planner.node')
