"""Online identification (pure): convergence, freezing, bounds, covariance, reset, refusals."""

import math

import numpy as np
import pytest
from scara_model import (
    coriolis,
    dynamics_from_parameters,
    load_model,
    mass_matrix,
    nominal_parameters,
    Payload,
)
from vsfuzzy_controller.feedforward import WithFeedforward
from vsfuzzy_controller.identification import IdentificationSettings, OnlineIdentification
from vsfuzzy_controller.settings import build_controller
from vsfuzzy_params import ParameterError

MODEL = load_model()
T = MODEL.sample_time
BAND = 0.05
# The arm in these tests: the paper's payload, Coulomb x1.3 and viscous x0.7 of the model's.
TRUE = np.array([3.76, 0.012, 3.2 * 1.3, 0.17 * 1.3, 0.24 * 0.7, 0.035 * 0.7])


def _reference(t):
    """Both joints always moving (speeds 0.2 .. 1.4 rad/s), accelerating and decelerating."""
    theta = np.array(
        [-1.0 + 0.8 * t + 0.2 * math.sin(3 * t), -1.0 + 0.8 * t + 0.15 * math.sin(4 * t)]
    )
    omega = np.array([0.8 + 0.6 * math.cos(3 * t), 0.8 + 0.6 * math.cos(4 * t)])
    alpha = np.array([-1.8 * math.sin(3 * t), -2.4 * math.sin(4 * t)])
    return theta, omega, alpha


def _simulate(phi, torque_of, samples, *, still_joint=None, sub_steps=20):
    """
    Integrate the arm with parameters phi (RK4, torque held over each sample).

    Yields (theta_k, omega_k, tau held over the interval before k).  ``still_joint`` is clamped
    at rest (as stiction would hold it).  Friction is the model's smooth tanh law.
    """
    params = dynamics_from_parameters(MODEL, phi)
    theta, omega = _reference(0.0)[0], _reference(0.0)[1]
    if still_joint is not None:
        omega[still_joint] = 0.0

    def accel(th, om, tau):
        f = [
            params.viscous[j] * om[j] + params.coulomb[j] * math.tanh(om[j] / BAND) for j in (0, 1)
        ]
        rhs = np.array(tau) - np.array(coriolis(params, th[1], om[0], om[1])) - f
        if still_joint is None:
            return np.linalg.solve(mass_matrix(params, th[1]), rhs)
        other = 1 - still_joint
        a = np.zeros(2)
        a[other] = rhs[other] / mass_matrix(params, th[1])[other, other]
        return a

    previous = None
    for k in range(samples):
        yield theta.copy(), omega.copy(), previous
        tau = torque_of(k * T, theta, omega)
        h = T / sub_steps
        for _ in range(sub_steps):

            def slope(c, k):  # (d theta, d omega) at theta + c k[0], omega + c k[1]
                om = omega + c * k[1]
                return om, accel(theta + c * k[0], om, tau)

            k1 = slope(0.0, (0.0, 0.0))
            k2 = slope(0.5 * h, k1)
            k3 = slope(0.5 * h, k2)
            k4 = slope(h, k3)
            theta = theta + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            omega = omega + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        previous = tau


def _tracking_torque(phi):
    """Inverse dynamics of the reference with phi plus a stiff PD: the arm follows _reference."""
    from scara_model import inverse_dynamics

    params = dynamics_from_parameters(MODEL, phi)

    def torque(t, theta, omega):
        th_d, om_d, al_d = _reference(t + 0.5 * T)
        ff = np.array(inverse_dynamics(params, th_d, om_d, al_d, coulomb_band=BAND))
        pd = np.array([2000.0, 200.0]) * (th_d - theta) + np.array([60.0, 6.0]) * (om_d - omega)
        return ff + pd

    return torque


def _identify(ident, data, quantum=None):
    history = []
    for theta, omega, applied in data:
        if quantum is not None:
            theta = np.floor(theta / quantum) * quantum
        ident.observe(theta, omega, applied)
        history.append(ident.estimates)
    return np.array(history)


@pytest.mark.parametrize('quantised', [False, True])
def test_rls_converges_to_known_parameters_on_synthetic_data(quantised):
    # Exact readings: the residual is integration error only (torque_noise small, 3 s of data);
    # resolver counts: the default noise, 6 s (the viscous terms are the weakest).
    noise, samples = ((1.0, 0.1), 1200) if quantised else ((0.1, 0.01), 600)
    settings = IdentificationSettings(mode='payload_friction', torque_noise=noise)
    ident = OnlineIdentification(MODEL, settings, Payload(), BAND)
    assert ident.estimates.tolist() == nominal_parameters(MODEL)[:6].tolist()
    quantum = np.array([j.radians_per_count for j in MODEL.joints]) if quantised else None
    history = _identify(ident, _simulate(TRUE, _tracking_torque(TRUE), samples), quantum)
    rel = np.abs(history[-1] / TRUE - 1.0)
    # Mass and friction within 3 % (exact readings: 0.5 %); the inertia, 0.012 kg m^2 against
    # a base inertia of 1.7, within 0.001 kg m^2.
    tol = 0.03 if quantised else 0.005
    assert rel[[0, 2, 3, 4, 5]].max() < tol, history[-1]
    assert abs(history[-1][1] - TRUE[1]) < 0.001
    assert ident.updates > 0.8 * samples and ident.updating
    # The covariance is a covariance: symmetric, positive definite, far below its start.
    p = ident.covariance
    assert np.array_equal(p, p.T) and np.all(np.linalg.eigvalsh(p) > 0.0)
    shrunk = np.diag(p) / np.diag(ident.p0)
    assert shrunk[[0, 2]].max() < 1e-3 and shrunk.max() < 0.25, shrunk


