"""
Emulator of two CiA 402 servo drives (CANopen) with the simulated arm behind them.

    ros2 run scara_fake_hardware cia402_emulator [--can-interface udp_multicast --can-port P]

Written from the standards (CiA 301 v4.2 communication profile, CiA 402 / IEC 61800-7-201 drive
profile) as a test double at least as strict as a real drive.  Each drive is a CANopen device
with the object dictionary of share/scara_cia402/config/scara_drive.eds
(:mod:`~scara_fake_hardware.emulated_drive`); both joints' plant (the simulator's model and
stick-slip code) runs in every process.

CiA 301, what each drive does
    * NMT slave (§7.2.8.3.1): boot-up message 0x700+id [0x00] at start and after every reset,
      then PRE-OPERATIONAL.  Commands 0x01 start, 0x02 stop, 0x80 pre-operational, 0x81 reset
      node (every object to its default), 0x82 reset communication (0x1000-0x1FFF to their
      defaults); both resets also put the power state machine back to SWITCH ON DISABLED with
      the torque off.  PDOs only in OPERATIONAL (RPDOs ignored, no TPDOs otherwise); no SDO and
      no EMCY in STOPPED.  NMT frames of another length than 2 are bad frames.
    * Heartbeat producer 0x1017 (ms, 0 off): 0x700+id with the NMT state (0x7F pre-operational,
      0x05 operational, 0x04 stopped).  Heartbeat consumer 0x1016 (sub 1..n: bits 16-23 the
      producer's node id, bits 0-15 the time in ms; 0 off; two entries for one producer abort
      0x06040043): monitoring of an entry starts with the first heartbeat from its producer; a
      missed deadline raises EMCY 0x8130, sets 0x1001 bit 4 and the statusword warning (bit 7)
      and performs 0x6007.  A heartbeat from that producer again clears bit 4 and the warning.
    * SDO server (§7.2.4): expedited and segmented transfers (block transfers abort 0x05040001),
      aborts as a drive answers them: 0x06020000 no such object, 0x06090011 no such sub-index,
      0x06010002 read-only, 0x06010001 write-only, 0x06070012 / 0x06070013 length, 0x06090030
      value range, 0x06090031 / 0x06090032 too high / low, 0x06040041 / 0x06040042 / 0x08000022
      PDO mapping.  Every object's current value is read through the drive: 0x6041, 0x6064
      (counts), 0x606C (counts/s), 0x6077 (per mille of 0x6076), 0x6061, 0x6071, 0x603F, 0x1001.
    * PDOs (§7.2.2): the configuration the master writes by SDO (0x1400-0x1401, 0x1600-0x1601,
      0x1800-0x1802, 0x1A00-0x1A02: COB-IDs with the valid bit 31, transmission types, mapping)
      is read when the node enters OPERATIONAL.  The mapping follows §7.5.2.36: a mapping changes
      only while its PDO is invalid and its sub-index 0 is 0; entries must exist, be mappable and
      fit 64 bits.  RPDO transmission types 0-240 are synchronous: the data is buffered and takes
      effect at the next SYNC, and of several frames between two SYNCs only the last counts;
      254/255 act on arrival.  An RPDO shorter than its mapping is not processed (EMCY 0x8210,
      a bad frame); longer ones use their first bytes.  TPDO types: 1-240 every n-th SYNC, 0 at
      a SYNC when the data changed, 254/255 after any sample when the data changed; 252/253
      (RTR) are refused.  Transmission types 241-251 are reserved: refused.
    * SYNC (COB-ID 0x80) with 0 data bytes, or 1 (a counter, ignored); others are bad frames.
    * EMCY 0x80+id: error code, error register (0x1001), 5 bytes 0; 0x0000 after a fault reset.

CiA 402, the drive profile
    * The power state machine (:class:`~scara_cia402.strict_drive.PowerStateMachine`):
      NOT READY TO SWITCH ON -> SWITCH ON DISABLED at power-up, then every transition 2-16 of
      the standard; fault reset on a RISING EDGE of controlword bit 7 from one applied
      controlword to the next (a 0x80 then a 0x00 between the same two SYNCs never give an
      edge: only the last is applied).  SDO writes of 0x6040 act at once (SDO is not
      synchronous).  Statusword bits 0-6, 4 voltage enabled (always: the DC link is charged), 5
      quick stop (0 only in QUICK STOP ACTIVE), 7 warning (a heartbeat lost), 9 remote, 10 at
      standstill after a quick stop, 11 internal limit active (0x6072 clamps the target), 12
      the drive follows the target (cst, OPERATION ENABLED).
    * Modes: 0x6502 = 0x200 (cyclic synchronous torque only); 0x6060 accepts only 10 (abort
      0x06090030 otherwise); 0x6061 shows it (0 until set: no torque flows until then).
    * 0x6071 target torque (per mille of the rated torque 0x6076) is applied in OPERATION
      ENABLED, clamped to 0x6072 (statusword bit 11, never a fault; 0x6072 above the power
      stage's peak aborts 0x06090031).  0x6077 is the torque over the current sample.
    * Quick stop, 0x605A (default 2): 0 coast (SWITCH ON DISABLED at once); 1 / 2 brake on the
      slow-down ramp 0x6084 / the quick-stop ramp 0x6085 (counts/s^2) then SWITCH ON DISABLED;
      5 / 6 the same ramps, then stay in QUICK STOP ACTIVE holding standstill.  The brake is the
      drive's own velocity loop (reference ramped to 0, proportional gain, torque bounded by
      0x6072); standstill is |velocity| <= 0.01 rad/s.  Disable voltage during the ramp cuts it
      (as the standard says) and is logged: "cut the quick-stop ramp".
    * Abort connection option 0x6007 (default 3): what a drive in OPERATION ENABLED does when
      its master's heartbeat is lost or it leaves NMT OPERATIONAL (NMT stop, pre-operational,
      reset, ``--preop-at``): 0 nothing more, 1 fault (EMCY 0x8130 / 0x8100), 2 disable voltage,
      3 quick stop (per 0x605A).  Leaving OPERATIONAL also sets the target torque to 0 whatever
      0x6007 says: the RPDO that carried it is gone.
    * Identity 0x1018 (vendor id, product code, revision, serial) from the EDS.

The timing model
    At each SYNC, for every drive in OPERATIONAL, in this order: (1) the synchronous TPDOs are
    sent with the values at that SYNC (statusword, the position and velocity the plant has
    reached, the torque of the sample that ends); (2) the RPDO data buffered since the previous
    SYNC is applied (controlword to the state machine, target torque); (3) each drive decides
    its torque for the next sample (target clamped in OPERATION ENABLED, the braking torque in
    QUICK STOP ACTIVE, else 0) and the plant integrates one 5 ms sample with it at once; SDO
    reads between two SYNCs therefore see the state the plant will have at the next SYNC.
    Without a SYNC for more than 3 sample times (a tool driving the drives by SDO only) the
    plant advances on its own wall clock, one sample every 5 ms, with the same step (3); the
    first SYNC takes over again at once (the samples between two SYNCs so run are counted in the
    summary line: a SYNC-synchronous run has none).  Fault-injection times (``--emcy-at`` ...)
    are emulated seconds (samples x 5 ms) since the first SYNC.  Heartbeats are on the wall
    clock.

Bad frames and a master's mistakes
    A frame for these drives that the standard does not allow (an SDO request not of 8 bytes or
    with an unknown command, an NMT frame not of 2 bytes or an unknown command, a SYNC of more
    than 1 byte, an RPDO shorter than its mapping, a heartbeat not of 1 byte; a datagram on the
    bus's port that is not a CAN frame; anything python-canopen's SDO server raises on) is
    counted and logged once per kind at most every 5 s, never a Traceback; the count is printed
    every 5 s when it changed and in the summary line at the end.  Two mistakes of a master are
    counted and logged too: a synchronous RPDO replaced before a SYNC applied it, and a
    quick-stop ramp cut by disable voltage.

What is not modelled
    The current loop and the power stage (the torque is applied exactly, within the sample),
    motor and encoder faults other than the injected ones, the fault reaction option 0x605E
    (a fault coasts at once), the NMT error behaviour 0x1029 (a lost heartbeat leaves the NMT
    state alone), SYNC counters (0x1019) and windows (0x1007), inhibit times and event timers,
    RTR, LSS, block SDO, storing parameters (0x1010), bus arbitration, bit timing, error frames
    and bus-off, and the coupling of the two joints when each drive is its own process (each
    process's plant sees only its own drive's torque).
"""

