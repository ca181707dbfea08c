"""
QoS profiles of the project's topics (one place, so publishers and subscribers always match).

Control topics are reliable with a deep history: at 200 Hz between two rclpy processes a history of
10 lost about a fifth of the messages here, 100 lost none; their publishers keep
1000 (STREAM), so that a recorder stalled by a loaded host loses nothing of a lock-step run.
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = ['CONTROL', 'STREAM', 'LATCHED', 'CLOCK']

CONTROL = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
"""joint_states, joint_commands, joint_reference, cartesian_reference, controller_state, ..."""

STREAM = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
"""The publishers of the control topics: CONTROL with a history of 1000.

A reliable writer keeps at most its history for a reader that has not acknowledged yet, then drops
the oldest.  Lock-step runs publish ~800 samples a second per topic: a history of 100 is 125 ms of
a stalled recorder (a loaded host; 0.4 s of SIGSTOP lost ~700 of 12 000 messages here), 1000 is
1.25 s (nothing lost).  Depth does not take part in QoS matching, so CONTROL subscribers match.
"""

LATCHED = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
"""planned_path, planner_status: a late subscriber still gets the last message."""

CLOCK = CONTROL
"""/clock subscriptions in lock-step: every tick matters (rclpy's own time source subscribes best
effort, which a reliable publisher also serves); its publishers use STREAM like the others."""
