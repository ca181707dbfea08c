"""
The CiA 402 drive's own behaviour, strict to the standard (pure: no bus, no clock).

What a drive decides from its controlword and its monitoring, as the emulator plays it; the time
is always an argument, never read here.

* :class:`PowerStateMachine` — the power drive system's state machine (CiA 402 / IEC 61800-7-201
  §6.2, "PDS FSA"): states, the device control commands decoded from controlword bits 0-3 and 7,
  transitions 1-16, and the statusword bits 0-6, 7 (warning), 9 (remote), 10 (target reached:
  standstill after a quick stop), 11 (internal limit active), 12 (cst: the drive follows the
  target).  Fault reset (transition 15) is the rising edge of bit 7 from one APPLIED controlword
  to the next: what a drive that latches RPDOs at SYNC sees, not every frame on the bus.
* :class:`QuickStopRamp` — the quick stop function of 0x605A: the drive's own velocity loop
  brakes the joint along a deceleration ramp (0x6084 or 0x6085) to standstill, its torque bounded
  by the max torque 0x6072.
* :class:`HeartbeatConsumer` — CiA 301 §7.2.8.3.2.4, object 0x1016: each entry (producer node id,
  time) starts being monitored with the first heartbeat received from that producer; a missed
  deadline is reported once per loss.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import enum
import math

from .drive_profile import State

__all__ = [
    'Command',
    'decode',
    'PowerStateMachine',
    'QuickStopRamp',
    'HeartbeatConsumer',
    'QUICK_STOP_OPTIONS',
    'ABORT_OPTIONS',
]

# 0x605A quick stop option codes supported: 0 disable drive function (coast), 1 / 2 slow down on
# the slow-down (0x6084) / quick-stop (0x6085) ramp then SWITCH ON DISABLED, 5 / 6 the same ramps
# and then stay in QUICK STOP ACTIVE.  3, 4, 7, 8 (current / voltage limit) are not supported.
QUICK_STOP_OPTIONS = (0, 1, 2, 5, 6)
# 0x6007 abort connection option codes: 0 no action, 1 fault, 2 disable voltage, 3 quick stop.
ABORT_OPTIONS = (0, 1, 2, 3)


class Command(enum.Enum):
    """Device control commands (CiA 402 table "Command coding", bits 0-3; bit 7 apart)."""

    SHUTDOWN = 'shutdown'
    SWITCH_ON = 'switch on'  # also "disable operation": the same bits 0111
    ENABLE_OPERATION = 'enable operation'  # also "switch on + enable operation": 1111
    DISABLE_VOLTAGE = 'disable voltage'
    QUICK_STOP = 'quick stop'


def decode(word: int) -> Command:
    """Return the command of controlword bits 0-3 (every 4-bit value is one of them)."""
    if not word & 0x02:
        return Command.DISABLE_VOLTAGE  # xxxx xx0x
    if not word & 0x04:
        return Command.QUICK_STOP  # xxxx x01x
    if word & 0x01 == 0:
        return Command.SHUTDOWN  # xxxx x110
    return Command.ENABLE_OPERATION if word & 0x08 else Command.SWITCH_ON  # xxxx 1111 / 0111


_BASE_WORD = {
    State.NOT_READY: 0x0000,
    State.SWITCH_ON_DISABLED: 0x0040,
    State.READY_TO_SWITCH_ON: 0x0021,
    State.SWITCHED_ON: 0x0023,
    State.OPERATION_ENABLED: 0x0027,
    State.QUICK_STOP_ACTIVE: 0x0007,
    State.FAULT_REACTION_ACTIVE: 0x000F,
    State.FAULT: 0x0008,
}
VOLTAGE_ENABLED, QUICK_STOP_BIT, WARNING, REMOTE = 0x0010, 0x0020, 0x0080, 0x0200
TARGET_REACHED, INTERNAL_LIMIT, FOLLOWS_TARGET = 0x0400, 0x0800, 0x1000


class PowerStateMachine:
    """
    The PDS state machine of one drive; :meth:`apply` takes each applied controlword.

    The transitions (CiA 402 figure "State machine"): 0/1 power-up to SWITCH ON DISABLED; 2
    shutdown; 3 switch on (3+4 at once with "switch on + enable operation"); 4 enable operation;
    5 disable operation; 6 shutdown; 7 disable voltage / quick stop; 8 shutdown; 9 disable
    voltage; 10 disable voltage / quick stop; 11 quick stop (to QUICK STOP ACTIVE); 12 from QUICK
    STOP ACTIVE to SWITCH ON DISABLED: the stop completed (0x605A 1, 2) or disable voltage
    (which cuts the ramp: counted in ``ramps_cut``); 13/14 a fault (the reaction here is to coast
    at once, so FAULT REACTION ACTIVE is not seen); 15 fault reset (a rising edge of bit 7); 16
    enable operation from QUICK STOP ACTIVE with 0x605A 5 or 6.  Any other command in a state is
    ignored (the state stays).  ``refuse_enable``: transition 4 (and 16) never happens (a drive
    whose power stage will not enable).
    """

    def __init__(self, *, refuse_enable: bool = False) -> None:
        self.refuse_enable = refuse_enable
        self.quick_stop_option = 2
        self.state = State.NOT_READY
        self.last_control = 0
        self.ramps_cut = 0  # disable voltage received during a quick-stop ramp
        self.stopped = False  # QUICK STOP ACTIVE: the ramp has reached standstill

    def power_up(self) -> None:
        """Transitions 0 and 1: initialised, the drive waits in SWITCH ON DISABLED."""
        self.state = State.SWITCH_ON_DISABLED
        self.last_control = 0
        self.stopped = False

    @property
    def torque_on(self) -> bool:
        """Return whether the power stage applies torque (OPERATION ENABLED, QUICK STOP ACTIVE)."""
        return self.state in (State.OPERATION_ENABLED, State.QUICK_STOP_ACTIVE)

    def fault(self) -> None:
        """Transitions 13 + 14: any state to FAULT (the reaction: the power stage off)."""
        self.state = State.FAULT
        self.stopped = False

    def apply(self, word: int) -> State:
        """Apply one controlword (the edge of bit 7 against the previous applied one)."""
        rising = bool(word & 0x80) and not self.last_control & 0x80
        self.last_control = word & 0xFFFF
        if self.state in (State.FAULT, State.FAULT_REACTION_ACTIVE):
            if rising and self.state is State.FAULT:
                self.state = State.SWITCH_ON_DISABLED  # 15
            return self.state
        if self.state is State.NOT_READY:
            return self.state
        self.state = self._next(self.state, decode(word))
        return self.state

    def _next(self, s: State, cmd: Command) -> State:
        if s is State.QUICK_STOP_ACTIVE:
            return self._from_quick_stop(cmd)
        if cmd is Command.DISABLE_VOLTAGE:
            return State.SWITCH_ON_DISABLED  # 7, 9, 10
        if cmd is Command.QUICK_STOP:
            if s is State.OPERATION_ENABLED:
                return self._quick_stop()  # 11
            return State.SWITCH_ON_DISABLED  # 7, 10 (SWITCH ON DISABLED stays)
        if cmd is Command.SHUTDOWN:
            return State.READY_TO_SWITCH_ON  # 2, 6, 8
        if s is State.SWITCH_ON_DISABLED:
            return s  # switch on / enable need READY TO SWITCH ON first
        if cmd is Command.SWITCH_ON:
            return State.SWITCHED_ON  # 3, 5
        if self.refuse_enable:
            return State.SWITCHED_ON if s is State.READY_TO_SWITCH_ON else s  # 3 only
        return State.OPERATION_ENABLED  # 3 + 4 from READY TO SWITCH ON, 4 from SWITCHED ON

    def _quick_stop(self) -> State:
        self.stopped = False
        if self.quick_stop_option == 0:
            return State.SWITCH_ON_DISABLED  # disable drive function: 11 and 12 at once, coast
        return State.QUICK_STOP_ACTIVE

    def _from_quick_stop(self, cmd: Command) -> State:
        if cmd is Command.DISABLE_VOLTAGE:
            if not self.stopped:
                self.ramps_cut += 1
            return State.SWITCH_ON_DISABLED  # 12
        if (
            cmd is Command.ENABLE_OPERATION
            and self.quick_stop_option in (5, 6)
            and not self.refuse_enable
        ):
            return State.OPERATION_ENABLED  # 16
        return State.QUICK_STOP_ACTIVE

    def standstill(self) -> None:
        """Take the end of the quick-stop ramp: transition 12 (0x605A 1, 2) or stay (5, 6)."""
        if self.state is not State.QUICK_STOP_ACTIVE:
            return
        self.stopped = True
        if self.quick_stop_option in (1, 2):
            self.state = State.SWITCH_ON_DISABLED

    def word(self, *, warning: bool = False, limited: bool = False, follows: bool = False) -> int:
        """
        Return the statusword.

        Bit 4 (voltage enabled) is set in every state after power-up: the emulated DC link is
        always charged.  Bit 5 (quick stop) is 0 only in QUICK STOP ACTIVE.  Bit 9 (remote): the
        controlword is obeyed.  ``limited``: bit 11; ``follows``: bit 12 (OPERATION ENABLED, cst).
        """
        s = self.state
        word = _BASE_WORD[s]
        if s is not State.NOT_READY:
            word |= VOLTAGE_ENABLED | REMOTE
        if s is not State.QUICK_STOP_ACTIVE:
            word |= QUICK_STOP_BIT
        if s is State.QUICK_STOP_ACTIVE and self.stopped:
            word |= TARGET_REACHED
        word |= WARNING if warning else 0
        word |= INTERNAL_LIMIT if limited else 0
        word |= FOLLOWS_TARGET if follows and s is State.OPERATION_ENABLED else 0
        return word


@dataclass
class QuickStopRamp:
    """
    The drive's quick stop: a velocity reference ramped to 0, a proportional velocity loop.

    The reference starts at the joint's velocity when the stop begins and moves towards 0 by
    ``deceleration * dt`` each sample; the torque is ``gain * (reference - omega)`` bounded by
    ``limit``.  Standstill: the reference is 0 and ``|omega| <= standstill`` (rad/s).
    """

    gain: float  # N m per rad/s (the drive's velocity-loop gain)
    standstill: float = 0.01  # rad/s
    reference: float | None = None  # rad/s; None: no ramp running

    def start(self, omega: float) -> None:
        self.reference = omega

    def stop(self) -> None:
        self.reference = None

    def torque(self, omega: float, deceleration: float, limit: float, dt: float) -> float:
        """Return the braking torque [N m] for the next sample (``deceleration`` rad/s^2)."""
        if self.reference is None:
            self.reference = omega
        step = max(0.0, deceleration) * dt
        r = self.reference
        self.reference = 0.0 if abs(r) <= step else r - math.copysign(step, r)
        tau = self.gain * (self.reference - omega)
        return max(-limit, min(limit, tau))

    def at_standstill(self, omega: float) -> bool:
        return self.reference == 0.0 and abs(omega) <= self.standstill


@dataclass
class _Entry:
    producer: int
    time: float  # s
    deadline: float | None = None  # None: not monitored yet (no heartbeat since configured)


@dataclass
class HeartbeatConsumer:
    """The consumer side of 0x1016: entries (producer id, time [s]); deadlines in caller time."""

    entries: dict[int, _Entry] = field(default_factory=dict)  # by sub-index

    @staticmethod
    def parse(value: int) -> tuple[int, float]:
        """Return (producer node id, time [s]) of a 0x1016 entry (bits 16-23, bits 0-15 ms)."""
        return (value >> 16) & 0xFF, (value & 0xFFFF) / 1000.0

    def conflicts(self, subindex: int, value: int) -> bool:
        """Return whether another active entry already watches the same producer."""
        node, t = self.parse(value)
        if node == 0 or t == 0.0:
            return False
        return any(
            e.producer == node and sub != subindex and e.time > 0.0
            for sub, e in self.entries.items()
        )

    def configure(self, subindex: int, value: int) -> None:
        node, t = self.parse(value)
        if node == 0 or t == 0.0:
            self.entries.pop(subindex, None)
        else:
            self.entries[subindex] = _Entry(node, t)

    def clear(self) -> None:
        self.entries.clear()

    def heard(self, producer: int, now: float) -> bool:
        """Take a heartbeat of ``producer`` at ``now``; return whether it resumed a lost one."""
        resumed = False
        for e in self.entries.values():
            if e.producer == producer:
                resumed = resumed or e.deadline == math.inf
                e.deadline = now + e.time
        return resumed

    def expired(self, now: float) -> list[int]:
        """Return the producers whose deadline passed (each reported once per loss)."""
        lost = []
        for e in self.entries.values():
            if e.deadline is not None and e.deadline != math.inf and now > e.deadline:
                e.deadline = math.inf
                lost.append(e.producer)
        return lost

    def next_deadline(self) -> float:
        pending = [
            e.deadline for e in self.entries.values() if e.deadline not in (None, math.inf)
        ]
        return min(pending, default=math.inf)

    @property
    def producers(self) -> set[int]:
        return {e.producer for e in self.entries.values()}
