"""
One emulated CiA 402 drive as a CANopen device around :mod:`scara_cia402.strict_drive`.

Its object dictionary, SDO server, NMT slave, heartbeat producer and consumer, EMCY producer and
PDOs.  No thread and no clock of its own:
:class:`~scara_fake_hardware.cia402_emulator.Cia402Emulator` calls it under one lock with the frame
and the time (``now``, monotonic seconds), and gives it a ``send`` that never raises.  The object
dictionary is python-canopen's (parsed from the EDS); reads and writes of every object, by SDO or
PDO, go through :meth:`EmulatedDrive.read` / :meth:`EmulatedDrive.write`, so an SDO client sees
what the PDOs carry.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
import struct
from typing import Callable

from canopen import LocalNode, objectdictionary
from canopen.sdo import SdoAbortedError, SdoServer
from canopen.sdo.constants import (
    NO_MORE_DATA,
    REQUEST_ABORTED,
    REQUEST_BLOCK_DOWNLOAD,
    REQUEST_BLOCK_UPLOAD,
    REQUEST_DOWNLOAD,
    REQUEST_SEGMENT_DOWNLOAD,
    REQUEST_SEGMENT_UPLOAD,
    REQUEST_UPLOAD,
)

from scara_cia402.drive_profile import MODE_CST, OD, State
from scara_cia402.strict_drive import ABORT_OPTIONS, HeartbeatConsumer, PowerStateMachine
from scara_cia402.strict_drive import QUICK_STOP_OPTIONS, QuickStopRamp

__all__ = ['EmulatedDrive', 'DriveParams', 'ABORT', 'NMT_CODES']

HEARTBEAT_CONSUMER, ABORT_CONNECTION = 0x1016, 0x6007
QUICK_STOP_OPTION, PROFILE_DECEL, QUICK_STOP_DECEL = 0x605A, 0x6084, 0x6085
IDENTITY = 0x1018
NMT_CODES = {'PRE-OPERATIONAL': 0x7F, 'OPERATIONAL': 0x05, 'STOPPED': 0x04}
HEARTBEAT_LOST, PDO_LENGTH, ERROR_RESET = 0x8130, 0x8210, 0x0000
EMCY_INHIBIT = 1.0  # s: at most one EMCY 0x8210 (RPDO too short) per drive in this time


class ABORT:
    """SDO abort codes (CiA 301 table 22) the drive answers with."""

    COMMAND = 0x05040001  # client/server command specifier not valid or unknown
    READ_ONLY = 0x06010002
    NO_OBJECT = 0x06020000
    NOT_MAPPABLE = 0x06040041
    PDO_TOO_LONG = 0x06040042
    INCOMPATIBLE = 0x06040043  # general parameter incompatibility
    RANGE = 0x06090030  # value range of parameter exceeded
    TOO_HIGH = 0x06090031
    TOO_LOW = 0x06090032
    STATE = 0x08000022  # not possible in the present device state
    GENERAL = 0x08000000


@dataclass(frozen=True)
class DriveParams:
    """What the drive knows about its motor and load (per joint; SI units)."""

    rad_per_count: float
    rated_torque_mnm: int  # 0x6076 preset
    peak_per_mille: int  # the highest 0x6072 the power stage accepts
    velocity_gain: float  # N m per rad/s, the quick-stop velocity loop
    quick_stop_decel: int  # counts/s^2 preset of 0x6085
    slow_down_decel: int  # counts/s^2 preset of 0x6084
    refuse_enable: bool = False
    quick_stop_option: int | None = None  # None: the EDS default of 0x605A
    identity: dict = field(default_factory=dict)  # 0x1018 sub -> value overrides
    hidden: frozenset = frozenset()  # indices this drive does not have (SDO: 0x06020000)


@dataclass
class _Pdo:
    cob_id: int
    trans_type: int
    entries: list  # (index, subindex, bits)
    count: int = 0  # SYNCs since the last transmission (synchronous TPDOs)
    last: bytes | None = None  # the data last sent (TPDO types 0, 254, 255: on change)

    @property
    def synchronous(self) -> bool:
        return self.trans_type <= 240


class _GuardedSdoServer(SdoServer):
    """
    python-canopen's SDO server behind a check of each frame; it never raises into the bus.

    It also tracks which segmented transfer is in progress (python-canopen's keeps a buffer
    only): a segment request of the other kind, or with none in progress, aborts 0x05040001.
    """

    def __init__(self, rx_cobid, tx_cobid, node, bad: Callable[[str, str], None]) -> None:
        super().__init__(rx_cobid, tx_cobid, node)
        self._bad = bad
        self._index, self._subindex = 0, 0  # what an abort names before any request
        self._transfer: str | None = None  # 'upload' / 'download': a segmented one going on

    def on_request(self, can_id, data, timestamp) -> None:
        data = bytes(data)
        if len(data) != 8:  # CiA 301: every SDO frame has 8 data bytes
            self._bad('sdo length', f'{len(data)} bytes')
            return
        ccs = data[0] & 0xE0
        if ccs not in _CCS:
            self._bad('sdo command', f'{data[0]:#04x}')
            self.abort(ABORT.COMMAND)
            return
        segment = _SEGMENT.get(ccs)
        if segment is not None and segment != self._transfer:
            self._bad('sdo segment', f'a {segment} segment with no {segment} in progress')
            self.abort(ABORT.COMMAND)
            return
        if segment is None:
            self._buffer, self._transfer = None, None  # a new request ends any transfer
        try:
            super().on_request(can_id, data, timestamp)
        except Exception as exc:  # noqa: BLE001 - a malformed request must not stop the bus
            self._bad('sdo request', f'{type(exc).__name__}: {exc}')
            self._transfer = None
            return
        self._follow(ccs, data[0])

    def _follow(self, ccs: int, command: int) -> None:
        """Update which segmented transfer goes on after a request was served."""
        if ccs in (REQUEST_UPLOAD, REQUEST_BLOCK_UPLOAD) and self._buffer is not None:
            self._transfer = 'upload'
        elif ccs == REQUEST_DOWNLOAD and self._buffer is not None:
            self._transfer = 'download'
        elif ccs == REQUEST_SEGMENT_UPLOAD and not self._buffer:
            self._transfer = None  # the last segment went out
        elif ccs == REQUEST_SEGMENT_DOWNLOAD and command & NO_MORE_DATA:
            self._transfer = None

    def abort(self, abort_code=ABORT.GENERAL) -> None:
        if abort_code == ABORT.GENERAL:
            self._bad('sdo request', 'internal error answered with 0x08000000')
        self._transfer = None
        self._buffer = None
        super().abort(abort_code)


_SEGMENT = {REQUEST_SEGMENT_UPLOAD: 'upload', REQUEST_SEGMENT_DOWNLOAD: 'download'}
_CCS = (
    REQUEST_UPLOAD,
    REQUEST_SEGMENT_UPLOAD,
    REQUEST_DOWNLOAD,
    REQUEST_SEGMENT_DOWNLOAD,
    REQUEST_BLOCK_UPLOAD,
    REQUEST_BLOCK_DOWNLOAD,
    REQUEST_ABORTED,
)


@dataclass
class _Network:
    """What python-canopen's SDO server sends its answers through."""

    send: Callable[[int, bytes], None]

    def send_message(self, can_id: int, data) -> None:
        self.send(can_id, bytes(data))


