"""
The hardware bridge's CiA 402 backend: the CANopen master of the two joint drives.

On python-canopen over python-can (``can_interface``, ``can_channel``, ``bitrate``; SocketCAN
``can0`` on a real bus, ``udp_multicast`` between processes for the emulator).  One node id per
joint, each drive described by its EDS/DCF.  At start-up, for each drive: NMT pre-operational,
the mode (cyclic synchronous torque, 10) and the PDO mapping written by SDO (RPDO1 controlword +
target torque, TPDO1 statusword + position, TPDO2 velocity + torque, all on SYNC), the heartbeat
producer time, the rated torque read (0x6076); then NMT operational.

Its own thread produces SYNC every sample on absolute deadlines (the ``realtime.*`` settings apply
to it), gathers each drive's two TPDOs of that SYNC and hands the sample to the bridge (stamped
with the SYNC's deadline: the sample moment), then moves each drive's state machine towards what
the safety rules allow: OPERATION ENABLED while the outputs are allowed, READY TO SWITCH ON
(power stage off) otherwise, QUICK STOP on an e-stop, a fault reset on ``~/reset``.  A drive whose
heartbeat stops (``heartbeat_timeout``) latches a ``heartbeat`` fault: every drive goes to zero
torque and off; an EMCY frame or a drive in FAULT latches a ``drive`` fault (named, with its error
code).  Torques are limited to the motors' limits before they are converted to per mille of the
rated torque.
"""

from __future__ import annotations

from dataclasses import dataclass
import struct
import threading
import time
from typing import Callable, Sequence

from scara_model import saturate
from vsfuzzy_params.realtime import apply_thread_settings, LatenessCounter, RealtimeSettings

from .drive_profile import (
    EMCY_CODES,
    MODE_CST,
    next_control,
    OD,
    State,
    state_of,
    stop_receiving,
    Units,
)

__all__ = ['CanopenSample', 'CanopenIO', 'CanopenBackend', 'CanopenError']


class CanopenError(RuntimeError):
    """The bus or a drive cannot be used; the message says which and why."""


@dataclass
class CanopenSample:
    """One SYNC's values of both drives, as on the bus."""

    cycle: int
    stamp_ns: int
    statusword: tuple[int, int]
    position: tuple[int, int]  # counts
    velocity: tuple[int, int]  # counts/s
    torque: tuple[int, int]  # per mille of the rated torque


class CanopenIO:
    """
    The bridge's conversions for CiA 402 drives (the board link's DriveIO counterpart).

    The units come from the backend once it has read each drive's rated torque; before that no
    torque goes out (0).
    """

    def __init__(self, backend: 'CanopenBackend', torque_limits: Sequence[float]) -> None:
        self.backend = backend
        self.torque_limits = tuple(torque_limits)

    def reset(self) -> None:
        pass  # positions are absolute counts: no history

    def sample(self, st: CanopenSample, now_ns: int):
        """Return (stamp [ns], positions [rad], velocities [rad/s], torques [N m])."""
        u = self.backend.units
        return (
            st.stamp_ns,
            [u[j].position(st.position[j]) for j in (0, 1)],
            [u[j].velocity(st.velocity[j]) for j in (0, 1)],
            [u[j].torque(st.torque[j]) for j in (0, 1)],
        )

    def output(self, torque: Sequence[float]) -> tuple[int, int]:
        """Return the target torques in per mille, the motors' limits applied first."""
        u = self.backend.units
        if u is None:
            return (0, 0)
        return tuple(u[j].per_mille(saturate(torque[j], self.torque_limits[j])) for j in (0, 1))


class _Drive:
    """What the master knows of one drive."""

    def __init__(self, node, joint: int) -> None:
        self.node, self.joint = node, joint
        self.heartbeat = 0.0  # monotonic time of the last heartbeat
        self.frames = [None, None]  # (cycle, values) of TPDO1 and TPDO2
        self.control = 0  # the controlword last sent
        self.target = 0  # per mille
        self.state: State | None = None
        self.word = 0  # the last statusword
        self.subscribed = False  # its TPDO callbacks added
        self.waiting_since = None  # monotonic time since when it should be enabled and is not


