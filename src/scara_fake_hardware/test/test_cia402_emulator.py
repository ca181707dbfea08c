"""
The CiA 402 drive emulator as a real process on a udp_multicast bus of the test's own.

The test is the master: python-canopen's SDO client (RemoteNode) and raw python-can frames for
NMT, SYNC, RPDOs and heartbeats.  Bounds are stated where they are checked.
"""

from contextlib import contextmanager
import random
import re
import signal
import socket
import struct
import subprocess
import threading
import time

import can
import canopen
import pytest
from scara_cia402.bus import default_eds
from scara_cia402.drive_profile import State, state_of
from scara_cia402.testing import can_bus_port, CAN_GROUP
from scara_model import load_model
from vsfuzzy_ros.processes import executable_path, NodeGroup, NodeSpec
from vsfuzzy_ros.testing import fresh_domain_ids

pytestmark = pytest.mark.e2e
MODEL = load_model()
T = MODEL.sample_time
Q1 = MODEL.joints[0].radians_per_count
SDO_TIMEOUT = 2.0  # s: an SDO answer on a loaded 2-core machine
WAIT = 5.0  # s: any condition a test waits for
SCHEDULER = 0.05  # s: what a loaded machine may add to a deadline (the drive's clock thread)


class Master:
    """The test's node on the bus: SDO clients of drives 1 and 2, every frame recorded."""

    def __init__(self, port: int) -> None:
        # (COB-ID, data, wall-clock time of arrival: python-can's kernel timestamp)
        self.frames: list[tuple[int, bytes, float]] = []
        self.cond = threading.Condition()
        self.network = canopen.Network()
        self.network.listeners.append(_Recorder(self))
        self.network.connect(interface='udp_multicast', channel=CAN_GROUP, port=port)
        self.nodes = {}
        for node_id in (1, 2):
            node = self.network.add_node(node_id, str(default_eds()))
            node.sdo.RESPONSE_TIMEOUT = SDO_TIMEOUT
            self.nodes[node_id] = node

    def close(self) -> None:
        self.network.disconnect()

    def send(self, can_id: int, data=b'') -> float:
        self.network.send_message(can_id, bytes(data))
        return time.time()

    def sync(self) -> None:
        self.send(0x80)

    def nmt(self, command: int, node_id: int) -> None:
        self.send(0x000, [command, node_id])

    def rpdo(self, node_id: int, control: int, target: int) -> None:
        self.send(0x200 + node_id, struct.pack('<Hh', control, target))

    def read(self, node_id: int, index: int, sub: int | None = None) -> int:
        obj = self.nodes[node_id].sdo[index]
        return int((obj if sub is None else obj[sub]).raw)

    def write(self, node_id: int, index: int, value: int, sub: int | None = None) -> None:
        obj = self.nodes[node_id].sdo[index]
        (obj if sub is None else obj[sub]).raw = value

    def abort_code(self, node_id: int, index: int, value: int, sub: int | None = None) -> int:
        """Return the abort code of a write the drive must refuse (0: it was accepted)."""
        try:
            self.write(node_id, index, value, sub)
        except canopen.SdoAbortedError as exc:
            return exc.code
        return 0

    def state(self, node_id: int) -> State | None:
        return state_of(self.read(node_id, 0x6041))

    def mark(self) -> int:
        with self.cond:
            return len(self.frames)

    def seen(self, can_id: int, since: int = 0) -> list[tuple[bytes, float]]:
        with self.cond:
            return [(d, t) for i, d, t in self.frames[since:] if i == can_id]

    def wait_frame(self, can_id: int, since: int = 0, pred=lambda data: True, timeout=WAIT):
        """Return (data, time) of the first frame on ``can_id`` after ``since`` that matches."""
        end = time.monotonic() + timeout
        with self.cond:
            while True:
                for i, d, t in self.frames[since:]:
                    if i == can_id and pred(d):
                        return d, t
                left = end - time.monotonic()
                assert left > 0, f'no frame on {can_id:#05x} within {timeout} s'
                self.cond.wait(left)

    def wait(self, condition, timeout=WAIT, what='condition'):
        """Poll ``condition()`` (SDO reads) until true; return its value."""
        end = time.monotonic() + timeout
        while True:
            value = condition()
            if value:
                return value
            assert time.monotonic() < end, f'{what} not within {timeout} s'
            time.sleep(0.005)

    def enable_by_sdo(self, node_id: int) -> None:
        """SWITCH ON DISABLED -> OPERATION ENABLED in mode 10 by SDO writes only."""
        self.write(node_id, 0x6060, 10)
        for word, state in (
            (0x06, State.READY_TO_SWITCH_ON),
            (0x07, State.SWITCHED_ON),
            (0x0F, State.OPERATION_ENABLED),
        ):
            self.write(node_id, 0x6040, word)
            assert self.state(node_id) is state  # SDO is not synchronous: at once

    def start(self, node_id: int) -> None:
        """NMT start, then SYNCs until the drive's TPDO1 comes."""
        mark = self.mark()
        self.nmt(0x01, node_id)
        end = time.monotonic() + WAIT
        while not self.seen(0x180 + node_id, mark):
            assert time.monotonic() < end, f'drive {node_id}: no TPDO1 after NMT start'
            self.sync()
            time.sleep(T)

    def cycle(self, node_id: int, control: int, target: int = 0) -> None:
        """One cycle of a synchronous master: the RPDO, then the SYNC that applies it."""
        self.rpdo(node_id, control, target)
        self.sync()


