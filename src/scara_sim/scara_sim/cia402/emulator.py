"""
Emulator of two CiA 402 servo drives (CANopen) with the simulated arm behind them.

    ros2 run scara_sim device_emulator --canopen [--can-interface udp_multicast --can-port P]

Two CANopen nodes (python-canopen LocalNode) with the object dictionary of
share/scara_sim/config/scara_drive.eds: SDO server, NMT slave with heartbeat, EMCY producer,
the power state machine (:class:`~scara_sim.cia402.drive_profile.DriveStateMachine`), cyclic
synchronous torque only (0x6060 = 10; other modes are refused).  On each SYNC the plant (the same
model and stick-slip code as the simulator) integrates one sample with each drive's target torque
— zero unless the drive is OPERATION ENABLED — and each operational drive sends its TPDOs:
statusword + position actual value (counts), velocity actual value (counts/s) + torque actual
value (per mille of the rated torque 0x6076).  A target arriving between two SYNCs applies from
the next one.  What the emulator does not model: current loops, the power stage's dynamics,
encoder faults, bus errors and arbitration, SDO segmented transfers of a real drive's DCF.

Faults: a target beyond the max torque (0x6072) latches FAULT with EMCY 0x8311 (excess torque);
``--emcy-at S`` raises an EMCY (``--emcy-code``, default 0x8611 following error) on
``--emcy-joint`` and latches FAULT; ``--refuse-enable J`` makes joint J's drive ignore
"enable operation".  python-canopen's LocalNode has no SYNC handling and no reload of its PDO
configuration after the master's SDO writes: both are done here (the mapping is read when a
drive enters OPERATIONAL).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
import signal
import struct
import sys
import threading
import time

from scara_model import load_model, Payload
from vsfuzzy_params.cli import number

from .drive_profile import DriveStateMachine, MODE_CST, OD, stop_receiving, Units
from ..plant import ScaraPlant, SimConfig

__all__ = ['Cia402Emulator', 'main']

OVER_TORQUE, FOLLOWING_ERROR = 0x8311, 0x8611
RATED_TORQUE_MNM = (50_000, 3_300)  # 50 N m and 3.3 N m: 1 per mille is 0.05 and 0.0033 N m


class _Drive:
    def __init__(self, node, units: Units, refuse_enable: bool) -> None:
        self.node = node
        self.units = units
        self.machine = DriveStateMachine(refuse_enable=refuse_enable)
        self.target = 0  # per mille
        self.operational = False  # its PDO configuration read since it entered OPERATIONAL
        self.faulted_code = 0


class Cia402Emulator:
    def __init__(
        self,
        network,
        node_ids=(1, 2),
        eds: str | None = None,
        *,
        payload: Payload = Payload(),
        initial=(0.0, 0.0),
        refuse_enable=(False, False),
        emcy_at: float | None = None,
        emcy_joint: int = 1,
        emcy_code: int = FOLLOWING_ERROR,
        joints=(1, 2),
    ) -> None:
        import canopen

        self.model = load_model()
        self.network = network
        self.plant = ScaraPlant(
            self.model, payload, SimConfig(quantise=False, velocity_measurement='true'), initial
        )
        self.lock = threading.RLock()
        self.drives: list[_Drive] = []
        eds = eds or str(default_eds())
        self.joints = tuple(joints)  # the joints whose drive this process is (the plant: both)
        for j, node_id in enumerate(node_ids):
            node = canopen.LocalNode(node_id, eds)
            if j + 1 in self.joints:
                network.add_node(node)
            rated = RATED_TORQUE_MNM[j]
            limit = self.model.torque_limits[j]
            node.data_store.setdefault(OD.RATED_TORQUE, {})[0] = struct.pack('<I', rated)
            max_pm = int(math.ceil(limit / (rated * 1e-6)))
            node.data_store.setdefault(OD.MAX_TORQUE, {})[0] = struct.pack('<H', max_pm)
            units = Units(self.model.joints[j].counts_per_rev, rated)
            drive = _Drive(node, units, refuse_enable[j])
            drive.served = j + 1 in self.joints
            node.add_write_callback(lambda d=drive, **kw: self._on_write(d, **kw))
            self.drives.append(drive)
        self.emcy_at, self.emcy_joint, self.emcy_code = emcy_at, emcy_joint, emcy_code
        self.syncs = 0
        self.frames_sent = 0
        self.emcy_sent = 0
        network.subscribe(0x80, self._on_sync)

    def boot(self) -> None:
        """Power-up: a boot-up message, then PRE-OPERATIONAL with the heartbeat running."""
        for d in self.drives:
            if d.served:
                self.network.send_message(0x700 + d.node.id, [0])
                d.node.nmt.state = 'PRE-OPERATIONAL'

    # ---- SDO writes of the master ---------------------------------------------------------------
    def _on_write(self, drive: _Drive, index, subindex, od, data) -> None:
        from canopen.sdo import SdoAbortedError

        if index == OD.MODES:
            mode = struct.unpack('<b', data)[0]
            if mode != MODE_CST:
                raise SdoAbortedError(0x06090030)  # value range exceeded: only mode 10
            drive.node.data_store.setdefault(OD.MODES_DISPLAY, {})[0] = struct.pack('<b', mode)

    # ---- the cycle ----------------------------------------------------------------------------
    def _on_rpdo(self, drive: _Drive, pdo_map) -> None:
        with self.lock:
            try:
                control, target = struct.unpack('<Hh', bytes(pdo_map.data))
            except struct.error:
                return
            drive.machine.control(control)
            limit = struct.unpack('<H', drive.node.data_store[OD.MAX_TORQUE][0])[0]
            if abs(target) > limit and drive.machine.torque_allowed:
                self._fault(drive, OVER_TORQUE)
                target = 0
            drive.target = target
            self._store(drive)

    def _store(self, drive: _Drive) -> None:
        """Keep the objects an SDO client may read in step with the drive."""
        store = drive.node.data_store
        store.setdefault(OD.STATUSWORD, {})[0] = struct.pack('<H', drive.machine.word)
        applied = drive.target if drive.machine.torque_allowed else 0
        store.setdefault(OD.TORQUE_ACTUAL, {})[0] = struct.pack('<h', applied)

    def _fault(self, drive: _Drive, code: int) -> None:
        drive.machine.fault()
        drive.target = 0
        drive.faulted_code = code
        drive.node.data_store.setdefault(OD.ERROR_CODE, {})[0] = struct.pack('<H', code)
        drive.node.emcy.send(code, 0x01)
        self._store(drive)
        self.emcy_sent += 1
        print(f'[device_emulator] drive {drive.node.id}: EMCY {code:#06x}, FAULT', flush=True)

    def _configure_pdos(self, drive: _Drive) -> None:
        node = drive.node
        node.tpdo.read()  # what the master wrote by SDO (LocalNode does not reload it)
        node.rpdo.read()
        for pdo in node.tpdo.map.values():  # a drive sends its TPDOs, it does not take them
            stop_receiving(self.network, pdo)
        node.rpdo[1].add_callback(lambda m, d=drive: self._on_rpdo(d, m))
        drive.operational = True

    def _on_sync(self, can_id, data, timestamp) -> None:
        with self.lock:
            self.syncs += 1
            for d in self.drives:
                state = d.node.nmt.state
                if state == 'OPERATIONAL' and not d.operational:
                    self._configure_pdos(d)
                elif state != 'OPERATIONAL':
                    d.operational = False
            t = self.syncs * self.model.sample_time
            if self.emcy_at is not None and t >= self.emcy_at:
                self.emcy_at = None
                self._fault(self.drives[self.emcy_joint - 1], self.emcy_code)
            torque = [
                d.units.torque(d.target) if d.operational and d.machine.torque_allowed else 0.0
                for d in self.drives
            ]
            self.plant.step(torque)
            for j, d in enumerate(self.drives):
                if not d.operational or not d.served:
                    continue
                step = self.model.joints[j].radians_per_count
                counts = math.floor(self.plant.theta[j] / step)
                velocity = int(round(self.plant.omega[j] / step))
                applied = d.target if d.machine.torque_allowed else 0
                t1, t2 = d.node.tpdo[1], d.node.tpdo[2]
                t1[OD.STATUSWORD].raw = d.machine.word
                t1[OD.POSITION_ACTUAL].raw = counts
                t2[OD.VELOCITY_ACTUAL].raw = velocity
                t2[OD.TORQUE_ACTUAL].raw = applied
                t1.transmit()
                t2.transmit()
                self.frames_sent += 2


def default_eds() -> Path:
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory('scara_sim')) / 'config' / 'scara_drive.eds'


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def main(args=None) -> int:
    import canopen

    from ..emulator import add_arm_options

    parser = argparse.ArgumentParser(
        prog='device_emulator --canopen', description=__doc__.split('\n\n')[0]
    )
    parser.add_argument('--canopen', action='store_true', help='(this emulator)')
    parser.add_argument('--can-interface', default='udp_multicast', help='python-can interface')
    parser.add_argument(
        '--can-channel',
        default='239.74.163.2',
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
    parser.add_argument(
        '--refuse-enable',
        type=number(1, 2, integer=True),
        action='append',
        default=[],
        metavar='JOINT',
        help="that joint's drive ignores 'enable operation' (repeatable)",
    )
    parser.add_argument(
        '--emcy-at', type=number(0.0, 1e6), default=None, metavar='S', help='raise an EMCY then'
    )
    parser.add_argument('--emcy-joint', type=number(1, 2, integer=True), default=1)
    parser.add_argument(
        '--emcy-code',
        type=lambda v: int(v, 0),
        default=FOLLOWING_ERROR,
        help='the EMCY error code (default 0x8611 following error)',
    )
    parser.add_argument(
        '--duration', type=number(0.0, 1e7, lo_exclusive=True), default=None, help='s, then exit'
    )
    parser.add_argument('--ready-file', metavar='PATH', help='written once the bus is open')
    o = parser.parse_args(sys.argv[1:] if args is None else args)
    network = canopen.Network()
    options = {'port': o.can_port} if o.can_interface == 'udp_multicast' and o.can_port else {}
    try:
        network.connect(interface=o.can_interface, channel=o.can_channel, **options)
    except Exception as exc:  # noqa: BLE001 - python-can raises many kinds
        print(f'[device_emulator] cannot open the CAN bus: {exc}', file=sys.stderr, flush=True)
        return 1
    emulator = Cia402Emulator(
        network,
        tuple(o.node_ids),
        o.eds,
        payload=Payload(o.payload_mass, o.payload_inertia),
        initial=o.initial,
        refuse_enable=tuple(j in o.refuse_enable for j in (1, 2)),
        emcy_at=o.emcy_at,
        emcy_joint=o.emcy_joint,
        emcy_code=o.emcy_code,
        joints=tuple(o.joints),
    )
    emulator.boot()
    where = f'{o.can_interface} {o.can_channel}' + (f' port {o.can_port}' if o.can_port else '')
    print(f'[device_emulator] CiA 402 drives {list(o.node_ids)} on {where}', flush=True)
    if o.ready_file:
        Path(o.ready_file).write_text(where + '\n')
    signal.signal(signal.SIGTERM, _interrupt)
    try:
        end = None if o.duration is None else time.monotonic() + o.duration
        while end is None or time.monotonic() < end:
            time.sleep(0.1)
            network.check()
    except KeyboardInterrupt:
        pass
    finally:
        for d in emulator.drives:
            if d.served:
                d.node.nmt.stop_heartbeat()
        network.disconnect()
        print(
            f'[device_emulator] stopped: {emulator.syncs} SYNCs, {emulator.plant.sample} samples, '
            f'{emulator.frames_sent} TPDOs sent, {emulator.emcy_sent} EMCY',
            flush=True,
        )
    return 0
