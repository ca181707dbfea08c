"""The hardware bridge's brake law (scara_hardware.drive.BrakeLaw) on the simulated arm."""

import itertools

import numpy as np
import pytest
from scara_hardware.bridge_settings import default_parameters
from scara_hardware.drive import BrakeLaw
from scara_model import load_model, Payload
from scara_sim.plant import ScaraPlant, SimConfig

MODEL = load_model()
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
