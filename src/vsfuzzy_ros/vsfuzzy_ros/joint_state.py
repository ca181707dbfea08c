"""
sensor_msgs/JointState in and out: validation with a reason, and construction.

The project's joint topics (joint_states, joint_commands, joint_reference) are JointState messages
whose names must equal the robot's joint names in order.
"""

from __future__ import annotations

import math
from typing import Sequence

from builtin_interfaces.msg import Time
from sensor_msgs.msg import JointState

__all__ = [
    'CommandInput',
    'JointStateError',
    'parse_joint_state',
    'make_joint_state',
    'stamp_to_ns',
    'ns_to_stamp',
]


class JointStateError(ValueError):
    """A JointState that cannot be used; the message says why."""


def stamp_to_ns(stamp: Time) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def ns_to_stamp(ns: int) -> Time:
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def _finite(values: Sequence[float], field: str) -> tuple[float, ...]:
    for v in values:
        if not math.isfinite(v):
            raise JointStateError(f'{field} holds a non-finite value ({v})')
    return tuple(values)


def parse_joint_state(
    msg: JointState,
    names: Sequence[str],
    *,
    position: bool = True,
    velocity: bool = True,
    effort: bool = False,
):
    """
    (stamp_ns, position, velocity, effort) of a valid message; JointStateError otherwise.

    Fields not asked for come back as None.  Names must match ``names`` exactly, in order.
    """
    n = len(names)
    if list(msg.name) != list(names):
        raise JointStateError(f'joint names {list(msg.name)} do not match {list(names)}')
    out = [stamp_to_ns(msg.header.stamp), None, None, None]
    for k, (wanted, field) in enumerate(
        ((position, 'position'), (velocity, 'velocity'), (effort, 'effort')), start=1
    ):
        if not wanted:
            continue
        values = getattr(msg, field)
        if len(values) != n:
            raise JointStateError(f'{field} has {len(values)} values, expected {n}')
        out[k] = _finite(values, field)
    return tuple(out)


def make_joint_state(
    names: Sequence[str],
    stamp: Time | int,
    position: Sequence[float] = (),
    velocity: Sequence[float] = (),
    effort: Sequence[float] = (),
) -> JointState:
    msg = JointState()
    msg.header.stamp = ns_to_stamp(stamp) if isinstance(stamp, int) else stamp
    msg.name = list(names)
    msg.position = [float(v) for v in position]
    msg.velocity = [float(v) for v in velocity]
    msg.effort = [float(v) for v in effort]
    return msg


class CommandInput:
    """
    Torques from ``joint_commands``; a malformed message is counted and reported (throttled).

    ``fallback`` is what a malformed command stands for: None (ignored) or a torque pair the
    caller applies instead (the simulator runs that sample with zero torque).
    """

    def __init__(
        self, node, names: Sequence[str], *, fallback: tuple[float, float] | None = None
    ) -> None:
        self.node, self.names, self.fallback = node, tuple(names), fallback
        self.rejected = 0

    def torques(self, msg: JointState) -> tuple[float, ...] | None:
        try:
            return parse_joint_state(msg, self.names, position=False, velocity=False, effort=True)[
                3
            ]
        except JointStateError as exc:
            self.rejected += 1
            then = '; ignored' if self.fallback is None else f'; {self.fallback} N m instead'
            self.node.get_logger().warning(
                f'rejected joint_commands ({self.rejected} so far): {exc}{then}',
                throttle_duration_sec=2.0,
            )
            return self.fallback
