"""
Online identification of the payload (and the friction) for the model's feedforward (pure).

The dynamics are linear in phi = (Mp, Ip, Tc_1, Tc_2, b_1, b_2) (:mod:`scara_model.regressor`).
Identification needs no acceleration from the counts: over each zero-order-hold interval
[t_a, t_b] of length h, with the torque tau held over it,

    tau = (M(theta_b) omega_b - M(theta_a) omega_a) / h + (w_a + w_b) / 2        (momentum form)

linear in phi (``y = Y phi`` after moving the parameter-free part to y), one equation per joint.
The nodes (theta, omega) are, by ``signal``:

- ``measured``: the readings; omega at a sample is interpolated between the mean speeds of the
  intervals either side (count differences over dt), so an interval's equation is formed one
  sample late;
- ``desired``: the reference (theta_d, omega_d), exact and noise-free; valid while the arm tracks.

y and Y are low-passed by the same filter (two first-order sections at ``filter_bandwidth``) so the
noise of the count differences is filtered while y = Y phi still holds exactly for the filtered
signals (a linear filter of a linear relation).  A joint's equation is used only while that joint
moves (|omega| >= ``min_speed`` at both ends of the interval: a joint at rest is held by stiction,
which no model of the friction predicts); its filter restarts from zero when it moves again
(a zero-state filter of the truncated signals keeps the relation).  The equation must also excite
the parameters: the torque the initial uncertainty of phi makes in it, ||Y_j sigma0||, at least
``excitation_threshold`` times the joint's torque limit.  Otherwise the estimates and the
covariance are held as they are: the covariance does not grow while frozen.

Recursive least squares, each joint's equation weighted by 1 / ``torque_noise_j``^2 (the residual
torque noise, so P is a covariance in SI units), exponential forgetting (``forgetting`` per sample
that updates) as long as the normalised trace sum_i P_ii / sigma0_i^2 stays below the number of
parameters (the initial value): no wind-up in directions the motion does not excite.  P is
symmetrised after every update and restarted at P0 if it ever loses positive diagonal or
finiteness (counted).  The estimates (what the feedforward uses and the node publishes) are the
RLS state projected onto physical ranges in the metric of P^-1: 0 <= Mp <= ``max_payload_mass``,
0 <= Ip <= ``max_payload_inertia``, each friction coefficient in [0, ``friction_factor`` x
nominal]; the RLS state itself is kept within one range's width of them.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Sequence

import numpy as np
from scara_model import (
    dynamics_from_parameters,
    DynamicsParams,
    momentum_regressor,
    nominal_parameters,
    PARAMETERS,
    Payload,
    power_regressor,
    ScaraModel,
)

__all__ = [
    'IDENTIFICATION_MODES',
    'IdentificationSettings',
    'OnlineIdentification',
    'SIGNALS',
]

IDENTIFICATION_MODES = ('none', 'payload', 'payload_friction')
SIGNALS = ('measured', 'desired')
_ACTIVE = {'payload': 2, 'payload_friction': 6}  # the first n of PARAMETERS


@dataclass(frozen=True)
class IdentificationSettings:
    """What the identification does; SI units (validated here)."""

    mode: str = 'payload'
    signal: str = 'measured'
    forgetting: float = 0.998  # per updating sample
    initial_std: tuple = (5.0, 0.05, 3.2, 0.17, 0.24, 0.035)  # of phi, SI units
    filter_bandwidth: float = 8.0  # Hz
    min_speed: float = 0.15  # rad/s
    excitation_threshold: float = 0.01  # of the joint's torque limit
    torque_noise: tuple = (1.0, 0.1)  # N m, per joint
    max_payload_mass: float = 20.0  # kg
    max_payload_inertia: float = 1.0  # kg m^2
    friction_factor: float = 3.0  # x nominal

    def __post_init__(self) -> None:
        if self.mode not in _ACTIVE:
            raise ValueError(f"identification mode must be one of {', '.join(_ACTIVE)}")
        if self.signal not in SIGNALS:
            raise ValueError(f"identification signal must be one of {', '.join(SIGNALS)}")
        if not 0.9 <= self.forgetting <= 1.0:
            raise ValueError(f'forgetting must be in [0.9, 1], got {self.forgetting}')
        _positive('initial_std', self.initial_std, 6)
        _positive('torque_noise', self.torque_noise, 2)
        for name in (
            'filter_bandwidth', 'min_speed', 'max_payload_mass', 'max_payload_inertia',
            'friction_factor',
        ):
            _positive(name, (getattr(self, name),), 1)
        if not 0.0 <= self.excitation_threshold < 1.0:
            raise ValueError(
                f'excitation_threshold must be in [0, 1), got {self.excitation_threshold}'
            )


def _positive(name: str, values: Sequence[float], length: int) -> None:
    if len(values) != length or not all(math.isfinite(v) and v > 0.0 for v in values):
        raise ValueError(f'{name} needs {length} finite value(s) > 0, got {list(values)}')


class _Node:
    """One end of an interval: the state and its momentum and power regressors."""

    __slots__ = ('m0', 'ym', 'w0', 'yw', 'omega')

    def __init__(self, model, theta, omega, band) -> None:
        self.omega = omega
        self.m0, self.ym = momentum_regressor(model, theta, omega)
        self.w0, self.yw = power_regressor(model, theta, omega, coulomb_band=band)


class OnlineIdentification:
    """
    RLS of the payload (and friction) from each sample's state and the torque held before it.

    Call :meth:`observe` once per sample; :meth:`dynamics_params` is the model with the
    estimates.  ``nominal``: the payload the model assumes (the estimates start from it and
    :meth:`reset` returns to it).
    """

    def __init__(
        self,
        model: ScaraModel,
        settings: IdentificationSettings,
        nominal: Payload = Payload(),
        coulomb_band: float = 0.05,
    ) -> None:
        if not coulomb_band > 0.0:
            raise ValueError(f'coulomb_band must be > 0 rad/s, got {coulomb_band}')
        self.model = model
        self.band = coulomb_band
        self.full_nominal = nominal_parameters(model, nominal)
        self.n = _ACTIVE[settings.mode]
        self.names = PARAMETERS[: self.n]
        self.nominal = self.full_nominal[: self.n].copy()
        self.torque_limits = np.array(model.torque_limits)
        self.resets_of_covariance = 0  # P restarted because it lost definiteness
        self.configure(settings)
        self.reset()

    # ---- settings and state -------------------------------------------------------------------
    def configure(self, settings: IdentificationSettings) -> None:
        """Apply new settings from the next sample (the mode cannot change: a new object)."""
        if _ACTIVE[settings.mode] != self.n:
            raise ValueError('the identification mode cannot change on a running identification')
        old = getattr(self, 'settings', None)
        self.settings = settings
        self.sigma0 = np.array(settings.initial_std[: self.n])
        self.p0 = np.diag(self.sigma0**2)
        friction_hi = settings.friction_factor * self.full_nominal[2:]
        hi = np.array([settings.max_payload_mass, settings.max_payload_inertia, *friction_hi])
        self.lower, self.upper = np.zeros(self.n), hi[: self.n]
        if old is not None:  # a running identification: estimates into the new bounds
            if old.initial_std != settings.initial_std:
                self.p = self.p0.copy()  # a new initial covariance restarts the covariance
            if old.signal != settings.signal:
                self.restart()  # the history was of the other signal
            self.phi = self._project(self.raw)

    def reset(self) -> None:
        """Estimates back to the nominal values, covariance to P0, signal history cleared."""
        self.raw = np.clip(self.nominal.copy(), self.lower, self.upper)
        self.phi = self.raw.copy()
        self.p = self.p0.copy()
        self.updates = 0
        self.restart()

    def restart(self) -> None:
        """Forget the signal history (a gap in the data), keep the estimates and covariance."""
        self.updating = False
        self._prev_theta = None  # measured: the last reading and the interval before it
        self._prev_dt = None
        self._prev_mean_speed = None
        self._node = None  # the start of the next interval
        self._tau_pending = None  # measured: the torque of the interval not yet closed
        self._filters = np.zeros((2, 2, 1 + self.n))  # joint, section, (y, Y row)

    @property
    def covariance(self) -> np.ndarray:
        return self.p.copy()

    @property
    def estimates(self) -> np.ndarray:
        return self.phi.copy()

    def full_parameters(self) -> np.ndarray:
        """All six of phi: the estimates, the rest nominal."""
        phi = self.full_nominal.copy()
        phi[: self.n] = self.phi
        return phi

    def dynamics_params(self) -> DynamicsParams:
        """Return the model with the estimates, for the feedforward."""
        return dynamics_from_parameters(self.model, self.full_parameters())

    # ---- the sample ---------------------------------------------------------------------------
    def observe(self, theta, omega, applied, dt: float | None = None) -> bool:
        """
        Take sample k; return whether the estimates changed.

        ``theta``, ``omega``: the signal's angles [rad] and speeds [rad/s] at the sample (omega is
        ignored for ``measured``: it is formed from the readings); ``applied``: the torque [N m]
        held since the previous sample (None after a restart); ``dt`` [s]: the time since the
        previous sample (None: one sample time).
        """
        dt = self.model.sample_time if dt is None else float(dt)
        theta = (float(theta[0]), float(theta[1]))
        if not (dt > 0.0 and all(map(math.isfinite, theta))):
            self.restart()
            return False
        if self.settings.signal == 'desired':
            node = (theta, (float(omega[0]), float(omega[1])))
            return self._close_interval(node, applied, dt)
        return self._observe_reading(theta, applied, dt)

    def _observe_reading(self, theta, applied, dt: float) -> bool:
        """Measured: the interval [k-2, k-1] closes now that the speed at k-1 is known."""
        prev, prev_dt, prev_speed = self._prev_theta, self._prev_dt, self._prev_mean_speed
        self._prev_theta, self._prev_dt = theta, dt
        if prev is None:
            self._prev_mean_speed = None
            self._node, self._tau_pending = None, None
            return False
        speed = ((theta[0] - prev[0]) / dt, (theta[1] - prev[1]) / dt)
        self._prev_mean_speed = speed
        tau_closing, self._tau_pending = self._tau_pending, applied
        if prev_speed is None:
            return False
        # The speed at the previous sample: between the mean speeds of the intervals either side,
        # at their midpoints (linear interpolation; the average for equal intervals).
        w = prev_dt / (prev_dt + dt)
        node_speed = tuple(a + (b - a) * w for a, b in zip(prev_speed, speed))
        return self._close_interval((prev, node_speed), tau_closing, prev_dt)

    def _close_interval(self, node, applied, h: float) -> bool:
        """Complete the interval from the last node to ``node`` (length h, torque ``applied``)."""
        start, end = self._node, _Node(self.model, node[0], node[1], self.band)
        self._node = end
        self.updating = False
        if start is None or applied is None:
            return False
        y, rows = self._equations(start, end, np.asarray(applied, float), h)
        if not (np.all(np.isfinite(y)) and np.all(np.isfinite(rows))):
            self.restart()
            return False
        moving = [
            min(abs(start.omega[j]), abs(end.omega[j])) >= self.settings.min_speed for j in (0, 1)
        ]
        filtered = self._filter(y, rows, moving, h)
        return self._update(filtered, moving)

    def _equations(self, a: _Node, b: _Node, tau: np.ndarray, h: float):
        """Return y (2,), Y (2, n) of the interval: tau - parameter-free part = Y phi [N m]."""
        y = tau - (b.m0 - a.m0) / h - 0.5 * (a.w0 + b.w0)
        rows = (b.ym - a.ym) / h + 0.5 * (a.yw + b.yw)
        if self.n < 6:  # the friction is the model's: part of the known torque
            y = y - rows[:, self.n:] @ self.full_nominal[self.n:]
        return y, rows[:, : self.n]

    def _filter(self, y, rows, moving, h: float) -> np.ndarray:
        """Low-pass y and Y alike per joint; a joint's filter restarts when it stops."""
        a = math.exp(-2.0 * math.pi * self.settings.filter_bandwidth * h)
        f = self._filters
        for j in (0, 1):
            if not moving[j]:
                f[j] = 0.0
                continue
            u = np.concatenate(([y[j]], rows[j]))
            f[j, 0] = a * f[j, 0] + (1.0 - a) * u
            f[j, 1] = a * f[j, 1] + (1.0 - a) * f[j, 0]
        return f[:, 1]

    def _update(self, filtered: np.ndarray, moving) -> bool:
        s = self.settings
        use = [
            moving[j]
            and np.linalg.norm(filtered[j, 1:] * self.sigma0)
            >= s.excitation_threshold * self.torque_limits[j]
            for j in (0, 1)
        ]
        if not any(use):
            return False
        if np.sum(np.diag(self.p) / self.sigma0**2) < self.n:
            self.p /= s.forgetting  # forgetting only below the initial (normalised) trace
        for j in (0, 1):
            if use[j]:
                noise = s.torque_noise[j]
                self._rls_row(filtered[j, 1:] / noise, filtered[j, 0] / noise)
        self.p = 0.5 * (self.p + self.p.T)
        if not (np.all(np.isfinite(self.p)) and np.all(np.diag(self.p) > 0.0)):
            self.p = self.p0.copy()
            self.resets_of_covariance += 1
        # The RLS state stays unconstrained (clipping it in place breaks the correlation P holds
        # between Mp and Ip, whose columns are nearly collinear, and drives Mp away); it is only
        # kept within one range's width of the bounds against wind-up.
        span = self.upper - self.lower
        self.raw = np.clip(self.raw, self.lower - span, self.upper + span)
        self.phi = self._project(self.raw)
        self.updates += 1
        self.updating = True
        return True

    def _rls_row(self, r: np.ndarray, z: float) -> None:
        """One scalar equation z = r phi + noise of unit variance."""
        pr = self.p @ r
        gain = pr / (1.0 + r @ pr)
        self.raw = self.raw + gain * (z - r @ self.raw)
        self.p = self.p - np.outer(gain, pr)

    def _project(self, raw: np.ndarray) -> np.ndarray:
        """
        Return the estimate within the bounds nearest ``raw`` in the metric of P^-1 (active set).

        A parameter at a bound is fixed there and the others take their mean conditioned on it
        (P's correlations), repeated until none leaves its range.
        """
        if np.all((raw >= self.lower) & (raw <= self.upper)):
            return raw.copy()
        phi = raw.copy()
        fixed = np.zeros(self.n, bool)
        for _ in range(self.n):
            out = ~fixed & ((phi < self.lower) | (phi > self.upper))
            if not out.any():
                break
            fixed |= out
            target = np.clip(phi, self.lower, self.upper)
            free = ~fixed
            if free.any():
                shift = raw[fixed] - target[fixed]
                # P_ff P_cc^-1 (raw_c - bound_c): P_cc is positive definite (a covariance).
                step = np.linalg.solve(self.p[np.ix_(fixed, fixed)], shift)
                phi[free] = raw[free] - self.p[np.ix_(free, fixed)] @ step
            phi[fixed] = target[fixed]
        return np.clip(phi, self.lower, self.upper)
