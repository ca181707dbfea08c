"""
The dynamics as a linear function of the parameters an arm's controller can identify online.

The inverse dynamics (:func:`scara_model.inverse_dynamics`) are linear in the payload's mass Mp and
inertia Ip (p1, p2, p3 are affine in them: :class:`~scara_model.model.InertiaTerm`) and in each
joint's Coulomb level Tc_j and viscous coefficient b_j.  With

    phi = (Mp, Ip, Tc_1, Tc_2, b_1, b_2)            (:data:`PARAMETERS`, SI units)

    tau = tau0(theta, omega, alpha) + Y(theta, omega, alpha) phi           (:func:`regressor`)

tau0 is the arm without payload and without friction, Y (2 x 6) the torque per unit of each
parameter.  Both are evaluated with the one dynamics kernel
(:func:`scara_model.dynamics.rigid_body_terms`, linear in p1, p2, p3), never a second formula.

Identification cannot use alpha measured from counts (a second difference of a quantised
angle).  The momentum form needs none:

    tau = d/dt [M(theta) omega] + w(theta, omega),   w = v - dM/dt omega + f(omega)

so the torque integrated over an interval is the change of the generalised momentum
M(theta) omega (:func:`momentum_regressor`) plus the integral of w (:func:`power_regressor`), both
linear in phi the same way.  dM/dt omega is the kernel's M differentiated in theta2 numerically
(central difference), times omega2.
"""

from __future__ import annotations

import math

import numpy as np

from .dynamics import DynamicsParams, rigid_body_terms
from .model import Payload, ScaraModel

__all__ = [
    'PARAMETERS',
    'dynamics_from_parameters',
    'momentum_regressor',
    'nominal_parameters',
    'power_regressor',
    'regressor',
]

# The identifiable parameters, in the order of phi and of vsfuzzy_msgs/ModelEstimates.
PARAMETERS = (
    'payload_mass',
    'payload_inertia',
    'coulomb_1',
    'coulomb_2',
    'viscous_1',
    'viscous_2',
)
# rad: the step of the central difference of M(theta2) (error ~ h^2 relative: 1e-12).
_DTHETA = 1e-6


def nominal_parameters(model: ScaraModel, payload: Payload = Payload()) -> np.ndarray:
    """Return phi of the model with ``payload``: (Mp, Ip, Tc_1, Tc_2, b_1, b_2) in SI units."""
    return np.array(
        [payload.mass, payload.inertia, *model.coulomb_friction, *model.viscous_friction]
    )


def dynamics_from_parameters(model: ScaraModel, phi) -> DynamicsParams:
    """
    Return the DynamicsParams of the model with the parameters phi (the inverse of nominal).

    A negative payload mass or inertia is a ModelError (:class:`~scara_model.model.Payload`).
    """
    mass, inertia, tc1, tc2, b1, b2 = (float(v) for v in phi)
    p1, p2, p3 = model.inertia_terms(Payload(mass, inertia))
    return DynamicsParams(p1, p2, p3, (b1, b2), (tc1, tc2), model.torque_limits)


def _inertia_coefficients(model: ScaraModel):
    """(p1, p2, p3) of the bare arm, per kg of Mp, and per kg m^2 of Ip."""
    terms = (model.p1, model.p2, model.p3)
    return (
        tuple(t.base for t in terms),
        tuple(t.per_payload_mass for t in terms),
        tuple(t.payload_inertia for t in terms),
    )


def _rigid(p, theta2: float, omega, alpha) -> tuple[float, float]:
    """M(theta) alpha + v(theta, omega) for inertia terms p = (p1, p2, p3), from the kernel."""
    m11, m12, m22, v1, v2 = rigid_body_terms(p[0], p[1], p[2], theta2, omega[0], omega[1])
    return (m11 * alpha[0] + m12 * alpha[1] + v1, m12 * alpha[0] + m22 * alpha[1] + v2)


def regressor(
    model: ScaraModel, theta, omega, alpha, *, coulomb_band: float = 0.05
) -> tuple[np.ndarray, np.ndarray]:
    """
    Return (tau0 (2,), Y (2, 6)) with inverse_dynamics = tau0 + Y phi [N m].

    ``theta``, ``omega``, ``alpha``: both joints' angle [rad], speed [rad/s], acceleration
    [rad/s^2]; ``coulomb_band`` [rad/s] as :func:`scara_model.inverse_dynamics` smooths Coulomb
    friction (tanh(omega / band)).
    """
    if not coulomb_band > 0.0:
        raise ValueError(f'coulomb_band must be > 0 rad/s, got {coulomb_band}')
    base, per_mass, per_inertia = _inertia_coefficients(model)
    y = np.zeros((2, 6))
    y[:, 0] = _rigid(per_mass, theta[1], omega, alpha)
    y[:, 1] = _rigid(per_inertia, theta[1], omega, alpha)
    for j in (0, 1):
        y[j, 2 + j] = math.tanh(omega[j] / coulomb_band)
        y[j, 4 + j] = omega[j]
    return np.array(_rigid(base, theta[1], omega, alpha)), y


def momentum_regressor(model: ScaraModel, theta, omega) -> tuple[np.ndarray, np.ndarray]:
    """
    Return (m0, Ym) with M(theta) omega = m0 + Ym phi [kg m^2 rad/s = N m s].

    The kernel with omega as the 'acceleration' and no speed: M(theta) omega exactly; the friction
    columns are zero (friction does not store momentum).
    """
    return regressor(model, theta, (0.0, 0.0), omega)


def power_regressor(
    model: ScaraModel, theta, omega, *, coulomb_band: float = 0.05
) -> tuple[np.ndarray, np.ndarray]:
    """
    Return (w0, Yw) with w = v(theta, omega) - dM/dt omega + f(omega) = w0 + Yw phi [N m].

    The torque beyond the rate of change of momentum: tau = d/dt (M omega) + w.
    """
    v0, yv = regressor(model, theta, omega, (0.0, 0.0), coulomb_band=coulomb_band)
    up = (theta[0], theta[1] + _DTHETA)
    down = (theta[0], theta[1] - _DTHETA)
    m_up, ym_up = momentum_regressor(model, up, omega)
    m_down, ym_down = momentum_regressor(model, down, omega)
    rate = omega[1] / (2.0 * _DTHETA)  # dtheta2/dt over the central difference's span
    return v0 - (m_up - m_down) * rate, yv - (ym_up - ym_down) * rate
