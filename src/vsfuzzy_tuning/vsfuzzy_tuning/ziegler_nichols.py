"""
Ziegler-Nichols starting gains for the PID baseline (the paper tuned its PID this way, §4).

The classic closed-loop method needs the ultimate gain Ku (the proportional gain at which the loop
oscillates steadily) and the period Tu of that oscillation.  Here they are computed, not measured:
each joint is linearised as J theta'' + b theta' = u (J its diagonal inertia at a pose, b its
viscous friction), discretised exactly under the zero-order hold of the 5 ms sample, and closed
with u_k = K (theta_d - theta_k) applied over the following sample — the loop the controller node
runs. Ku is the K at which the closed loop's spectral radius reaches 1 (found by bisection); Tu
follows from the angle of the critical eigenvalue, Tu = 2 pi T / angle.

Ziegler-Nichols (classic PID): Kp = 0.6 Ku, Ti = Tu / 2, Td = Tu / 8, i.e. Ki = Kp / Ti, Kd = Kp
Td. The result is a starting point only: friction, saturation and quantisation are not in the
linear model.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
from scara_model import dynamics_params, Payload, ScaraModel
from scipy.linalg import expm

__all__ = ['UltimateGain', 'ultimate_gain', 'ziegler_nichols', 'joint_inertia']


@dataclass(frozen=True)
class UltimateGain:
    ku: float  # N m/rad
    tu: float  # s


def _loop_matrix(inertia: float, viscous: float, T: float, gain: float) -> np.ndarray:
    a = np.array([[0.0, 1.0], [0.0, -viscous / inertia]])
    b = np.array([[0.0], [1.0 / inertia]])
    # Exact ZOH discretisation via the augmented matrix exponential.
    aug = np.zeros((3, 3))
    aug[:2, :2] = a
    aug[:2, 2:] = b
    e = expm(aug * T)
    ad, bd = e[:2, :2], e[:2, 2:]
    return ad - gain * bd @ np.array([[1.0, 0.0]])


def ultimate_gain(inertia: float, viscous: float, sample_time: float) -> UltimateGain:
    """Ku and Tu of the sampled P loop on J theta'' + b theta' = u."""
    if not (inertia > 0 and viscous >= 0 and sample_time > 0):
        raise ValueError('need inertia > 0, viscous >= 0, sample_time > 0')

    def radius(k):
        return max(abs(np.linalg.eigvals(_loop_matrix(inertia, viscous, sample_time, k))))

    lo, hi = 0.0, 1.0
    while radius(hi) < 1.0:
        lo, hi = hi, hi * 2.0
        if hi > 1e12:
            raise ValueError('no ultimate gain below 1e12')
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if radius(mid) < 1.0:
            lo = mid
        else:
            hi = mid
    ku = 0.5 * (lo + hi)
    eig = np.linalg.eigvals(_loop_matrix(inertia, viscous, sample_time, ku))
    crit = eig[np.argmax(np.abs(eig))]
    angle = abs(math.atan2(crit.imag, crit.real))
    return UltimateGain(ku, 2.0 * math.pi * sample_time / angle if angle > 0 else math.inf)


def ziegler_nichols(ug: UltimateGain) -> tuple[float, float, float]:
    """(Kp, Ki, Kd) of the classic Ziegler-Nichols PID rule."""
    kp = 0.6 * ug.ku
    ti, td = ug.tu / 2.0, ug.tu / 8.0
    return kp, kp / ti, kp * td


def joint_inertia(
    model: ScaraModel, theta2: float, payload: Payload = Payload()
) -> tuple[float, float]:
    """Diagonal inertias (m11, m22) [kg m^2] at an elbow angle: what each motor sees alone."""
    p = dynamics_params(model, payload)
    return p.p3 + 2.0 * p.p1 * math.cos(theta2), p.p2
