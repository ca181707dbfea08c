"""The bridge's drive logic, conversions and brake, without processes, clocks or a link."""

import itertools
import math

import numpy as np
import pytest
from scara_model import load_model, Payload
from scara_sim.bridge_settings import brake_law, default_parameters, drive_limits
from scara_sim.drive import BrakeLaw, Drive, DriveIO
from scara_sim.link.counters import counts_to_u32
from scara_sim.link.protocol import DAC_FULL_SCALE, HelloReply, Status
from scara_sim.plant import ScaraPlant, SimConfig
from scara_sim.safety import BRAKE, DriveSafety, OFF

MODEL = load_model()
NAMES = MODEL.joint_names


def drive():
    p = default_parameters()
    sent = []
    d = Drive(
        DriveSafety(drive_limits(p), NAMES),
        DriveIO.from_parameters(p, MODEL),
        lambda dac, enable: sent.append((dac, enable)),
        brake_law(p, MODEL),
    )
    return d, sent


def status(counter=(0, 0), board_us=0, seq=1):
    return Status(seq, counter, (0, 0), board_us, 0, 0, (0, 0))


def test_torque_goes_out_only_while_enabled_and_every_other_event_sends_zero():
    d, sent = drive()
    assert not d.command((10.0, 1.0), 0)  # no sample to answer yet
    assert sent == []  # disabled: nothing but the watchdog feed
    assert not d.enable(True)[0]  # no link yet
    first = d.on_status(status(), 0)
    assert first.first and first.faults == [] and sent[-1] == ((0, 0), False)
    assert d.enable(True)[0]
    assert d.command((1e300, -math.nan), first.stamp)  # absurd: saturated, NaN is 0
    assert sent[-1] == ((DAC_FULL_SCALE, 0), True)
    assert d.estop() and sent[-1] == ((0, 0), False)  # at rest: off at once
    assert not d.estop()  # already latched: not new, still 0 V
    d.command((1.0, 1.0), first.stamp)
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


def test_a_stale_command_is_dropped_and_never_reaches_the_board():
    d, sent = drive()
    stamps = [
        d.on_status(status(board_us=5000 * k, seq=k + 1), 5_000_000 * k).stamp for k in range(4)
    ]
    assert d.enable(True)[0]
    n = len(sent)
    assert not d.command((5.0, 0.5), stamps[0])  # 3 samples old: stale
    assert len(sent) == n and d.safety.stale_commands == 1
    assert d.command((5.0, 0.5), stamps[1]) and sent[-1][1]  # 2 samples old: fresh, sent


def velocity_status(omega, k):
    """Return a STATUS at sample k with the joints at ``omega`` [rad/s] (counts/s on the wire)."""
    counts = [int(round(w / MODEL.joints[j].radians_per_count)) for j, w in enumerate(omega)]
    return Status(k + 1, (0, 0), tuple(counts), 5000 * k, 0, 0, (0, 0))


def test_a_fault_while_moving_sends_the_brakes_torque_until_standstill_then_0v():
    d, sent = drive()
    d.on_status(velocity_status((2.0, -2.0), 0), 5_000_000 * 0)
    assert d.enable(True)[0]
    assert d.estop() and d.safety.output_mode == BRAKE
    (dac, enable), gain = sent[-1], d.io.gain
    torque = [dac[j] * MODEL.volts_full_scale / DAC_FULL_SCALE / gain[j] for j in (0, 1)]
    assert enable and torque[0] < -1.0 and torque[1] > 0.1  # against the motion, powered
    assert torque == pytest.approx(d.braking_torque(), rel=1e-3, abs=0.01)
    d.on_status(velocity_status((1.0, -1.0), 1), 5_000_000 * 1)  # every sample: the brake from it
    assert sent[-1][1] and d.safety.output_mode == BRAKE
    d.on_status(velocity_status((0.0, 0.0), 2), 5_000_000 * 2)
    assert sent[-1] == ((0, 0), False) and d.safety.output_mode == OFF


# ---- the brake law on the plant ----------------------------------------------------------------
LAW = BrakeLaw(MODEL)
SPEED_LIMITS = tuple(default_parameters()['speed_limits'])
PATH_PEAKS = (1.62, 2.10)  # rad/s: the shipped paths' peak joint speeds (bridge_settings.py)


