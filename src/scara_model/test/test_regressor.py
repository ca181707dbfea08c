"""The dynamics linear in the parameters are the one kernel: tau0 + Y phi = inverse dynamics."""

import math

import numpy as np
import pytest
from scara_model import (
    dynamics_from_parameters,
    dynamics_params,
    inverse_dynamics,
    load_model,
    mass_matrix,
    momentum_regressor,
    nominal_parameters,
    Payload,
    power_regressor,
    regressor,
)

MODEL = load_model()


def _random_phi(rng):
    return np.array(
        [
            rng.uniform(0.0, 10.0),
            rng.uniform(0.0, 0.1),
            rng.uniform(0.0, 6.0),
            rng.uniform(0.0, 0.5),
            rng.uniform(0.0, 0.5),
            rng.uniform(0.0, 0.1),
        ]
    )


def test_tau0_plus_y_phi_is_the_inverse_dynamics_for_random_states_and_parameters():
    rng = np.random.default_rng(25)
    for _ in range(200):
        theta = rng.uniform(-2.5, 2.5, 2)
        omega = rng.uniform(-5.0, 5.0, 2)
        alpha = rng.uniform(-100.0, 100.0, 2)
        band = rng.uniform(0.01, 0.2)
        phi = _random_phi(rng)
        tau0, y = regressor(MODEL, theta, omega, alpha, coulomb_band=band)
        expected = inverse_dynamics(
            dynamics_from_parameters(MODEL, phi), theta, omega, alpha, coulomb_band=band
        )
        assert tau0 + y @ phi == pytest.approx(expected, rel=1e-12, abs=1e-10)


def test_nominal_parameters_give_the_models_dynamics_params():
    payload = MODEL.payload('paper')
    phi = nominal_parameters(MODEL, payload)
    assert phi.tolist() == [3.76, 0.012, 3.2, 0.17, 0.24, 0.035]
    assert dynamics_from_parameters(MODEL, phi) == dynamics_params(MODEL, payload)


def test_the_momentum_is_m_theta_omega():
    rng = np.random.default_rng(3)
    for _ in range(20):
        theta, omega, phi = rng.uniform(-2, 2, 2), rng.uniform(-3, 3, 2), _random_phi(rng)
        m0, ym = momentum_regressor(MODEL, theta, omega)
        params = dynamics_from_parameters(MODEL, phi)
        assert m0 + ym @ phi == pytest.approx(mass_matrix(params, theta[1]) @ omega, rel=1e-12)
        assert not ym[:, 2:].any()  # friction stores no momentum


def test_momentum_rate_plus_power_is_the_torque_along_a_trajectory():
    """d/dt (M omega) + w = tau: the form identification integrates, checked by differences."""
    payload = Payload(3.76, 0.012)
    phi = nominal_parameters(MODEL, payload)
    params = dynamics_from_parameters(MODEL, phi)

    def state(t):
        theta = np.array([0.3 + 0.8 * math.sin(2.0 * t), 1.0 - 0.6 * math.cos(3.0 * t)])
        omega = np.array([1.6 * math.cos(2.0 * t), 1.8 * math.sin(3.0 * t)])
        alpha = np.array([-3.2 * math.sin(2.0 * t), 5.4 * math.cos(3.0 * t)])
        return theta, omega, alpha

    h = 1e-5
    for t in np.linspace(0.0, 2.0, 9):
        theta, omega, alpha = state(t)
        ahead, behind = state(t + h), state(t - h)

        def momentum(s):
            m0, ym = momentum_regressor(MODEL, s[0], s[1])
            return m0 + ym @ phi

        rate = (momentum(ahead) - momentum(behind)) / (2 * h)
        w0, yw = power_regressor(MODEL, theta, omega)
        tau = inverse_dynamics(params, theta, omega, alpha)
        assert rate + w0 + yw @ phi == pytest.approx(tau, rel=1e-7, abs=1e-7)


def test_a_band_that_is_not_positive_is_refused():
    with pytest.raises(ValueError, match='coulomb_band'):
        regressor(MODEL, (0, 0), (0, 0), (0, 0), coulomb_band=0.0)
