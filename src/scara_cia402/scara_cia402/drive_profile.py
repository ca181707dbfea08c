"""
The CiA 402 drive profile as this project uses it (pure: no bus, no clock).

Cyclic synchronous torque mode (10): each SYNC the drives send statusword + position actual value
(TPDO1) and velocity actual value + torque actual value (TPDO2); the master sends controlword +
target torque (RPDO1).  Units on the bus: positions in resolver counts (0x6064), velocities in
counts/s (0x606C), torques in per mille of the motor's rated torque (0x6071, 0x6077; 0x6076 in
mN m).  At the topics: rad, rad/s, N m.

:func:`next_control` is what the master writes to move a drive to the state it wants; the
drive's side of the profile (the power state machine, quick stop, heartbeat consumer) is the
emulator's, in :mod:`scara_cia402.strict_drive`.
"""

from __future__ import annotations

from dataclasses import dataclass
import enum
import math

__all__ = [
    'OD',
    'State',
    'state_of',
    'statusword',
    'Control',
    'next_control',
    'Units',
    'EMCY_CODES',
    'MODE_CST',
    'stop_receiving',
]

MODE_CST = 10  # cyclic synchronous torque


class OD:
    """Object dictionary indices of the objects used."""

    DEVICE_TYPE = 0x1000
    ERROR_REGISTER = 0x1001
    HEARTBEAT_CONSUMER = 0x1016
    HEARTBEAT_PRODUCER = 0x1017
    IDENTITY = 0x1018
    RPDO1_COMM, RPDO1_MAP = 0x1400, 0x1600
    TPDO1_COMM, TPDO1_MAP = 0x1800, 0x1A00
    TPDO2_COMM, TPDO2_MAP = 0x1801, 0x1A01
    ABORT_CONNECTION = 0x6007
    ERROR_CODE = 0x603F
    CONTROLWORD = 0x6040
    STATUSWORD = 0x6041
    QUICK_STOP_OPTION = 0x605A
    MODES = 0x6060
    MODES_DISPLAY = 0x6061
    POSITION_ACTUAL = 0x6064
    VELOCITY_ACTUAL = 0x606C
    TARGET_TORQUE = 0x6071
    MAX_TORQUE = 0x6072
    RATED_TORQUE = 0x6076
    TORQUE_ACTUAL = 0x6077
    SUPPORTED_MODES = 0x6502


class State(enum.Enum):
    NOT_READY = 'not ready to switch on'
    SWITCH_ON_DISABLED = 'switch on disabled'
    READY_TO_SWITCH_ON = 'ready to switch on'
    SWITCHED_ON = 'switched on'
    OPERATION_ENABLED = 'operation enabled'
    QUICK_STOP_ACTIVE = 'quick stop active'
    FAULT_REACTION_ACTIVE = 'fault reaction active'
    FAULT = 'fault'


# (mask, value) of the statusword of each state (CiA 402 table 30).
_PATTERNS = (
    (0x004F, 0x0000, State.NOT_READY),
    (0x004F, 0x0040, State.SWITCH_ON_DISABLED),
    (0x006F, 0x0021, State.READY_TO_SWITCH_ON),
    (0x006F, 0x0023, State.SWITCHED_ON),
    (0x006F, 0x0027, State.OPERATION_ENABLED),
    (0x006F, 0x0007, State.QUICK_STOP_ACTIVE),
    (0x004F, 0x000F, State.FAULT_REACTION_ACTIVE),
    (0x004F, 0x0008, State.FAULT),
)
_WORDS = {state: value for _, value, state in _PATTERNS}
VOLTAGE_ENABLED, WARNING, REMOTE = 0x0010, 0x0080, 0x0200


def state_of(word: int) -> State | None:
    """Return the state a statusword says (None: no state's pattern)."""
    for mask, value, state in _PATTERNS:
        if word & mask == value:
            return state
    return None


