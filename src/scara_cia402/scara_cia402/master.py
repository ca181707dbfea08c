"""
The hardware bridge's backend ``canopen``: the CANopen master of the two CiA 402 joint drives.

:class:`CanopenBackend` implements :class:`scara_hardware.interface.Backend` (installed under the
entry-point group ``scara_hardware.backends`` as ``canopen``).  The drives brake on their own:
a controlled stop is their quick stop (0x605A, 0x6085), asked through ``want``.

On python-canopen over python-can (SocketCAN ``can0`` on a real bus, ``udp_multicast`` between
processes for the emulator), as the bus description (:mod:`.bus`) says.  At start-up, for each
drive, by SDO in PRE-OPERATIONAL: the DCF's values (python-canopen's ``load_configuration``), the
identity (0x1018) checked against the description, cyclic synchronous torque (bit 9 of 0x6502;
0x6060 = 10, read back in 0x6061), the rated torque (0x6076) read and the max torque (0x6072)
written from the model's torque limits, the quick stop option (0x605A), the PDO mapping (RPDO1
controlword + target torque, TPDO1 statusword + position, TPDO2 velocity + torque + mode display,
all synchronous), the description's own SDO writes, the drive's heartbeat producer time (0x1017)
and last its consumer of the master's heartbeat (0x1016) with the abort connection option
(0x6007): a drive whose master dies stops itself.  Then NMT OPERATIONAL.

Its own thread (the ``realtime.*`` settings apply to it) runs the cycle on absolute deadlines
(with ``sync_hold``, the emulator's board-synchronous runs, a SYNC waits for the last sample's
command and a late one moves the later deadlines with it):

1. each drive's RPDO with ONE controlword (:class:`.commander.DriveCommander`) and its target;
2. SYNC — the RPDOs take effect at this SYNC (CiA 301) — and the master's heartbeat when due;
3. the drives' TPDOs of this SYNC gathered: the sample (stamped with the SYNC's deadline) goes to
   the bridge; each drive's statusword, mode display and heartbeat (age AND NMT state) checked.

SYNC keeps running while any drive may apply torque, so every zero, quick stop and state change
reaches the drives; a clean stop (:meth:`CanopenBackend.stop`) quick-stops every enabled drive,
keeps SYNCing until no drive is enabled or ramping, then puts the drives in PRE-OPERATIONAL.

Faults (``on_fault(kind, text)``; the bridge latches them, every torque goes to zero and the
enabled drives quick-stop): ``heartbeat`` — a drive silent for its timeout, or its heartbeat says
it is not OPERATIONAL (pre-operational, stopped); ``drive`` — an EMCY, a drive in FAULT, a boot-up
(the drive reset: configured again on ``~/reset``), the mode display not 10, a state not reached
in its bound, a drive whose TPDOs stop; ``can_bus`` — a transmit error (bus-off), another SYNC
producer, another master's RPDOs or heartbeat, two devices answering with one node id.  A
transmit error never stops the thread: it keeps its period and recovers when the bus returns.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
import math
import struct
import threading
import time
from typing import Callable, Sequence

from scara_hardware.interface import Backend, BusEvents, JointSample
from vsfuzzy_params.realtime import apply_thread_settings, LatenessCounter, RealtimeSettings

from .bus import apply_overrides, BusDescription, default_bus_file, default_eds, load_bus
from .bus import load_object_dictionary
from .commander import DriveCommander
from .drive_profile import EMCY_CODES, MODE_CST, OD, State, state_of, stop_receiving, Units

__all__ = ['CanopenSample', 'CanopenBackend', 'CanopenError', 'ECHOING_INTERFACES']

# Interfaces on which a node receives the frames it sends itself (python-can's udp_multicast
# loops multicast back to every socket of the group; SocketCAN does not give a socket its own).
ECHOING_INTERFACES = frozenset({'udp_multicast'})
NMT_STATES = {0x00: 'BOOT-UP', 0x04: 'STOPPED', 0x05: 'OPERATIONAL', 0x7F: 'PRE-OPERATIONAL'}
SUPPORTED_CST = 1 << 9  # 0x6502 bit 9: cyclic synchronous torque
MISSED_SYNCS = 10  # SYNCs in a row without a drive's TPDOs: a fault (its heartbeat may still run)
CONFLICTING_SYNCS = 5  # SYNCs in a row with two different frames of one TPDO: two devices


class CanopenError(RuntimeError):
    """The bus or a drive cannot be used; the message says which and why."""


class BusSendError(CanopenError):
    """A frame could not be sent (bus-off, the interface down)."""


class BusFailed(CanopenError):
    """The bus's receive side died: open it again."""


class Reconfigure(CanopenError):
    """A reset drive is to be configured again (on ``~/reset``)."""