from __future__ import annotations

import argparse
import logging
import math
from pathlib import Path
import signal
import sys
import threading
import time

from scara_cia402.bus import default_eds, UDP_MULTICAST_GROUP
from scara_model import dynamics_params, load_model, Payload
from scara_sim.plant import ScaraPlant, SimConfig
from vsfuzzy_params.cli import number

from .arm import add_arm_options
from .emulated_drive import ABORT_CONNECTION, DriveParams, EmulatedDrive, HEARTBEAT_CONSUMER

__all__ = ['Cia402Emulator', 'main', 'default_eds', 'QUICK_STOP_DECEL_RAD', 'FOLLOWING_ERROR']

FOLLOWING_ERROR = 0x8611
RATED_TORQUE_MNM = (50_000, 3_300)  # 50 N m and 3.3 N m: 1 per mille is 0.05 and 0.0033 N m
# 0x6085 preset: 20 rad/s^2 stops a joint at 4 rad/s (above what the planner's paths reach at
# v_max 0.4 m/s) in 0.2 s; 0x6084 (the slow-down ramp of 0x605A 1 and 5) half of it.
QUICK_STOP_DECEL_RAD, SLOW_DOWN_DECEL_RAD = 20.0, 10.0
VELOCITY_LOOP_TIME = 0.02  # s: the quick-stop velocity loop's time constant (gain = inertia / it)
FREE_RUN_AFTER = 3  # samples without SYNC, then the plant runs on the wall clock
CLOCK_MAX_WAIT = 0.005  # s: the clock thread looks at least this often
LOG_EVERY = 5.0  # s: a kind of bad frame, and the bad-frame figure, at most this often