def statusword(state: State, *, warning: bool = False) -> int:
    """Return the statusword of a state (remote on; voltage enabled once switched on)."""
    word = _WORDS[state] | REMOTE
    if state in (State.SWITCHED_ON, State.OPERATION_ENABLED, State.QUICK_STOP_ACTIVE):
        word |= VOLTAGE_ENABLED
    return word | (WARNING if warning else 0)


class Control:
    """Controlword commands (bits 0-3 and 7)."""

    SHUTDOWN = 0x0006
    SWITCH_ON = 0x0007
    DISABLE_VOLTAGE = 0x0000
    QUICK_STOP = 0x0002
    DISABLE_OPERATION = 0x0007
    ENABLE_OPERATION = 0x000F
    FAULT_RESET = 0x0080


def next_control(word: int, want: str, *, reset: bool = False, last: int = 0) -> int:
    """
    Return the controlword that moves a drive from its statusword towards ``want``.

    ``want``: 'enabled' (OPERATION_ENABLED), 'disabled' (READY_TO_SWITCH_ON: no torque, the power
    stage off), 'quick_stop'.  ``reset``: leave FAULT (a rising edge of bit 7 after ``last``).
    """
    state = state_of(word)
    if state in (State.FAULT, State.FAULT_REACTION_ACTIVE):
        if reset and not last & Control.FAULT_RESET:
            return Control.FAULT_RESET
        return Control.DISABLE_VOLTAGE
    if want == 'quick_stop':
        return Control.QUICK_STOP if state is State.OPERATION_ENABLED else Control.DISABLE_VOLTAGE
    if want == 'disabled':
        return Control.SHUTDOWN
    if want != 'enabled':
        raise ValueError(f"want must be 'enabled', 'disabled' or 'quick_stop', got '{want}'")
    if state in (State.SWITCH_ON_DISABLED, State.NOT_READY, State.QUICK_STOP_ACTIVE, None):
        return Control.SHUTDOWN
    if state is State.READY_TO_SWITCH_ON:
        return Control.SWITCH_ON
    return Control.ENABLE_OPERATION


# EMCY error codes (CiA 301 / 402) the emulator raises and the bridge names.
EMCY_CODES = {
    0x0000: 'error reset or no error',
    0x1000: 'generic error',
    0x2310: 'continuous over-current',
    0x3210: 'DC link over-voltage',
    0x4310: 'drive temperature',
    0x5441: 'power stage disabled',
    0x8130: 'life guard or heartbeat error',
    0x8311: 'excess torque',
    0x8611: 'following error',
    0xFF00: 'manufacturer specific',
}


@dataclass(frozen=True)
class Units:
    """Conversions of one joint between the bus and SI."""

    counts_per_rev: int
    rated_torque_mnm: int  # 0x6076, mN m
    sign: int = 1
    offset: float = 0.0  # rad at count 0

    @property
    def rad_per_count(self) -> float:
        return 2.0 * math.pi / self.counts_per_rev

    def position(self, counts: int) -> float:
        return self.sign * counts * self.rad_per_count + self.offset

    def velocity(self, counts_per_s: int) -> float:
        return self.sign * counts_per_s * self.rad_per_count

    def torque(self, per_mille: int) -> float:
        """N m of a torque in per mille of the rated torque."""
        return self.sign * per_mille * self.rated_torque_mnm * 1e-6

    def per_mille(self, torque: float) -> int:
        """Per mille of the rated torque of ``torque`` [N m], rounded, within INTEGER16."""
        value = round(self.sign * torque / (self.rated_torque_mnm * 1e-6))
        return max(-32768, min(32767, value))


def stop_receiving(network, pdo_map) -> None:
    """
    Take a PDO map this node sends off the bus's receivers (python-canopen subscribes every map).

    A frame on its COB-ID (the bus echo of our own, a stranger's, garbage) would otherwise
    overwrite the data the next transmit sends.
    """
    subscribers = network.subscribers.get(pdo_map.cob_id, [])
    while pdo_map.on_message in subscribers:
        subscribers.remove(pdo_map.on_message)
