"""
The hardware bridge's CiA 402 backend against the strict drive emulator, process by process.

Real processes on a real bus (python-can's udp_multicast between processes, a port per test),
real DDS.  The emulator acts on a synchronous RPDO only at the next SYNC, consumes the bridge's
heartbeat (0x1016, 0x6007), ramps on a quick stop (0x605A) and limits to 0x6072: what a drive
does, so these tests hold what a real bus demands.  Drive states and torques are read by SDO
from the test's own node, as any CANopen tool would.
"""

import os
import signal
import subprocess
import sys
import time

import pytest
from scara_cia402.testing import CAN_GROUP, canopen_group, SdoProbe
from scara_hardware.testing import diagnostics, Driver, near, wait_for
from scara_model import load_model
from std_msgs.msg import Bool

pytestmark = pytest.mark.e2e
OE_MASK, OE = 0x6F, 0x27  # statusword: OPERATION ENABLED
QSA = 0x07  # statusword & 0x6F: QUICK STOP ACTIVE
SOD_MASK, SOD = 0x4F, 0x40  # SWITCH ON DISABLED
TORQUE = (5.0, 0.5)  # N m: 100 per mille of the emulator's base drive, 152 of the upper


@pytest.fixture(autouse=True)
def no_traceback(tmp_path):
    """Whatever a test does to the bridge and the drives, no process logs a Traceback."""
    yield
    for log in tmp_path.rglob('*.log'):
        text = log.read_text(errors='replace')
        assert 'Traceback' not in text, f'{log.name}: {text[-3000:]}'


def diagnostics_until(d: Driver, condition, timeout: float, torque=None) -> dict:
    """
    Return the first /diagnostics values that meet ``condition`` (the last after timeout).

    The samples answered with ``torque`` meanwhile, if given.
    """
    end = time.monotonic() + timeout
    values = diagnostics(d, torque)
    while not condition(values) and time.monotonic() < end:
        values = diagnostics(d, torque)
    return values


def effort(msg):
    return tuple(round(e, 3) for e in msg.effort)


def enabled(word: int) -> bool:
    return word & OE_MASK == OE


STARVED = 'EMCY 0x8130'  # a drive's consumer missed the master's heartbeat (200 ms)


def drive_and_enable(d: Driver, torque=TORQUE, samples: int = 40) -> None:
    d.wait_states(10)
    result = d.enable(answer=torque)
    for retry in (1, 2):
        # Refused because a drive missed the master's heartbeat before the test did anything:
        # a host so loaded that the bridge did not send for 200 ms (the drive acts as a real one
        # must).  That cause, detected by its EMCY code, is cleared by ~/reset and counted.
        if result.success or STARVED not in result.message:
            break
        print(f'enable refused, master heartbeat missed before the test ({retry}): reset, retry')
        assert d.reset().success, diagnostics(d)['faults']
        result = d.enable(answer=torque)
    assert result.success, result.message
    d.answer(torque, samples)
    assert near(d.states[-1].effort, torque), d.states[-1].effort


def test_enable_drive_disable_and_estop_brake_on_the_drives_ramp(tmp_path):
    group, domain, port = canopen_group(tmp_path)
    with group:
        d, probe = Driver(domain), SdoProbe(port)
        try:
            d.wait_states(20)
            assert all(effort(m) == (0.0, 0.0) for m in d.states)
            d.answer(TORQUE, 10)
            assert effort(d.states[-1]) == (0.0, 0.0)  # not enabled: the drives get 0
            drive_and_enable(d)
            assert all(enabled(probe.power(n)[0]) for n in (1, 2))
            assert d.enable(False).success
            d.answer(TORQUE, 60)  # the drives brake on their ramp, then are off
            assert effort(d.states[-1]) == (0.0, 0.0)
            assert not any(enabled(probe.power(n)[0]) for n in (1, 2))
            back = (-5.0, -0.5)
            drive_and_enable(d, back, 60)
            d.estop.publish(Bool(data=True))
            first = len(d.states)
            d.answer(back, 100)
            states = [s.split(': ')[1] for s in diagnostics(d)['drive_states'].split(', ')]
            after = d.states[first:]
            # The commanded torque is gone within 3 samples of the e-stop (one to reach the
            # bridge, the quick stop taking effect at the next SYNC, a sample's torque reported
            # at the SYNC that ends it); each drive brakes on its own ramp, then holds no torque.
            k = next(i for i, m in enumerate(after) if not near(m.effort, back))
            assert k <= 3, [effort(m) for m in after[:5]]
            # (the torque of each sample against the velocity it started from)
            pairs = [(m.effort, p.velocity) for p, m in zip(after[k:], after[k + 1 :])]  # noqa
            braking = [(e, v) for e, v in pairs if any(abs(x) > 1e-9 for x in e)]
            assert braking and all(
                e[j] * v[j] <= 0.0 or abs(v[j]) < 0.02 for e, v in braking for j in (0, 1)
            ), [(tuple(e), tuple(v)) for e, v in braking]
            assert all(abs(v) < 0.05 for v in after[-1].velocity), after[-1].velocity
            assert states == ['switch on disabled'] * 2, states
            assert not d.enable().success  # latched until ~/reset
            assert d.reset().success and d.enable().success
            d.answer(TORQUE, 30)
            assert near(d.states[-1].effort, TORQUE)
            values = diagnostics(d, TORQUE)
            assert values['can_bad_frames'] == '0' and values['can_emcy'] == '0'
            assert not values['faults'], values['faults']
        finally:
            probe.close()
            d.close()


