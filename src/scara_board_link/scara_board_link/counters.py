"""Quadrature counters to joint angles: 32-bit wrap-around, direction sign, offset (pure)."""

from __future__ import annotations

import math

__all__ = ['BoardClock', 'CounterUnwrapper', 'counts_to_u32']

_WRAP = 1 << 32
_HALF = 1 << 31


def counts_to_u32(counts: int) -> int:
    """Return what a 32-bit hardware counter holds for a signed count."""
    return counts % _WRAP


class CounterUnwrapper:
    """
    Turns successive raw u32 counter readings into a continuous angle.

    Between two readings the counter may move less than half its range (2^31 counts: thousands of
    revolutions at 5 ms), so the shortest signed difference is the motion.
    """

    def __init__(self, counts_per_rev: int, sign: int = 1, offset: float = 0.0) -> None:
        if counts_per_rev <= 0 or sign not in (1, -1):
            raise ValueError('counts_per_rev must be > 0 and sign +1 or -1')
        self.radians_per_count = 2.0 * math.pi / counts_per_rev
        self.sign = sign
        self.offset = offset
        self._last: int | None = None
        self.total = 0  # accumulated signed counts since the first reading

    def reset(self) -> None:
        """Forget the history (after a reconnect the board's counter may have restarted)."""
        self._last = None
        self.total = 0

    def update(self, raw: int) -> float:
        """Return the angle [rad] for a raw counter reading."""
        raw &= _WRAP - 1
        if self._last is None:
            self.total = raw - _WRAP if raw >= _HALF else raw
        else:
            self.total += ((raw - self._last + _HALF) % _WRAP) - _HALF
        self._last = raw
        return self.sign * self.total * self.radians_per_count + self.offset

    def velocity(self, counts_per_second: int) -> float:
        return self.sign * counts_per_second * self.radians_per_count


class BoardClock:
    """
    The board's u32 microsecond clock mapped onto the PC's clock [ns].

    The first status after a (re)connection fixes the offset; a status that would then seem to
    arrive before it was sent (the first one was delayed) moves the offset back.  Stamping
    joint_states with board time keeps the sample intervals exact (5 ms, or 10 ms after a lost
    frame) instead of carrying the PC's receive jitter into the controller's differences.
    """

    def __init__(self) -> None:
        self._unwrap = CounterUnwrapper(1)  # reused for the 32-bit wrap only
        self.offset_ns: int | None = None

    def reset(self) -> None:
        self._unwrap.reset()
        self.offset_ns = None

    def stamp_ns(self, board_us: int, now_ns: int) -> int:
        board_ns = self._unwrap_us(board_us) * 1000
        if self.offset_ns is None or board_ns + self.offset_ns > now_ns:
            self.offset_ns = now_ns - board_ns
        return board_ns + self.offset_ns

    def _unwrap_us(self, board_us: int) -> int:
        self._unwrap.update(board_us)
        return self._unwrap.total
