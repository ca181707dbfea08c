"""The bridge's drive logic and conversions, without processes, clocks or a link."""

import math

from scara_model import load_model
from scara_sim.bridge_settings import default_parameters, drive_limits
from scara_sim.drive import Drive, DriveIO
from scara_sim.link.counters import counts_to_u32
from scara_sim.link.protocol import DAC_FULL_SCALE, HelloReply, Status
from scara_sim.safety import DriveSafety

MODEL = load_model()
NAMES = MODEL.joint_names


def drive():
    p = default_parameters()
    sent = []
    d = Drive(
        DriveSafety(drive_limits(p), NAMES),
        DriveIO.from_parameters(p, MODEL),
        lambda dac, enable: sent.append((dac, enable)),
    )
    return d, sent


def status(counter=(0, 0), board_us=0, seq=1):
    return Status(seq, counter, (0, 0), board_us, 0, 0, (0, 0))


def test_torque_goes_out_only_while_enabled_and_every_other_event_sends_zero():
    d, sent = drive()
    d.command((10.0, 1.0))
    assert sent == []  # disabled: nothing but the watchdog feed
    assert not d.enable(True)[0]  # no link yet
    first = d.on_status(status(), 0)
    assert first.first and first.faults == [] and sent[-1] == ((0, 0), False)
    assert d.enable(True)[0]
    d.command((1e300, -math.nan))  # absurd: saturated at the limit, NaN is 0
    assert sent[-1] == ((DAC_FULL_SCALE, 0), True)
    assert d.estop() and sent[-1] == ((0, 0), False)
    assert not d.estop()  # already latched: not new, still 0 V
    d.command((1.0, 1.0))
    assert sent[-1] == ((0, 0), False)
    d.shutdown()
    assert sent[-3:] == [((0, 0), False)] * 3


def test_samples_convert_counts_and_latch_limit_faults():
    d, sent = drive()
    cpr = MODEL.joints[0].counts_per_rev
    s = d.on_status(status((counts_to_u32(cpr // 4), 0)), 1_000)
    assert math.isclose(s.position[0], math.pi / 2) and s.position[1] == 0.0
    # Beyond the base joint's +pi limit (wrapping over 2^32 is unwrapped, not a jump).
    s = d.on_status(status((counts_to_u32(cpr * 3 // 4), 0), 5_000, 2), 6_000)
    assert 'position_limit' in s.faults and not s.first


def test_a_board_with_other_counts_per_revolution_is_reported():
    d, _ = drive()
    good = HelloReply(1, 2, 200, d.io.counts_per_rev, bytes(16), bytes(16))
    assert d.io.check_board(good) == ''
    other = HelloReply(1, 2, 200, (1, 2), bytes(16), bytes(16))
    assert 'counts per rev' in d.io.check_board(other)
