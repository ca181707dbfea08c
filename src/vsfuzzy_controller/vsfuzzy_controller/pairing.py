"""
What the controller node decides about its inputs, as pure classes (no rclpy, no clock).

* :class:`LockstepPairing`: joint_states and joint_reference of the same sample stamp make a pair.
  A stamp not after the last answered sample, or further ahead of it than the pairing window, is
  rejected (with a reason): no single message, and no sequence of bad messages, can stop the
  pairing of good samples.  A state of the sample answered last is a duplicate (a re-published
  sample): the node re-sends the same command, so lost messages cost a retry, not the run.
* :class:`ReferenceBuffer`: real time, the reference at a state's stamp (interpolated between the
  references around it, or the newest one when it is fresh enough).
* :class:`AccelerationMatcher`: with feedforward, a reference reaches the pairing only together
  with its acceleration (joint_reference_acceleration, the same stamp), in whichever order the two
  arrive; :class:`RecentByStamp` is its real-time counterpart.  With
  ``feedforward.interval: mean`` the partner is the sample's reference_interval instead (the same
  matcher), :class:`RecentByStamp` in real time; :func:`interval_nodes` checks one.
* :class:`InputGuard`: physical plausibility — positions beyond the joint limits plus a margin,
  speeds beyond a multiple of the speed limits, references outside the joint limits.
"""

from __future__ import annotations

from collections import deque, OrderedDict
from dataclasses import dataclass
import math
from typing import Any, Sequence

from scara_model import IntervalNodes

__all__ = [
    'InputRejected',
    'Pair',
    'LockstepPairing',
    'ReferenceBuffer',
    'AccelerationMatcher',
    'RecentByStamp',
    'InputGuard',
    'interval_nodes',
    'MAX_INTERVAL_NODES',
    'DUPLICATE',
]


class InputRejected(ValueError):
    """An input message that must not reach the law; the message says why."""


DUPLICATE = 'duplicate'


@dataclass(frozen=True)
class Pair:
    stamp: int  # ns, the sample
    state: Any
    reference: Any


class LockstepPairing:
    """
    Pairs by exact stamp within ``window`` samples ahead of the last answered sample.

    A message outside that window is rejected (the caller counts it) but kept in a small
    quarantine: if its partner arrives too, the pair is real evidence that the anchor itself was
    wrong (a bogus pair answered before the run began, say), so the pairing re-anchors on it.  A
    lone bad message therefore never pairs, and no bad message can wedge the good stream.
    """

    QUARANTINE = 16

    def __init__(self, window: int, ns_per_sample: int) -> None:
        if window < 1 or ns_per_sample < 1:
            raise ValueError('window and ns_per_sample must be >= 1')
        self.window = window
        self.ns_per_sample = ns_per_sample
        self.last_answered: int | None = None
        self.states: OrderedDict[int, Any] = OrderedDict()
        self.references: OrderedDict[int, Any] = OrderedDict()
        self._quarantine: dict[str, OrderedDict[int, Any]] = {
            'states': OrderedDict(),
            'references': OrderedDict(),
        }
        self.dropped = 0  # unpaired entries pushed out of the window
        self.reanchors = 0

    def _outside(self, stamp: int, kind: str) -> str:
        last = self.last_answered
        if last is None:
            return ''
        if stamp <= last:
            return f'{kind} stamp {stamp} ns is not after the last answered sample ({last} ns)'
        if stamp > last + self.window * self.ns_per_sample:
            return (
                f'{kind} stamp {stamp} ns is more than the pairing window ({self.window} samples) '
                f'ahead of the last answered sample ({last} ns)'
            )
        return ''

    def add_state(self, stamp: int, state: Any) -> Pair | str | None:
        """
        Return a pair to answer, :data:`DUPLICATE` or None (waiting).

        :data:`DUPLICATE`: the last answered sample again.  InputRejected for a stamp outside the
        window.
        """
        if stamp == self.last_answered:
            return DUPLICATE
        return self._add(stamp, state, 'states', 'references', 'joint_states')

    def add_reference(self, stamp: int, reference: Any) -> Pair | None:
        if stamp == self.last_answered:
            return None  # a re-published reference of the answered sample
        return self._add(stamp, reference, 'references', 'states', 'joint_reference')

    def _add(self, stamp: int, item: Any, mine_name: str, other_name: str, kind: str):
        why = self._outside(stamp, kind)
        if why:
            quarantine = self._quarantine[mine_name]
            partner = self._quarantine[other_name].pop(stamp, None)
            if partner is None:
                quarantine[stamp] = item
                while len(quarantine) > self.QUARANTINE:
                    quarantine.popitem(last=False)
                raise InputRejected(why)
            self.reanchors += 1
            return self._paired(stamp, item, partner, mine_name == 'states')
        mine, other = getattr(self, mine_name), getattr(self, other_name)
        partner = other.pop(stamp, None)
        if partner is None:
            mine[stamp] = item
            while len(mine) > self.window:
                mine.popitem(last=False)
                self.dropped += 1
            return None
        return self._paired(stamp, item, partner, mine_name == 'states')

    def _paired(self, stamp: int, item: Any, partner: Any, state_first: bool) -> Pair:
        self.last_answered = stamp
        top = stamp + self.window * self.ns_per_sample
        for name in ('states', 'references'):
            pending, quarantine = getattr(self, name), self._quarantine[name]
            # Pending entries now outside the window wait in quarantine: after a re-anchor on a
            # bogus pair the good partner of one of them proves the anchor wrong.
            inside = [s for s in quarantine if stamp < s <= top]
            for s in [s for s in pending if s <= stamp or s > top]:
                quarantine[s] = pending.pop(s)
            for s in inside:  # and quarantined ones now inside it pair again
                pending[s] = quarantine.pop(s)
            quarantine.pop(stamp, None)
            while len(quarantine) > self.QUARANTINE:
                quarantine.popitem(last=False)
        return Pair(stamp, item, partner) if state_first else Pair(stamp, partner, item)


