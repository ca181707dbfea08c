"""The bridge's drive logic and its torque limits, without processes, clocks or a bus."""

import math

import pytest
from scara_hardware.bridge_settings import brake_law, default_parameters, drive_limits
from scara_hardware.drive import Drive
from scara_hardware.interface import JointSample
from scara_hardware.safety import BRAKE, DriveSafety, OFF
from scara_model import load_model

MODEL = load_model()
NAMES = MODEL.joint_names
LIMITS = MODEL.torque_limits  # N m


def drive(brake=True):
    p = default_parameters()
    sent = []
    d = Drive(
        DriveSafety(drive_limits(p), NAMES),
        lambda torque, enable: sent.append((torque, enable)),
        LIMITS,
        brake_law(p, MODEL) if brake else None,
    )
    return d, sent


def sample(k=0, position=(0.0, 0.0), velocity=(0.0, 0.0)):
    """Return sample k (5 ms apart) at ``position`` [rad] and ``velocity`` [rad/s]."""
    return JointSample(5_000_000 * k, list(position), list(velocity), [0.0, 0.0])


def test_torque_goes_out_only_while_enabled_and_every_other_event_sends_zero():
    d, sent = drive()
    assert not d.command((10.0, 1.0), 0)  # no sample to answer yet
    assert sent == []  # disabled: nothing but the watchdog feed
    assert not d.enable(True)[0]  # no drives yet
    first = d.on_sample(sample())
    assert first.first and first.faults == [] and sent[-1] == ((0.0, 0.0), False)
    assert d.enable(True)[0]
    assert d.command((1e300, -math.nan), 0)  # absurd: saturated, NaN is 0
    assert sent[-1] == ((LIMITS[0], 0.0), True)
    assert d.estop() and sent[-1] == ((0.0, 0.0), False)  # at rest: off at once
    assert not d.estop()  # already latched: not new, still 0 V
    d.command((1.0, 1.0), 0)
    assert sent[-1] == ((0.0, 0.0), False)
    d.shutdown()
    assert sent[-3:] == [((0.0, 0.0), False)] * 3


def test_the_torque_limits_are_applied_once_here_on_both_signs():
    d, sent = drive()
    d.on_sample(sample())
    assert d.enable(True)[0]
    for tau, out in (
        ((200.0, -20.0), (LIMITS[0], -LIMITS[1])),
        ((-200.0, 20.0), (-LIMITS[0], LIMITS[1])),
        ((5.0, -0.5), (5.0, -0.5)),
    ):
        assert d.command(tau, 0) and sent[-1] == (out, True)


def test_a_position_beyond_its_limit_latches_a_fault_and_zeroes_the_outputs():
    d, sent = drive()
    s = d.on_sample(sample(0, (0.0, 0.0)))
    assert d.enable(True)[0]
    s = d.on_sample(sample(1, (4.0, 0.0)))  # beyond the base joint's +pi limit
    assert 'position_limit' in s.faults and not s.first
    assert sent[-1] == ((0.0, 0.0), False)


def test_a_stale_command_is_dropped_and_never_reaches_the_drives():
    d, sent = drive()
    stamps = [sample(k).stamp for k in range(4)]
    for k in range(4):
        d.on_sample(sample(k))
    assert d.enable(True)[0]
    n = len(sent)
    assert not d.command((5.0, 0.5), stamps[0])  # 3 samples old: stale
    assert len(sent) == n and d.safety.stale_commands == 1
    assert d.command((5.0, 0.5), stamps[1]) and sent[-1] == ((5.0, 0.5), True)  # 2 old: fresh


def test_a_fault_while_moving_sends_the_brakes_torque_until_standstill_then_off():
    d, sent = drive()
    d.on_sample(sample(0, velocity=(2.0, -2.0)))
    assert d.enable(True)[0]
    assert d.estop() and d.safety.output_mode == BRAKE
    torque, enable = sent[-1]
    assert enable and torque[0] < -1.0 and torque[1] > 0.1  # against the motion, powered
    assert torque == pytest.approx(d.braking_torque(), rel=1e-12)
    d.on_sample(sample(1, velocity=(1.0, -1.0)))  # every sample: the brake from it
    assert sent[-1][1] and d.safety.output_mode == BRAKE
    d.on_sample(sample(2))
    assert sent[-1] == ((0.0, 0.0), False) and d.safety.output_mode == OFF


def test_drives_that_brake_themselves_get_zero_torque_powered_in_a_controlled_stop():
    d, sent = drive(brake=False)
    d.on_sample(sample(0, velocity=(2.0, -2.0)))
    assert d.enable(True)[0]
    assert d.estop() and d.safety.output_mode == BRAKE
    assert sent[-1] == ((0.0, 0.0), True)