class _Recorder(can.Listener):
    def __init__(self, master: Master) -> None:
        self.master = master

    def on_message_received(self, msg) -> None:
        with self.master.cond:
            self.master.frames.append((msg.arbitration_id, bytes(msg.data), msg.timestamp))
            self.master.cond.notify_all()


@contextmanager
def drives(tmp_path, *args):
    """Start the emulator (both drives) on a bus of this test's own; yield the test's master."""
    domain = next(fresh_domain_ids())
    port = can_bus_port(domain)
    ready = tmp_path / 'emulator.ready'
    bus = ('--can-interface', 'udp_multicast', '--can-channel', CAN_GROUP, '--can-port', str(port))
    spec = NodeSpec(
        'emulator',
        'scara_fake_hardware',
        'cia402_emulator',
        {},
        (*bus, '--ready-file', str(ready), *args),
    )
    group = NodeGroup([spec], domain_id=domain, log_dir=tmp_path)
    with group:
        end = time.monotonic() + 30.0
        while not ready.exists():
            assert group['emulator'].returncode is None, group['emulator'].tail()
            assert time.monotonic() < end, 'the emulator did not open the bus'
            time.sleep(0.05)
        master = Master(port)
        master.port = port
        master.group = group
        try:
            yield master
        finally:
            master.close()


def stopped_log(master: Master, sig=signal.SIGINT) -> str:
    """Stop the emulator with ``sig``, check it ends with its summary line; return its output."""
    proc = master.group['emulator']
    proc.proc.send_signal(sig)
    assert proc.wait(timeout=20.0) == 0, proc.tail()
    proc.stop()
    log = proc.log()
    assert re.search(
        r'stopped: \d+ SYNCs, \d+ samples \(\d+ on the wall clock between two SYNCs\), '
        r'\d+ TPDOs sent, \d+ EMCY, bad frames',
        log,
    ), log[-500:]
    return log


def test_an_sdo_client_enables_a_drive_in_mode_10_and_its_target_torque_moves_the_joint(tmp_path):
    with drives(tmp_path) as m:
        assert m.state(1) is State.SWITCH_ON_DISABLED
        assert m.read(1, 0x6502) & 0x200  # cyclic synchronous torque supported
        assert m.abort_code(1, 0x6060, 4) == 0x06090030  # torque profile mode: not supported
        assert m.abort_code(1, 0x6041, 0) == 0x06010002  # the statusword is read-only
        with pytest.raises(canopen.SdoAbortedError) as info:
            m.nodes[1].sdo.upload(0x2000, 0)  # no such object
        assert info.value.code == 0x06020000
        mark = m.mark()
        m.send(0x601, b'\x40\x41\x60')  # an SDO request of 3 bytes: not answered
        m.send(0x601, bytes(8))  # a download segment with no download going on
        data, _ = m.wait_frame(0x581, mark)
        assert data[0] == 0x80 and struct.unpack('<I', data[4:])[0] == 0x05040001
        assert len(m.seen(0x581, mark)) == 1
        m.enable_by_sdo(1)
        assert m.read(1, 0x6061) == 10
        start = m.read(1, 0x6064)
        m.write(1, 0x6071, 100)  # 5 N m on joint 1 (3.2 N m Coulomb friction)
        # No SYNC on this bus: the plant runs on the drive's own 5 ms clock.
        moved = m.wait(lambda: m.read(1, 0x6064) - start > 200, what='the position to move')
        assert moved and m.read(1, 0x606C) > 0
        assert m.read(1, 0x6077) == 100  # per mille of 0x6076


