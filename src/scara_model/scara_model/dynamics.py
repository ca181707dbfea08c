"""
Rigid-body dynamics of the SCARA (paper §3), the terms the simulator integrates.

    M(theta) omega_dot + v(theta, omega) + f(omega, tau) = tau,   g = 0 (horizontal plane)

    M = [[p3 + 2 p1 cos th2, p2 + p1 cos th2], [p2 + p1 cos th2, p2]]
    v = [-w2 (2 w1 + w2) p1 sin th2, w1^2 p1 sin th2]
    f_i = b_i w_i + (Coulomb / stiction term; its stick-slip logic lives in scara_sim)

All functions are plain floats in, floats out: the simulator calls them thousands of times a
second.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from .model import Payload, ScaraModel

__all__ = [
    'DynamicsParams',
    'dynamics_params',
    'rigid_body_terms',
    'mass_matrix',
    'coriolis',
    'kinetic_energy',
    'inverse_dynamics',
    'mid_sample_torque',
    'mid_sample_inverse_dynamics',
]


@dataclass(frozen=True)
class DynamicsParams:
    """The numbers the dynamics need for one payload, flattened for speed."""

    p1: float
    p2: float
    p3: float
    viscous: tuple[float, float]  # b1, b2 [N m s/rad]
    coulomb: tuple[float, float]  # T1, T2 [N m]
    torque_limits: tuple[float, float]


def dynamics_params(model: ScaraModel, payload: Payload = Payload()) -> DynamicsParams:
    p1, p2, p3 = model.inertia_terms(payload)
    return DynamicsParams(
        p1, p2, p3, model.viscous_friction, model.coulomb_friction, model.torque_limits
    )


def rigid_body_terms(
    p1: float, p2: float, p3: float, theta2: float, omega1: float, omega2: float
) -> tuple[float, float, float, float, float]:
    """
    Return (m11, m12, m22, v1, v2): M(theta) [kg m^2] and v(theta, omega) [N m].

    The one dynamics kernel: the simulator calls it several times per RK4 step, and
    :func:`mass_matrix`, :func:`coriolis` and :func:`kinetic_energy` are built on it.
    """
    c = math.cos(theta2)
    h = p1 * math.sin(theta2)
    return (
        p3 + 2.0 * p1 * c,
        p2 + p1 * c,
        p2,
        -omega2 * (2.0 * omega1 + omega2) * h,
        omega1 * omega1 * h,
    )


def mass_matrix(params: DynamicsParams, theta2: float) -> np.ndarray:
    """M(theta) [kg m^2], symmetric positive definite, shape (2, 2)."""
    m11, m12, m22, _, _ = rigid_body_terms(params.p1, params.p2, params.p3, theta2, 0.0, 0.0)
    return np.array([[m11, m12], [m12, m22]])


def coriolis(
    params: DynamicsParams, theta2: float, omega1: float, omega2: float
) -> tuple[float, float]:
    """v(theta, omega) [N m]: Coriolis and centrifugal torques."""
    return rigid_body_terms(params.p1, params.p2, params.p3, theta2, omega1, omega2)[3:]


def kinetic_energy(params: DynamicsParams, theta2: float, omega1: float, omega2: float) -> float:
    """0.5 omega^T M(theta) omega [J]."""
    m11, m12, m22, _, _ = rigid_body_terms(params.p1, params.p2, params.p3, theta2, 0.0, 0.0)
    return 0.5 * (m11 * omega1 * omega1 + 2.0 * m12 * omega1 * omega2 + m22 * omega2 * omega2)


def inverse_dynamics(
    params: DynamicsParams,
    theta,
    omega,
    alpha,
    *,
    coulomb_band: float = 0.05,
) -> tuple[float, float]:
    """
    Return the torque [N m] that makes the arm follow (theta, omega, alpha): the model's inverse.

    tau = M(theta) alpha + v(theta, omega) + b omega + T tanh(omega / band): rigid body,
    Coulomb and centrifugal terms, viscous friction, and Coulomb friction smoothed over
    ``coulomb_band`` [rad/s] around zero speed (a sign would switch the full friction torque on a
    speed that only noise gives; inside the band the friction is what the arm's stiction supplies
    anyway).  ``alpha`` in rad/s^2.
    """
    if not coulomb_band > 0.0:
        raise ValueError(f'coulomb_band must be > 0 rad/s, got {coulomb_band}')
    m11, m12, m22, v1, v2 = rigid_body_terms(
        params.p1, params.p2, params.p3, theta[1], omega[0], omega[1]
    )
    tau = [m11 * alpha[0] + m12 * alpha[1] + v1, m12 * alpha[0] + m22 * alpha[1] + v2]
    for j in (0, 1):
        tau[j] += params.viscous[j] * omega[j]
        tau[j] += params.coulomb[j] * math.tanh(omega[j] / coulomb_band)
    return tau[0], tau[1]


def mid_sample_torque(
    params: DynamicsParams,
    theta,
    omega,
    alpha,
    sample_time: float,
    *,
    coulomb_band: float = 0.05,
) -> tuple[float, float]:
    """
    Return the torque [N m] a zero-order hold needs over one sample starting at (theta, omega).

    The inverse dynamics at the middle of the sample (theta + T/2 omega, omega + T/2 alpha) with
    ``alpha`` the mean acceleration over it [rad/s^2].
    """
    half = 0.5 * sample_time
    mid_theta = (theta[0] + half * omega[0], theta[1] + half * omega[1])
    mid_omega = (omega[0] + half * alpha[0], omega[1] + half * alpha[1])
    return inverse_dynamics(params, mid_theta, mid_omega, alpha, coulomb_band=coulomb_band)


def mid_sample_inverse_dynamics(
    params: DynamicsParams,
    theta: np.ndarray,
    omega: np.ndarray,
    sample_time: float,
    *,
    coulomb_band: float = 0.05,
) -> np.ndarray:
    """
    Return the inverse-dynamics torque of a sampled trajectory, one row per sample [N m].

    Each sample's :func:`mid_sample_torque` with the mean acceleration over it,
    (omega[k+1] - omega[k]) / T; the last sample holds (acceleration 0).  ``theta``, ``omega``:
    (N, 2) rad, rad/s.
    """
    theta, omega = np.asarray(theta, float), np.asarray(omega, float)
    alpha = np.zeros_like(omega)
    alpha[:-1] = (omega[1:] - omega[:-1]) / sample_time
    out = np.empty_like(omega)
    for k in range(len(omega)):
        out[k] = mid_sample_torque(
            params, theta[k], omega[k], alpha[k], sample_time, coulomb_band=coulomb_band
        )
    return out