def test_a_quick_stop_is_held_through_the_ramp_never_cut_by_disable_voltage(tmp_path):
    """
    Hold quick stop through the drive's ramp.

    At speed, an e-stop: each drive stays in QUICK STOP ACTIVE while it brakes and is off only
    at standstill (a disable voltage during the ramp would drop it to SWITCH ON DISABLED moving).
    """
    group, domain, port = canopen_group(tmp_path)
    counts_per_rad = [j.counts_per_rev / 6.283185307179586 for j in load_model().joints]
    with group:
        d, probe = Driver(domain), SdoProbe(port)
        try:
            # Up to speed (0.8 N m with the base's 8 stays stuck: the coupling takes 0.65 of it)
            drive_and_enable(d, (8.0, -0.8), 60)
            speed = [abs(v) for v in d.states[-1].velocity]
            assert min(speed) > 0.3, speed
            d.estop.publish(Bool(data=True))
            seen = {1: [], 2: []}
            end = time.monotonic() + 3.0
            while time.monotonic() < end and not all(
                s and s[-1][0] & SOD_MASK == SOD for s in seen.values()
            ):
                d.spin(0.0)
                for n in (1, 2):
                    word = probe.read(n, 0x6041)
                    seen[n].append((word, probe.read(n, 0x606C) / counts_per_rad[n - 1]))
            for n, polls in seen.items():
                words = [w & 0x6F for w, _ in polls]
                assert QSA in words, (n, [hex(w) for w in words])
                first_off = next(k for k, (w, _) in enumerate(polls) if w & SOD_MASK == SOD)
                assert abs(polls[first_off][1]) < 0.05, (n, polls[first_off])  # at standstill
                assert all(w == QSA for w in words[words.index(QSA) : first_off]), words  # noqa
        finally:
            probe.close()
            d.close()


def test_the_bridge_killed_leaves_no_drive_applying_torque(tmp_path):
    # The test stops answering to read the drives by SDO (on a loaded host longer than the
    # watchdog's 20 samples): a watchdog of 2 s, so that what stops the drives is the kill.
    group, domain, port = canopen_group(tmp_path, bridge={'watchdog_samples': 400})
    with group:
        d, probe = Driver(domain), SdoProbe(port)
        try:
            drive_and_enable(d, (2.0, 0.2))
            assert all(enabled(probe.power(n)[0]) for n in (1, 2))
            group['bridge'].proc.kill()  # SIGKILL: no goodbye, its heartbeat just stops
            t0 = time.monotonic()
            assert wait_for(
                lambda: all(probe.power(n)[1] == 0 and not enabled(probe.power(n)[0])
                            for n in (1, 2)),
                2.0,
            ), [probe.power(n) for n in (1, 2)]
            took = time.monotonic() - t0
            assert took <= 0.5, f'{took:.3f} s until both drives applied no torque'
        finally:
            probe.close()
            d.close()


def test_the_bridge_stopped_with_sigint_leaves_every_drive_off(tmp_path):
    group, domain, port = canopen_group(tmp_path)
    with group:
        d, probe = Driver(domain), SdoProbe(port)
        try:
            drive_and_enable(d, (2.0, 0.2))
            proc = group['bridge'].proc
            os.kill(proc.pid, signal.SIGINT)
            assert proc.wait(timeout=10) == 0
            for n in (1, 2):
                word, torque = probe.power(n)
                assert not enabled(word) and word & 0x6F != QSA and torque == 0, (n, hex(word))
        finally:
            probe.close()
            d.close()


