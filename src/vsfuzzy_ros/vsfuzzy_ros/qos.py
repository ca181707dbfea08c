"""
QoS profiles of the project's topics (one place, so publishers and subscribers always match).

Control topics are reliable with a deep history: at 200 Hz between two rclpy processes a history of
10 lost about a fifth of the messages here, 100 lost none (DESIGN.md §6).
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = ['CONTROL', 'LATCHED', 'CLOCK']

CONTROL = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
"""joint_states, joint_commands, joint_reference, cartesian_reference, controller_state, ..."""

LATCHED = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
"""planned_path, planner_status: a late subscriber still gets the last message."""

CLOCK = CONTROL
"""/clock in lock-step: every tick matters (rclpy's own time source subscribes best effort, which a
reliable publisher also serves)."""