class _Events:
    """Timed fault injections: (emulated seconds since the first SYNC, joint, what)."""

    def __init__(self, events) -> None:
        self.pending = sorted((t, j, what) for t, j, what in events if t is not None)

    def due(self, t: float):
        while self.pending and self.pending[0][0] <= t:
            yield self.pending.pop(0)[1:]


class Cia402Emulator:
    """The drives, the plant and the clock; frames come in through :meth:`on_message`."""

    def __init__(
        self,
        bus,
        node_ids=(1, 2),
        eds: str | None = None,
        *,
        payload: Payload = Payload(),
        initial=(0.0, 0.0),
        refuse_enable=(False, False),
        joints=(1, 2),
        events=(),
        emcy_code: int = FOLLOWING_ERROR,
        heartbeat_consumer: bool = True,
        identity: dict | None = None,
        quick_stop_option: int | None = None,
        log=print,
    ) -> None:
        self.model = load_model()
        self.bus = bus
        self.log = log
        self.plant = ScaraPlant(
            self.model, payload, SimConfig(quantise=False, velocity_measurement='true'), initial
        )
        self.lock = threading.RLock()
        self.send_lock = threading.Lock()
        self.joints = tuple(joints)
        eds = eds or str(default_eds())
        common = {
            'quick_stop_option': quick_stop_option,
            'identity': dict(identity or {}),
            'hidden': frozenset(
                () if heartbeat_consumer else (HEARTBEAT_CONSUMER, ABORT_CONNECTION)
            ),
        }
        self.drives: dict[int, EmulatedDrive] = {}  # by joint (1, 2): the drives served here
        for j in self.joints:
            params = self._params(j, payload, refuse_enable=refuse_enable[j - 1], **common)
            self.drives[j] = EmulatedDrive(
                node_ids[j - 1], eds, params, self._send, self._bad, self._log
            )
        self.events = _Events(events)
        self.emcy_code = emcy_code
        self.syncs = self.frames_in = 0
        # Samples the plant ran on the wall clock between two SYNCs (a SYNC more than
        # FREE_RUN_AFTER samples late): a SYNC-synchronous run has none.
        self.free_samples = self._free_since_sync = 0
        self.sent = self.send_errors = 0
        self.bad_frames = 0
        self._bad_logged: dict[str, float] = {}
        self._bad_reported = (0, 0.0)
        self.first_sync_sample: int | None = None
        self.last_sync = -math.inf
        self.next_free = math.inf
        self._stop = threading.Event()

    def _params(self, joint: int, payload: Payload, **options) -> DriveParams:
        """Return what joint ``joint``'s drive knows of its motor and load (the model's)."""
        dyn = dynamics_params(self.model, payload)
        inertia = (dyn.p3 + 2.0 * dyn.p1, dyn.p2)[joint - 1]  # M11 of the stretched arm, M22
        q = self.model.joints[joint - 1].radians_per_count
        rated = RATED_TORQUE_MNM[joint - 1]
        return DriveParams(
            rad_per_count=q,
            rated_torque_mnm=rated,
            peak_per_mille=int(math.ceil(self.model.torque_limits[joint - 1] / (rated * 1e-6))),
            velocity_gain=inertia / VELOCITY_LOOP_TIME,
            quick_stop_decel=round(QUICK_STOP_DECEL_RAD / q),
            slow_down_decel=round(SLOW_DOWN_DECEL_RAD / q),
            **options,
        )

    # ---- output ---------------------------------------------------------------------------------
    def _log(self, text: str) -> None:
        self.log(f'[cia402_emulator] {text}')

    def _send(self, can_id: int, data: bytes) -> None:
        import can

        msg = can.Message(arbitration_id=can_id, data=data, is_extended_id=False)
        try:
            with self.send_lock:
                self.bus.send(msg)
            self.sent += 1
        except Exception as exc:  # noqa: BLE001 - python-can raises many kinds; count, go on
            self.send_errors += 1
            self._throttled('send', f'cannot send {can_id:#05x}: {exc}')

    def _bad(self, kind: str, detail: str) -> None:
        self.bad_frames += 1
        self._throttled(kind, f'bad frame ({kind}): {detail}')

    def _throttled(self, kind: str, text: str) -> None:
        now = time.monotonic()
        if now - self._bad_logged.get(kind, -math.inf) >= LOG_EVERY:
            self._bad_logged[kind] = now
            self._log(f'{text} (this kind logged at most every {LOG_EVERY:g} s)')

    def report_bad_frames(self, now: float) -> None:
        count, when = self._bad_reported
        if self.bad_frames != count and now - when >= LOG_EVERY:
            self._bad_reported = (self.bad_frames, now)
            self._log(f'bad frames {self.bad_frames}')

    # ---- start, frames ------------------------------------------------------------------------
    def boot(self) -> None:
        """Power-up: each drive sends its boot-up message and is PRE-OPERATIONAL."""
        with self.lock:
            now = time.monotonic()
            for d in self.drives.values():
                d.boot(now)
            self.next_free = now + FREE_RUN_AFTER * self.model.sample_time

    def on_message(self, msg) -> None:
        """Take a frame from the bus (the receive thread)."""
        if msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id:
            return  # not CANopen frames of the predefined connection set: not for these drives
        with self.lock:
            self.frames_in += 1
            now = _arrival(msg.timestamp)
            data = bytes(msg.data)
            if msg.arbitration_id == 0x80:
                self._on_sync(data, now)
                return
            for d in self.drives.values():
                d.on_frame(msg.arbitration_id, data, now)

    def _on_sync(self, data: bytes, now: float) -> None:
        if len(data) > 1:
            self._bad('sync length', f'{len(data)} bytes')
            return
        if all(d.silent for d in self.drives.values()):
            return
        self.syncs += 1
        if self.first_sync_sample is not None:
            self.free_samples += self._free_since_sync
        self._free_since_sync = 0
        self.last_sync = now
        self.next_free = math.inf
        if self.first_sync_sample is None:
            self.first_sync_sample = self.plant.sample
        for d in self.drives.values():
            d.sync()
        self._step()

    # ---- the plant ----------------------------------------------------------------------------
    def _step(self) -> None:
        """One sample: each drive's torque, the plant, the drives observe, injections."""
        T = self.model.sample_time
        torque = [0.0, 0.0]
        for j, d in self.drives.items():
            torque[j - 1] = d.torque(T)
        self.plant.step(torque)
        theta, omega = self.plant.theta, self.plant.omega
        for j, d in self.drives.items():
            d.observe(theta[j - 1], omega[j - 1])
            d.after_sample()
        if self.first_sync_sample is not None:
            t = (self.plant.sample - self.first_sync_sample) * T
            for joint, what in self.events.due(t):
                self._inject(joint, what)

    def _inject(self, joint: int, what: str) -> None:
        d = self.drives.get(joint)
        if d is None:
            return
        now = time.monotonic()
        self._log(f'drive {d.id}: injected {what}')
        if what == 'emcy':
            d.fault(self.emcy_code, '--emcy-at')
        elif what == 'preop':
            d.enter('PRE-OPERATIONAL', '--preop-at')
        elif what == 'reset':
            d.leave_operational('--reset-at')
            d.boot(now)
        elif what == 'silent':
            d.silent = True
            d.sm.fault()  # a dead CPU: the power stage has no torque
            d.applied = 0.0

    def clock(self) -> None:
        """Run the wall-clock thread: heartbeats, consumer deadlines, free-running samples."""
        T = self.model.sample_time
        while not self._stop.is_set():
            with self.lock:
                now = time.monotonic()
                due = min((d.tick(now) for d in self.drives.values()), default=math.inf)
                if self.next_free == math.inf and now - self.last_sync > FREE_RUN_AFTER * T:
                    self.next_free = now
                if now >= self.next_free:
                    self._step()
                    self._free_since_sync += 1
                    self.next_free = max(self.next_free + T, now - T)
                due = min(due, self.next_free)
                self.report_bad_frames(now)
            self._stop.wait(max(0.0, min(due - time.monotonic(), CLOCK_MAX_WAIT)))

    def receive(self) -> None:
        """Run the receive thread: every frame, never an exception out of it."""
        import can

        while not self._stop.is_set():
            try:
                msg = self.bus.recv(0.1)
            except can.CanOperationError as exc:  # e.g. a datagram that is not a CAN frame
                self._bad('undecodable', str(exc))
                continue
            except Exception as exc:  # noqa: BLE001 - the bus is gone: say so, stop
                self._log(f'the CAN bus failed: {exc}')
                self._stop.set()
                self.failed = True
                return
            if msg is not None:
                try:
                    self.on_message(msg)
                except Exception as exc:  # noqa: BLE001 - count, never a Traceback
                    self._bad('internal', f'{type(exc).__name__}: {exc}')

    def start(self) -> list[threading.Thread]:
        self.failed = False
        threads = [
            threading.Thread(target=self.receive, name='can-rx', daemon=True),
            threading.Thread(target=self.clock, name='drive-clock', daemon=True),
        ]
        for t in threads:
            t.start()
        return threads

    def stop(self) -> None:
        self._stop.set()

    def summary(self) -> str:
        drives = self.drives.values()
        tpdos = sum(d.tpdos_sent for d in drives)
        emcy = sum(d.emcy_sent for d in drives)
        overwritten = sum(d.rpdos_overwritten for d in drives)
        cut = sum(d.sm.ramps_cut for d in drives)
        return (
            f'{self.syncs} SYNCs, {self.plant.sample} samples ({self.free_samples} on the wall '
            f'clock between two SYNCs), {tpdos} TPDOs sent, {emcy} EMCY, '
            f'bad frames {self.bad_frames}, send errors {self.send_errors}, RPDOs replaced '
            f'before their SYNC {overwritten}, quick-stop ramps cut {cut}'
        )