def test_a_drive_gone_silent_stops_the_other_within_its_timeout(tmp_path):
    timeout = 0.06
    group, domain, port = canopen_group(
        tmp_path,
        emulators=(('drive1', ('--joints', '1')), ('drive2', ('--joints', '2'))),
        bridge={'heartbeat_timeout': timeout},
    )
    with group:
        d, probe = Driver(domain), SdoProbe(port, node_ids=(1,))
        try:
            drive_and_enable(d, (2.0, 0.2))
            group['drive2'].proc.kill()  # SIGKILL: its heartbeat just stops
            t0 = time.monotonic()
            assert wait_for(lambda: not enabled(probe.power(1)[0]), 2.0), hex(probe.power(1)[0])
            took = time.monotonic() - t0
            assert took <= timeout + 0.1, f'{took:.3f} s until drive 1 left OPERATION ENABLED'
            assert wait_for(lambda: probe.power(1)[1] == 0, 1.0)  # its ramp ended
            # (the first /diagnostics this test reads may have been published before the fault)
            values = diagnostics_until(d, lambda v: v['faults'], 5.0)
            assert 'heartbeat lost: drive 2 (joint 2) silent' in values['faults'], values
            assert not d.enable().success
        finally:
            probe.close()
            d.close()


def test_a_drive_gone_pre_operational_stops_the_other(tmp_path):
    group, domain, port = canopen_group(tmp_path)
    with group:
        d, probe = Driver(domain), SdoProbe(port)
        try:
            drive_and_enable(d, (2.0, 0.2), 20)
            probe.network.send_message(0x000, bytes([0x80, 0x02]))  # NMT: node 2 PRE-OPERATIONAL
            t0 = time.monotonic()
            assert wait_for(lambda: not enabled(probe.power(1)[0]), 2.0)
            took = time.monotonic() - t0
            assert took <= 0.5, f'{took:.3f} s until drive 1 left OPERATION ENABLED'
            named = 'drive 2 (joint 2) says NMT PRE-OPERATIONAL'
            assert d.spin_until(lambda: named in str(d.diag[-1:]), 5.0), diagnostics(d)['faults']
        finally:
            probe.close()
            d.close()


def test_a_drive_fault_is_reset_and_both_drives_enabled_again_within_2_s(tmp_path):
    group, domain, port = canopen_group(
        tmp_path, emulators=(('emulator', ('--emcy-at', '5.0', '--emcy-joint', '2')),)
    )
    with group:
        d, probe = Driver(domain), SdoProbe(port)
        try:
            d.wait_states(10)
            assert d.enable().success
            k = 0  # the EMCY comes 5 s after the first SYNC; back and forth until then
            while 'EMCY' not in str(d.diag[-1:]) and k < 40:
                d.answer(TORQUE if k % 2 == 0 else (-5.0, -0.5), 50)
                k += 1
            efforts = [tuple(m.effort) for m in d.states]
            driving = [k for k, e in enumerate(efforts) if near(e, TORQUE)]
            assert driving, 'never drove'
            stopped = next(k for k in range(driving[0], len(efforts)) if efforts[k][1] == 0.0)
            # Joint 2's drive faulted at `stopped`; joint 1 no longer gets the command from the
            # next sample on (it brakes on its ramp).
            assert not any(
                near(e, TORQUE) or near(e, (-5.0, -0.5)) for e in efforts[stopped + 1 :]  # noqa
            ), efforts
            values = diagnostics_until(d, lambda v: '0x8611' in v['faults'], 5.0)
            assert '0x8611 following error' in values['faults'], values['faults']
            refused = d.enable()
            assert not refused.success and 'drive fault' in refused.message
            t0 = time.monotonic()
            assert d.reset().success
            assert d.enable().success
            assert d.spin_until(
                lambda: all(enabled(probe.power(n)[0]) for n in (1, 2)), 2.0
            ), [hex(probe.power(n)[0]) for n in (1, 2)]
            assert time.monotonic() - t0 <= 2.0
            d.answer(TORQUE, 20)
            assert near(d.states[-1].effort, TORQUE)
        finally:
            probe.close()
            d.close()


