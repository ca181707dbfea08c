"""
What the master writes to one CiA 402 drive at each SYNC (pure: no bus, no clock but the cycle).

A synchronous RPDO takes effect at the next SYNC and of the RPDOs received between two SYNCs only
the last one counts (CiA 301), so the master decides ONE controlword per drive per SYNC, from the
statusword of the last SYNC and what the safety rules want:

* ``enabled``: shutdown -> switch on -> enable operation, one transition per SYNC;
* ``disabled``: shutdown (READY TO SWITCH ON: no torque, power stage off); a drive in OPERATION
  ENABLED gets quick stop first (brake on its ramp to SWITCH ON DISABLED, then shutdown);
* ``quick_stop``: quick stop; the drive brakes on its own ramp (0x605A).

Rules that hold whatever is wanted:

* a drive in QUICK STOP ACTIVE keeps getting quick stop until it reports SWITCH ON DISABLED: a
  disable voltage or shutdown there would cut its ramp and let a brakeless arm coast;
* a fault reset is a rising edge of bit 7 seen by the drive: bit 7 low at one SYNC, high at the
  next (and low again before another try);
* a wanted state not reached within its bound is a fault named with the state the drive is in
  (enable: ``enable_cycles``; disable: ``disable_cycles``; the quick-stop ramp:
  ``quick_stop_cycles``).
"""

from __future__ import annotations

from dataclasses import dataclass

from .drive_profile import Control, State, state_of

__all__ = ['DriveCommander', 'Decision', 'WANTS']

WANTS = ('enabled', 'disabled', 'quick_stop')
RESET_BIT = Control.FAULT_RESET


@dataclass(frozen=True)
class Decision:
    control: int  # the controlword to send with this SYNC
    torque: bool  # the target torque may be non-zero (OPERATION ENABLED and wanted)
    fault: str = ''  # a bound ran out: why (the caller latches it)


class DriveCommander:
    """One drive's controlwords, SYNC by SYNC (see the module docstring)."""

    def __init__(
        self, *, enable_cycles: int, disable_cycles: int, quick_stop_cycles: int
    ) -> None:
        self.enable_cycles = enable_cycles
        self.disable_cycles = disable_cycles
        self.quick_stop_cycles = quick_stop_cycles
        self.last = Control.DISABLE_VOLTAGE
        self._waiting = 0  # SYNCs the wanted state has not been reached
        self._waiting_for = ''
        self._ramp = 0  # SYNCs in QUICK STOP ACTIVE

    def forget(self) -> None:
        """Forget the history (a drive configured again)."""
        self.last = Control.DISABLE_VOLTAGE
        self._waiting, self._waiting_for, self._ramp = 0, '', 0

    def step(self, word: int | None, want: str, *, reset: bool = False) -> Decision:
        """Return this SYNC's controlword for a drive whose last statusword is ``word``."""
        if want not in WANTS:
            raise ValueError(f"want must be one of {', '.join(WANTS)}, got {want!r}")
        state = None if word is None else state_of(word)
        fault = ''
        if state is State.QUICK_STOP_ACTIVE:
            self._ramp += 1
            control = Control.QUICK_STOP
            if self._ramp == self.quick_stop_cycles:
                fault = f'still in QUICK STOP ACTIVE after {self._ramp} SYNCs (its ramp)'
        else:
            self._ramp = 0
            control = self._control(state, want, reset)
        if not fault:
            fault = self._bound(state, want)
        self.last = control
        torque = state is State.OPERATION_ENABLED and want == 'enabled'
        return Decision(control, torque, fault)

    def _control(self, state: State | None, want: str, reset: bool) -> int:
        if state in (State.FAULT, State.FAULT_REACTION_ACTIVE):
            if reset and state is State.FAULT and not self.last & RESET_BIT:
                return RESET_BIT  # low at the last SYNC, high now: the edge
            return Control.DISABLE_VOLTAGE  # bit 7 low (and the power stage off)
        if want == 'quick_stop' or (want == 'disabled' and state is State.OPERATION_ENABLED):
            return Control.QUICK_STOP  # from torque: the drive's own ramp, never a coast
        if want == 'disabled':
            return Control.SHUTDOWN
        if state is State.READY_TO_SWITCH_ON:
            return Control.SWITCH_ON
        if state in (State.SWITCHED_ON, State.OPERATION_ENABLED):
            return Control.ENABLE_OPERATION
        return Control.SHUTDOWN  # SWITCH ON DISABLED, NOT READY, unknown

    def _bound(self, state: State | None, want: str) -> str:
        """Count SYNCs towards a state not yet reached; the fault text when the bound ran out."""
        if want == 'enabled' and state is not State.OPERATION_ENABLED:
            goal, bound = 'OPERATION ENABLED', self.enable_cycles
        elif want != 'enabled' and state is State.OPERATION_ENABLED:
            goal, bound = 'a state without torque', self.disable_cycles
        else:
            self._waiting, self._waiting_for = 0, ''
            return ''
        if goal != self._waiting_for:
            self._waiting, self._waiting_for = 0, goal
        self._waiting += 1
        if self._waiting != bound:
            return ''
        now = state.value.upper() if state else 'in no state its statusword names'
        return f'did not reach {goal} within {bound} SYNCs (it is {now})'
