"""
The reading stage before every law: what the controller takes the joint state to be (pure).

A resolver counter reports a whole count r = k q (q rad per count, the model's resolution), and
the true angle lies in the count's interval:

* ``floor`` counter (the board and the simulator: the last edge passed): theta in [r, r + q);
* ``round`` counter (the nearest count): theta in [r - q/2, r + q/2).

**Unbiased reading** (``resolver.unbiased``): the estimate is the middle of that interval — the
reading + q/2 for a floor counter, the reading itself for a rounding one.  A floor reading taken
as the angle is on average q/2 low, and a stiff loop settles on the count line below the target.

**Model observer** (``observer.mode: model``): between counts the state is predicted from the
model and the torque commanded over the last sample (RK4 on M(theta) alpha = tau - ID(theta,
omega, 0), the one inverse-dynamics kernel), and each reading corrects the prediction by
projection: a predicted angle outside the count's interval is moved to its nearest edge and the
velocity corrected by ``velocity_gain`` x (that move) / T.  When the prediction is more than
``max_counts`` counts outside the interval the model is not trusted: the stage falls back to
the unbiased reading and the measured velocity (counted in :attr:`ReadingStage.fallbacks`) and
predicts again from there.

No clock, no logging: the node and the in-process runner call :meth:`ReadingStage.estimate`
before the law and :meth:`ReadingStage.commanded` after it, identically.
"""

from __future__ import annotations

import math
from typing import Sequence

from scara_model import DynamicsParams, inverse_dynamics, rigid_body_terms

__all__ = ['COUNTERS', 'OBSERVERS', 'ModelObserver', 'ReadingStage']

COUNTERS = ('floor', 'round')
OBSERVERS = ('none', 'model')


class ModelObserver:
    """
    Position and velocity between counts from the model and the commanded torque.

    ``params`` (the dynamics the prediction uses) is one attribute that may be replaced between
    samples (an online identification updating the model).
    """

    def __init__(
        self,
        params: DynamicsParams,
        sample_time: float,
        *,
        coulomb_band: float = 0.05,
        max_counts: float = 2.0,
        velocity_gain: float = 0.1,
        sub_steps: int = 2,
    ) -> None:
        if not (sample_time > 0.0 and coulomb_band > 0.0):
            raise ValueError('sample_time and coulomb_band must be > 0')
        if not max_counts > 0.0:
            raise ValueError(f'max_counts must be > 0, got {max_counts}')
        if not 0.0 <= velocity_gain <= 2.0:
            raise ValueError(f'velocity_gain must be in [0, 2], got {velocity_gain}')
        if not (isinstance(sub_steps, int) and sub_steps >= 1):
            raise ValueError(f'sub_steps must be an integer >= 1, got {sub_steps}')
        self.params = params
        self.sample_time = sample_time
        self.coulomb_band = coulomb_band
        self.max_counts = max_counts
        self.velocity_gain = velocity_gain
        self.sub_steps = sub_steps

    def acceleration(self, theta, omega, torque) -> tuple[float, float]:
        """Return alpha = M(theta)^-1 (tau - v - friction) [rad/s^2] (the forward dynamics)."""
        p = self.params
        h = inverse_dynamics(p, theta, omega, (0.0, 0.0), coulomb_band=self.coulomb_band)
        m11, m12, m22, _, _ = rigid_body_terms(p.p1, p.p2, p.p3, theta[1], 0.0, 0.0)
        r0, r1 = torque[0] - h[0], torque[1] - h[1]
        det = m11 * m22 - m12 * m12
        return (m22 * r0 - m12 * r1) / det, (m11 * r1 - m12 * r0) / det

    def predict(self, theta, omega, torque, dt: float):
        """Return (theta, omega) after ``dt`` s under a held ``torque`` (RK4, ``sub_steps``)."""
        h = dt / self.sub_steps
        th, om = tuple(theta), tuple(omega)
        f = self.acceleration
        for _ in range(self.sub_steps):
            a1 = f(th, om, torque)
            om2 = (om[0] + 0.5 * h * a1[0], om[1] + 0.5 * h * a1[1])
            a2 = f((th[0] + 0.5 * h * om[0], th[1] + 0.5 * h * om[1]), om2, torque)
            om3 = (om[0] + 0.5 * h * a2[0], om[1] + 0.5 * h * a2[1])
            a3 = f((th[0] + 0.5 * h * om2[0], th[1] + 0.5 * h * om2[1]), om3, torque)
            om4 = (om[0] + h * a3[0], om[1] + h * a3[1])
            a4 = f((th[0] + h * om3[0], th[1] + h * om3[1]), om4, torque)
            th = tuple(
                th[j] + h / 6.0 * (om[j] + 2.0 * om2[j] + 2.0 * om3[j] + om4[j]) for j in (0, 1)
            )
            om = tuple(
                om[j] + h / 6.0 * (a1[j] + 2.0 * a2[j] + 2.0 * a3[j] + a4[j]) for j in (0, 1)
            )
        return th, om

    def correct(self, theta, omega, centre, half, resolution, dt: float):
        """
        Return (theta, omega, trusted): the prediction projected into the count's interval.

        ``centre`` +- ``half`` is each joint's interval [rad]; ``trusted`` is False when a
        prediction lies more than ``max_counts`` counts outside it (nothing corrected then).
        """
        th, om = list(theta), list(omega)
        for j in (0, 1):
            outside = abs(th[j] - centre[j]) - half[j]
            if outside > self.max_counts * resolution[j]:
                return tuple(theta), tuple(omega), False
            if outside > 0.0:
                edge = centre[j] + math.copysign(half[j], th[j] - centre[j])
                om[j] += self.velocity_gain * (edge - th[j]) / dt
                th[j] = edge
        return tuple(th), tuple(om), True