@dataclass
class CanopenSample:
    """One SYNC's values of both drives, as on the bus."""

    cycle: int
    stamp_ns: int
    statusword: tuple[int, int]
    position: tuple[int, int]  # counts
    velocity: tuple[int, int]  # counts/s
    torque: tuple[int, int]  # per mille of the rated torque


def _network_class():
    """Return a python-canopen Network class that counts what it sends, naming a failed send."""
    import canopen

    class CountingNetwork(canopen.Network):
        def __init__(self) -> None:
            super().__init__()
            self.sent: dict[int, int] = {}

        def send_message(self, can_id: int, data: bytes, remote: bool = False) -> None:
            try:
                super().send_message(can_id, data, remote)
            except Exception as exc:  # noqa: BLE001 - python-can's CanError, OSError, ...
                raise BusSendError(f'cannot send on the CAN bus: {type(exc).__name__}: {exc}')
            self.sent[can_id] = self.sent.get(can_id, 0) + 1

    return CountingNetwork


class _Drive:
    """What the master knows of one drive."""

    def __init__(self, node, joint: int, description, commander: DriveCommander) -> None:
        self.node, self.joint, self.description = node, joint, description
        self.commander = commander
        self.heartbeat = 0.0  # monotonic time of the last heartbeat
        self.nmt = 0x05  # the NMT state its last heartbeat said
        self.in_operational = False  # a heartbeat has said OPERATIONAL since it was started
        self.started = 0.0  # monotonic time of its NMT start
        self.booted = False  # a boot-up message since it was configured
        self.frames = [None, None]  # (cycle, values) of TPDO1 and TPDO2
        self.conflicts = 0  # SYNCs in a row with two different frames of one of its TPDOs
        self.conflicting = False  # this SYNC
        self.missed = 0  # SYNCs in a row without its TPDOs (counted once it answered)
        self.answered = False  # a complete sample since it was configured
        self.target = 0  # per mille, as commanded
        self.word: int | None = None  # the last statusword
        self.mode = MODE_CST
        self.subscribed = False

    @property
    def name(self) -> str:
        return f'drive {self.node.id} (joint {self.joint + 1})'

    @property
    def state(self) -> State | None:
        return None if self.word is None else state_of(self.word)