def test_the_payload_alone_is_found_with_the_friction_the_models():
    true = np.concatenate((TRUE[:2], nominal_parameters(MODEL)[2:]))
    ident = OnlineIdentification(MODEL, IdentificationSettings(mode='payload'), Payload(), BAND)
    history = _identify(ident, _simulate(true, _tracking_torque(true), 300))
    assert ident.names == ('payload_mass', 'payload_inertia')
    assert history[-1][0] == pytest.approx(3.76, rel=0.005)
    k = int(np.argmax(np.abs(history[:, 0] / 3.76 - 1.0) < 0.05))
    assert 0 < k * T < 0.5  # within 5 % within 0.5 s of motion (and stays there)
    assert np.all(np.abs(history[k:, 0] / 3.76 - 1.0) < 0.05)


def test_standstill_freezes_estimates_and_covariance():
    ident = OnlineIdentification(
        MODEL, IdentificationSettings(mode='payload_friction', forgetting=0.95), Payload(), BAND
    )
    data = list(_simulate(TRUE, _tracking_torque(TRUE), 200))
    _identify(ident, data)
    theta = data[-1][0]  # the arm stops there
    for _ in range(3):  # the intervals still open close (the last of the motion)
        ident.observe(theta, (0.0, 0.0), (20.0, -1.5))
    phi, p, updates = ident.estimates, ident.covariance, ident.updates
    for _ in range(400):  # at rest, holding a torque stiction supplies: no model predicts it
        ident.observe(theta, (0.0, 0.0), (20.0, -1.5))
        assert not ident.updating
    assert np.array_equal(ident.estimates, phi)
    assert np.array_equal(ident.covariance, p)  # no wind-up while frozen
    assert ident.updates == updates


def test_a_joint_at_rest_does_not_update_its_own_friction():
    """Joint 2 held still (stiction): its equation is not used, its friction stays nominal."""
    nominal = nominal_parameters(MODEL)
    ident = OnlineIdentification(
        MODEL, IdentificationSettings(mode='payload_friction'), Payload(), BAND
    )

    def torque(t, theta, omega):
        return np.array([30.0 * math.sin(4.0 * t) + 6.0, 1.0])  # joint 2's torque: stiction's

    _identify(ident, _simulate(TRUE, torque, 400, still_joint=1))
    est = ident.estimates
    assert ident.updates > 100
    assert est[2] != nominal[2]  # joint 1's Coulomb level learnt
    assert est[3] == nominal[3] and est[5] == nominal[5]  # joint 2's friction untouched


def test_estimates_stay_within_the_physical_bounds():
    heavy = TRUE.copy()
    heavy[0] = 30.0  # beyond max_payload_mass
    settings = IdentificationSettings(mode='payload_friction', max_payload_mass=20.0)
    ident = OnlineIdentification(MODEL, settings, Payload(), BAND)
    history = _identify(ident, _simulate(heavy, _tracking_torque(heavy), 300))
    assert history[:, 0].max() == 20.0 and history[-1][0] == 20.0
    assert np.all(history >= 0.0)
    assert np.all(history[:, 2:] <= 3.0 * nominal_parameters(MODEL)[2:] + 1e-12)
    light = TRUE.copy()
    light[0], light[1] = 0.0, 0.0  # the truth at the lower bound: never below it
    ident = OnlineIdentification(MODEL, settings, Payload(), BAND)
    history = _identify(ident, _simulate(light, _tracking_torque(light), 300))
    assert history[:, :2].min() == 0.0 and history[-1][0] < 0.1


def test_the_covariance_cannot_wind_up_under_forgetting_with_poor_excitation():
    ident = OnlineIdentification(
        MODEL, IdentificationSettings(mode='payload_friction', forgetting=0.9), Payload(), BAND
    )
    _identify(ident, _simulate(TRUE, _tracking_torque(TRUE), 400))
    traces = []
    for theta, omega, applied in _simulate(TRUE, lambda t, th, om: np.array([8.0, 0.5]), 400):
        ident.observe(theta, omega, applied)  # a torque ramping the speed up: little excitation
        traces.append(np.sum(np.diag(ident.p) / ident.sigma0**2))
    assert max(traces) <= 6.0 / 0.9 + 1e-9  # bounded by the initial normalised trace
    assert np.all(np.isfinite(ident.covariance))