def test_a_synchronous_rpdo_takes_effect_at_the_next_sync_and_the_last_of_two_counts(tmp_path):
    with drives(tmp_path) as m:
        m.write(1, 0x6060, 10)
        m.start(1)
        before = State.SWITCH_ON_DISABLED
        for word, after in (
            (0x06, State.READY_TO_SWITCH_ON),
            (0x07, State.SWITCHED_ON),
            (0x0F, State.OPERATION_ENABLED),
        ):
            m.rpdo(1, word, 0)
            assert m.state(1) is before  # the controlword waits for the SYNC
            m.sync()
            assert m.state(1) is after
            before = after
        m.rpdo(1, 0x0F, 200)
        assert m.read(1, 0x6077) == 0  # buffered until the SYNC
        m.sync()
        assert m.read(1, 0x6077) == 200
        m.rpdo(1, 0x0F, 300)
        m.rpdo(1, 0x0F, 50)
        assert m.read(1, 0x6077) == 200
        mark = m.mark()
        m.sync()
        assert m.read(1, 0x6077) == 50  # of two RPDOs between SYNCs only the last counts
        m.sync()
        data, _ = m.wait_frame(0x281, mark)  # TPDO2 at the first SYNC: the sample that ended
        assert struct.unpack('<ih', data)[1] == 200
        data, _ = m.wait_frame(0x281, mark, lambda d: d != data)
        assert struct.unpack('<ih', data)[1] == 50
        m.rpdo(1, 0x00, 0)  # controlword by RPDO: disable voltage, also only at the SYNC
        assert m.state(1) is State.OPERATION_ENABLED
        m.sync()
        assert m.state(1) is State.SWITCH_ON_DISABLED
    assert re.search(r'RPDOs replaced before their SYNC 1,', stopped_log(m))


def test_a_fault_reset_needs_bit_7_low_at_one_sync_and_high_at_the_next(tmp_path):
    with drives(tmp_path, '--emcy-at', '0', '--emcy-joint', '1') as m:
        mark = m.mark()
        m.start(1)
        data, _ = m.wait_frame(0x81, mark)
        assert struct.unpack('<HB', data[:3]) == (0x8611, 0x21)  # following error, register
        assert m.state(1) is State.FAULT and m.read(1, 0x603F) == 0x8611
        m.cycle(1, 0x00)
        m.rpdo(1, 0x80, 0)
        m.rpdo(1, 0x00, 0)  # 0x80 then 0x00 between the same two SYNCs: no edge is applied
        m.sync()
        assert m.state(1) is State.FAULT
        m.cycle(1, 0x80)  # low at the last SYNC, high at this one: the edge
        assert m.state(1) is State.SWITCH_ON_DISABLED
        data, _ = m.wait_frame(0x81, mark, lambda d: d[:2] == b'\x00\x00')  # EMCY error reset
        assert m.read(1, 0x603F) == 0 and m.read(1, 0x1001) == 0