def _arrival(timestamp: float) -> float:
    """
    Return when a frame arrived, on the monotonic clock.

    python-can's receive timestamp (the kernel's, wall clock) when it is plausible: a heartbeat
    deadline then counts from the frame's arrival, not from when a loaded machine got round to
    reading it (as a drive's own controller would).
    """
    now = time.monotonic()
    late = time.time() - timestamp
    return now - late if 0.0 <= late < 1.0 else now


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='cia402_emulator',
        description=__doc__.split('\n\n')[0],
        epilog='Fault-injection times S are emulated seconds (samples x 5 ms) since the first '
        'SYNC.  Exit codes: 0 done, 2 bad usage or the bus cannot be opened, 1 the bus failed.',
    )
    parser.add_argument('--can-interface', default='udp_multicast', help='python-can interface')
    parser.add_argument(
        '--can-channel',
        default=UDP_MULTICAST_GROUP,
        help='the channel (udp_multicast: the multicast group; socketcan: vcan0, can0)',
    )
    parser.add_argument(
        '--can-port',
        type=number(0, 65535, integer=True),
        default=0,
        help="udp_multicast: the UDP port, one bus per port (0: python-can's default)",
    )
    parser.add_argument(
        '--node-ids',
        type=number(1, 127, integer=True),
        nargs=2,
        default=(1, 2),
        metavar=('ID1', 'ID2'),
        help="the two joints' node ids",
    )
    parser.add_argument(
        '--joints',
        type=number(1, 2, integer=True),
        nargs='+',
        default=(1, 2),
        help='the joints whose drives this process is (default both; the plant is always both)',
    )
    parser.add_argument('--eds', default=None, help="the drives' EDS (default: the shipped one)")
    add_arm_options(parser)
    _fault_options(parser)
    parser.add_argument(
        '--duration', type=number(0.0, 1e7, lo_exclusive=True), default=None, help='s, then exit'
    )
    parser.add_argument('--ready-file', metavar='PATH', help='written once the bus is open')
    return parser