def test_reset_returns_to_nominal_and_the_initial_covariance():
    paper = MODEL.payload('paper')
    ident = OnlineIdentification(MODEL, IdentificationSettings(mode='payload'), paper, BAND)
    _identify(ident, _simulate(TRUE, _tracking_torque(TRUE), 200))
    assert ident.updates > 0 and not np.array_equal(ident.covariance, ident.p0)
    ident.reset()
    assert ident.estimates.tolist() == [3.76, 0.012]
    assert np.array_equal(ident.covariance, np.diag([5.0**2, 0.05**2]))
    assert ident.updates == 0 and not ident.updating


def test_a_real_time_interval_is_used_as_given():
    """Every second sample lost (dt = 2 T): the equations still hold, the estimate converges."""
    true = np.concatenate((TRUE[:2], nominal_parameters(MODEL)[2:]))
    ident = OnlineIdentification(MODEL, IdentificationSettings(mode='payload'), Payload(), BAND)
    first_half = None
    for k, (theta, omega, applied) in enumerate(_simulate(true, _tracking_torque(true), 600)):
        if k % 2 == 1:
            first_half = applied
        elif k == 0:
            ident.observe(theta, omega, None)
        else:  # the mean torque over the 2 T interval (the simulation changed it at the middle)
            ident.observe(theta, omega, 0.5 * (first_half + applied), 2 * T)
    assert ident.updates > 200
    assert ident.estimates[0] == pytest.approx(3.76, rel=0.01)


def test_the_feedforward_uses_the_estimates_and_reset_restores_the_nominal():
    law = build_controller(
        {'controller': 'pid', 'feedforward.mode': 'model', 'identification.mode': 'payload'},
        MODEL,
    )
    assert isinstance(law, WithFeedforward) and law.identification is not None
    bare = law.feedforward.params
    true = np.concatenate((TRUE[:2], nominal_parameters(MODEL)[2:]))

    def closed_loop(t, theta, omega):  # the law drives the arm: its torque is the one applied
        th_d, om_d, al_d = _reference(t)
        return law.step(tuple(theta), tuple(omega), tuple(th_d), tuple(om_d), None, tuple(al_d))

    for _ in _simulate(true, closed_loop, 300):
        pass
    assert law.identification.estimates[0] == pytest.approx(3.76, rel=0.05)
    assert law.feedforward.params == law.identification.dynamics_params()
    assert law.feedforward.params.p1 > bare.p1 + 0.08 * 1.0  # more than a kg learnt
    law.reset()  # a restart of the law keeps the estimates
    assert law.feedforward.params.p1 > bare.p1 + 0.08
    law.reset_estimates()
    assert law.feedforward.params == bare


def test_identification_without_the_model_feedforward_is_refused():
    with pytest.raises(ParameterError, match='needs feedforward.mode: model'):
        build_controller({'controller': 'vsfuzzy', 'identification.mode': 'payload'}, MODEL)
    with pytest.raises(ParameterError, match='identification.forgetting'):
        build_controller(
            {'feedforward.mode': 'model', 'identification.mode': 'payload',
             'identification.forgetting': 0.5},
            MODEL,
        )


@pytest.mark.parametrize(
    'change, message',
    [
        ({'mode': 'friction'}, 'mode must be one of'),
        ({'signal': 'guessed'}, 'signal must be one of'),
        ({'forgetting': 1.01}, 'forgetting'),
        ({'initial_std': (1.0, 0.0, 1.0, 1.0, 1.0, 1.0)}, 'initial_std'),
        ({'torque_noise': (1.0,)}, 'torque_noise needs 2'),
        ({'filter_bandwidth': -1.0}, 'filter_bandwidth'),
        ({'max_payload_mass': math.nan}, 'max_payload_mass'),
        ({'excitation_threshold': 1.0}, 'excitation_threshold'),
    ],
)
def test_bad_settings_are_refused_with_their_name(change, message):
    with pytest.raises(ValueError, match=message):
        IdentificationSettings(**change)


def test_the_mode_cannot_change_on_a_running_identification():
    ident = OnlineIdentification(MODEL, IdentificationSettings(mode='payload'))
    with pytest.raises(ValueError, match='cannot change'):
        ident.configure(IdentificationSettings(mode='payload_friction'))


def test_non_finite_input_is_skipped_and_a_broken_covariance_restarts():
    ident = OnlineIdentification(MODEL, IdentificationSettings(mode='payload'), Payload(), BAND)
    data = list(_simulate(TRUE, _tracking_torque(TRUE), 120))
    _identify(ident, data[:100])
    theta, omega, _ = data[100]
    ident.observe(theta, omega, (float('nan'), 0.0))  # a torque no drive applies
    phi, updates = ident.estimates, ident.updates
    ident.observe(*data[101][:2], data[101][2])  # closes the interval of the NaN: skipped
    assert not ident.updating and np.array_equal(ident.estimates, phi)
    ident.observe((float('inf'), 0.0), omega, data[101][2])  # a reading no resolver gives
    assert np.array_equal(ident.estimates, phi) and ident.updates == updates
    ident.p[0, 0] = -1.0  # as if rounding had broken it
    _identify(ident, data[102:])
    assert ident.resets_of_covariance == 1
    assert np.all(np.isfinite(ident.estimates)) and np.all(np.diag(ident.covariance) > 0.0)
