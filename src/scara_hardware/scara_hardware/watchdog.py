"""
The command watchdog of the drives, real or simulated (pure: no clock, no I/O).

Time is counted in samples, and a command counts for the sample it answers (its header stamp is
that sample's), never for when it arrived: a command is fresh while the sample being run is at
most ``limit`` samples after the sample the command was for; without a fresh command the outputs
go to zero.  So a starved controller whose late answers keep arriving expires it.  The hardware
bridge counts board samples (:class:`~scara_hardware.safety.DriveSafety` latches a fault when it
expires and stops the arm); the real-time simulator counts its own samples from the stamps (it
runs the sample with zero torque).  Both use this one type.
"""

from __future__ import annotations

from collections import deque

__all__ = ['CommandWatchdog', 'RecentSamples']


class CommandWatchdog:
    """Freshness of the latest command, with the transitions a node reports once each."""

    def __init__(self, limit: float) -> None:
        self.limit = self._checked(limit)
        self.last_command: float | None = None  # the sample the latest command was for
        self.expired = False  # the state at the last check
        self.trips = 0  # checks that found no fresh command

    @staticmethod
    def _checked(limit: float) -> float:
        if not limit >= 1:
            raise ValueError(f'watchdog_samples must be >= 1, got {limit}')
        return limit

    def configure(self, limit: float) -> None:
        self.limit = self._checked(limit)

    @property
    def armed(self) -> bool:
        return self.last_command is not None

    def command(self, sample: float) -> None:
        """Record a command for ``sample`` (arms the watchdog); an older one changes nothing."""
        if self.last_command is None or sample > self.last_command:
            self.last_command = sample

    def disarm(self) -> None:
        self.last_command = None
        self.expired = False

    def fresh(self, sample: float) -> bool:
        return self.last_command is not None and sample - self.last_command <= self.limit

    def check(self, sample: float) -> str | None:
        """
        Check before running ``sample``: 'expired' or 'recovered' on a change, else None.

        An unarmed watchdog expires too (no command at all is no fresh command).
        """
        fresh = self.fresh(sample)
        if not fresh:
            self.trips += 1
        change = None
        if fresh == self.expired:
            change = 'recovered' if fresh else 'expired'
        self.expired = not fresh
        return change


class RecentSamples:
    """
    The newest samples' stamps [ns], numbered 1, 2, ...: a command's age from its stamp (pure).

    A command answers the sample whose stamp it carries (the project's sample-stamp pairing); its
    age is the number of samples seen since that one, whatever the stamps' spacing (jitter, a lost
    sample).  Only the newest ``keep`` samples are kept: older answers are too old anyway.
    """

    def __init__(self, keep: int) -> None:
        self.samples: deque[tuple[int, int]] = deque(maxlen=self._checked(keep))
        self.count = 0  # samples seen: the number of the newest

    @staticmethod
    def _checked(keep: int) -> int:
        if not keep >= 1:
            raise ValueError(f'at least one sample must be kept, got {keep}')
        return int(keep)

    def resize(self, keep: int) -> None:
        self.samples = deque(self.samples, maxlen=self._checked(keep))

    def add(self, stamp: int) -> int:
        """Record the next sample, stamped ``stamp`` [ns]; return its number."""
        self.count += 1
        self.samples.append((stamp, self.count))
        return self.count

    @property
    def newest_stamp(self) -> int | None:
        return self.samples[-1][0] if self.samples else None

    def age(self, stamp: int) -> int | None:
        """
        Return the age [samples] of an answer to the sample stamped ``stamp`` [ns].

        0: the newest sample; n: n samples have come since (a stamp between two samples' counts
        from the earlier one).  None when older than every sample kept (or none yet), -1 when
        stamped after the newest sample.
        """
        if not self.samples:
            return None
        if stamp > self.samples[-1][0]:
            return -1
        for sample_stamp, number in reversed(self.samples):
            if sample_stamp <= stamp:
                return self.count - number
        return None