class _DriveNode(LocalNode):
    """The object dictionary and SDO server; every access goes through the drive."""

    def __init__(self, node_id: int, eds: str, drive: 'EmulatedDrive') -> None:
        super().__init__(node_id, eds)
        self._write_callbacks.clear()  # python-canopen's own 0x1017 heartbeat: the drive runs it
        self.drive = drive
        self.sdo = _GuardedSdoServer(0x600 + node_id, 0x580 + node_id, self, drive.bad)
        self.sdo.network = _Network(drive.send)

    def _find_object(self, index, subindex):
        if index in self.drive.params.hidden:
            raise SdoAbortedError(ABORT.NO_OBJECT)
        return super()._find_object(index, subindex)

    def get_data(self, index: int, subindex: int, check_readable: bool = False) -> bytes:
        obj = self._find_object(index, subindex)
        if check_readable and not obj.readable:
            raise SdoAbortedError(0x06010001)
        value = self.drive.read(index, subindex)
        if value is not None:
            return obj.encode_raw(value)
        return super().get_data(index, subindex)

    def set_data(self, index: int, subindex: int, data: bytes, check_writable: bool = False):
        obj = self._find_object(index, subindex)
        if check_writable and not obj.writable:
            raise SdoAbortedError(ABORT.READ_ONLY)
        if obj.data_type in objectdictionary.NUMBER_TYPES and 8 * len(data) != len(obj):
            raise SdoAbortedError(0x06070012 if 8 * len(data) > len(obj) else 0x06070013)
        self.drive.write(index, subindex, obj.decode_raw(bytes(data)))
        self.data_store.setdefault(index, {})[subindex] = bytes(data)

    def value(self, index: int, subindex: int = 0):
        """Return the current value of an object (decoded)."""
        obj = self._find_object(index, subindex)
        return obj.decode_raw(self.get_data(index, subindex))


