"""
The drive's safety rules as one pure class (no clock, no I/O, no logging): what the outputs may do.

The hardware bridge feeds it events (enable requests, e-stop, commands, board samples, link state)
and asks :attr:`DriveSafety.output_mode` before it sends anything; everything it decides is
returned as a value, so each rule is tested sample by sample without processes.

Rules:
* the outputs start disabled; ``enable`` is refused while an e-stop or a fault is latched, without
  a link, or without an authenticated link (unless that was explicitly allowed);
* ``estop`` latches until ``reset``; ``reset`` clears e-stop and faults but never enables;
* a command is judged by the stamp of the sample it answers (joint_commands' header stamp is the
  joint_states stamp it answers): one more than ``command_age_samples`` samples old, or stamped
  after the newest sample, is refused and counts as missing;
* command watchdog: armed at ``enable`` (as if a command had answered the sample of the enable:
  a controller that never answers fresh trips it before the path has gone anywhere); then more
  than ``watchdog_samples`` samples since the sample the newest fresh command answered latch a
  fault —
  it counts samples (board STATUS frames, SYNC cycles), never commands received, so a starved
  controller whose late answers keep arriving trips it;
* a position outside [lower, upper] or a speed above its limit latches a fault;
* losing the link while enabled latches a fault; losing it always disables;
* a stop while the arm moves is a controlled stop (IEC 60204-1 stop category 1, below), any other
  stop removes power at once (category 0).
Faults are latched by kind (position_limit, speed_limit, watchdog, link_lost, board, internal;
with CiA 402 drives also drive — an EMCY frame, a drive in FAULT or reset, a state not reached —,
heartbeat — a drive gone silent or out of NMT OPERATIONAL — and can_bus — a transmit error,
another master or SYNC producer, two devices with one node id): a count and the first message
of each, so a storm of one fault stays one entry.

Output modes (:attr:`DriveSafety.output_mode`, what a backend does on every sample):

* ``'torque'``: enabled, linked, nothing latched: the controller's torque goes out.
* ``'brake'``: a controlled stop (category 1).  It begins when a fault or an e-stop latches, or the
  outputs are disabled, while the outputs were in ``'torque'`` and a joint moves faster than
  ``standstill_speed``.  The outputs stay powered and decelerate every joint towards standstill
  with a bounded torque (the board link: :class:`~scara_hardware.drive.BrakeLaw`, a deceleration
  limited per joint and within the motors' torque limits, from the latest measured velocity;
  CiA 402 drives: their own quick stop, 0x6085).  It ends in ``'off'`` on the first sample with
  every joint at or below ``standstill_speed``, or after ``brake_samples`` samples whatever the
  speed (counted as a brake timeout: the stop is then category 0).  Commands are ignored meanwhile;
  a reset does not end it; a successful ``enable`` does (the controller takes the arm back).
* ``'off'``: 0 V and the drives disabled (category 0: power removed).

Category 0 whatever the speed: the faults that make braking impossible — ``link_lost`` (nothing
reaches the board), ``board`` (the board's own watchdog holds 0 V), ``heartbeat`` (a drive gone
silent) and ``internal`` (the bridge cannot trust its own computation) — and any stop without a
link.  The board's own watchdog (it holds 0 V after 20 samples without a COMMAND) is category 0 by
nature: while the bridge brakes it sends a COMMAND every sample, so that watchdog stays quiet.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
import math
from typing import Sequence

from .watchdog import CommandWatchdog, RecentSamples

__all__ = [
    'BRAKE',
    'CATEGORY_0_FAULTS',
    'DriveLimits',
    'DriveSafety',
    'Fault',
    'FAULT_KINDS',
    'OFF',
    'OUTPUT_MODES',
    'TORQUE',
]

FAULT_KINDS = (
    'position_limit',
    'speed_limit',
    'watchdog',
    'link_lost',
    'board',
    'internal',
    'drive',
    'heartbeat',
    'can_bus',
)
OUTPUT_MODES = ('torque', 'brake', 'off')
TORQUE, BRAKE, OFF = OUTPUT_MODES
CATEGORY_0_FAULTS = frozenset({'link_lost', 'board', 'heartbeat', 'internal'})


@dataclass(frozen=True)
class DriveLimits:
    position_lower: tuple[float, float]  # rad
    position_upper: tuple[float, float]  # rad
    speed: tuple[float, float]  # rad/s
    watchdog_samples: int
    command_age_samples: int = 2  # samples: an older command is missing
    standstill_speed: float = 0.05  # rad/s: below it on every joint a controlled stop ends
    brake_samples: int = 60  # samples: a controlled stop ends after this many whatever the speed

    def __post_init__(self) -> None:
        for lo, hi in zip(self.position_lower, self.position_upper):
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ValueError('each lower position limit must be below its upper limit')
        if not all(math.isfinite(s) and s > 0.0 for s in self.speed):
            raise ValueError('speed limits must be finite and > 0')
        if self.watchdog_samples < 1:
            raise ValueError('watchdog_samples must be >= 1')
        if self.command_age_samples < 0:
            raise ValueError('command_age_samples must be >= 0')
        if not (math.isfinite(self.standstill_speed) and self.standstill_speed > 0.0):
            raise ValueError('standstill_speed must be finite and > 0')
        if self.brake_samples < 1:
            raise ValueError('brake_samples must be >= 1')

    def violations(self, position: Sequence[float], names: Sequence[str]) -> list[str]:
        """Why ``position`` is outside these limits (empty when inside)."""
        return [
            f'{names[j]} at {position[j]:.4f} rad is outside [{self.position_lower[j]:.4f}, '
            f'{self.position_upper[j]:.4f}] rad'
            for j in range(len(position))
            if not self.position_lower[j] <= position[j] <= self.position_upper[j]
        ]


@dataclass
class Fault:
    kind: str
    first: str  # the first message of this kind
    count: int = 1


class DriveSafety:
    def __init__(
        self,
        limits: DriveLimits,
        names: Sequence[str],
        *,
        authenticated: bool = True,
        unauthenticated_reason: str = '',
    ) -> None:
        self.limits = limits
        self.names = tuple(names)
        self.authenticated = authenticated
        self.unauthenticated_reason = unauthenticated_reason
        self.enabled = False
        self.estop = False
        self.connected = False
        self.samples = 0  # board samples seen; the n-th sample is sample n
        self.watchdog = CommandWatchdog(limits.watchdog_samples)
        self.faults: dict[str, Fault] = {}
        self.totals: Counter[str] = Counter()  # every latch since start, by kind (not reset)
        self.last_position: tuple[float, ...] | None = None
        self.last_velocity: tuple[float, ...] | None = None
        # The newest samples' stamps: a command's age comes from its stamp.
        self.recent = RecentSamples(limits.command_age_samples + 1)
        self.stale_commands = 0  # refused: older than command_age_samples
        self.early_commands = 0  # refused: stamped after the newest sample
        self.braking = False  # a controlled stop is under way
        self.brake_samples = 0  # samples of the current (or last) controlled stop
        self.brakes = 0  # controlled stops begun
        self.brake_timeouts = 0  # controlled stops ended by brake_samples, not standstill
        self.stop_stamp: int | None = None  # ns: the newest sample when 'torque' last ended

    # ---- configuration ----------------------------------------------------------------------
    def check_limits(self, limits: DriveLimits) -> None:
        """Raise ValueError when new limits would be violated by the arm where it is now."""
        if self.last_position is not None:
            bad = limits.violations(self.last_position, self.names)
            if bad:
                raise ValueError('the arm is outside the new limits: ' + '; '.join(bad))

    def configure(self, limits: DriveLimits) -> None:
        self.check_limits(limits)
        self.limits = limits
        self.watchdog.configure(limits.watchdog_samples)
        self.recent.resize(limits.command_age_samples + 1)

    # ---- state ------------------------------------------------------------------------------
    @property
    def output_allowed(self) -> bool:
        """Return whether the controller's torque may go out (``output_mode == 'torque'``)."""
        return self.enabled and self.connected and not self.estop and not self.faults

    @property
    def output_mode(self) -> str:
        """Return what the outputs do now: ``'torque'``, ``'brake'`` or ``'off'`` (see above)."""
        if self.output_allowed:
            return TORQUE
        return BRAKE if self.braking and self.connected else OFF

    def latch(self, kind: str, message: str) -> bool:
        """Latch a fault of ``kind``; True when it is new (the caller logs it once)."""
        if kind not in FAULT_KINDS:
            raise ValueError(f'unknown fault kind {kind}')
        was = self.output_mode
        self.enabled = False
        self.totals[kind] += 1
        self._stopped(was, cancel=kind in CATEGORY_0_FAULTS)
        fault = self.faults.get(kind)
        if fault is None:
            self.faults[kind] = Fault(kind, message)
            return True
        fault.count += 1
        return False

    def moving(self) -> bool:
        """Return whether the latest sample has a joint faster than ``standstill_speed``."""
        v = self.last_velocity
        return v is not None and any(abs(w) > self.limits.standstill_speed for w in v)

    def _stopped(self, was: str, *, cancel: bool = False) -> None:
        """Decide the stop after the outputs lost 'torque': brake (category 1) or off (0)."""
        if was == TORQUE and self.recent.newest_stamp is not None:
            self.stop_stamp = self.recent.newest_stamp
        if cancel or not self.connected:
            self.braking = False
        elif was == TORQUE and self.moving():
            self.braking = True
            self.brake_samples = 0
            self.brakes += 1

    def figures(self) -> dict:
        """Return the state and the counts the bridge's diagnostics report."""
        return {
            'connected': self.connected,
            'enabled': self.enabled,
            'estop': self.estop,
            'authenticated': self.authenticated,
            'output_mode': self.output_mode,
            'faults': self.fault_text(),
            **{f'trips_{k}': v for k, v in sorted(self.totals.items())},
            'watchdog_trips': self.totals['watchdog'],
            'stale_commands': self.stale_commands,
            'early_commands': self.early_commands,
            'brakes': self.brakes,
            'brake_samples': self.brake_samples,
            'brake_timeouts': self.brake_timeouts,
            'stop_stamp_ns': self.stop_stamp if self.stop_stamp is not None else '',
        }

    def summary(self) -> tuple[str, str]:
        """Return (level, message) of the drives' state: level 'error', 'warn' or 'ok'."""
        braking = ', braking' if self.output_mode == BRAKE else ''
        if self.faults or self.estop:
            return 'error', 'fault' + braking
        if not self.authenticated:
            return 'error', 'not authenticated'
        if not self.connected:
            return 'warn', 'link lost'
        return 'ok', ('enabled' if self.enabled else 'disabled') + braking

    def fault_text(self) -> str:
        return '; '.join(f'{f.kind} x{f.count}: {f.first}' for f in self.faults.values())

    # ---- events -----------------------------------------------------------------------------
    def request_enable(self, on: bool) -> tuple[bool, str]:
        if not on:
            was = self.output_mode
            self.enabled = False
            self._stopped(was)
            if self.output_mode == BRAKE:
                return True, 'outputs disabled: braking to standstill, then 0 V'
            return True, 'outputs disabled (0 V)'
        blockers = (['emergency stop latched'] if self.estop else []) + [
            f'{f.kind} fault ({f.first})' for f in self.faults.values()
        ]
        if not self.connected:
            blockers.append('no link to the drives')
        if not self.authenticated:
            blockers.append('the link is not authenticated: ' + self.unauthenticated_reason)
        if blockers:
            return False, 'cannot enable: ' + '; '.join(blockers) + (
                ' (call ~/reset first)' if self.estop or self.faults else ''
            )
        self.enabled = True
        self.braking = False  # the controller takes the arm back
        self.watchdog.disarm()
        self.watchdog.command(self.samples)  # armed from the enable on
        return True, (
            f'outputs enabled (a fresh command is due within {self.limits.watchdog_samples} '
            'samples)'
        )

    def request_estop(self) -> bool:
        """Return True when this latched a new e-stop."""
        new = not self.estop
        was = self.output_mode
        self.estop = True
        self.enabled = False
        self._stopped(was)
        return new

    def reset(self) -> str:
        cleared = (['emergency stop'] if self.estop else []) + [
            f.kind for f in self.faults.values()
        ]
        self.estop = False
        self.faults = {}
        return (
            'cleared: ' + '; '.join(cleared) if cleared else 'nothing latched'
        ) + '; outputs stay disabled until ~/enable'

    def command_age(self, stamp: int) -> int | None:
        """
        Return the age [samples] of a command answering the sample stamped ``stamp`` [ns].

        See :meth:`RecentSamples.age <scara_hardware.watchdog.RecentSamples.age>`: None when older
        than ``command_age_samples`` (or before any sample), -1 when after the newest sample.
        """
        return self.recent.age(stamp)

    def on_command(self, stamp: int) -> bool:
        """
        Judge a command by the stamp [ns] of the sample it answers; True when it is fresh.

        A fresh command feeds the watchdog (from the sample it answers) and may go out; a stale
        one (older than ``command_age_samples``) or an early one is counted and is missing.  A
        missing one still arms an unarmed watchdog, as if it had been just too old: a controller
        whose every answer is late is a controller, and trips it.
        """
        age = self.command_age(stamp)
        fresh = age is not None and 0 <= age <= self.limits.command_age_samples
        if not fresh:
            if age is not None and age < 0:
                self.early_commands += 1
            else:
                self.stale_commands += 1
            if not self.watchdog.armed:
                self.watchdog.command(self.samples - self.limits.command_age_samples - 1)
            return False
        self.watchdog.command(self.samples - age)
        return True

    def link_up(self) -> None:
        self.connected = True

    def link_lost(self, why: str) -> bool:
        """Disable; True when a fault was latched (the link went while enabled)."""
        was_enabled = self.enabled
        self.connected = False
        self.enabled = False
        self.braking = False  # nothing reaches the board: category 0
        return was_enabled and self.latch('link_lost', f'link lost while enabled ({why})')

    def _brake_progress(self) -> None:
        """Advance a controlled stop by one sample: it ends at standstill or at its bound."""
        if not self.braking:
            return
        self.brake_samples += 1
        if not self.moving():
            self.braking = False
        elif self.brake_samples >= self.limits.brake_samples:
            self.braking = False
            self.brake_timeouts += 1

    def on_sample(
        self, position: Sequence[float], velocity: Sequence[float], stamp: int
    ) -> list[str]:
        """
        Take a board sample (stamp [ns]): limits, the watchdog, the stop under way.

        Returns the kinds newly latched.
        """
        self.last_position = tuple(position)
        self.last_velocity = tuple(velocity)
        self.samples = self.recent.add(stamp)
        self._brake_progress()
        new = []
        for j, name in enumerate(self.names):
            if not self.limits.position_lower[j] <= position[j] <= self.limits.position_upper[j]:
                if self.latch(
                    'position_limit',
                    f'{name} at {position[j]:.4f} rad is outside its position limits',
                ):
                    new.append('position_limit')
            if abs(velocity[j]) > self.limits.speed[j]:
                if self.latch(
                    'speed_limit', f'{name} at {velocity[j]:.2f} rad/s is above its speed limit'
                ):
                    new.append('speed_limit')
        if self.enabled and self.watchdog.armed and not self.watchdog.fresh(self.samples):
            if self.latch('watchdog', self._watchdog_text()):
                new.append('watchdog')
        return new

    def _watchdog_text(self) -> str:
        return (
            f'command watchdog: no fresh joint_commands (at most '
            f'{self.limits.command_age_samples} samples old) for '
            f'{self.limits.watchdog_samples} samples'
        )
