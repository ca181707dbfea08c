"""
Kinematics of the planar SCARA: forward, the paper's closed-form inverse, Jacobian.

Angles in rad, lengths in m.  theta2 is the elbow angle relative to the first link, so the arm is
singular (stretched or folded) where sin(theta2) = 0.  ``elbow=+1`` is the paper's formula
(sin(theta2) >= 0); ``elbow=-1`` is the mirror branch.

The functions take scalars or numpy arrays (the planner checks whole paths at once).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # the model's methods call into this module, not the other way round
    from .model import ScaraModel

__all__ = [
    'IKResult',
    'Unreachable',
    'forward_kinematics',
    'inverse_kinematics',
    'inverse_kinematics_array',
    'jacobian',
    'joint_velocities',
    'joint_accelerations',
    'cartesian_velocity',
    'singularity_distance',
    'radial_margin',
]


class Unreachable:
    """Reason codes of an inverse kinematics failure."""

    OK = 0
    NOT_FINITE = 1
    BEYOND_REACH = 2  # r > a1 + a2
    INSIDE_INNER = 3  # r < |a1 - a2|
    BAD_BRANCH = 4

    TEXT = {
        OK: 'reachable',
        NOT_FINITE: 'target is not a finite number',
        BEYOND_REACH: 'target is beyond the outer reach a1 + a2',
        INSIDE_INNER: 'target is inside the inner reach |a1 - a2|',
        BAD_BRANCH: 'elbow branch must be +1 or -1',
    }


@dataclass(frozen=True)
class IKResult:
    """Outcome of an inverse kinematics query: the joint angles, or why there are none."""

    ok: bool
    theta1: float = math.nan
    theta2: float = math.nan
    reason: str = ''

    def __bool__(self) -> bool:
        return self.ok


def forward_kinematics(model: ScaraModel, theta1, theta2):
    """Tool position (x, y) [m] of joint angles [rad]."""
    t12 = theta1 + theta2
    x = model.a1 * np.cos(theta1) + model.a2 * np.cos(t12)
    y = model.a1 * np.sin(theta1) + model.a2 * np.sin(t12)
    return x, y


def _ik_core(model: ScaraModel, x, y, elbow):
    a1, a2 = model.a1, model.a2
    r2 = x * x + y * y
    c2 = (r2 - a1 * a1 - a2 * a2) / (2.0 * a1 * a2)
    # On the boundary |c2| may exceed 1 by rounding only; clip to keep the exact boundary
    # reachable.
    c2c = np.clip(c2, -1.0, 1.0)
    s2 = elbow * np.sqrt(1.0 - c2c * c2c)
    theta2 = np.arctan2(s2, c2c)
    theta1 = np.arctan2(y, x) - np.arctan2(a2 * s2, a1 + a2 * c2c)
    return theta1, theta2, r2, c2


def _reach_codes(model: ScaraModel, x, y, r2, c2, tol: float = 1e-12):
    outer = model.a1 + model.a2
    inner = abs(model.a1 - model.a2)
    codes = np.zeros(np.shape(r2), dtype=np.int8)
    finite = np.isfinite(x) & np.isfinite(y)
    r = np.sqrt(np.where(finite, r2, 0.0))
    codes = np.where(~finite, Unreachable.NOT_FINITE, codes)
    codes = np.where(finite & (r > outer + tol), Unreachable.BEYOND_REACH, codes)
    codes = np.where(finite & (r < inner - tol), Unreachable.INSIDE_INNER, codes)
    return codes


def inverse_kinematics(model: ScaraModel, x: float, y: float, elbow: int = 1) -> IKResult:
    """
    Closed-form inverse kinematics (paper §4) for one point.

    Returns an :class:`IKResult`; an unreachable point gives ``ok=False`` with the reason, never
    NaN.
    """
    if elbow not in (1, -1):
        return IKResult(False, reason=Unreachable.TEXT[Unreachable.BAD_BRANCH])
    if not (math.isfinite(x) and math.isfinite(y)):
        return IKResult(False, reason=Unreachable.TEXT[Unreachable.NOT_FINITE])
    theta1, theta2, r2, c2 = _ik_core(model, x, y, elbow)
    code = int(_reach_codes(model, x, y, r2, c2))
    if code != Unreachable.OK:
        r = math.sqrt(r2)
        return IKResult(
            False,
            reason=(
                f'{Unreachable.TEXT[code]} (r = {r:.6f} m, reach {abs(model.a1 - model.a2):.6f}'
                f' .. {model.a1 + model.a2:.6f} m)'
            ),
        )
    return IKResult(True, float(theta1), float(theta2))


def inverse_kinematics_array(model: ScaraModel, x, y, elbow: int = 1):
    """
    Vectorised inverse kinematics: (theta1, theta2, codes) with codes from :class:`Unreachable`.

    Where a code is not ``Unreachable.OK`` the angles are NaN.
    """
    if elbow not in (1, -1):
        raise ValueError(Unreachable.TEXT[Unreachable.BAD_BRANCH])
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    with np.errstate(invalid='ignore'):
        theta1, theta2, r2, c2 = _ik_core(model, x, y, elbow)
        codes = _reach_codes(model, x, y, r2, c2)
    bad = codes != Unreachable.OK
    theta1 = np.where(bad, np.nan, theta1)
    theta2 = np.where(bad, np.nan, theta2)
    return theta1, theta2, codes


def jacobian_entries(a1: float, a2: float, theta1, theta2, sin=math.sin, cos=math.cos):
    """
    Return (j11, j12, j21, j22) of d(x, y)/d(theta1, theta2) [m/rad] (paper §4).

    The one place the Jacobian is written: floats with the default ``math`` functions, arrays
    with ``np.sin`` / ``np.cos``.
    """
    s1, c1 = sin(theta1), cos(theta1)
    s12, c12 = sin(theta1 + theta2), cos(theta1 + theta2)
    return -a1 * s1 - a2 * s12, -a2 * s12, a1 * c1 + a2 * c12, a2 * c12


def jacobian(model: ScaraModel, theta1: float, theta2: float) -> np.ndarray:
    """Return the manipulator Jacobian d(x, y)/d(theta1, theta2) [m/rad], shape (2, 2)."""
    j11, j12, j21, j22 = jacobian_entries(model.a1, model.a2, theta1, theta2)
    return np.array([[j11, j12], [j21, j22]])


def joint_velocities(model: ScaraModel, theta1, theta2, xdot, ydot):
    """
    Return theta_dot = J^-1 x_dot [rad/s], vectorised, in closed form.

    det J = a1 a2 sin(theta2); at the singularity the result is inf/NaN, so callers check
    :func:`singularity_distance` first (the planner does).
    """
    j11, j12, j21, j22 = jacobian_entries(model.a1, model.a2, theta1, theta2, np.sin, np.cos)
    det = model.a1 * model.a2 * np.sin(theta2)
    # inverse of [[j11, j12], [j21, j22]] = [[j22, -j12], [-j21, j11]] / det
    with np.errstate(divide='ignore', invalid='ignore'):
        w1 = (j22 * xdot - j12 * ydot) / det
        w2 = (-j21 * xdot + j11 * ydot) / det
    return w1, w2


def joint_accelerations(model: ScaraModel, theta1, theta2, omega1, omega2, xddot, yddot):
    """
    Return theta_ddot = J^-1 (x_ddot - J_dot theta_dot) [rad/s^2], vectorised, in closed form.

    J_dot theta_dot of the planar arm is -(a1 c1 w1^2 + a2 c12 (w1 + w2)^2,
    a1 s1 w1^2 + a2 s12 (w1 + w2)^2): the centripetal acceleration of the tool.  Singular where
    :func:`joint_velocities` is.
    """
    w12 = omega1 + omega2
    cx = model.a1 * np.cos(theta1) * omega1**2 + model.a2 * np.cos(theta1 + theta2) * w12**2
    cy = model.a1 * np.sin(theta1) * omega1**2 + model.a2 * np.sin(theta1 + theta2) * w12**2
    return joint_velocities(model, theta1, theta2, xddot + cx, yddot + cy)


def cartesian_velocity(model: ScaraModel, theta1, theta2, omega1, omega2):
    """Return x_dot = J theta_dot [m/s], vectorised."""
    j11, j12, j21, j22 = jacobian_entries(model.a1, model.a2, theta1, theta2, np.sin, np.cos)
    return j11 * omega1 + j12 * omega2, j21 * omega1 + j22 * omega2


def singularity_distance(theta2):
    """
    |sin(theta2)|: 0 at the singularity (arm stretched or folded), 1 at a right-angled elbow.

    |det J| = a1 a2 |sin(theta2)|, so this is the normalised manipulability.
    """
    return np.abs(np.sin(theta2))


def radial_margin(model: ScaraModel, x, y):
    """
    Distance [m] of a Cartesian point from the workspace boundary (outer or inner circle).

    Negative outside the workspace.  Both circles are where the arm is singular.
    """
    r = np.hypot(x, y)
    return np.minimum(model.a1 + model.a2 - r, r - abs(model.a1 - model.a2))