@pytest.mark.parametrize('option, state', [(3, State.SWITCH_ON_DISABLED), (1, State.FAULT)])
def test_a_lost_master_heartbeat_quick_stops_or_faults_the_drive(tmp_path, option, state):
    consumer = 0.1  # s, 0x1016 time
    with drives(tmp_path) as m:
        m.write(1, 0x1016, (0x7F << 16) | int(consumer * 1000), sub=1)
        m.write(1, 0x6007, option)
        m.enable_by_sdo(1)
        m.write(1, 0x6071, 100)
        mark = m.mark()
        time.sleep(3 * consumer)  # no heartbeat yet: monitoring has not started
        assert not m.seen(0x81, mark) and m.state(1) is State.OPERATION_ENABLED
        for _ in range(15):  # the master's heartbeat, 20 ms, then it stops
            m.send(0x77F, [0x05])
            time.sleep(0.02)
        data, when = m.wait_frame(0x81, mark, lambda d: d[:2] == b'\x30\x81')
        last = m.seen(0x77F, mark)[-1][1]  # its arrival (the bus loops it back to us too)
        # The deadline is the consumer time after the last heartbeat's arrival; the drive's
        # clock looks every sample (5 ms), and a loaded machine may wake it later.
        assert consumer - 0.002 <= when - last <= consumer + T + SCHEDULER, when - last
        assert data[2] & 0x10  # error register: communication error
        m.wait(lambda: m.state(1) is state, what=str(state))
        assert m.read(1, 0x6077) == 0
        assert m.read(1, 0x6041) & 0x80 or state is State.FAULT  # warning while it is lost


def test_quick_stop_brakes_to_standstill_then_switch_on_disabled_and_disable_voltage_cuts(
    tmp_path,
):
    decel = 5.0  # rad/s^2: a slow ramp the test can watch by SDO
    with drives(tmp_path) as m:
        m.write(1, 0x6085, round(decel / Q1))
        assert m.read(1, 0x605A) == 2
        for cut in (False, True):
            m.enable_by_sdo(1)
            m.write(1, 0x6071, 300)  # 15 N m
            m.wait(lambda: m.read(1, 0x606C) * Q1 > 1.0, what='1 rad/s')
            m.write(1, 0x6040, 0x02)  # quick stop
            assert m.state(1) is State.QUICK_STOP_ACTIVE
            limit = m.read(1, 0x6072)
            samples = []
            if cut:
                m.write(1, 0x6040, 0x00)  # disable voltage during the ramp
                assert m.state(1) is State.SWITCH_ON_DISABLED
                assert m.read(1, 0x606C) * Q1 > 0.5  # it coasts: the ramp was cut
                assert m.read(1, 0x6077) == 0
                continue
            while (s := m.state(1)) is State.QUICK_STOP_ACTIVE:
                samples.append((m.read(1, 0x606C) * Q1, m.read(1, 0x6077)))
                assert len(samples) < 2000, 'no standstill'
            assert s is State.SWITCH_ON_DISABLED
            assert abs(m.read(1, 0x606C) * Q1) <= 0.01 and m.read(1, 0x6077) == 0  # standstill
            assert len(samples) >= 3 and samples[0][0] > 0.5  # QUICK STOP ACTIVE while braking
            # (0x6077 is the torque over the current sample: the sample under way when the quick
            # stop came still shows the target)
            braking = [t for _, t in samples[:-1]]
            while braking and braking[0] == 300:
                braking.pop(0)
            assert braking and all(t < 0 and abs(t) <= limit for t in braking), samples
            speeds = [v for v, _ in samples]
            assert all(b <= a + 0.05 for a, b in zip(speeds, speeds[1:])), speeds
        assert m.abort_code(1, 0x605A, 3) == 0x06090030  # current-limit stop: not supported
    log = stopped_log(m, signal.SIGTERM)
    assert 'cut the quick-stop ramp' in log and 'quick-stop ramps cut 1' in log


def test_a_target_above_max_torque_is_clamped_with_bit_11_and_no_emcy(tmp_path):
    with drives(tmp_path) as m:
        mark = m.mark()
        m.write(1, 0x6072, 100)
        assert m.abort_code(1, 0x6072, 5000) == 0x06090031  # above the power stage's peak
        m.enable_by_sdo(1)
        m.write(1, 0x6071, 300)  # applies from the drive's next sample
        m.wait(lambda: m.read(1, 0x6077) == 100, what='the torque clamped to 0x6072')
        assert m.read(1, 0x6041) & 0x0800
        assert m.state(1) is State.OPERATION_ENABLED
        m.write(1, 0x6071, -50)
        m.wait(lambda: m.read(1, 0x6077) == -50, what='-50 per mille')
        assert not m.read(1, 0x6041) & 0x0800
        assert not m.seen(0x81, mark)