def _fault_options(parser) -> None:
    joint = number(1, 2, integer=True)
    at = number(0.0, 1e6)
    parser.add_argument(
        '--refuse-enable',
        type=joint,
        action='append',
        default=[],
        metavar='JOINT',
        help="that joint's drive never reaches OPERATION ENABLED (repeatable)",
    )
    for name, what in (
        ('emcy', 'raises an EMCY (--emcy-code) and goes to FAULT'),
        ('preop', 'enters NMT PRE-OPERATIONAL by itself (heartbeat 0x7F, no TPDOs, 0x6007 acts)'),
        ('silent', 'goes silent: nothing sent, nothing obeyed, no torque (a dead drive CPU)'),
        ('reset', 'resets: boot-up, PRE-OPERATIONAL, SWITCH ON DISABLED, defaults'),
    ):
        parser.add_argument(
            f'--{name}-at', type=at, default=None, metavar='S', help=f'then the drive {what}'
        )
        parser.add_argument(
            f'--{name}-joint', type=joint, default=1, help=f'the joint of --{name}-at (default 1)'
        )
    parser.add_argument(
        '--emcy-code',
        type=_code,
        default=FOLLOWING_ERROR,
        help='the EMCY error code of --emcy-at (default 0x8611 following error)',
    )
    parser.add_argument(
        '--no-heartbeat-consumer',
        action='store_true',
        help='the drives have no 0x1016 / 0x6007 (SDO access aborts 0x06020000)',
    )
    parser.add_argument(
        '--vendor-id', type=_u32, default=None, help="0x1018 sub 1, instead of the EDS's 0"
    )
    parser.add_argument(
        '--product-code', type=_u32, default=None, help="0x1018 sub 2, instead of the EDS's 0x402"
    )
    parser.add_argument(
        '--quick-stop-option',
        type=_quick_stop_option,
        default=None,
        help='the initial 0x605A: 0 coast, 1/2 ramp then switch on disabled, 5/6 ramp and stay '
        'in quick stop active (default: the EDS, 2)',
    )


