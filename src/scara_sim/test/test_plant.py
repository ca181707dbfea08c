"""The plant: energy, stick-slip, convergence, agreement with scipy, determinism, disturbances."""

import math

import numpy as np
import pytest
from scara_model import coriolis, dynamics_params, load_model, mass_matrix, Payload
from scara_sim.plant import ScaraPlant, SimConfig, TipForce
from scipy.integrate import solve_ivp


@pytest.fixture(scope='module')
def model():
    return load_model()


FRICTIONLESS = SimConfig(coulomb=False, viscous=False, quantise=False)


def spin_up(plant, torque, samples):
    for _ in range(samples):
        plant.step(torque)


def test_energy_is_conserved_without_friction_and_torque(model):
    plant = ScaraPlant(model, Payload(), FRICTIONLESS, (0.3, 1.0))
    spin_up(plant, (20.0, 2.0), 40)  # give it some motion (0.2 s)
    e0 = plant.kinetic_energy()
    assert e0 > 0.1
    energies = []
    for _ in range(2000):  # 10 s coasting
        plant.step((0.0, 0.0))
        energies.append(plant.kinetic_energy())
    drift = np.max(np.abs(np.array(energies) - e0)) / e0
    assert drift < 1e-6


@pytest.mark.parametrize('joint', [0, 1])
def test_torque_below_coulomb_leaves_the_joint_exactly_at_rest(model, joint):
    plant = ScaraPlant(model, Payload(), SimConfig(quantise=False), (0.2, 0.7))
    tau = [0.0, 0.0]
    tau[joint] = 0.95 * model.coulomb_friction[joint]
    start = plant.theta
    for _ in range(400):
        plant.step(tau)
    assert plant.theta == start and plant.omega == (0.0, 0.0)
    assert plant.stuck == [True, True]


def test_base_stays_stuck_while_the_upper_joint_moves(model):
    # The upper joint is driven back and forth; the reaction on the base (m12 * a2 - w2^2 p1 sin
    # th2, about 1.6 N m at most here) stays below T1 = 3.2 N m, so the base must not creep at all.
    plant = ScaraPlant(model, Payload(), SimConfig(quantise=False), (0.0, 0.5))
    upper = []
    for k in range(200):
        plant.step((0.0, 0.6 if k < 100 else -0.6))
        assert plant.theta[0] == 0.0 and plant.omega[0] == 0.0
        upper.append(plant.theta[1])
    assert max(upper) - 0.5 > 0.05  # the upper joint really moved
    assert plant.crossings >= 1  # and reversed


def test_upper_stays_stuck_while_the_base_moves(model):
    # A gentle base acceleration: the inertial reaction on the upper joint stays below T2.
    plant = ScaraPlant(model, Payload(), SimConfig(quantise=False), (0.0, 1.2))
    for _ in range(200):
        plant.step((3.5, 0.0))
        assert plant.theta[1] == 1.2 and plant.omega[1] == 0.0
    assert plant.theta[0] > 1e-3


def test_coupling_can_break_the_other_joint_away(model):
    # A hard base acceleration drags the (unpowered) upper joint loose through the coupling.
    plant = ScaraPlant(model, Payload(), SimConfig(quantise=False), (0.0, 1.2))
    spin_up(plant, (140.0, 0.0), 40)
    assert plant.theta[1] != 1.2


@pytest.mark.parametrize('joint', [0, 1])
def test_torque_above_coulomb_breaks_away_in_its_direction(model, joint):
    for sign in (1.0, -1.0):
        plant = ScaraPlant(model, Payload(), SimConfig(quantise=False), (0.2, 0.7))
        tau = [0.0, 0.0]
        tau[joint] = sign * 1.2 * model.coulomb_friction[joint]
        spin_up(plant, tau, 20)
        assert sign * (plant.theta[joint] - (0.2, 0.7)[joint]) > 0
        assert sign * plant.omega[joint] > 0


def test_joint_coming_to_rest_stops_without_chatter(model):
    plant = ScaraPlant(model, Payload(), SimConfig(quantise=False), (0.0, 0.5))
    spin_up(plant, (20.0, 1.0), 20)
    positions = []
    for _ in range(600):  # coast: friction stops both joints
        plant.step((0.0, 0.0))
        positions.append(plant.theta)
    assert plant.omega == (0.0, 0.0) and plant.stuck == [True, True]
    tail = positions[-300:]
    assert all(p == tail[0] for p in tail)  # exactly at rest: no creep, no chatter
    assert plant.crossings >= 2