class ReferenceBuffer:
    """Real time: recent references (stamp ascending) and the reference at a given stamp."""

    def __init__(self, size: int = 400) -> None:
        self.refs: deque[tuple[tuple, tuple, int]] = deque(maxlen=size)

    @property
    def newest(self):
        return self.refs[-1] if self.refs else None

    def add(self, stamp: int, position: tuple, velocity: tuple) -> None:
        if self.refs and stamp <= self.refs[-1][2]:
            raise InputRejected(f'joint_reference stamp {stamp} ns is not after the newest one')
        self.refs.append((position, velocity, stamp))

    def clear(self) -> None:
        self.refs.clear()

    def at(self, stamp: int, max_age: float, interpolate: bool):
        """
        (position, velocity, stamp) at ``stamp``, or None when no reference is fresh enough.

        Interpolated linearly between the two around it; the newest one if the state is later than
        all of them but within ``max_age`` [s].
        """
        refs = self.refs
        if not refs:
            return None
        newest = refs[-1]
        if stamp >= newest[2]:
            return newest if (stamp - newest[2]) * 1e-9 <= max_age else None
        if not interpolate or stamp <= refs[0][2]:
            older = [r for r in refs if r[2] <= stamp]
            return older[-1] if older else refs[0]
        hi = len(refs) - 1
        while refs[hi - 1][2] > stamp:
            hi -= 1
        a, b = refs[hi - 1], refs[hi]
        w = (stamp - a[2]) / (b[2] - a[2])
        return (
            tuple(x + w * (y - x) for x, y in zip(a[0], b[0])),
            tuple(x + w * (y - x) for x, y in zip(a[1], b[1])),
            stamp,
        )


class AccelerationMatcher:
    """
    Joins a reference and its acceleration by stamp; each side waits (at most ``window``).

    ``reference(stamp, ref)`` and ``acceleration(stamp, acc)`` return ``(*ref, acc)`` once both
    are there, else None.
    """

    def __init__(self, window: int) -> None:
        self.window = window
        self.references: OrderedDict[int, tuple] = OrderedDict()
        self.accelerations: OrderedDict[int, tuple] = OrderedDict()
        self.dropped = 0

    def _join(self, stamp: int, item, mine: OrderedDict, other: OrderedDict):
        partner = other.pop(stamp, None)
        if partner is not None:
            return partner, item
        mine[stamp] = item
        while len(mine) > self.window:
            mine.popitem(last=False)
            self.dropped += 1
        return None

    def reference(self, stamp: int, ref: tuple):
        joined = self._join(stamp, ref, self.references, self.accelerations)
        return None if joined is None else (*ref, joined[0])

    def acceleration(self, stamp: int, acc: tuple):
        joined = self._join(stamp, acc, self.accelerations, self.references)
        return None if joined is None else (*joined[0], acc)


class RecentByStamp:
    """
    Real time: what the planner sent with each reference (its acceleration, its hold interval).

    ``at(stamp)`` is the newest item at or before ``stamp``; with ``within_ns`` only one less
    than that before it (an older one belongs to another sample).
    """

    def __init__(self, size: int = 400) -> None:
        self.items: OrderedDict[int, object] = OrderedDict()
        self.size = size

    def add(self, stamp: int, item) -> None:
        self.items[stamp] = item
        while len(self.items) > self.size:
            self.items.popitem(last=False)

    def at(self, stamp: int, within_ns: int | None = None):
        newest = max((s for s in self.items if s <= stamp), default=None)
        if newest is None or (within_ns is not None and stamp - newest >= within_ns):
            return None
        return self.items[newest]