class EmulatedDrive:
    """
    One drive: NMT slave, SDO server, PDOs, heartbeat, EMCY, the power state machine, the ramp.

    ``send(can_id, data)`` puts a frame on the bus; ``bad(kind, detail)`` counts a malformed
    frame; ``log(text)`` writes a line.
    """

    def __init__(self, node_id: int, eds: str, params: DriveParams, send, bad, log) -> None:
        self.id = node_id
        self.params = params
        self.send_frame, self.bad, self.log = send, bad, log
        self.node = _DriveNode(node_id, eds, self)
        self.sm = PowerStateMachine(refuse_enable=params.refuse_enable)
        self.ramp = QuickStopRamp(params.velocity_gain)
        self.consumer = HeartbeatConsumer()
        self.nmt = 'INITIALISING'
        self.silent = False
        self.rpdos: dict[int, _Pdo] = {}  # by COB-ID
        self.tpdos: list[_Pdo] = []
        self.pending: dict[int, bytes] = {}  # synchronous RPDO data by COB-ID, the last one
        self.target = 0  # 0x6071, per mille
        self.mode = 0  # 0x6061
        self.applied = 0.0  # N m over the current sample
        self.limited = False
        self.theta = self.omega = 0.0
        self.error_code, self.error_register = 0, 0
        self.heartbeat_lost = False
        self.next_beat = math.inf
        self.beat_restart = False
        self.length_emcy_at = -math.inf
        self.rpdos_overwritten, self.overwrite_logged_at = 0, -math.inf
        self.tpdos_sent = self.emcy_sent = 0

    # ---- life cycle -----------------------------------------------------------------------------
    def boot(self, now: float, *, communication_only: bool = False) -> None:
        """Power-up or NMT reset: objects to defaults, boot-up message, PRE-OPERATIONAL."""
        store = self.node.data_store
        for index in list(store):
            if not communication_only or 0x1000 <= index < 0x2000:
                del store[index]
        if not communication_only:
            self._preset()
        for sub, value in self.params.identity.items():
            store.setdefault(IDENTITY, {})[sub] = struct.pack('<I', value)
        self.consumer.clear()
        self._configure_consumer()
        self.sm.power_up()
        self.sm.quick_stop_option = int(self.node.value(QUICK_STOP_OPTION))
        self.ramp.stop()
        self.target, self.applied, self.limited = 0, 0.0, False
        self.error_code = self.error_register = 0
        self.heartbeat_lost = False
        self.rpdos, self.tpdos, self.pending = {}, [], {}
        self.nmt = 'PRE-OPERATIONAL'
        self.send(0x700 + self.id, b'\x00')  # boot-up
        period = self._heartbeat_period()
        self.next_beat = now + period if period else math.inf

    def _preset(self) -> None:
        """Preset the per-joint values the EDS cannot hold (one EDS for both joints)."""
        p, store = self.params, self.node.data_store
        store[OD.RATED_TORQUE] = {0: struct.pack('<I', p.rated_torque_mnm)}
        store[OD.MAX_TORQUE] = {0: struct.pack('<H', p.peak_per_mille)}
        store[QUICK_STOP_DECEL] = {0: struct.pack('<I', p.quick_stop_decel)}
        store[PROFILE_DECEL] = {0: struct.pack('<I', p.slow_down_decel)}
        if p.quick_stop_option is not None:
            store[QUICK_STOP_OPTION] = {0: struct.pack('<h', p.quick_stop_option)}
        self.mode = 0

    def _configure_consumer(self) -> None:
        if HEARTBEAT_CONSUMER in self.params.hidden:
            return
        record = self.node.object_dictionary[HEARTBEAT_CONSUMER]
        for sub in record.subindices:
            if sub:
                self.consumer.configure(sub, int(self.node.value(HEARTBEAT_CONSUMER, sub)))

    def send(self, can_id: int, data: bytes) -> None:
        if not self.silent:
            self.send_frame(can_id, bytes(data))

    def emcy(self, code: int) -> None:
        """Send an EMCY (not in STOPPED): error code, error register, 5 bytes 0."""
        if self.nmt == 'STOPPED':
            return
        self.send(0x80 + self.id, struct.pack('<HB5x', code, self.error_register))
        self.emcy_sent += 1

    def fault(self, code: int, why: str) -> None:
        """Latch a drive fault: FAULT (the power stage off), 0x603F, 0x1001, an EMCY."""
        self.sm.fault()
        self.ramp.stop()
        self.error_code = code
        self.error_register |= 0x01 | _register_bit(code)
        self.emcy(code)
        self.log(f'drive {self.id}: EMCY {code:#06x} ({why}), FAULT')

    # ---- reads and writes of objects (SDO and PDO) ----------------------------------------------
    def read(self, index: int, subindex: int):
        """Return the live value of a process object, or None (then the stored value)."""
        if index == OD.STATUSWORD:
            return self.statusword()
        if index == OD.POSITION_ACTUAL:
            return math.floor(self.theta / self.params.rad_per_count)
        if index == OD.VELOCITY_ACTUAL:
            return int(round(self.omega / self.params.rad_per_count))
        if index == OD.TORQUE_ACTUAL:
            return self.torque_actual()
        if index == OD.MODES_DISPLAY:
            return self.mode
        if index == OD.TARGET_TORQUE:
            return self.target
        if index == OD.CONTROLWORD:
            return self.sm.last_control
        if index == OD.ERROR_CODE:
            return self.error_code
        if index == OD.ERROR_REGISTER:
            return self.error_register
        return None

    def write(self, index: int, subindex: int, value) -> None:
        """Check and apply an object written by SDO or by an RPDO; SdoAbortedError refuses it."""
        if index == OD.CONTROLWORD:
            self.control(int(value))
        elif index == OD.TARGET_TORQUE:
            self.target = int(value)
        elif index == OD.MODES:
            if value != MODE_CST:
                raise SdoAbortedError(ABORT.RANGE)  # cyclic synchronous torque only
            self.mode = MODE_CST
        elif index == OD.MAX_TORQUE and value > self.params.peak_per_mille:
            raise SdoAbortedError(ABORT.TOO_HIGH)
        elif index == QUICK_STOP_OPTION:
            if value not in QUICK_STOP_OPTIONS:
                raise SdoAbortedError(ABORT.RANGE)
            self.sm.quick_stop_option = int(value)
        elif index == ABORT_CONNECTION and value not in ABORT_OPTIONS:
            raise SdoAbortedError(ABORT.RANGE)
        elif index in (QUICK_STOP_DECEL, PROFILE_DECEL) and value == 0:
            raise SdoAbortedError(ABORT.TOO_LOW)
        elif index == OD.RATED_TORQUE and value == 0:
            raise SdoAbortedError(ABORT.TOO_LOW)
        elif index == HEARTBEAT_CONSUMER and subindex:
            self._write_consumer(subindex, int(value))
        elif index == OD.HEARTBEAT_PRODUCER:
            self.beat_restart = True  # the clock restarts the producer (it knows the time)
        elif 0x1400 <= index < 0x1C00:
            self._write_pdo_parameter(index, subindex, int(value))

    def _write_consumer(self, subindex: int, value: int) -> None:
        if self.consumer.conflicts(subindex, value):
            raise SdoAbortedError(ABORT.INCOMPATIBLE)  # two entries for one producer
        self.consumer.configure(subindex, value)

    def _write_pdo_parameter(self, index: int, subindex: int, value: int) -> None:
        """Check a PDO parameter by the rules of CiA 301 §7.5.2.35-38 (COB-ID, type, mapping)."""
        comm = index if index & 0x0200 == 0 else index - 0x0200
        transmit = comm >= 0x1800
        cob = int(self.node.value(comm, 1))
        if index == comm and subindex == 1:
            valid_now, valid_new = not cob & 0x80000000, not value & 0x80000000
            if value & 0x20000000:
                raise SdoAbortedError(ABORT.RANGE)  # 29-bit identifiers not supported
            if valid_new and valid_now and (value & 0x7FF) != (cob & 0x7FF):
                raise SdoAbortedError(ABORT.RANGE)  # the CAN-ID of a valid PDO is fixed
            if valid_new and _restricted(value & 0x7FF):
                raise SdoAbortedError(ABORT.RANGE)
        elif index == comm and subindex == 2:
            if not (value <= 240 or value in (254, 255)):
                raise SdoAbortedError(ABORT.RANGE)  # reserved, or RTR-only (not supported)
        elif index != comm:
            self._write_mapping(index, subindex, value, transmit, valid=not cob & 0x80000000)

    def _write_mapping(self, index, subindex, value, transmit, *, valid) -> None:
        if valid:
            raise SdoAbortedError(ABORT.STATE)  # invalidate the PDO (COB-ID bit 31) first
        if subindex == 0:
            if value > len(self.node.object_dictionary[index]) - 1:
                raise SdoAbortedError(ABORT.PDO_TOO_LONG)
            bits = 0
            for sub in range(1, value + 1):
                entry = int(self.node.value(index, sub))
                self._check_entry(entry, transmit)
                bits += entry & 0xFF
            if bits > 64:
                raise SdoAbortedError(ABORT.PDO_TOO_LONG)
            return
        if int(self.node.value(index, 0)) != 0:
            raise SdoAbortedError(ABORT.STATE)  # sub-index 0 must be 0 while entries change
        if value:  # 0: an unused entry
            self._check_entry(value, transmit)

    def _check_entry(self, entry: int, transmit: bool) -> None:
        index, sub, bits = entry >> 16, (entry >> 8) & 0xFF, entry & 0xFF
        try:
            obj = self.node._find_object(index, sub)
        except SdoAbortedError:
            raise SdoAbortedError(ABORT.NOT_MAPPABLE) from None
        usable = obj.readable if transmit else obj.writable
        if not (obj.pdo_mappable and usable and bits == len(obj)):
            raise SdoAbortedError(ABORT.NOT_MAPPABLE)

    # ---- the power state machine ----------------------------------------------------------------
    def control(self, word: int) -> None:
        """Apply a controlword now (an SDO write, or a PDO's at its time)."""
        before = self.sm.state
        cuts = self.sm.ramps_cut
        after = self.sm.apply(word)
        if after is State.QUICK_STOP_ACTIVE and before is not State.QUICK_STOP_ACTIVE:
            self.ramp.start(self.omega)
        if self.sm.ramps_cut != cuts:
            self.log(
                f'drive {self.id}: disable voltage (controlword {word:#06x}) cut the quick-stop '
                f'ramp at {self.omega:+.3f} rad/s: the joint coasts'
            )
        if after is State.SWITCH_ON_DISABLED and before is State.FAULT:
            self.error_code = 0
            self.error_register = 0x11 if self.heartbeat_lost else 0  # communication error stays
            self.emcy(ERROR_RESET)
        if after is not State.QUICK_STOP_ACTIVE:
            self.ramp.stop()

    def statusword(self) -> int:
        return self.sm.word(
            warning=self.heartbeat_lost,
            limited=self.limited,
            follows=self.mode == MODE_CST,
        )

    def torque_actual(self) -> int:
        """0x6077: the torque over the current sample, per mille of 0x6076 (0: power stage off)."""
        if self.silent or not self.sm.torque_on:
            return 0
        rated = int(self.node.value(OD.RATED_TORQUE))
        return max(-32768, min(32767, round(self.applied / (rated * 1e-6))))

    def communication_lost(self, why: str) -> None:
        """0x6007 (abort connection option) in OPERATION ENABLED: 0 none, 1 fault, 2, 3."""
        if ABORT_CONNECTION in self.params.hidden:
            option = 0
        else:
            option = int(self.node.value(ABORT_CONNECTION))
        if self.sm.state is not State.OPERATION_ENABLED:
            return
        if option == 1:
            self.fault(HEARTBEAT_LOST if 'heartbeat' in why else 0x8100, why)
        elif option == 2:
            self.control(0x0000)
        elif option == 3:
            self.control(0x0002)
        if option:
            self.log(f'drive {self.id}: {why}: 0x6007 = {option}, now {self.sm.state.value}')

    # ---- NMT ------------------------------------------------------------------------------------
    def nmt_command(self, command: int, now: float) -> None:
        if command == 0x01:
            if self.nmt != 'OPERATIONAL':
                self._load_pdos()
                self.nmt = 'OPERATIONAL'
        elif command in (0x02, 0x80):
            self.enter(('STOPPED' if command == 0x02 else 'PRE-OPERATIONAL'), 'NMT command')
        elif command in (0x81, 0x82):
            self.leave_operational('NMT reset')
            self.boot(now, communication_only=command == 0x82)
        else:
            self.bad('nmt command', f'{command:#04x}')

    def enter(self, state: str, why: str) -> None:
        """Enter PRE-OPERATIONAL or STOPPED (from OPERATIONAL: PDOs off, 0x6007 acts)."""
        if self.nmt == 'OPERATIONAL':
            self.leave_operational(f'{why}: left NMT OPERATIONAL for {state}')
        self.nmt = state

    def leave_operational(self, why: str) -> None:
        if self.nmt != 'OPERATIONAL':
            return
        self.target = 0  # the set-point's source (the RPDO) is gone
        self.pending.clear()
        self.communication_lost(why)

    def _load_pdos(self) -> None:
        """Read the PDO configuration from the object dictionary (entering OPERATIONAL)."""
        self.rpdos, self.tpdos, self.pending = {}, [], {}
        od = self.node.object_dictionary
        for comm in range(0x1400, 0x1600):
            if comm in od:
                pdo = self._pdo(comm)
                if pdo:
                    self.rpdos[pdo.cob_id] = pdo
        for comm in range(0x1800, 0x1A00):
            if comm in od:
                pdo = self._pdo(comm)
                if pdo:
                    self.tpdos.append(pdo)

    def _pdo(self, comm: int) -> _Pdo | None:
        cob = int(self.node.value(comm, 1))
        if cob & 0x80000000:
            return None
        mapping = comm + 0x0200
        n = int(self.node.value(mapping, 0))
        entries = []
        for sub in range(1, n + 1):
            e = int(self.node.value(mapping, sub))
            entries.append((e >> 16, (e >> 8) & 0xFF, e & 0xFF))
        return _Pdo(cob & 0x7FF, int(self.node.value(comm, 2)), entries)

    # ---- frames ---------------------------------------------------------------------------------
    def on_frame(self, can_id: int, data: bytes, now: float) -> None:
        """Take a frame from the bus (not SYNC: the emulator handles SYNC for all drives)."""
        if self.silent:
            return
        if can_id == 0x000:
            if len(data) != 2:
                self.bad('nmt length', f'{len(data)} bytes')
            elif data[1] in (0, self.id):
                self.nmt_command(data[0], now)
        elif can_id == 0x600 + self.id:
            if self.nmt != 'STOPPED':  # no SDO in STOPPED (CiA 301 §7.3.2.2.4)
                self.node.sdo.on_request(can_id, data, now)
        elif can_id in self.rpdos:
            if self.nmt == 'OPERATIONAL':
                self._on_rpdo(self.rpdos[can_id], data, now)
        elif 0x701 <= can_id <= 0x77F and (can_id - 0x700) in self.consumer.producers:
            self._on_heartbeat(can_id - 0x700, data, now)

    def _on_rpdo(self, pdo: _Pdo, data: bytes, now: float) -> None:
        size = sum(bits for _, _, bits in pdo.entries) // 8
        if len(data) < size:  # CiA 301: not processed, EMCY 0x8210
            self.bad('rpdo length', f'{len(data)} of {size} bytes on {pdo.cob_id:#05x}')
            if now - self.length_emcy_at >= EMCY_INHIBIT:
                self.length_emcy_at = now
                self.emcy(PDO_LENGTH)
            return
        if pdo.synchronous:
            if pdo.cob_id in self.pending:
                self._overwritten(pdo, self.pending[pdo.cob_id], data[:size], now)
            self.pending[pdo.cob_id] = bytes(data[:size])  # the last one before SYNC counts
        else:
            self._apply_pdo(pdo, bytes(data[:size]))

    def _overwritten(self, pdo: _Pdo, old: bytes, new: bytes, now: float) -> None:
        """Count (and now and then log) a synchronous RPDO that replaced one not yet applied."""
        self.rpdos_overwritten += 1
        if now - self.overwrite_logged_at >= 5.0:
            self.overwrite_logged_at = now
            self.log(
                f'drive {self.id}: RPDO {pdo.cob_id:#05x} {new.hex()} replaced {old.hex()} before '
                f'a SYNC applied it ({self.rpdos_overwritten} so far; only the last one counts)'
            )

    def _apply_pdo(self, pdo: _Pdo, data: bytes) -> None:
        offset = 0
        for index, sub, bits in pdo.entries:
            chunk = data[offset : offset + bits // 8]  # noqa: E203
            offset += bits // 8
            obj = self.node._find_object(index, sub)
            try:
                self.write(index, sub, obj.decode_raw(chunk))
                self.node.data_store.setdefault(index, {})[sub] = chunk
            except SdoAbortedError as exc:
                self.bad('rpdo value', f'{index:#06x}:{sub} refused ({exc.code:#010x})')

    def _on_heartbeat(self, producer: int, data: bytes, now: float) -> None:
        if len(data) != 1 or data[0] & 0x7F not in (0x00, 0x04, 0x05, 0x7F):
            self.bad('heartbeat', f'{len(data)} bytes from node {producer}')
            return
        if self.consumer.heard(producer, now) and self.heartbeat_lost:
            self.heartbeat_lost = False
            self.error_register &= ~0x10
            self.log(f'drive {self.id}: heartbeat of node {producer} back')

    # ---- the cycle (called by the emulator) -----------------------------------------------------
    def sync(self) -> None:
        """SYNC: the synchronous TPDOs with the values now, then the buffered RPDOs apply."""
        if self.silent or self.nmt != 'OPERATIONAL':
            return
        for pdo in self.tpdos:
            if pdo.trans_type == 0:
                self._transmit(pdo, only_changed=True)
            elif pdo.synchronous:
                pdo.count += 1
                if pdo.count >= pdo.trans_type:
                    pdo.count = 0
                    self._transmit(pdo)
        pending, self.pending = self.pending, {}
        for cob_id, data in pending.items():
            self._apply_pdo(self.rpdos[cob_id], data)

    def after_sample(self) -> None:
        """Send the event-driven TPDOs (254, 255) whose data changed."""
        if self.silent or self.nmt != 'OPERATIONAL':
            return
        for pdo in self.tpdos:
            if not pdo.synchronous:
                self._transmit(pdo, only_changed=True)

    def _transmit(self, pdo: _Pdo, *, only_changed: bool = False) -> None:
        data = b''.join(
            self.node.get_data(index, sub)[: bits // 8] for index, sub, bits in pdo.entries
        )
        if only_changed and data == pdo.last:
            return
        pdo.last = data
        self.send(pdo.cob_id, data)
        self.tpdos_sent += 1

    def torque(self, dt: float) -> float:
        """Return the torque [N m] the power stage applies over the next sample."""
        rated = int(self.node.value(OD.RATED_TORQUE)) * 1e-6
        limit = int(self.node.value(OD.MAX_TORQUE)) * rated
        self.limited = False
        tau = 0.0
        if self.silent:
            tau = 0.0
        elif self.sm.state is State.OPERATION_ENABLED and self.mode == MODE_CST:
            demand = self.target * rated
            self.limited = abs(demand) > limit
            tau = max(-limit, min(limit, demand))
        elif self.sm.state is State.QUICK_STOP_ACTIVE:
            option = self.sm.quick_stop_option
            index = PROFILE_DECEL if option in (1, 5) else QUICK_STOP_DECEL
            decel = int(self.node.value(index)) * self.params.rad_per_count
            tau = self.ramp.torque(self.omega, decel, limit, dt)
            self.limited = abs(tau) >= limit
        self.applied = tau
        return tau

    def observe(self, theta: float, omega: float) -> None:
        """Take the joint's state after the sample (a quick-stop ramp at standstill completes)."""
        self.theta, self.omega = theta, omega
        if self.sm.state is State.QUICK_STOP_ACTIVE and self.ramp.at_standstill(omega):
            if not self.sm.stopped:
                self.sm.standstill()
                self.log(f'drive {self.id}: quick stop at standstill, {self.sm.state.value}')
            if self.sm.state is not State.QUICK_STOP_ACTIVE:
                self.ramp.stop()

    def tick(self, now: float) -> float:
        """Heartbeat production and consumption at ``now``; return the next time it is due."""
        if self.silent:
            return math.inf
        if self.beat_restart:
            self.beat_restart = False
            period = self._heartbeat_period()
            self.next_beat = now + period if period else math.inf
        if now >= self.next_beat:
            self.send(0x700 + self.id, bytes([NMT_CODES[self.nmt]]))
            period = self._heartbeat_period()
            self.next_beat = max(self.next_beat + period, now) if period else math.inf
        for producer in self.consumer.expired(now):
            self._heartbeat_timeout(producer)
        return min(self.next_beat, self.consumer.next_deadline())

    def _heartbeat_period(self) -> float:
        return int(self.node.value(OD.HEARTBEAT_PRODUCER)) / 1000.0

    def _heartbeat_timeout(self, producer: int) -> None:
        self.heartbeat_lost = True
        self.error_register |= 0x10  # communication error
        self.emcy(HEARTBEAT_LOST)
        self.log(f'drive {self.id}: EMCY 0x8130: heartbeat of node {producer} lost')
        self.communication_lost(f'heartbeat of node {producer} lost')


def _register_bit(code: int) -> int:
    """Return the error register (0x1001) bit of an EMCY error code's class."""
    cls = code >> 12
    if code >> 8 == 0x81:
        return 0x10  # communication
    return {0x2: 0x02, 0x3: 0x04, 0x4: 0x08, 0xF: 0x80}.get(cls, 0x20 if cls in (0x8, 0x5) else 0)


def _restricted(can_id: int) -> bool:
    """Return whether no PDO may use a CAN-ID (CiA 301 §7.3.5: NMT, EMCY, SDO, heartbeat...)."""
    return (
        can_id <= 0x7F
        or 0x101 <= can_id <= 0x180
        or 0x581 <= can_id <= 0x5FF
        or 0x601 <= can_id <= 0x67F
        or 0x6E0 <= can_id <= 0x6FF
        or can_id >= 0x701
    )