def _int(text: str, lo: int, hi: int, what: str) -> int:
    try:
        value = int(text, 0)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{what} must be an integer, got '{text}'") from None
    if not lo <= value <= hi:
        raise argparse.ArgumentTypeError(f'{what} must be in [{lo:#x}, {hi:#x}], got {text}')
    return value


def _code(text: str) -> int:
    return _int(text, 0, 0xFFFF, 'an EMCY code')


def _u32(text: str) -> int:
    return _int(text, 0, 0xFFFFFFFF, 'an UNSIGNED32')


def _quick_stop_option(text: str) -> int:
    from scara_cia402.strict_drive import QUICK_STOP_OPTIONS

    value = _int(text, -32768, 32767, 'a quick stop option code')
    if value not in QUICK_STOP_OPTIONS:
        raise argparse.ArgumentTypeError(f'quick stop option must be one of {QUICK_STOP_OPTIONS}')
    return value


def _quiet_canopen() -> None:
    """python-canopen logs (with Tracebacks) what the drives count and report themselves."""
    log = logging.getLogger('canopen')
    log.addHandler(logging.NullHandler())
    log.propagate = False


def _open_bus(o):
    import can

    options = {'port': o.can_port} if o.can_interface == 'udp_multicast' and o.can_port else {}
    try:
        return can.Bus(interface=o.can_interface, channel=o.can_channel, **options)
    except Exception as exc:  # noqa: BLE001 - python-can raises many kinds
        print(f'[cia402_emulator] cannot open the CAN bus: {exc}', file=sys.stderr, flush=True)
        return None