def test_a_drive_that_reset_is_a_fault_and_configured_again_on_reset(tmp_path):
    group, domain, port = canopen_group(
        tmp_path, emulators=(('emulator', ('--reset-at', '5.0', '--reset-joint', '1')),)
    )
    with group:
        d, probe = Driver(domain), SdoProbe(port)
        try:
            drive_and_enable(d, (0.0, 0.0), 20)  # the reset comes 5 s after the first SYNC
            named = 'drive 1 (joint 1) reset (boot-up message)'
            assert d.spin_until(lambda: named in str(d.diag[-1:]), 15.0), diagnostics(d)['faults']
            assert not d.enable().success
            assert d.reset().success
            assert wait_for(lambda: 'drives configured' in group['bridge'].log().split(named)[-1],
                            5.0)
            assert d.spin_until(lambda: d.enable().success, 5.0)
            d.answer((1.0, 0.1), 30)
            assert near(d.states[-1].effort, (1.0, 0.1)), d.states[-1].effort
            assert all(enabled(probe.power(n)[0]) for n in (1, 2))
            # The reconfiguration is the CAN bus's, never said of a board link.
            log = group['bridge'].log()
            assert 'the CAN bus to the drives lost (a drive was reset' in log, log[-2000:]
            assert 'the board' not in log and 'board connected' not in log, log[-2000:]
        finally:
            probe.close()
            d.close()


def test_a_drive_that_refuses_to_enable_is_a_fault_not_a_silent_zero(tmp_path):
    group, domain, _ = canopen_group(tmp_path, emulators=(('emulator', ('--refuse-enable', '2')),))
    with group:
        d = Driver(domain)
        try:
            d.wait_states(10)
            assert d.enable().success
            d.answer(TORQUE, 200)
            values = diagnostics_until(d, lambda v: 'OPERATION ENABLED' in v['faults'], 5.0)
            assert 'did not reach OPERATION ENABLED' in values['faults'], values['faults']
            assert effort(d.states[-1]) == (0.0, 0.0)
        finally:
            d.close()


def test_a_torque_beyond_the_limits_is_limited_before_the_drive_sees_it(tmp_path):
    # Each SYNC waits (20 ms at most) for this test's answer to the last sample: on a loaded
    # host its answers came samples late, so that the one large torque was stale, or applied
    # until the speed limit latched.  The limit is what is tested here, not the timing.
    group, domain, _ = canopen_group(tmp_path, bridge={'sync_hold': 0.02})
    limits = load_model().torque_limits
    with group:
        d = Driver(domain)
        try:
            drive_and_enable(d, (0.0, 0.0), 20)
            # (a zero torque does not tell an enabled drive: the drives say when they are)
            both = '1: operation enabled, 2: operation enabled'
            values = diagnostics_until(d, lambda v: v['drive_states'] == both, 5.0, (0.0, 0.0))
            assert values['drive_states'] == both, values
            first = len(d.states)
            d.answer((1e6, -1e6), 1)  # one sample: 0.36 rad/s on the upper joint, in its limit
            # The torque of a sample is reported at the SYNC that ends it, a few samples later
            # when this test's answer was late (a loaded host): zeros until it shows, 40 at most.
            for _ in range(40):
                d.answer((0.0, 0.0), 1)
                if any(near(m.effort, (limits[0], -limits[1])) for m in d.states[first:]):
                    break
            seen = [tuple(m.effort) for m in d.states[first:]]
            assert any(near(e, (limits[0], -limits[1])) for e in seen), seen
            assert all(abs(e[j]) <= limits[j] + 0.05 for e in seen for j in (0, 1)), seen
            values = diagnostics(d, (0.0, 0.0))
            assert values['can_emcy'] == '0' and not values['faults'], values  # never over
        finally:
            d.close()


FRAMES = """
import sys, time
import can
bus = can.Bus(interface='udp_multicast', channel=sys.argv[1], port=int(sys.argv[2]))
cob, data = int(sys.argv[3], 0), bytes.fromhex(sys.argv[4])
n, period = int(sys.argv[5]), float(sys.argv[6])
for _ in range(n):
    bus.send(can.Message(arbitration_id=cob, data=data, is_extended_id=False))
    time.sleep(period)
bus.shutdown()
"""


