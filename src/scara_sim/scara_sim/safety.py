"""
The drive's safety rules as one pure class (no clock, no I/O, no logging): what the outputs may do.

The hardware bridge feeds it events (enable requests, e-stop, commands, board samples, link state)
and asks :attr:`DriveSafety.output_allowed` before it sends any torque; everything it decides is
returned as a value, so each rule is tested sample by sample without processes.

Rules:
* the outputs start disabled; ``enable`` is refused while an e-stop or a fault is latched, without
  a link, or without an authenticated link (unless that was explicitly allowed);
* ``estop`` latches until ``reset``; ``reset`` clears e-stop and faults but never enables;
* command watchdog: after ``enable`` it arms with the first command; then more than
  ``watchdog_samples`` board samples without a command latch a fault;
* a position outside [lower, upper] or a speed above its limit latches a fault;
* losing the link while enabled latches a fault; losing it always disables.
Faults are latched by kind (position_limit, speed_limit, watchdog, link_lost, board, internal;
with CiA 402 drives also drive — an EMCY frame, a drive in FAULT or reset, a state not reached —,
heartbeat — a drive gone silent or out of NMT OPERATIONAL — and can_bus — a transmit error,
another master or SYNC producer, two devices with one node id): a count and the first message
of each, so a storm of one fault stays one entry.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
import math
from typing import Sequence

from .watchdog import CommandWatchdog

__all__ = ['DriveLimits', 'DriveSafety', 'Fault', 'FAULT_KINDS']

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


@dataclass(frozen=True)
class DriveLimits:
    position_lower: tuple[float, float]  # rad
    position_upper: tuple[float, float]  # rad
    speed: tuple[float, float]  # rad/s
    watchdog_samples: int

    def __post_init__(self) -> None:
        for lo, hi in zip(self.position_lower, self.position_upper):
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ValueError('each lower position limit must be below its upper limit')
        if not all(math.isfinite(s) and s > 0.0 for s in self.speed):
            raise ValueError('speed limits must be finite and > 0')
        if self.watchdog_samples < 1:
            raise ValueError('watchdog_samples must be >= 1')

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
        self.samples = 0  # board samples seen
        self.watchdog = CommandWatchdog(limits.watchdog_samples)
        self.faults: dict[str, Fault] = {}
        self.totals: Counter[str] = Counter()  # every latch since start, by kind (not reset)
        self.last_position: tuple[float, ...] | None = None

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

    # ---- state ------------------------------------------------------------------------------
    @property
    def output_allowed(self) -> bool:
        return self.enabled and self.connected and not self.estop and not self.faults

    def latch(self, kind: str, message: str) -> bool:
        """Latch a fault of ``kind``; True when it is new (the caller logs it once)."""
        if kind not in FAULT_KINDS:
            raise ValueError(f'unknown fault kind {kind}')
        self.enabled = False
        self.totals[kind] += 1
        fault = self.faults.get(kind)
        if fault is None:
            self.faults[kind] = Fault(kind, message)
            return True
        fault.count += 1
        return False

    def figures(self) -> dict:
        """Return the state and the counts the bridge's diagnostics report."""
        return {
            'connected': self.connected,
            'enabled': self.enabled,
            'estop': self.estop,
            'authenticated': self.authenticated,
            'faults': self.fault_text(),
            **{f'trips_{k}': v for k, v in sorted(self.totals.items())},
            'watchdog_trips': self.totals['watchdog'],
        }

    def summary(self) -> tuple[str, str]:
        """Return (level, message) of the drives' state: level 'error', 'warn' or 'ok'."""
        if self.faults or self.estop:
            return 'error', 'fault'
        if not self.authenticated:
            return 'error', 'not authenticated'
        if not self.connected:
            return 'warn', 'link lost'
        return 'ok', 'enabled' if self.enabled else 'disabled'

    def fault_text(self) -> str:
        return '; '.join(f'{f.kind} x{f.count}: {f.first}' for f in self.faults.values())

    # ---- events -----------------------------------------------------------------------------
    def request_enable(self, on: bool) -> tuple[bool, str]:
        if not on:
            self.enabled = False
            return True, 'outputs disabled (0 V)'
        blockers = (['emergency stop latched'] if self.estop else []) + [
            f'{f.kind} fault ({f.first})' for f in self.faults.values()
        ]
        if not self.connected:
            blockers.append('no link to the board')
        if not self.authenticated:
            blockers.append('the link is not authenticated: ' + self.unauthenticated_reason)
        if blockers:
            return False, 'cannot enable: ' + '; '.join(blockers) + (
                ' (call ~/reset first)' if self.estop or self.faults else ''
            )
        self.enabled = True
        self.watchdog.disarm()  # it arms with the first command from now on
        return True, 'outputs enabled (the command watchdog arms with the first command)'

    def request_estop(self) -> bool:
        """Return True when this latched a new e-stop."""
        new = not self.estop
        self.estop = True
        self.enabled = False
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

    def on_command(self) -> None:
        self.watchdog.command(self.samples)

    def link_up(self) -> None:
        self.connected = True

    def link_lost(self, why: str) -> bool:
        """Disable; True when a fault was latched (the link went while enabled)."""
        was_enabled = self.enabled
        self.connected = False
        self.enabled = False
        return was_enabled and self.latch('link_lost', f'link lost while enabled ({why})')

    def on_sample(self, position: Sequence[float], velocity: Sequence[float]) -> list[str]:
        """Return a board sample: limits and the watchdog.  Returns the kinds newly latched."""
        self.last_position = tuple(position)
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
        self.samples += 1
        if self.enabled and self.watchdog.armed and not self.watchdog.fresh(self.samples):
            if self.latch(
                'watchdog',
                f'command watchdog: no joint_commands for {self.limits.watchdog_samples} samples',
            ):
                new.append('watchdog')
        return new