@pytest.mark.parametrize('option', [3, 0])
def test_leaving_operational_while_enabled_stops_the_torque(tmp_path, option):
    with drives(tmp_path) as m:
        m.write(1, 0x6060, 10)
        m.write(1, 0x6007, option)
        m.start(1)
        for word in (0x06, 0x0F):
            m.cycle(1, word)
        m.cycle(1, 0x0F, 200)
        assert m.read(1, 0x6077) == 200
        m.nmt(0x80, 1)  # enter PRE-OPERATIONAL
        m.wait(lambda: m.read(1, 0x6077) == 0, what='zero torque')
        expected = State.SWITCH_ON_DISABLED if option == 3 else State.OPERATION_ENABLED
        m.wait(lambda: m.state(1) is expected, what=str(expected))
        mark = m.mark()
        m.cycle(1, 0x0F, 200)  # RPDOs are ignored outside OPERATIONAL, no TPDOs either
        m.sync()
        m.wait_frame(0x701, mark, lambda d: d == b'\x7f')
        assert m.read(1, 0x6077) == 0 and not m.seen(0x181, mark)


def test_preop_silent_and_identity_injections(tmp_path):
    args = ('--preop-at', '1', '--preop-joint', '1', '--silent-at', '1', '--silent-joint', '2')
    ident = ('--vendor-id', '0x1234', '--product-code', '77', '--quick-stop-option', '6')
    with drives(tmp_path, *args, *ident) as m:
        assert (m.read(1, 0x1018, 1), m.read(1, 0x1018, 2)) == (0x1234, 77)
        assert m.read(2, 0x605A) == 6
        for node in (1, 2):
            m.write(node, 0x6060, 10)
            m.start(node)
            for word in (0x06, 0x0F):
                m.cycle(node, word)
            m.cycle(node, 0x0F, 100)
        mark = m.mark()
        assert [m.read(n, 0x6077) for n in (1, 2)] == [100, 100]  # before the injections at 1 s
        end = time.monotonic() + WAIT
        while not m.seen(0x701, mark) or m.seen(0x701, mark)[-1][0] != b'\x7f':
            assert time.monotonic() < end, 'drive 1 did not go PRE-OPERATIONAL'
            m.rpdo(1, 0x0F, 100)
            m.cycle(2, 0x0F, 100)
            time.sleep(T)
        late = m.mark()
        for _ in range(10):
            m.sync()
            time.sleep(T)
        assert not m.seen(0x181, late) and not m.seen(0x702, late) and not m.seen(0x182, late)
        # 0x6007 = 3: a quick stop; 0x605A = 6: braked to standstill, then held there.
        m.wait(lambda: m.read(1, 0x6041) & 0x0400, what='standstill (statusword bit 10)')
        assert m.state(1) is State.QUICK_STOP_ACTIVE and abs(m.read(1, 0x606C) * Q1) <= 0.01
        with pytest.raises(canopen.SdoCommunicationError):
            m.read(2, 0x6041)  # a dead drive answers nothing


def test_reset_refuse_enable_and_a_drive_without_heartbeat_consumer(tmp_path):
    args = ('--reset-at', '1', '--reset-joint', '1', '--no-heartbeat-consumer')
    with drives(tmp_path, *args, '--refuse-enable', '2') as m:
        for word in (0x06, 0x07, 0x0F):
            m.write(2, 0x6040, word)
        assert m.state(2) is State.SWITCHED_ON  # the drive that refuses to enable
        assert m.abort_code(1, 0x1016, 0x7F0064, sub=1) == 0x06020000
        with pytest.raises(canopen.SdoAbortedError) as info:
            m.read(1, 0x6007)
        assert info.value.code == 0x06020000
        m.write(1, 0x1017, 50)
        m.write(1, 0x6060, 10)
        m.start(1)
        for word in (0x06, 0x0F):
            m.cycle(1, word)
        assert m.state(1) is State.OPERATION_ENABLED  # before the reset at 1 s
        mark = m.mark()
        end = time.monotonic() + WAIT
        while b'\x00' not in [d for d, _ in m.seen(0x701, mark)]:  # the boot-up message
            assert time.monotonic() < end, 'drive 1 did not reset'
            m.cycle(1, 0x0F, 100)
            time.sleep(T)
        assert m.state(1) is State.SWITCH_ON_DISABLED
        assert m.read(1, 0x1017) == 20 and m.read(1, 0x6061) == 0  # defaults again
        m.wait_frame(0x701, mark, lambda d: d == b'\x7f')