def send_frames(port, cob, data: bytes, n: int, period: float = 0.005) -> None:
    subprocess.run(
        [sys.executable, '-c', FRAMES, CAN_GROUP, str(port), hex(cob), data.hex(), str(n),
         str(period)],
        check=True,
        timeout=60,
    )


@pytest.mark.parametrize(
    'cob, data, named',
    [
        (0x80, b'', 'another SYNC producer on the bus'),
        (0x201, bytes([0x0F, 0, 0xE8, 0x03]), 'another master on the bus'),
        (0x702, bytes([0x04]), 'drive 2 (joint 2) says NMT STOPPED'),
        (0x701, bytes([0x00]), 'drive 1 (joint 1) reset (boot-up message)'),
    ],
    ids=['second-sync-producer', 'second-master-rpdo', 'forged-stopped-heartbeat', 'boot-up'],
)
def test_a_stranger_on_the_bus_is_a_named_fault_and_the_outputs_stop(tmp_path, cob, data, named):
    group, domain, port = canopen_group(tmp_path)
    with group:
        d, probe = Driver(domain), SdoProbe(port)
        try:
            drive_and_enable(d, (2.0, 0.2))
            send_frames(port, cob, data, 20)
            assert d.spin_until(lambda: named in str(d.diag[-1:]), 5.0), diagnostics(d)['faults']
            assert wait_for(lambda: not any(enabled(probe.power(n)[0]) for n in (1, 2)), 1.0)
            d.answer((2.0, 0.2), 20)
            assert not near(d.states[-1].effort, (2.0, 0.2))
        finally:
            probe.close()
            d.close()


def test_a_second_emulator_with_the_same_node_ids_is_a_fault(tmp_path):
    group, domain, port = canopen_group(tmp_path)
    with group:
        d = Driver(domain)
        try:
            drive_and_enable(d, (2.0, 0.2))
            (tmp_path / 'twin').mkdir()
            twin, _, _ = canopen_group(tmp_path / 'twin', bridge=False, domain=domain)
            with twin:
                assert d.spin_until(
                    lambda: 'reset (boot-up message)' in str(d.diag[-1:])
                    or 'two devices answer' in str(d.diag[-1:]),
                    5.0,
                ), diagnostics(d)['faults']
        finally:
            d.close()


GARBAGE = """
import random, sys, time
import can
bus = can.Bus(interface='udp_multicast', channel=sys.argv[1], port=int(sys.argv[2]))
rng = random.Random(7)
end = time.monotonic() + float(sys.argv[3])
sent = 0
while time.monotonic() < end:
    # The drives' TPDO and EMCY identifiers with wrong lengths (TPDO1 6 bytes, TPDO2 7, EMCY 8),
    # SDO answers nobody asked for, and identifiers nobody uses.  (Not the RPDO, SDO request,
    # NMT, heartbeat or SYNC ones: a frame there is a stranger commanding the drives, a fault.)
    cob = rng.choice([0x181, 0x182, 0x281, 0x282, 0x81, 0x82, 0x581, 0x582,
                      rng.randrange(0x300, 0x580), rng.randrange(0x780, 0x800)])
    short = cob in (0x181, 0x182, 0x281, 0x282, 0x81, 0x82)
    n = rng.choice([0, 1, 3, 5]) if short else rng.randrange(9)
    bus.send(can.Message(arbitration_id=cob, data=bytes(rng.randrange(256) for _ in range(n)),
                         is_extended_id=False))
    sent += 1
    time.sleep(0.0005)
print(sent)
bus.shutdown()
"""


