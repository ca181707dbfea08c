"""
The simulator's lock-step bookkeeping (pure: no clock, no ROS; times are passed in).

One sample is published and its command awaited; only a command stamped with that sample is
applied.  A command for the sample applied last is the answer to a sample published again (a
repeat, already applied); any other stamp is stale.  While waiting, the sample is published again
after ``republish_timeout`` (something was lost on the way; everybody answers a repeat exactly as
the first time) and the run fails after ``command_timeout`` without the command.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ['APPLY', 'REPEAT', 'STALE', 'REPUBLISH', 'TIMED_OUT', 'Lockstep']

APPLY, REPEAT, STALE = 'apply', 'repeat', 'stale'
REPUBLISH, TIMED_OUT = 'republish', 'timed_out'


@dataclass
class Lockstep:
    command_timeout: float  # s without the awaited command: the run fails
    republish_timeout: float  # s without it: publish the sample again (0: never)
    waiting_for: int | None = None  # the stamp [ns] whose command is awaited
    last_applied: int | None = None
    stale: int = 0  # commands for a sample other than the one awaited
    repeated: int = 0  # answers to a sample published again, after the first answer
    republished: int = 0  # samples published again
    t_sent: float = 0.0  # when the awaited sample was last published
    t_waiting: float = 0.0  # since when it is awaited

    def published(self, stamp: int, now: float, *, again: bool = False) -> None:
        self.waiting_for = stamp
        self.t_sent = now
        if not again:
            self.t_waiting = now

    def on_command(self, stamp: int) -> str:
        """APPLY (the awaited sample: the plant steps), REPEAT or STALE (both ignored)."""
        if stamp == self.last_applied:
            self.repeated += 1
            return REPEAT
        if stamp != self.waiting_for:
            self.stale += 1
            return STALE
        self.waiting_for = None
        self.last_applied = stamp
        return APPLY

    def supervise(self, now: float) -> str | None:
        """TIMED_OUT, REPUBLISH (counted; the caller publishes ``waiting_for`` again) or None."""
        if self.waiting_for is None:
            return None
        if now - self.t_waiting > self.command_timeout:
            return TIMED_OUT
        if 0.0 < self.republish_timeout < now - self.t_sent:
            self.republished += 1
            return REPUBLISH
        return None