def test_a_random_frame_flood_is_counted_and_the_drive_still_answers(tmp_path):
    with drives(tmp_path) as m:
        m.start(1)
        rng = random.Random(24)
        # Drive 2's SDO channel gets garbage; drive 1's (0x601 / 0x581) is the test's own SDO
        # client's, which would take the drive's answers to garbage requests for its own.
        ours = (0x000, 0x080, 0x602, 0x201, 0x202, 0x77F)
        flood = can.Bus(interface='udp_multicast', channel=CAN_GROUP, port=m.port)
        surely_bad = 0
        try:
            start = time.monotonic()
            sent = 0
            while time.monotonic() < start + 10.0:
                can_id = rng.choice(ours) if rng.random() < 0.5 else rng.randrange(0x800)
                if can_id in (0x601, 0x581):
                    continue
                data = bytes(rng.randrange(256) for _ in range(rng.randrange(9)))
                if can_id == 0x000 and len(data) == 2 and data[1] in (0, 1, 2):
                    continue  # an NMT command to these drives is not garbage
                n = len(data)
                surely_bad += (
                    (can_id == 0x000 and n != 2)
                    or (can_id == 0x080 and n > 1)
                    or (can_id == 0x602 and n != 8)
                    or (can_id == 0x201 and n < 4)
                )
                flood.send(can.Message(arbitration_id=can_id, data=data, is_extended_id=False))
                sent += 1
                if sent % 2000 == 0:
                    assert m.read(1, 0x6041)  # it answers during the flood
                time.sleep(max(0.0, start + sent / 2000.0 - time.monotonic()))  # 2 kHz
        finally:
            flood.shutdown()
        m.close()  # python-can's own receive thread dies of the next datagrams: the drive's not
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as raw:
            for _ in range(5):  # datagrams that are not CAN frames at all
                raw.sendto(b'\xc1 not msgpack', (CAN_GROUP, m.port))
        after = Master(m.port)
        try:
            assert after.read(1, 0x1018, 2) == 0x402 and after.state(2) is not None  # both answer
        finally:
            after.close()
    log = stopped_log(m)
    assert 'Traceback' not in log, log[-3000:]
    bad = int(re.findall(r'bad frames (\d+)', log)[-1])
    # UDP may drop datagrams when the receiver falls behind under load: at least half counted.
    assert surely_bad > 500 and bad >= surely_bad / 2, (bad, surely_bad)


def test_a_bus_that_cannot_be_opened_exits_2_with_one_line():
    exe = str(executable_path('scara_fake_hardware', 'cia402_emulator'))
    done = subprocess.run(
        [exe, '--can-interface', 'no_such_interface', '--duration', '5'],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2, done
    assert done.stderr.strip().startswith('[cia402_emulator] cannot open the CAN bus')
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr


def test_the_pdo_configuration_written_by_sdo_is_used_from_nmt_start(tmp_path):
    with drives(tmp_path) as m:
        node = m.nodes[1]
        node.tpdo.read()
        node.rpdo.read()
        # The mapping of a valid PDO cannot change (CiA 301: invalidate it first, sub 0 to 0).
        assert m.abort_code(1, 0x1A01, 0x60610008, sub=3) == 0x08000022
        node.tpdo[2].add_variable(0x6061)  # mode display in TPDO2, python-canopen's procedure
        node.tpdo[2].save()
        node.rpdo[1].trans_type = 255  # asynchronous: acts on arrival
        node.rpdo[1].save()
        assert m.read(1, 0x1A01, 0) == 3 and m.read(1, 0x1400, 2) == 255
        m.write(1, 0x6060, 10)
        m.start(1)
        mark = m.mark()
        m.rpdo(1, 0x06, 0)
        m.wait(lambda: m.state(1) is State.READY_TO_SWITCH_ON, what='RPDO on arrival, no SYNC')
        m.sync()
        data, _ = m.wait_frame(0x281, mark)
        assert len(data) == 7 and data[6] == 10  # velocity, torque, mode display
        m.nmt(0x82, 1)  # reset communication: the EDS's PDO configuration again
        m.wait(lambda: m.read(1, 0x1400, 2) == 1 and m.read(1, 0x1A01, 0) == 2, what='defaults')