class CanopenBackend(Backend):
    """
    The CANopen master (see the module docstring).

    Callbacks, called on its thread with :attr:`lock` held: ``on_sample(CanopenSample, now_ns)``,
    ``on_up()``, ``on_lost(why)``, ``on_fault(kind, text)``, ``on_error(text)``.  ``want()`` (also
    under the lock) returns what the drives should do: 'enabled', 'disabled' or 'quick_stop'.
    ``ods``: each drive's checked object dictionary (:func:`.bus.load_object_dictionary`).
    """

    title = 'CiA 402 drives'
    brakes_itself = True

    def __init__(
        self,
        bus: BusDescription,
        ods: Sequence,
        *,
        counts_per_rev: Sequence[int],
        signs: Sequence[int],
        offsets: Sequence[float],
        torque_limits: Sequence[float],
        sample_time: float,
        enable_timeout: float = 0.5,
        disable_timeout: float = 0.1,
        allow_unwatched: bool = False,
        sync_hold: float = 0.0,
        realtime: RealtimeSettings = RealtimeSettings(),
        clock_ns: Callable[[], int] = time.time_ns,
        on_sample: Callable,
        on_up: Callable,
        on_lost: Callable,
        on_fault: Callable,
        on_error: Callable,
        want: Callable[[], str],
    ) -> None:
        self.bus = bus
        self.ods = tuple(ods)
        self.scale = [
            (
                d.counts_per_rev or int(counts_per_rev[j]),
                d.sign or int(signs[j]),
                float(offsets[j]) if d.offset is None else d.offset,
            )
            for j, d in enumerate(bus.drives)
        ]
        self.torque_limits = tuple(torque_limits)
        self.sample_time = sample_time
        self.allow_unwatched = allow_unwatched
        self.sync_hold = sync_hold
        self.answered_cycle = -1  # the newest sample a fresh command answered (cycle number)
        self._commanders = self._make_commanders(enable_timeout, disable_timeout)
        self.realtime = realtime
        self.clock_ns = clock_ns
        self.on_sample, self.on_up, self.on_lost = on_sample, on_up, on_lost
        self.on_fault, self.on_error, self.want = on_fault, on_error, want
        self.lock = threading.RLock()
        self._frames = threading.Condition(self.lock)
        self._stop = threading.Event()
        self._closing = False
        self._thread = threading.Thread(target=self._loop, name='canopen-sync', daemon=True)
        self._init_state()
        self._init_counters()
        where = f'{bus.interface} {bus.channel}' + (f' port {bus.port}' if bus.port else '')
        self.where = f'{where}, nodes {list(bus.node_ids)}'

    def _make_commanders(self, enable_timeout: float, disable_timeout: float) -> list:
        """One DriveCommander per drive, its bounds in cycles (3 at least)."""
        cycles = lambda s: max(3, int(math.ceil(s / self.sample_time)))  # noqa: E731
        return [
            DriveCommander(
                enable_cycles=cycles(enable_timeout),
                disable_cycles=cycles(disable_timeout),
                quick_stop_cycles=cycles(d.quick_stop_timeout),
            )
            for d in self.bus.drives
        ]

    def _init_state(self) -> None:
        """Start with the bus and the drives unknown: nothing connected, nothing heard."""
        self.network = None
        self.drives: list[_Drive] = []
        self.units: list[Units] | None = None
        self.up = False
        self.bus_ok = True
        self.cycle = 0
        self.reset_requested = False
        self.echo = 1 if self.bus.interface in ECHOING_INTERFACES else 0
        self.heard: dict[int, int] = {}  # frames received on the COB-IDs only this master sends
        self._last_beat = 0.0
        self._beat_lock = threading.Lock()
        self._listening = 0.0  # monotonic time the cycles last resumed after a stall
        self._last_check = math.inf
        self._stamp0 = 0
        self._reported: set[tuple[str, str]] = set()

    def _init_counters(self) -> None:
        """Set the counts and lateness figures of /diagnostics to zero."""
        self.held = LatenessCounter(threshold=0.5e-3)  # SYNCs held for the command
        # Where late cycles come from: SYNC later than its deadline by > 0.5 ms (lateness); of
        # those, the thread woke late from a sleep to the deadline (wakeups: the scheduler or
        # the GIL), or the drives' answer to the last SYNC took longer than a period (answers).
        self.lateness = LatenessCounter(threshold=0.5e-3)
        self.wakeups = LatenessCounter(threshold=0.5e-3)
        self.answers = LatenessCounter(threshold=self.sample_time)
        self.realtime_applied: list[str] = []
        self.counts = {
            'syncs': 0,
            'samples': 0,
            'incomplete_samples': 0,
            'unanswered_syncs': 0,
            'bad_frames': 0,
            'duplicate_frames': 0,
            'emcy': 0,
            'heartbeat_losses': 0,
            'configurations': 0,
            'tx_errors': 0,
            'foreign_frames': 0,
        }

    @classmethod
    def from_parameters(cls, p, model, events: BusEvents, realtime, clock_ns):
        """Return the master of the bus the parameters describe; ValueError (BusError) if bad."""
        bus = apply_overrides(load_bus(p['bus_file'] or default_bus_file()), p, str(default_eds()))
        unwatched = p['allow_unwatched_drives']
        checked = [
            load_object_dictionary(d.eds, d.node_id, allow_unwatched=unwatched) for d in bus.drives
        ]
        for _, warning in checked:
            if warning:
                events.warning(warning + ' (accepted: allow_unwatched_drives)')
        backend = cls(
            bus,
            [od for od, _ in checked],
            counts_per_rev=[int(c) for c in p['counts_per_rev']],
            signs=[int(x) for x in p['signs']],
            offsets=list(p['offsets']),
            torque_limits=model.torque_limits,
            sample_time=model.sample_time,
            allow_unwatched=unwatched,
            sync_hold=p['sync_hold'],
            realtime=realtime,
            clock_ns=clock_ns,
            on_sample=lambda sample, now: events.sample(backend.joint_sample(sample)),
            on_up=lambda: events.up(f'drives configured ({backend.where}), operational'),
            on_lost=lambda why: events.lost('the CAN bus to the drives', why),
            on_fault=events.fault,
            on_error=events.error,
            want=events.want,
        )
        return backend

    def joint_sample(self, st: CanopenSample) -> JointSample:
        """Return a SYNC's values in SI units (the units read from each drive at set-up)."""
        u = self.units
        return JointSample(
            st.stamp_ns,
            [u[j].position(st.position[j]) for j in (0, 1)],
            [u[j].velocity(st.velocity[j]) for j in (0, 1)],
            [u[j].torque(st.torque[j]) for j in (0, 1)],
        )

    def command(self, torque: tuple[float, float], enable: bool) -> None:
        """Take torques [N m, within the limits]: per mille of each drive's rated torque."""
        u = self.units
        targets = (0, 0) if u is None else tuple(u[j].per_mille(torque[j]) for j in (0, 1))
        self.send_command(targets, enable)

    def answered(self, stamp: int) -> None:
        self.command_answered(stamp)

    def reset(self) -> None:
        self.request_reset()

    def diagnostics(self) -> dict:
        return self.figures()

    def summary(self) -> str:
        c = self.counts
        return (
            f'{c["samples"]} samples of {c["syncs"]} SYNCs, incomplete {c["incomplete_samples"]}, '
            f'bad frames {c["bad_frames"]}, EMCY {c["emcy"]}'
        )

    def describe(self) -> str:
        return f'canopen ({self.where})'

    # ---- the bridge's calls (any thread) --------------------------------------------------------
    def start(self) -> None:
        self._thread.start()

    def send_command(self, targets: tuple[int, int], enable: bool) -> None:
        """Take the targets [per mille] (0 unless ``enable``): they go with the next SYNC."""
        with self.lock:
            for d in self.drives:
                d.target = targets[d.joint] if enable else 0

    def command_answered(self, stamp_ns: int) -> None:
        """Note that a fresh command answering the sample stamped ``stamp_ns`` came (sync_hold)."""
        with self._frames:
            cycle = round((stamp_ns - self._stamp0) / (self.sample_time * 1e9))
            if cycle > self.answered_cycle:
                self.answered_cycle = cycle
                self._frames.notify_all()

    def _hold_for_command(self, k: int, deadline: float) -> None:
        """
        Wait (``sync_hold`` at most) for the command answering sample k - 1 before SYNC k.

        Board-synchronous runs on the emulator: a loaded host's late answer still takes effect
        at this SYNC.  Enabled, a SYNC that goes without that command (the answer later than
        its deadline and the hold) is counted: ``can_unanswered_syncs``, the samples whose
        drives kept an older torque.
        """
        with self._frames:
            if k == 0 or self.want() != 'enabled':
                return
            if self.sync_hold > 0.0:
                end = deadline + self.sync_hold
                while self.answered_cycle < k - 1 and time.monotonic() < end:
                    self._frames.wait(end - time.monotonic())
                self.held.record(time.monotonic() - deadline)
            if self.answered_cycle < k - 1:
                self.counts['unanswered_syncs'] += 1

    def request_reset(self) -> None:
        """Clear drive faults (a fault-reset edge) and configure reset drives again."""
        with self.lock:
            self.reset_requested = True

    def stop(self, timeout: float | None = None) -> None:
        """
        Stop under control.

        Quick stop of every enabled drive, SYNCs until none is enabled or ramping (bounded by
        the longest quick-stop timeout + 0.5 s), then PRE-OPERATIONAL.
        """
        with self.lock:
            self._closing = True
        bound = max(d.quick_stop_timeout for d in self.bus.drives) + 0.5
        if self._thread.is_alive():
            self._thread.join(timeout=bound + 1.0 if timeout is None else timeout)
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)

    def close(self) -> None:
        """Leave the bus (after :meth:`stop`)."""
        with self.lock:
            network, self.network = self.network, None
        if network is not None:
            try:
                network.disconnect()
            except Exception:  # noqa: BLE001 - leaving a bus that already failed
                pass

    def figures(self) -> dict:
        with self.lock:
            return {
                **{f'can_{k}': v for k, v in self.counts.items()},
                'drive_states': ', '.join(
                    f'{d.node.id}: {d.state.value if d.state else "?"}' for d in self.drives
                ),
                **self.lateness.figures(),
                'late_wakeups': self.wakeups.late,
                'max_wakeup_lateness_ms': round(self.wakeups.max * 1e3, 3),
                'slow_answers': self.answers.late,
                'max_answer_ms': round(self.answers.max * 1e3, 3),
                'held_syncs': self.held.late,
                'max_hold_ms': round(self.held.max * 1e3, 3),
                'realtime': ', '.join(self.realtime_applied) or 'off',
            }

    # ---- bus callbacks (python-can's receive thread) ------------------------------------------
    def _on_tpdo(self, drive: _Drive, which: int, pdo_map) -> None:
        data = bytes(pdo_map.data)
        try:
            values = struct.unpack('<Hi', data) if which == 0 else struct.unpack('<ihb', data)
        except struct.error:
            with self.lock:
                self.counts['bad_frames'] += 1
            return
        with self._frames:
            previous = drive.frames[which]
            if previous is not None and previous[0] == self.cycle:
                # A second frame of this COB-ID in one cycle: a frame of the last cycle that came
                # late, or another device with this node id (CAN has no sender authentication).
                # The newest is kept; different ones SYNC after SYNC are a fault (_check).
                self.counts['duplicate_frames'] += 1
                drive.conflicting = drive.conflicting or previous[1] != values
            drive.frames[which] = (self.cycle, values)
            if all(f is not None and f[0] == self.cycle for f in drive.frames):
                self._frames.notify_all()  # the drive's sample is whole: one wake-up, not two

    def _on_heartbeat(self, drive: _Drive, state: int) -> None:
        with self.lock:
            drive.heartbeat = time.monotonic()
            if state == 0x00:
                drive.booted = True
            else:
                drive.nmt = state
                drive.in_operational = drive.in_operational or state == 0x05

    def _on_emcy(self, drive: _Drive, error) -> None:
        with self.lock:
            if error.code == 0:  # error reset
                return
            self.counts['emcy'] += 1
            name = EMCY_CODES.get(error.code, 'unknown error code')
            self.on_fault(
                'drive',
                f'{drive.name} EMCY {error.code:#06x} {name}, error register '
                f'{error.register:#04x}',
            )

    def _on_own_cob(self, can_id, data, timestamp) -> None:
        with self.lock:
            self.heard[can_id] = self.heard.get(can_id, 0) + 1

    # ---- configuration ----------------------------------------------------------------------
    def _connect(self) -> None:
        b = self.bus
        network = _network_class()()
        options = {'bitrate': b.bitrate} if b.interface == 'socketcan' else {}
        if b.interface == 'udp_multicast' and b.port:
            options['port'] = b.port
        try:
            network.connect(interface=b.interface, channel=b.channel, **options)
        except Exception as exc:  # noqa: BLE001 - python-can raises many kinds
            raise CanopenError(f'cannot open the CAN bus {self.where}: {exc}') from None
        self.network = network
        self.drives = []
        for joint, (description, od) in enumerate(zip(b.drives, self.ods)):
            node = network.add_node(description.node_id, od)
            drive = _Drive(node, joint, description, self._commanders[joint])
            node.nmt.add_heartbeat_callback(lambda s, d=drive: self._on_heartbeat(d, s))
            node.emcy.add_callback(lambda e, d=drive: self._on_emcy(d, e))
            self.drives.append(drive)
        own = [0x80, 0x700 + b.master_node_id] + [0x200 + d.node_id for d in b.drives]
        for cob in own:
            network.subscribe(cob, self._on_own_cob)

    def _beat(self) -> None:
        """Send the master's heartbeat when due (the cycle's thread; in set-up also a helper's)."""
        with self._beat_lock:
            now = time.monotonic()
            if now - self._last_beat >= self.bus.master_heartbeat_time:
                self._last_beat = now
                self.network.send_message(0x700 + self.bus.master_node_id, bytes([0x05]))

    def _beat_until(self, done: threading.Event) -> None:
        """
        Beat while the drives are configured by SDO (no drive is enabled then).

        One drive's slow SDO answer (a timeout is 0.3 s, a drive's consumer of our heartbeat
        0.2 s) must not make another drive, already watching us, miss a beat.  The cycles beat
        on their own thread: a stalled control loop is never covered by this one.
        """
        while not done.wait(0.5 * self.bus.master_heartbeat_time):
            try:
                self._beat()
            except BusSendError:
                pass  # the SDO transfer fails too, and says so on the configuring thread

    def _sdo(self, d: _Drive, what: str, action: Callable):
        """Run one SDO transfer (heartbeat kept); CanopenError naming the drive and the object."""
        self._beat()
        try:
            return action()
        except BusSendError:
            raise
        except Exception as exc:  # noqa: BLE001 - SDO timeouts and aborts
            raise CanopenError(
                f'{d.name}: {what}: {type(exc).__name__}: {" ".join(str(exc).split())[:160]}'
            ) from None

    def _configure(self) -> list[Units]:
        """Configure every drive by SDO (see the module docstring); return the units."""
        done = threading.Event()
        beats = threading.Thread(
            target=self._beat_until, args=(done,), name='canopen-setup-heartbeat', daemon=True
        )
        beats.start()
        try:
            return self._configure_drives()
        finally:
            done.set()
            beats.join()

    def _configure_drives(self) -> list[Units]:
        units = []
        for d in self.drives:
            units.append(self._configure_drive(d))
        # Last, once every drive's SDO configuration is done: each drive's consumer of our
        # heartbeat (a slow SDO answer of one drive must not make another miss a beat).
        for d in self.drives:
            self._watch_master(d)
        for d in self.drives:
            operational = lambda d=d: setattr(d.node.nmt, 'state', 'OPERATIONAL')  # noqa: E731
            self._sdo(d, 'NMT operational', operational)
            d.heartbeat = time.monotonic()
            d.nmt, d.booted, d.missed, d.word, d.answered = 0x05, False, 0, None, False
            d.in_operational = False  # heartbeats sent before the NMT start may still come
            d.started = time.monotonic()
            d.commander.forget()
        self.counts['configurations'] += 1
        return units

    def _configure_drive(self, d: _Drive) -> Units:
        node, desc = d.node, d.description
        sdo = node.sdo
        self._sdo(d, 'NMT pre-operational', lambda: setattr(node.nmt, 'state', 'PRE-OPERATIONAL'))
        self._sdo(d, 'the DCF values', node.load_configuration)
        self._check_identity(d)
        modes = int(self._sdo(d, 'read 0x6502', lambda: sdo[OD.SUPPORTED_MODES].raw))
        if not modes & SUPPORTED_CST:
            raise CanopenError(
                f'{d.name}: 0x6502 {modes:#010x} does not list cyclic synchronous torque (bit 9)'
            )
        self._sdo(d, 'write 0x6060', lambda: setattr(sdo[OD.MODES], 'raw', MODE_CST))
        display = int(self._sdo(d, 'read 0x6061', lambda: sdo[OD.MODES_DISPLAY].raw))
        if display != MODE_CST:
            raise CanopenError(f'{d.name}: mode {display} after asking for {MODE_CST} (CST)')
        rated = int(self._sdo(d, 'read 0x6076', lambda: sdo[OD.RATED_TORQUE].raw))
        if rated <= 0:
            raise CanopenError(f'{d.name}: rated torque 0x6076 is {rated} mN m')
        counts, sign, offset = self.scale[d.joint]
        unit = Units(counts, rated, sign, offset)
        limit = max(1, min(0xFFFF, int(self.torque_limits[d.joint] / (rated * 1e-6))))
        self._sdo(d, 'write 0x6072', lambda: setattr(sdo[OD.MAX_TORQUE], 'raw', limit))
        option = desc.quick_stop_option
        self._sdo(d, 'write 0x605A', lambda: setattr(sdo[OD.QUICK_STOP_OPTION], 'raw', option))
        self._map_pdos(d)
        for index, sub, value in desc.sdo:
            self._sdo(d, f'write {index:#06x}:{sub}', lambda i=index, s=sub, v=value: self._write(
                node, i, s, v))
        producer = int(round(desc.heartbeat_time * 1e3))
        self._sdo(d, 'write 0x1017', lambda: setattr(sdo[OD.HEARTBEAT_PRODUCER], 'raw', producer))
        return unit

    @staticmethod
    def _write(node, index: int, sub: int, value: int) -> None:
        obj = node.sdo[index]
        (obj[sub] if isinstance(obj, Mapping) else obj).raw = value

    def _check_identity(self, d: _Drive) -> None:
        desc = d.description
        for sub, want, name in (
            (1, desc.vendor_id, 'vendor id'),
            (2, desc.product_code, 'product code'),
        ):
            if want is None:
                continue
            got = int(self._sdo(d, f'read 0x1018:{sub}', lambda s=sub: d.node.sdo[0x1018][s].raw))
            if got != want:
                raise CanopenError(
                    f'{d.name}: {name} {got:#010x}, the bus description expects {want:#010x}'
                )

    def _map_pdos(self, d: _Drive) -> None:
        node = d.node
        self._sdo(d, 'read the PDO configuration', lambda: (node.tpdo.read(), node.rpdo.read()))
        for pdo, objects in (
            (node.tpdo[1], (OD.STATUSWORD, OD.POSITION_ACTUAL)),
            (node.tpdo[2], (OD.VELOCITY_ACTUAL, OD.TORQUE_ACTUAL, OD.MODES_DISPLAY)),
            (node.rpdo[1], (OD.CONTROLWORD, OD.TARGET_TORQUE)),
        ):
            pdo.clear()
            for index in objects:
                pdo.add_variable(index)
            pdo.trans_type = 1
            pdo.enabled = True
        self._sdo(d, 'write the PDO configuration', lambda: (node.tpdo.save(), node.rpdo.save()))
        if not d.subscribed:
            node.tpdo[1].add_callback(lambda m, d=d: self._on_tpdo(d, 0, m))
            node.tpdo[2].add_callback(lambda m, d=d: self._on_tpdo(d, 1, m))
            d.subscribed = True
        stop_receiving(self.network, node.rpdo[1])  # the master sends it, does not take it

    def _watch_master(self, d: _Drive) -> None:
        """0x1016: consume the master's heartbeat; 0x6007: what to do when it stops."""
        from canopen.sdo import SdoAbortedError

        desc = d.description
        if 0x1016 not in d.node.object_dictionary or 0x6007 not in d.node.object_dictionary:
            return  # accepted at start-up (allow_unwatched_drives) with a warning
        entry = (self.bus.master_node_id << 16) | int(round(desc.master_timeout * 1e3))
        sdo = d.node.sdo
        option = desc.abort_connection_option
        try:
            self._beat()
            sdo[OD.ABORT_CONNECTION].raw = option
            sdo[OD.HEARTBEAT_CONSUMER][1].raw = entry
        except SdoAbortedError as exc:
            if exc.code not in (0x06020000, 0x06090011):  # no such object / sub-index
                raise CanopenError(f'{d.name}: write 0x6007 / 0x1016: {exc}') from None
            text = (
                f'{d.name} has no heartbeat consumer 0x1016 or abort connection option 0x6007 '
                f'(SDO abort {exc.code:#010x}): it would keep its last torque if the bridge died'
            )
            if not self.allow_unwatched:
                raise CanopenError(text + '; set allow_unwatched_drives to accept that') from None
            self.on_error(text + ' (accepted: allow_unwatched_drives)')
        except BusSendError:
            raise
        except Exception as exc:  # noqa: BLE001 - SDO timeouts
            raise CanopenError(f'{d.name}: write 0x6007 / 0x1016: {exc}') from None

    # ---- the cycle ----------------------------------------------------------------------------
    def _wanted(self) -> str:
        return 'disabled' if self._closing else self.want()

    def _command(self) -> None:
        """Each drive's RPDO: one controlword (its commander's) and the target (lock held)."""
        want = self._wanted()
        for d in self.drives:
            decision = d.commander.step(d.word, want, reset=self.reset_requested)
            if decision.fault:
                self.on_fault('drive', f'{d.name} {decision.fault}')
            ok = decision.torque and d.mode == MODE_CST and self.bus_ok
            pdo = d.node.rpdo[1]
            pdo[OD.CONTROLWORD].raw = decision.control
            pdo[OD.TARGET_TORQUE].raw = d.target if ok else 0
            pdo.transmit()

    def _send_cycle(self, k: int, deadline: float) -> None:
        """RPDOs, SYNC and the heartbeat of cycle ``k``; a failed send is a ``can_bus`` fault."""
        try:
            self._command()
            self.cycle = k
            for d in self.drives:
                d.frames = [None, None]
            self.network.sync.transmit()
            self.counts['syncs'] += 1
            self._beat()
        except BusSendError as exc:
            self.counts['tx_errors'] += 1
            if self.bus_ok:
                self.bus_ok = False
                self.on_fault('can_bus', f'CAN transmit failed ({exc}); every torque zero')
            return
        if not self.bus_ok:
            self.bus_ok = True
            self.on_error(f'CAN bus {self.where} sends again (the fault stays until ~/reset)')

    def _gather(self, cycle: int, deadline: float) -> CanopenSample | None:
        """Wait until both drives' TPDOs of ``cycle`` are in (or ``deadline``); the sample."""
        with self._frames:
            now = time.monotonic()
            awaited = [now - d.heartbeat <= d.description.heartbeat_timeout for d in self.drives]
            while True:
                have = [
                    all(f is not None and f[0] == cycle for f in d.frames) for d in self.drives
                ]
                if all(h or not a for h, a in zip(have, awaited)):
                    break
                left = deadline - time.monotonic()
                if left <= 0.0 or not self.bus_ok:
                    break
                self._frames.wait(left)
            for d, ok in zip(self.drives, have):
                if self.bus_ok and (ok or d.answered):
                    d.missed = 0 if ok else d.missed + 1
                d.answered = d.answered or ok
                d.conflicts = d.conflicts + 1 if d.conflicting else 0
                d.conflicting = False
                if ok:
                    d.word = d.frames[0][1][0]
                    d.mode = d.frames[1][1][2]
            if not all(have):
                self.counts['incomplete_samples'] += 1
                return None
            (s0, p0), (v0, t0, _) = (f[1] for f in self.drives[0].frames)
            (s1, p1), (v1, t1, _) = (f[1] for f in self.drives[1].frames)
            return CanopenSample(cycle, 0, (s0, s1), (p0, p1), (v0, v1), (t0, t1))

    def _check(self) -> None:
        """Each drive's heartbeat, NMT state, mode, TPDOs; strangers on the bus (lock held)."""
        now = time.monotonic()
        if now - self._last_check > 10 * self.sample_time:  # this thread stalled since
            self._listening = now
        self._last_check = now
        for d in self.drives:
            # Heard since we listen: after a stall of this thread (the host, the GIL) the
            # receive thread gets its chance before a drive is called silent.
            silent = now - max(d.heartbeat, self._listening) > d.description.heartbeat_timeout
            if d.booted:
                self._fault(
                    'drive', f'{d.name} reset (boot-up message): configured again on ~/reset'
                )
            elif not d.in_operational and now - d.started > d.description.heartbeat_timeout + 0.1:
                self._fault('heartbeat', f'{d.name} never said OPERATIONAL after its NMT start')
            elif silent or (d.in_operational and d.nmt != 0x05):
                why = (
                    f'silent for more than {d.description.heartbeat_timeout * 1e3:.0f} ms'
                    if silent
                    else f'says NMT {NMT_STATES.get(d.nmt, hex(d.nmt))}'
                )
                if self._fault('heartbeat', f'heartbeat lost: {d.name} {why}'):
                    self.counts['heartbeat_losses'] += 1
            elif d.missed >= MISSED_SYNCS:
                self._fault('drive', f'{d.name} sent no PDO for {d.missed} SYNCs')
            if d.mode != MODE_CST:
                self._fault('drive', f'{d.name} mode display {d.mode}, not {MODE_CST} (CST)')
            if d.conflicts >= CONFLICTING_SYNCS:
                self._fault(
                    'can_bus', f'two devices answer as node {d.node.id} (its TPDOs differ)'
                )
        sent = self.network.sent
        for cob, heard in self.heard.items():
            extra = heard - self.echo * sent.get(cob, 0)
            if extra > 0:
                self.counts['foreign_frames'] += extra
                self.heard[cob] -= extra
                who = 'another SYNC producer' if cob == 0x80 else 'another master'
                self._fault('can_bus', f'{who} on the bus (frames on COB-ID {cob:#05x})')

    def _fault(self, kind: str, text: str) -> bool:
        """Report a fault once per kind and text until ``~/reset``; True when reported now."""
        if (kind, text) in self._reported:
            return False
        self._reported.add((kind, text))
        self.on_fault(kind, text)
        return True

    def _stopped_safely(self) -> bool:
        return all(
            d.state not in (State.OPERATION_ENABLED, State.QUICK_STOP_ACTIVE) for d in self.drives
        )

    def _loop(self) -> None:
        try:
            self.realtime_applied = apply_thread_settings(self.realtime)
        except Exception as exc:  # noqa: BLE001 - reported, the loop runs without them
            self.on_error(f'real-time settings: {exc}')
        while not self._stop.is_set() and not (self._closing and not self.up):
            try:
                self._session()
                return
            except CanopenError as exc:
                with self.lock:
                    if not isinstance(exc, Reconfigure):
                        self.on_error(str(exc))
                    if self.up:
                        self.up = False
                        self.on_lost(str(exc))
                if isinstance(exc, BusFailed):
                    self.close()
                if self._closing:
                    return
                self._stop.wait(0.05 if isinstance(exc, Reconfigure) else 1.0)  # and try again
            except Exception as exc:  # noqa: BLE001 - a driver thread must not die silently
                with self.lock:
                    self.on_fault(
                        'internal',
                        f'internal error in the CANopen thread: {type(exc).__name__}: {exc}',
                    )
                self._stop.wait(1.0)

    def _session(self) -> None:
        """Connect, configure, run the cycles until stopped (CanopenError: start again)."""
        if self.network is None:
            self._connect()
        units = self._configure()  # without the lock: the bus thread takes it
        with self.lock:
            self.units = units
            self.up = True
            self._reported = set()
            self.on_up()
        self._cycles()
        self._leave()

    def _leave(self) -> None:
        """After a clean stop: PRE-OPERATIONAL (no PDOs), then the heartbeat ends with us."""
        for d in self.drives:
            try:
                d.node.nmt.state = 'PRE-OPERATIONAL'
            except Exception:  # noqa: BLE001 - the bus may be gone; the drives watch our heartbeat
                pass

    def _cycles(self) -> None:
        period = self.sample_time
        period_ns = int(round(period * 1e9))
        bound = max(d.quick_stop_timeout for d in self.bus.drives) + 0.5
        t0 = time.monotonic()
        stamp0 = self._stamp0 = self.clock_ns()
        self.answered_cycle = -1
        closing_since = None
        # (never so long that the drives miss the master's heartbeat)
        max_wait = max(
            2 * period,
            min(min(d.heartbeat_timeout, 0.5 * d.master_timeout) for d in self.bus.drives),
        )
        k = 0
        while not self._stop.is_set():
            deadline = t0 + k * period
            now = time.monotonic()
            if deadline > now:
                time.sleep(deadline - now)
                woke = time.monotonic()
                self.wakeups.record(woke - deadline)
                if woke - deadline > 10 * period:  # stalled in the sleep
                    self._listening = woke
            elif now - deadline > 10 * period:  # this host stalled: skip the missed cycles
                k = int((now - t0) / period)
                self._listening = now
                continue
            self._hold_for_command(k, deadline)
            late = time.monotonic() - deadline
            self.lateness.record(late)
            if self.sync_hold > 0.0 and late > self.lateness.threshold:
                # Board-synchronous on the emulator: the schedule slips with a late SYNC (the
                # emulated drives pause with this host, as the board emulator does), never a
                # burst of SYNCs past their deadlines that no command could answer in time.
                t0 += late
            with self.lock:
                if self._closing:
                    closing_since = closing_since or time.monotonic()
                    if self._stopped_safely() or time.monotonic() - closing_since > bound:
                        return
                self._send_cycle(k, deadline)
            # A late drive delays this cycle (the next SYNC waits, up to ``max_wait``) rather
            # than losing the sample; a drive whose heartbeat is lost is not waited for.
            sent = time.monotonic()
            sample = self._gather(k, deadline + max_wait)
            if sample is not None:
                self.answers.record(time.monotonic() - sent)
            with self.lock:
                self._check()
                if sample is not None:
                    sample.stamp_ns = stamp0 + k * period_ns
                    self.counts['samples'] += 1
                    self.on_sample(sample, self.clock_ns())
                    bad = [d.name for d in self.drives if d.state is State.FAULT]
                    if bad and not self.reset_requested:
                        self._fault('drive', ', '.join(bad) + ' in FAULT')
                if self.reset_requested and any(d.booted for d in self.drives):
                    raise Reconfigure('a drive was reset: configuring the drives again')
                if self.reset_requested and all(
                    d.state is not State.FAULT for d in self.drives
                ):
                    self.reset_requested = False
                    self._reported = set()
            try:
                self.network.check()
            except Exception as exc:  # noqa: BLE001 - the receive thread died
                raise BusFailed(f'the CAN bus failed: {exc}') from None
            k += 1