def _trajectory(model, sub_steps, samples=300):
    plant = ScaraPlant(
        model, Payload(3.76, 0.012), SimConfig(sub_steps=sub_steps, quantise=False), (0.1, 0.9)
    )
    out = []
    for k in range(samples):
        t = k * model.sample_time
        plant.step((25.0 * math.sin(5 * t), 2.0 * math.cos(7 * t)))
        out.append(plant.theta + plant.omega)
    return np.array(out)


def test_results_converge_as_the_sub_step_shrinks(model):
    ref = _trajectory(model, 64)
    errors = [np.max(np.abs(_trajectory(model, n) - ref)) for n in (1, 2, 4, 8)]
    assert all(b < a for a, b in zip(errors, errors[1:]))  # monotone
    assert errors[2] < 1e-6  # the default (4) is accurate


def test_agrees_with_solve_ivp_on_a_smooth_frictionless_case(model):
    payload = Payload(3.76, 0.012)
    params = dynamics_params(model, payload)
    T = model.sample_time
    taus = [(10.0 * math.sin(3 * k * T), 1.0 * math.cos(4 * k * T)) for k in range(400)]
    plant = ScaraPlant(model, payload, FRICTIONLESS, (0.2, 1.1))
    for tau in taus:
        plant.step(tau)

    x = np.array([0.2, 1.1, 0.0, 0.0])
    for tau in taus:

        def f(t, s, tau=tau):
            M = mass_matrix(params, s[1])
            v = coriolis(params, s[1], s[2], s[3])
            acc = np.linalg.solve(M, np.array(tau) - np.array(v))
            return [s[2], s[3], acc[0], acc[1]]

        x = solve_ivp(f, (0.0, T), x, rtol=1e-11, atol=1e-12, method='DOP853').y[:, -1]
    assert np.allclose(plant.theta + plant.omega, x, atol=1e-8)


def test_identical_results_in_two_runs(model):
    assert np.array_equal(_trajectory(model, 4), _trajectory(model, 4))


def test_torque_is_saturated_and_must_be_finite(model):
    plant = ScaraPlant(model, Payload(), SimConfig(quantise=False))
    plant.step((1000.0, -50.0))
    assert plant.applied == (147.0, -9.8)
    with pytest.raises(ValueError, match='finite'):
        plant.step((math.nan, 0.0))


def test_measurements_are_quantised_to_counts(model):
    plant = ScaraPlant(model, Payload(), SimConfig(), (0.1234567, -0.7654321))
    pos, vel = plant.measure()
    for j, p in enumerate(pos):
        counts = p / model.joints[j].radians_per_count
        assert counts == pytest.approx(round(counts), abs=1e-6)
        assert 0 <= plant.theta[j] - p < model.joints[j].radians_per_count
    assert vel == (0.0, 0.0)
    spin_up(plant, (30.0, 2.0), 10)
    pos2, vel2 = plant.measure()
    prev = plant._prev_meas
    assert vel2[0] == pytest.approx((pos2[0] - prev[0]) / model.sample_time)
    exact = ScaraPlant(model, Payload(), SimConfig(quantise=False, velocity_measurement='true'))
    spin_up(exact, (30.0, 2.0), 10)
    assert exact.measure() == (exact.theta, exact.omega)


def test_tip_force_maps_through_the_jacobian_transpose(model):
    base = ScaraPlant(model, Payload(), FRICTIONLESS, (0.0, math.pi / 2))
    pushed = ScaraPlant(model, Payload(), FRICTIONLESS, (0.0, math.pi / 2))
    # The tip at (a1, a2); a force along +x: tau = J^T F = (-a2 * F, -a2 * F).
    pushed.add_disturbance(TipForce(0.0, 0.01, 100.0, 0.0, 'base'))
    assert pushed._tip_torques(0.0, 0.0, math.pi / 2) == pytest.approx((-25.0, -25.0))
    # In the link frame, y is perpendicular to the upper link (here along -x).
    pushed.disturbances = [TipForce(0.0, 0.01, 0.0, 100.0, 'link')]
    tau = pushed._tip_torques(0.0, 0.0, math.pi / 2)
    assert tau[1] == pytest.approx(100.0 * model.a2)  # perpendicular push: full lever arm a2
    for _ in range(4):
        base.step((0.0, 0.0))
        pushed.step((0.0, 0.0))
    assert pushed.omega[1] > 0 and base.omega == (0.0, 0.0)
    assert pushed._tip_torques(0.5, 0.0, 0.0) == (0.0, 0.0)  # over after its duration
    with pytest.raises(ValueError, match='duration'):
        TipForce(0.0, 0.0, 1.0, 0.0)