# Nodes in one reference_interval at most (3 Gauss points on each of a few pieces: a handful).
MAX_INTERVAL_NODES = 64
# |desired acceleration| beyond which a reference input is refused [rad/s^2] (the motors reach a
# few hundred at their torque limits).
MAX_ACCELERATION = 1e5


def interval_nodes(
    names: Sequence[str],
    duration: float,
    time: Sequence[float],
    weight: Sequence[float],
    position: Sequence[float],
    velocity: Sequence[float],
    acceleration: Sequence[float],
    *,
    joint_names: Sequence[str],
    sample_time: float,
    guard: 'InputGuard',
) -> IntervalNodes:
    """
    Return a reference_interval's nodes, or raise InputRejected saying what is wrong with it.

    Refused: other joint names, sizes that do not match (m nodes, node-major m x 2 values), a
    duration that is not the sample time, a non-finite value, a node time outside [0, T],
    negative weights or weights not summing to 1, accelerations beyond ``MAX_ACCELERATION``, and
    positions / velocities the guard refuses for a reference.
    """
    if list(names) != list(joint_names):
        raise InputRejected(
            f'reference_interval: joints {list(names)}, expected {list(joint_names)}'
        )
    m, n = len(weight), len(joint_names)
    if not 1 <= m <= MAX_INTERVAL_NODES or len(time) != m:
        raise InputRejected(
            f'reference_interval: {m} weights and {len(time)} times, expected the same number '
            f'between 1 and {MAX_INTERVAL_NODES}'
        )
    arrays = (('position', position), ('velocity', velocity), ('acceleration', acceleration))
    for what, values in arrays:
        if len(values) != m * n:
            raise InputRejected(
                f'reference_interval: {len(values)} {what} values, expected {m} nodes x {n} joints'
            )
    flat = (duration, *time, *weight, *position, *velocity, *acceleration)
    if not all(math.isfinite(v) for v in flat):
        raise InputRejected('reference_interval: a non-finite value')
    if abs(duration - sample_time) > 1e-6 * sample_time:
        raise InputRejected(
            f'reference_interval: duration {duration:.9g} s is not the sample time '
            f'{sample_time:g} s'
        )
    if not all(-1e-12 <= t <= duration + 1e-12 for t in time):
        raise InputRejected(f'reference_interval: a node time outside [0, {duration:g}] s')
    if min(weight) < 0.0 or abs(math.fsum(weight) - 1.0) > 1e-9:
        raise InputRejected(
            f'reference_interval: weights must be >= 0 and sum to 1, sum {math.fsum(weight):.12g}'
        )
    if max(abs(a) for a in acceleration) >= MAX_ACCELERATION:
        raise InputRejected(
            f'reference_interval: an acceleration beyond {MAX_ACCELERATION:g} rad/s^2'
        )
    nodes = IntervalNodes(
        tuple(time),
        tuple(weight),
        tuple((position[i * n], position[i * n + 1]) for i in range(m)),
        tuple((velocity[i * n], velocity[i * n + 1]) for i in range(m)),
        tuple((acceleration[i * n], acceleration[i * n + 1]) for i in range(m)),
    )
    for p, v in zip(nodes.position, nodes.velocity):
        guard.check_reference(p, v)
    return nodes


class InputGuard:
    """Rejects inputs no arm can produce: they are faults of a sensor, a peer or a person."""

    def __init__(
        self,
        position_limits: Sequence[tuple[float, float]],
        speed_limits: Sequence[float],
        *,
        position_margin: float = 0.5,
        speed_factor: float = 2.0,
    ) -> None:
        if not (position_margin >= 0.0 and speed_factor >= 1.0):
            raise ValueError('position_margin must be >= 0 and speed_factor >= 1')
        self.position_limits = tuple(tuple(p) for p in position_limits)
        self.speed_limits = tuple(speed_limits)
        self.position_margin = position_margin
        self.speed_factor = speed_factor

    def _check(self, what: str, position, velocity, margin: float) -> None:
        for j, ((lo, hi), vmax) in enumerate(zip(self.position_limits, self.speed_limits)):
            p, v = position[j], velocity[j]
            if not (math.isfinite(p) and math.isfinite(v)):
                raise InputRejected(f'{what}: joint {j} holds a non-finite value')
            if not lo - margin <= p <= hi + margin:
                raise InputRejected(
                    f'{what}: joint {j} at {p:.6g} rad is outside its limits '
                    f'[{lo:.4g}, {hi:.4g}] rad' + (f' + {margin:g} rad' if margin else '')
                )
            if abs(v) > self.speed_factor * vmax:
                raise InputRejected(
                    f'{what}: joint {j} at {v:.6g} rad/s is beyond {self.speed_factor:g} x '
                    f'its speed limit ({vmax:.4g} rad/s)'
                )

    def check_state(self, position, velocity) -> None:
        self._check('joint_states', position, velocity, self.position_margin)

    def check_reference(self, position, velocity) -> None:
        self._check('joint_reference', position, velocity, 0.0)