def test_garbage_on_the_bus_is_counted_and_changes_nothing(tmp_path):
    group, domain, port = canopen_group(tmp_path)
    with group:
        d = Driver(domain)
        try:
            drive_and_enable(d, (1.0, 0.1), 20)
            noise = subprocess.Popen(
                [sys.executable, '-c', GARBAGE, CAN_GROUP, str(port), '2.0'],
                stdout=subprocess.PIPE,
                text=True,
            )
            k = 0
            try:  # answered while the noise lasts, back and forth: the arm stays in its limits
                while noise.poll() is None:
                    d.answer((3.0, 0.3) if (k // 50) % 2 == 0 else (-3.0, -0.3), 1)
                    k += 1
            finally:
                sent = int(noise.communicate(timeout=30)[0])
            assert sent > 500
            d.answer((1.0, 0.1), 20)
            assert near(d.states[-1].effort, (1.0, 0.1)), d.states[-1].effort
            values = diagnostics(d, (1.0, 0.1))
            assert int(values['can_bad_frames']) > 0 and not values['faults'], values
        finally:
            d.close()
    logs = ''.join(p.read_text(errors='replace') for p in tmp_path.rglob('*.log'))
    assert 'Traceback' not in logs, logs[-3000:]


def test_a_bad_bus_file_or_eds_stops_the_bridge_at_start_up_with_one_line(tmp_path):
    from vsfuzzy_ros.processes import executable_path
    from vsfuzzy_ros.testing import fresh_domain_ids

    junk = tmp_path / 'junk.eds'
    junk.write_bytes(bytes(range(256)) * 12)
    bus = tmp_path / 'bus.yaml'
    bus.write_text('drives: [{joint: 1, node_id: 1}]\n')
    for params, expected in (
        (['-p', f"eds_files:=['{junk}', '']"], 'is not a valid EDS/DCF'),
        (['-p', f'bus_file:={bus}'], 'drives: expected a list of two drives'),
        (['-p', 'node_ids:=[3, 3]'], 'node ids must differ'),
    ):
        res = subprocess.run(
            [str(executable_path('scara_hardware', 'hardware_bridge')), '--ros-args',
             '-p', 'backend:=canopen', *params],
            capture_output=True,
            text=True,
            timeout=60,
            env={**os.environ, 'ROS_DOMAIN_ID': str(next(fresh_domain_ids()))},
        )
        out = res.stderr + res.stdout
        assert res.returncode == 2 and expected in out, out
        assert 'Traceback' not in out and len(out.strip().splitlines()) <= 3, out


def _bus_file(tmp_path, drives_extra: str = '', eds: str = '') -> str:
    from scara_cia402.bus import default_eds

    path = tmp_path / 'bus.yaml'
    path.write_text(
        f'defaults: {{eds: {eds or default_eds()}}}\n'
        f'drives:\n  - {{joint: 1, node_id: 1{drives_extra}}}\n  - {{joint: 2, node_id: 2}}\n'
    )
    return str(path)


def test_a_drive_of_another_identity_is_named_and_never_enabled(tmp_path):
    bus = _bus_file(tmp_path, ', identity: {vendor_id: 0x1234}')
    group, domain, _ = canopen_group(
        tmp_path,
        emulators=(('emulator', ('--vendor-id', '0x9999')),),
        bridge={'bus_file': bus},
    )
    with group:
        d = Driver(domain)
        try:
            assert wait_for(lambda: 'vendor id' in group['bridge'].log(), 10.0)
            assert 'drive 1 (joint 1): vendor id 0x00009999, the bus description expects ' \
                '0x00001234' in group['bridge'].log()
            assert not d.enable().success
        finally:
            d.close()


@pytest.mark.parametrize('accepted', [False, True], ids=['refused', 'accepted'])
def test_a_drive_that_cannot_watch_the_bridge_is_named_and_needs_consent(tmp_path, accepted):
    group, domain, _ = canopen_group(
        tmp_path,
        emulators=(('emulator', ('--no-heartbeat-consumer',)),),
        bridge={'allow_unwatched_drives': accepted},
    )
    with group:
        d = Driver(domain)
        try:
            named = 'has no heartbeat consumer 0x1016 or abort connection option 0x6007'
            assert wait_for(lambda: named in group['bridge'].log(), 10.0), group['bridge'].log()
            if accepted:
                drive_and_enable(d, (1.0, 0.1))
                assert 'accepted: allow_unwatched_drives' in group['bridge'].log()
            else:
                assert not d.enable().success
                assert 'set allow_unwatched_drives to accept that' in group['bridge'].log()
        finally:
            d.close()


def test_the_values_of_a_dcf_are_downloaded_to_the_drive(tmp_path):
    from scara_cia402.bus import default_eds

    text = open(default_eds()).read()
    head, _, rest = text.partition('[6085]')  # the quick-stop deceleration, counts/s^2
    dcf = tmp_path / 'drive.dcf'
    dcf.write_text(head + '[6085]\nParameterValue=123456\n' + rest)
    group, domain, port = canopen_group(tmp_path, bridge={'eds_files': [str(dcf), str(dcf)]})
    with group:
        d, probe = Driver(domain), SdoProbe(port)
        try:
            d.wait_states(10)
            assert [probe.read(n, 0x6085) for n in (1, 2)] == [123456, 123456]
        finally:
            probe.close()
            d.close()