# ---- bad input: pushes, resets, absurd values
# -----------------------------------------------------


def test_a_push_beyond_breakaway_moves_a_resting_arm_as_it_moves_a_moving_one(model):
    # 60 N perpendicular to the upper link at its tip: 15 N m about the elbow (T2 = 0.17 N m) and
    # more about the base (T1 = 3.2 N m).  Both from rest and while moving, the push accelerates.
    push = TipForce(0.0, 0.05, 0.0, 60.0, 'link')
    resting = ScaraPlant(model, initial=(0.3, 0.5))
    resting.add_disturbance(push)
    for _ in range(5):
        resting.step((0.0, 0.0))
    assert resting.omega[1] > 0.5 and resting.theta[1] > 0.5
    moving = ScaraPlant(model, initial=(0.3, 0.5))
    spin_up(moving, (0.0, 0.2), 10)  # the upper joint slides slowly
    w0 = moving.omega[1]
    moving.add_disturbance(TipForce(moving.time, 0.05, 0.0, 60.0, 'link'))
    for _ in range(5):
        moving.step((0.0, 0.2))
    assert moving.omega[1] - w0 > 0.5
    small = ScaraPlant(model, initial=(0.3, 0.5))
    small.add_disturbance(TipForce(0.0, 0.05, 0.0, 0.5, 'link'))  # 0.125 N m < T2: stays
    for _ in range(5):
        small.step((0.0, 0.0))
    assert small.omega == (0.0, 0.0) and small.theta == (0.3, 0.5)


def test_resets_and_disturbances_outside_the_documented_ranges_are_refused(model):
    from scara_sim.settings import check_disturbance, check_reset

    assert check_reset(model, [0.5, -0.5], 3.76, 0.012)[1] == Payload(3.76, 0.012)
    for pose, mass, inertia in (
        ([1e300, 0.0], 0.0, 0.0),
        ([0.0, 3.0], 0.0, 0.0),
        ([0.0, 0.0], 1e300, 0.0),
        ([0.0, 0.0], -3.0, 0.0),
        ([0.0, 0.0], 0.0, math.nan),
        ([0.0], 0.0, 0.0),
    ):
        with pytest.raises(ValueError):
            check_reset(model, pose, mass, inertia)
    check_disturbance(TipForce(0.0, 0.02, 100.0, 0.0))
    for fx in (1e5, 1e6, 1e8):
        with pytest.raises(ValueError, match='beyond'):
            check_disturbance(TipForce(0.0, 0.02, fx, 0.0))


def test_runtime_configuration_recomputes_friction_and_keeps_the_motion(model):
    plant = ScaraPlant(model, initial=(0.0, 0.0))
    plant.step((2.0, 0.0))  # below T1 = 3.2 N m: stuck
    assert plant.omega == (0.0, 0.0)
    plant.configure(SimConfig(coulomb=False))
    plant.step((2.0, 0.0))  # without Coulomb friction it moves at once
    assert plant.omega[0] > 0.0
    plant.configure(payload=Payload(3.76, 0.012))
    assert plant.omega[0] > 0.0 and plant.payload.mass == 3.76


def test_the_plant_never_raises_on_an_accepted_input(model):
    from hypothesis import given, settings
    from hypothesis import strategies as st
    from scara_sim.settings import MAX_TIP_FORCE

    torque = st.floats(-1e6, 1e6, allow_nan=False)
    force = st.floats(-MAX_TIP_FORCE, MAX_TIP_FORCE, allow_nan=False)

    @settings(max_examples=60, deadline=None)
    @given(
        st.lists(st.tuples(torque, torque), min_size=1, max_size=40),
        force,
        force,
        st.sampled_from(['base', 'link']),
        st.floats(0.001, 0.5),
        st.tuples(st.floats(-3.1, 3.1), st.floats(-2.6, 2.6)),
        st.booleans(),
    )
    def run(torques, fx, fy, frame, duration, start, quantise):
        plant = ScaraPlant(model, initial=start, config=SimConfig(quantise=quantise))
        plant.add_disturbance(TipForce(0.0, duration, fx, fy, frame))
        for tau in torques:
            plant.step(tau)
            pos, vel = plant.measure()
            assert all(math.isfinite(v) for v in (*plant.theta, *plant.omega, *pos, *vel))

    run()