class ReadingStage:
    """Turns each (reading, measured velocity) into the state the law is given."""

    def __init__(
        self,
        resolution: Sequence[float],
        sample_time: float,
        *,
        counter: str = 'floor',
        unbiased: bool = True,
        observer: ModelObserver | None = None,
    ) -> None:
        if counter not in COUNTERS:
            raise ValueError(f"counter must be one of {', '.join(COUNTERS)}, got {counter!r}")
        if len(resolution) != 2 or not all(q > 0.0 for q in resolution):
            raise ValueError(f'resolution must be two angles > 0 rad, got {resolution!r}')
        self.resolution = tuple(float(q) for q in resolution)
        self.sample_time = sample_time
        self.counter = counter
        self.unbiased = unbiased
        self.observer = observer
        # The middle of a count's interval relative to its reading, and its half-width [rad].
        self.centre_offset = tuple(0.5 * q if counter == 'floor' else 0.0 for q in self.resolution)
        self.half = tuple(0.5 * q for q in self.resolution)
        self.fallbacks = 0  # readings the observer's prediction did not explain
        self.reset()

    def reset(self) -> None:
        """Forget the observer's state and the pending torque (a fresh start of the law)."""
        self._state = None
        self._torque = None

    def centre(self, reading) -> tuple[float, float]:
        """Return the middle of each joint's count interval [rad] (the unbiased reading)."""
        return (reading[0] + self.centre_offset[0], reading[1] + self.centre_offset[1])

    def estimate(self, reading, velocity, dt: float | None = None):
        """
        Return (position, velocity) for the law from a reading [rad] and a velocity [rad/s].

        ``dt`` [s]: the time since the last estimate (None: one sample).
        """
        if self.observer is None:
            position = self.centre(reading) if self.unbiased else (reading[0], reading[1])
            return position, (velocity[0], velocity[1])
        centre = self.centre(reading)
        if self._state is None or self._torque is None:
            self._state = (centre, (velocity[0], velocity[1]))
            return self._state
        dt = self.sample_time if dt is None else dt
        theta, omega = self.observer.predict(*self._state, self._torque, dt)
        theta, omega, trusted = self.observer.correct(
            theta, omega, centre, self.half, self.resolution, dt
        )
        if not trusted:
            self.fallbacks += 1
            theta, omega = centre, (velocity[0], velocity[1])
        self._state = (theta, omega)
        self._torque = None
        return self._state

    def commanded(self, torque) -> None:
        """Take the torque [N m] held over the next sample (the observer's input)."""
        self._torque = (float(torque[0]), float(torque[1]))