class CanopenBackend:
    """
    The CANopen master (see the module docstring).

    Callbacks, called on its thread with :attr:`lock` held: ``on_sample(CanopenSample, now_ns)``,
    ``on_up()``, ``on_lost(why)``, ``on_fault(kind, text)``, ``on_error(text)``.  ``want()`` (also
    under the lock) returns what the drives should do: 'enabled', 'disabled' or 'quick_stop'.
    """

    def __init__(
        self,
        *,
        interface: str,
        channel: str,
        bitrate: int,
        node_ids: Sequence[int],
        eds: Sequence[str],
        counts_per_rev: Sequence[int],
        signs: Sequence[int],
        offsets: Sequence[float],
        sample_time: float,
        heartbeat_time: float,
        heartbeat_timeout: float,
        enable_timeout: float = 0.5,
        bus_options: dict | None = None,
        realtime: RealtimeSettings = RealtimeSettings(),
        clock_ns: Callable[[], int] = time.time_ns,
        on_sample: Callable,
        on_up: Callable,
        on_lost: Callable,
        on_fault: Callable,
        on_error: Callable,
        want: Callable[[], str],
    ) -> None:
        self.interface, self.channel, self.bitrate = interface, channel, bitrate
        self.node_ids, self.eds = tuple(node_ids), tuple(eds)
        self.counts_per_rev, self.signs, self.offsets = counts_per_rev, signs, offsets
        self.sample_time = sample_time
        self.heartbeat_time, self.heartbeat_timeout = heartbeat_time, heartbeat_timeout
        self.enable_timeout = enable_timeout
        self.bus_options = dict(bus_options or {})
        self.realtime = realtime
        self.clock_ns = clock_ns
        self.on_sample, self.on_up, self.on_lost = on_sample, on_up, on_lost
        self.on_fault, self.on_error, self.want = on_fault, on_error, want
        self.lock = threading.RLock()
        self._frames = threading.Condition(self.lock)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name='canopen-sync', daemon=True)
        self.network = None
        self.drives: list[_Drive] = []
        self.units: list[Units] | None = None
        self.up = False
        self.cycle = 0
        self.reset_requested = False
        self.lateness = LatenessCounter(threshold=0.5e-3)
        self.realtime_applied: list[str] = []
        self.counts = {
            'syncs': 0,
            'samples': 0,
            'incomplete_samples': 0,
            'late_frames': 0,
            'bad_frames': 0,
            'duplicate_frames': 0,
            'emcy': 0,
            'heartbeat_losses': 0,
            'configurations': 0,
        }
        self.where = f'{interface} {channel}, nodes {list(self.node_ids)}'

    # ---- the bridge's calls (any thread) --------------------------------------------------------
    def start(self) -> None:
        self._thread.start()

    def send_command(self, targets: tuple[int, int], enable: bool) -> None:
        """Send the targets [per mille] now (0 unless ``enable``) with each drive's controlword."""
        with self.lock:
            for d in self.drives:
                d.target = targets[d.joint] if enable else 0
            if self.up:
                self._transmit()

    def request_reset(self) -> None:
        """Clear drive faults (a rising edge of the fault-reset bit) on the next cycles."""
        with self.lock:
            self.reset_requested = True

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=3.0)

    def close(self) -> None:
        """Zero torque and the power stages off, then leave the bus."""
        with self.lock:
            if self.network is not None and self.up:
                for d in self.drives:
                    d.target = 0
                for _ in range(2):
                    for d in self.drives:
                        self._send_rpdo(d, 0x0006)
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
                'realtime': ', '.join(self.realtime_applied) or 'off',
            }

    # ---- bus callbacks (python-can's receive thread) ------------------------------------------
    def _on_tpdo(self, drive: _Drive, which: int, pdo_map) -> None:
        data = bytes(pdo_map.data)
        try:
            values = struct.unpack('<Hi', data) if which == 0 else struct.unpack('<ih', data)
        except struct.error:
            with self.lock:
                self.counts['bad_frames'] += 1
            return
        with self._frames:
            previous = drive.frames[which]
            if previous is not None and previous[0] == self.cycle:
                # A second frame of this COB-ID in one cycle: not the drive's (CAN has no
                # sender authentication); the first one is kept.
                self.counts['duplicate_frames'] += 1
                return
            drive.frames[which] = (self.cycle, values)
            self._frames.notify_all()

    def _on_heartbeat(self, drive: _Drive, state: int) -> None:
        with self.lock:
            drive.heartbeat = time.monotonic()

    def _on_emcy(self, drive: _Drive, error) -> None:
        with self.lock:
            if error.code == 0:  # error reset
                return
            self.counts['emcy'] += 1
            name = EMCY_CODES.get(error.code, 'unknown error code')
            self.on_fault(
                'drive',
                f'drive {drive.node.id} (joint {drive.joint + 1}) EMCY {error.code:#06x} {name}, '
                f'error register {error.register:#04x}',
            )
            self._transmit()  # zero torque now, not at the next SYNC

    # ---- configuration ----------------------------------------------------------------------
    def _connect(self) -> None:
        import canopen

        network = canopen.Network()
        options = {'bitrate': self.bitrate} if self.interface == 'socketcan' else {}
        try:
            network.connect(
                interface=self.interface, channel=self.channel, **options, **self.bus_options
            )
        except Exception as exc:  # noqa: BLE001 - python-can raises many kinds
            raise CanopenError(
                f'cannot open the CAN bus {self.interface} {self.channel}: {exc}'
            ) from None
        self.network = network
        self.drives = []
        for joint, (node_id, eds) in enumerate(zip(self.node_ids, self.eds)):
            try:
                node = network.add_node(node_id, eds)
            except Exception as exc:  # noqa: BLE001 - a bad EDS
                raise CanopenError(f'drive {node_id}: cannot read its EDS {eds}: {exc}') from None
            drive = _Drive(node, joint)
            node.nmt.add_heartbeat_callback(lambda s, d=drive: self._on_heartbeat(d, s))
            node.emcy.add_callback(lambda e, d=drive: self._on_emcy(d, e))
            self.drives.append(drive)

    def _configure(self) -> list[Units]:
        """Write each drive's mode, PDOs and heartbeat by SDO; return the units (rated torque)."""
        units = []
        for d in self.drives:
            node, j = d.node, d.joint
            try:
                node.nmt.state = 'PRE-OPERATIONAL'
                node.sdo[OD.MODES].raw = MODE_CST
                rated = int(node.sdo[OD.RATED_TORQUE].raw)
                node.sdo[OD.HEARTBEAT_PRODUCER].raw = int(round(self.heartbeat_time * 1e3))
                node.tpdo.read()
                node.rpdo.read()
                for pdo, objects in (
                    (node.tpdo[1], (OD.STATUSWORD, OD.POSITION_ACTUAL)),
                    (node.tpdo[2], (OD.VELOCITY_ACTUAL, OD.TORQUE_ACTUAL)),
                    (node.rpdo[1], (OD.CONTROLWORD, OD.TARGET_TORQUE)),
                ):
                    pdo.clear()
                    for index in objects:
                        pdo.add_variable(index)
                    pdo.trans_type = 1
                    pdo.enabled = True
                node.tpdo.save()
                node.rpdo.save()
                display = int(node.sdo[OD.MODES_DISPLAY].raw)
            except Exception as exc:  # noqa: BLE001 - SDO timeouts and aborts
                raise CanopenError(
                    f'drive {node.id} (joint {j + 1}) does not answer its configuration: '
                    f'{type(exc).__name__}: {exc}'
                ) from None
            if display != MODE_CST:
                raise CanopenError(
                    f'drive {node.id}: mode {display} after asking for cyclic synchronous torque '
                    f'({MODE_CST}): it does not support it'
                )
            if rated <= 0:
                raise CanopenError(f'drive {node.id}: rated torque 0x6076 is {rated} mN m')
            if not d.subscribed:
                node.tpdo[1].add_callback(lambda m, d=d: self._on_tpdo(d, 0, m))
                node.tpdo[2].add_callback(lambda m, d=d: self._on_tpdo(d, 1, m))
                d.subscribed = True
            stop_receiving(self.network, node.rpdo[1])  # the master sends it, does not take it
            units.append(Units(self.counts_per_rev[j], rated, self.signs[j], self.offsets[j]))
            d.heartbeat = time.monotonic()
            d.control, d.target = 0, 0
        for d in self.drives:
            d.node.nmt.state = 'OPERATIONAL'
        self.counts['configurations'] += 1
        return units

    # ---- the cycle ----------------------------------------------------------------------------
    def _send_rpdo(self, d: _Drive, control: int) -> None:
        pdo = d.node.rpdo[1]
        pdo[OD.CONTROLWORD].raw = control
        pdo[OD.TARGET_TORQUE].raw = d.target if d.state is State.OPERATION_ENABLED else 0
        pdo.transmit()
        d.control = control

    def _transmit(self) -> None:
        """Each drive's controlword towards what is wanted, with its target (lock held)."""
        want = self.want()
        reset = self.reset_requested
        for d in self.drives:
            if want != 'enabled':
                d.target = 0
            control = next_control(d.word, want, reset=reset, last=d.control)
            self._send_rpdo(d, control)

    def _gather(self, cycle: int, deadline: float) -> CanopenSample | None:
        """Wait until both drives' TPDOs of ``cycle`` are in (or ``deadline``); the sample."""
        with self._frames:
            while True:
                got = [f for d in self.drives for f in d.frames if f is not None and f[0] == cycle]
                if len(got) == 2 * len(self.drives):
                    break
                left = deadline - time.monotonic()
                if left <= 0.0:
                    self.counts['incomplete_samples'] += 1
                    return None
                self._frames.wait(left)
            d0, d1 = self.drives
            (s0, p0), (v0, t0) = d0.frames[0][1], d0.frames[1][1]
            (s1, p1), (v1, t1) = d1.frames[0][1], d1.frames[1][1]
            return CanopenSample(cycle, 0, (s0, s1), (p0, p1), (v0, v1), (t0, t1))

    def _check_enabling(self) -> None:
        """Latch a drive fault for a drive asked to enable that does not get there in time."""
        now = time.monotonic()
        want = self.want()
        for d in self.drives:
            if want != 'enabled' or d.state is State.OPERATION_ENABLED:
                d.waiting_since = None
            elif d.waiting_since is None:
                d.waiting_since = now
            elif now - d.waiting_since > self.enable_timeout:
                d.waiting_since = None
                self.on_fault(
                    'drive',
                    f'drive {d.node.id} (joint {d.joint + 1}) did not reach OPERATION ENABLED '
                    f'within {self.enable_timeout:.1f} s (it is '
                    f'{d.state.value if d.state else "?"})',
                )

    def _heartbeats_ok(self) -> bool:
        now = time.monotonic()
        silent = [d for d in self.drives if now - d.heartbeat > self.heartbeat_timeout]
        if silent and self.up:
            self.up = False
            self.counts['heartbeat_losses'] += 1
            names = ', '.join(f'{d.node.id} (joint {d.joint + 1})' for d in silent)
            why = f'drive {names} silent for more than {self.heartbeat_timeout * 1e3:.0f} ms'
            for d in self.drives:
                d.target = 0
            self.on_fault('heartbeat', f'heartbeat lost: {why}')
            self._transmit()  # the others to zero torque and off
            self.on_lost(why)
        return not silent

    def _wait_for_heartbeats(self) -> None:
        """Wait for the silent drives; CanopenError (configure again) after a second."""
        since = time.monotonic()
        while not self._stop.is_set():
            with self.lock:
                if self._heartbeats_ok():
                    raise CanopenError('a drive was silent: configuring the drives again')
            if time.monotonic() - since > 1.0:
                raise CanopenError('a drive stays silent: configuring the drives again')
            self._stop.wait(0.05)

    def _loop(self) -> None:
        try:
            self.realtime_applied = apply_thread_settings(self.realtime)
        except Exception as exc:  # noqa: BLE001 - reported, the loop runs without them
            self.on_error(f'real-time settings: {exc}')
        period = self.sample_time
        period_ns = int(round(period * 1e9))
        while not self._stop.is_set():
            try:
                if self.network is None:
                    self._connect()
                units = self._configure()  # without the lock: the bus thread takes it
                with self.lock:
                    self.units = units
                    self.up = True
                    self.on_up()
                self._cycles(period, period_ns)
            except CanopenError as exc:
                with self.lock:
                    self.on_error(str(exc))
                    if self.up:
                        self.up = False
                        self.on_lost(str(exc))
                self._stop.wait(1.0)  # and try again
            except Exception as exc:  # noqa: BLE001 - a driver thread must not die silently
                with self.lock:
                    self.on_error(
                        f'internal error in the CANopen thread: {type(exc).__name__}: {exc}'
                    )
                self._stop.wait(1.0)

    def _cycles(self, period: float, period_ns: int) -> None:
        t0 = time.monotonic()
        stamp0 = self.clock_ns()
        k = 0
        while not self._stop.is_set():
            deadline = t0 + k * period
            now = time.monotonic()
            if deadline > now:
                time.sleep(deadline - now)
            elif now - deadline > 10 * period:  # this host stalled: skip the missed cycles
                k = int((now - t0) / period)
                continue
            self.lateness.record(time.monotonic() - deadline)
            with self.lock:
                alive = self._heartbeats_ok()
            if not alive:
                self._wait_for_heartbeats()
                continue
            with self.lock:
                self.cycle = k
                self.network.sync.transmit()
                self.counts['syncs'] += 1
            # A late drive delays this cycle (the next SYNC waits) rather than losing the sample;
            # only one silent for the heartbeat timeout makes the sample incomplete.
            sample = self._gather(k, deadline + max(self.heartbeat_timeout, 2 * period))
            with self.lock:
                if sample is not None:
                    sample.stamp_ns = stamp0 + k * period_ns
                    for d, word in zip(self.drives, sample.statusword):
                        d.state = state_of(word)
                        d.word = word
                    self.counts['samples'] += 1
                    self.on_sample(sample, self.clock_ns())
                    if not self.reset_requested and any(
                        d.state is State.FAULT for d in self.drives
                    ):
                        bad = [d for d in self.drives if d.state is State.FAULT]
                        self.on_fault(
                            'drive',
                            'drive ' + ', '.join(str(d.node.id) for d in bad) + ' in FAULT',
                        )
                self._check_enabling()
                self._transmit()
                if self.reset_requested and all(d.state is not State.FAULT for d in self.drives):
                    self.reset_requested = False
            try:
                self.network.check()
            except Exception as exc:  # noqa: BLE001 - the receive thread died
                raise CanopenError(f'the CAN bus failed: {exc}') from None
            k += 1