def main(args=None) -> int:
    o = _parser().parse_args(sys.argv[1:] if args is None else args)
    _quiet_canopen()
    bus = _open_bus(o)
    if bus is None:
        return 2
    identity = {
        sub: v for sub, v in ((1, o.vendor_id), (2, o.product_code)) if v is not None
    }
    events = [
        (o.emcy_at, o.emcy_joint, 'emcy'),
        (o.preop_at, o.preop_joint, 'preop'),
        (o.silent_at, o.silent_joint, 'silent'),
        (o.reset_at, o.reset_joint, 'reset'),
    ]
    try:
        emulator = Cia402Emulator(
            bus,
            tuple(o.node_ids),
            o.eds,
            payload=Payload(o.payload_mass, o.payload_inertia),
            initial=o.initial,
            refuse_enable=tuple(j in o.refuse_enable for j in (1, 2)),
            joints=tuple(sorted(set(o.joints))),
            events=events,
            emcy_code=o.emcy_code,
            heartbeat_consumer=not o.no_heartbeat_consumer,
            identity=identity,
            quick_stop_option=o.quick_stop_option,
            log=lambda text: print(text, flush=True),
        )
    except Exception as exc:  # noqa: BLE001 - a bad EDS: one line
        print(f'[cia402_emulator] cannot load the drives: {exc}', file=sys.stderr, flush=True)
        bus.shutdown()
        return 2
    return _run(emulator, bus, o)


def _run(emulator: Cia402Emulator, bus, o) -> int:
    signal.signal(signal.SIGTERM, _interrupt)
    emulator.boot()
    threads = emulator.start()
    where = f'{o.can_interface} {o.can_channel}' + (f' port {o.can_port}' if o.can_port else '')
    ids = [d.id for d in emulator.drives.values()]
    print(f'[cia402_emulator] CiA 402 drives {ids} on {where}', flush=True)
    if o.ready_file:
        Path(o.ready_file).write_text(where + '\n')
    try:
        end = math.inf if o.duration is None else time.monotonic() + o.duration
        while time.monotonic() < end and not emulator.failed:
            time.sleep(min(0.1, max(0.0, end - time.monotonic())))
    except KeyboardInterrupt:
        pass
    finally:
        emulator.stop()
        for t in threads:
            t.join(timeout=2.0)
        bus.shutdown()
        print(f'[cia402_emulator] stopped: {emulator.summary()}', flush=True)
    return 1 if emulator.failed else 0