def brake_on_plant(theta2, omega, delay=1, payload=Payload()):
    """
    Brake the plant from (0, theta2) rad at ``omega`` [rad/s] with the bridge's law.

    The law is ``delay`` samples late (the command computed from sample k is applied from sample
    k + delay; the first ``delay`` samples coast at 0 N m).

    Returns (largest excursion per joint [rad], time to standstill [s]).
    """
    plant = ScaraPlant(
        MODEL, payload, SimConfig(quantise=False, velocity_measurement='true'), (0.0, theta2)
    )
    plant.s.omega1, plant.s.omega2 = omega
    plant.stuck = [False, False]
    start, pending, worst, stopped = plant.theta, [(0.0, 0.0)] * delay, [0.0, 0.0], None
    for k in range(200):
        pending.append(LAW.torque(plant.theta, plant.omega))
        plant.step(pending.pop(0))
        worst = [max(worst[j], abs(plant.theta[j] - start[j])) for j in (0, 1)]
        if stopped is None and all(abs(w) <= 0.05 for w in plant.omega):
            stopped = (k + 1) * MODEL.sample_time
    return worst, stopped


def stop_bound(theta2, omega, delay=1):
    """
    Return the stop the law asks for: distances per joint [rad], time to standstill [s].

    Per joint: ``delay`` samples coasting, then the deceleration
    s a_j (s: the fraction the torque limits allow at the start, :meth:`BrakeLaw.scale`; it only
    grows as the speeds, and so the centrifugal torques, fall) down to omega / time_constant,
    then exponential: w T d + w^2 / (2 s a) + a tc^2, plus 0.01 rad for the coupling while
    coasting and the integration.  And the time to standstill [s]: d T + w / (s a) + 3 tc (5 %).
    """
    T, tc = MODEL.sample_time, LAW.time_constant
    s = LAW.scale((0.0, theta2), omega)
    return [
        w * T * delay + w * w / (2 * s * a) + a * tc * tc + 0.01
        for w, a in zip(map(abs, omega), LAW.deceleration)
    ], delay * T + max(abs(w) / (s * a) for w, a in zip(omega, LAW.deceleration)) + 3 * tc


def test_the_brake_torque_opposes_the_motion_within_the_motors_limits():
    for theta2, w1, w2 in itertools.product(
        np.linspace(-2.6, 2.6, 7), (-4.0, -0.3, 0.0, 0.3, 4.0), (-5.0, -0.02, 0.0, 5.0)
    ):
        tau = LAW.torque((0.0, theta2), (w1, w2))
        assert all(abs(tau[j]) <= MODEL.torque_limits[j] + 1e-9 for j in (0, 1))
        alpha = LAW.deceleration_for((w1, w2))
        assert all(a * w <= 0.0 for a, w in zip(alpha, (w1, w2)))
    with pytest.raises(ValueError):
        BrakeLaw(MODEL, (0.0, 1.0))


@pytest.mark.parametrize('speeds', [PATH_PEAKS, SPEED_LIMITS], ids=['path_peaks', 'speed_limits'])
def test_the_brake_stops_the_arm_from_its_speeds_within_the_derived_bounds(speeds):
    """Every direction of (w1, w2) at these speeds, the elbow across its range, one sample late."""
    worst, slowest = [0.0, 0.0], 0.0
    for theta2 in np.linspace(-2.6, 2.6, 9):
        for s1, s2 in itertools.product((-1, 0, 1), repeat=2):
            if (s1, s2) == (0, 0):
                continue
            omega = (s1 * speeds[0], s2 * speeds[1])
            exc, t = brake_on_plant(theta2, omega)
            distance, time = stop_bound(theta2, omega)
            assert t is not None and t <= time, (theta2, omega, t, time)
            assert all(exc[j] <= distance[j] for j in (0, 1)), (theta2, omega, exc, distance)
            worst = [max(a, b) for a, b in zip(worst, exc)]
            slowest = max(slowest, t)
    print(f'from {speeds} rad/s: worst excursion {np.round(worst, 3)} rad, stop {slowest:.3f} s')
    if speeds == PATH_PEAKS:
        assert max(worst) < 0.1 and slowest < 0.1  # the shipped paths: far inside issue 27's 0.2
    else:
        assert max(worst) < 0.35 and slowest < 0.2  # BrakeLaw's docstring
