"""The board link's conversions (BoardIO): counters, velocities, DAC values, the board's hello."""

import math

from scara_board_link.backend import BoardIO
from scara_board_link.counters import counts_to_u32
from scara_board_link.protocol import DAC_FULL_SCALE, HelloReply, Status
from scara_hardware.bridge_settings import default_parameters
from scara_model import load_model

MODEL = load_model()


def board_io() -> BoardIO:
    return BoardIO.from_parameters(default_parameters(), MODEL)


def status(counter=(0, 0), board_us=0, seq=1, velocity=(0, 0), applied=(0, 0)):
    return Status(seq, counter, velocity, board_us, 0, 0, applied)


def test_counters_are_unwrapped_to_radians_across_the_32_bit_wrap():
    io = board_io()
    cpr = MODEL.joints[0].counts_per_rev
    s = io.sample(status((counts_to_u32(cpr // 4), 0)), 1_000)
    assert math.isclose(s.position[0], math.pi / 2) and s.position[1] == 0.0
    # -1/4 rev is just below 2^32 on the wire: unwrapped, not a jump of 2^32 counts.
    s = io.sample(status((counts_to_u32(-cpr // 4), 0), 5_000, 2), 6_000)
    assert math.isclose(s.position[0], -math.pi / 2)


def test_velocities_and_applied_dac_values_convert_to_si_units():
    io = board_io()
    q = MODEL.joints[0].radians_per_count
    s = io.sample(status(velocity=(1000, 0), applied=(DAC_FULL_SCALE, 0)), 0)
    assert math.isclose(s.velocity[0], 1000 * q)
    assert math.isclose(s.applied[0], MODEL.volts_full_scale / io.gain[0])


def test_torques_convert_to_dac_values_within_the_dac_range_and_nan_is_zero():
    io = board_io()
    assert io.output((MODEL.torque_limits[0], 0.0)) == (DAC_FULL_SCALE, 0)
    assert io.output((-MODEL.torque_limits[0], math.nan)) == (-DAC_FULL_SCALE, 0)
    assert io.output((0.0, 0.0)) == (0, 0)


def test_a_board_with_other_counts_per_revolution_is_reported():
    io = board_io()
    good = HelloReply(1, 2, 200, io.counts_per_rev, bytes(16), bytes(16))
    assert io.check_board(good) == ''
    other = HelloReply(1, 2, 200, (1, 2), bytes(16), bytes(16))
    assert 'counts per rev' in io.check_board(other)
