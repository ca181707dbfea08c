"""
The control laws: variable-structure fuzzy (the paper's proposal), conventional fuzzy PD, PID.

All three share one interface (:class:`Controller`): per sample, measured (theta, theta_dot) and
reference (theta_d, theta_dot_d) of both joints in, saturated torques out; per-axis diagnostics are
left in ``controller.diagnostics``.  They never read a clock, log or publish: the sample time is a
setting, so a run is a pure function of its inputs.

Variable structure (paper §2.2), per axis, at sample k:

    e(k) = theta_d - theta,   e_dot = (e(k) - e(k-1)) / T
    flag ON  when |e(k) - e(k-1)| < threshold and |e(k)| < e_ss_max
    flag OFF (and the integral reset) when either fails
    integral = sum_{i=j}^{k} e(i) T, j = the sample at which the flag turned on
    U = f(E, DE) when the flag is off,  U = f(E, DE, SE) when it is on
    u = U * output gain, saturated at the motor's torque limit
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
import math
from typing import Sequence

from scara_model import saturate
from vsfuzzy_inference.lut import DirectSurface, FuzzyTables

__all__ = [
    'AxisDiagnostics',
    'AxisFuzzyParams',
    'AxisPidParams',
    'Controller',
    'FuzzyController',
    'PidController',
    'MODE_PD',
    'MODE_PID',
    'ERROR_RATE_SOURCES',
    'SWITCHING_MODES',
]

MODE_PD = 0  # values equal vsfuzzy_msgs/JointControlState MODE_PD / MODE_PID
MODE_PID = 1
ERROR_RATE_SOURCES = ('difference', 'velocity')
SWITCHING_MODES = ('crisp', 'soft', 'never')


class AxisDiagnostics:
    """
    What one axis did at the last sample.

    (mutable, reused every sample to keep the loop cheap).
    """

    __slots__ = (
        'mode',
        'membership',
        'error',
        'error_rate',
        'error_integral',
        'scaled_error',
        'scaled_error_rate',
        'scaled_error_integral',
        'output',
        'torque',
        'saturated',
        'fallback',
    )

    def __init__(self) -> None:
        self.mode = MODE_PD
        self.membership = 0.0  # of "steady state": 0 or 1 when crisp, in [0, 1] when soft
        self.error = self.error_rate = self.error_integral = 0.0
        self.scaled_error = self.scaled_error_rate = self.scaled_error_integral = 0.0
        self.output = self.torque = 0.0
        self.saturated = False
        self.fallback = False

    def as_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__slots__}


class Controller(ABC):
    """One control law for both joints."""

    name: str = ''

    def __init__(self, sample_time: float, torque_limits: Sequence[float]) -> None:
        if not (math.isfinite(sample_time) and sample_time > 0.0):
            raise ValueError(f'sample_time must be > 0, got {sample_time}')
        if len(torque_limits) != 2 or not all(t > 0 for t in torque_limits):
            raise ValueError(f'torque_limits must be two positive values, got {torque_limits}')
        self.sample_time = float(sample_time)
        self.torque_limits = (float(torque_limits[0]), float(torque_limits[1]))
        self.diagnostics = [AxisDiagnostics(), AxisDiagnostics()]

    @abstractmethod
    def reset(self) -> None:
        """Forget the past (previous errors, integrals, flags)."""

    @abstractmethod
    def step(
        self,
        theta: Sequence[float],
        omega: Sequence[float],
        theta_d: Sequence[float],
        omega_d: Sequence[float],
        dt: float | None = None,
    ) -> tuple[float, float]:
        """
        Torques [N m] answering one sample; angles in rad, rates in rad/s.

        ``dt``: the time since the previous sample [s] when it is not the nominal sample time (real
        time, where a sample can be lost); differences and integrals use it.
        """


def _check_choice(name: str, value: str | None, choices: Sequence[str]) -> None:
    if value is not None and value not in choices:
        raise ValueError(f"{name} must be one of {tuple(choices)}, got '{value}'")


def _check_pair(items, cls) -> None:
    if items is not None and (len(items) != 2 or not all(isinstance(x, cls) for x in items)):
        raise ValueError(f'two {cls.__name__} expected')


def _clip1(x: float) -> float:
    """Clip to [-1, 1]; NaN (an input no sensor produces) counts as 0, never as a torque."""
    return -1.0 if x < -1.0 else (1.0 if x > 1.0 else (x if x == x else 0.0))


def _ramp_down(x: float, full: float, zero: float) -> float:
    """1 for x <= full, 0 for x >= zero, linear between (NaN gives 0)."""
    if x <= full:
        return 1.0
    if x < zero:
        return (zero - x) / (zero - full)
    return 0.0


@dataclass(frozen=True)
class AxisFuzzyParams:
    """Scaling (paper Table 1) and switching thresholds of one axis."""

    error_scale: float  # rad mapped to E = 1
    error_rate_scale: float  # rad/s mapped to DE = 1
    error_integral_scale: float  # rad s mapped to SE = 1
    output_gain: float  # N m for U = 1
    threshold: float = 3e-5  # rad, |e(k) - e(k-1)| below it may start steady state
    max_steady_state_error: float = 0.01  # rad, |e| below it may start steady state
    # Soft switching: mu = min(ramp(|e(k) - e(k-1)|), ramp(|e|)), each ramp 1 up to its "full"
    # value, falling linearly to 0 at its "zero" value [rad].
    soft_rate_full: float = 1.5e-5
    soft_rate_zero: float = 4.8e-4
    soft_error_full: float = 0.005
    soft_error_zero: float = 0.01

    def __post_init__(self) -> None:
        for key in (
            'error_scale',
            'error_rate_scale',
            'error_integral_scale',
            'output_gain',
            'threshold',
            'max_steady_state_error',
            'soft_rate_full',
            'soft_rate_zero',
            'soft_error_full',
            'soft_error_zero',
        ):
            v = getattr(self, key)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f'{key} must be finite and > 0, got {v}')
        if not (
            self.soft_rate_full < self.soft_rate_zero
            and self.soft_error_full < self.soft_error_zero
        ):
            raise ValueError(
                'soft switching: each "full" breakpoint must be below its "zero" breakpoint'
            )


class FuzzyController(Controller):
    """
    The variable-structure fuzzy controller; with ``switching=False`` the conventional fuzzy PD.

    ``switching_mode='crisp'`` is the paper's flag.  ``'soft'`` (beyond the paper, its "future
    work"): a membership mu of steady state from |e(k) - e(k-1)| and |e(k)| (``AxisFuzzyParams``
    soft_*: mu = min of two ramps, 1 below the "full" breakpoint, 0 above the "zero" one) blends
    the two surfaces, U = (1 - mu) U_PD + mu U_PID, and weights the integral,
    I(k) = mu (I(k-1) + e(k) T), so it leaks away as mu falls instead of being reset: nothing jumps
    at a switch.  At mu = 0 the output is the PD table's, at mu = 1 the PID table's.
    ``'never'``: steady state is never detected, so the law is the fuzzy PD it contains, to the
    bit (what lets a tuner's search box reach the fuzzy PD).
    """

    def __init__(
        self,
        surface: FuzzyTables | DirectSurface,
        axes: Sequence[AxisFuzzyParams],
        sample_time: float,
        torque_limits: Sequence[float],
        *,
        switching: bool = True,
        error_rate_source: str = 'difference',
        switching_mode: str = 'crisp',
    ) -> None:
        super().__init__(sample_time, torque_limits)
        if len(axes) != 2:
            raise ValueError('two axes expected')
        _check_choice('error_rate_source', error_rate_source, ERROR_RATE_SOURCES)
        _check_choice('switching_mode', switching_mode, SWITCHING_MODES)
        self.surface = surface
        self.axes = tuple(axes)
        self.switching = switching
        self.soft = switching and switching_mode == 'soft'
        self.detects = switching and switching_mode != 'never'
        self.error_rate_source = error_rate_source
        self.name = 'vsfuzzy' if switching else 'fuzzy_pd'
        self.reset()

    def reset(self) -> None:
        self._prev_error: list[float | None] = [None, None]
        self._integral = [0.0, 0.0]
        self._flag = [False, False]
        self.diagnostics = [AxisDiagnostics(), AxisDiagnostics()]

    def set_axes(self, axes: Sequence[AxisFuzzyParams]) -> None:
        """
        Apply new scaling / thresholds between samples.

        State carries over (the law is memoryless apart from e(k-1) and the integral, both in
        physical units).
        """
        self.configure(axes=axes)

    def configure(
        self,
        *,
        axes: Sequence[AxisFuzzyParams] | None = None,
        error_rate_source: str | None = None,
        switching_mode: str | None = None,
    ) -> None:
        """
        Change settings between samples, validated as a whole (nothing changes on an error).

        The state carries over, so the change is bumpless.
        """
        _check_pair(axes, AxisFuzzyParams)
        _check_choice('error_rate_source', error_rate_source, ERROR_RATE_SOURCES)
        _check_choice('switching_mode', switching_mode, SWITCHING_MODES)
        if axes is not None:
            self.axes = tuple(axes)
        if error_rate_source is not None:
            self.error_rate_source = error_rate_source
        if switching_mode is not None:
            self.soft = self.switching and switching_mode == 'soft'
            self.detects = self.switching and switching_mode != 'never'

    def _error(
        self, i: int, theta, omega, theta_d, omega_d, T: float
    ) -> tuple[float, float | None, float]:
        """(e(k), e(k-1) or None, e_dot) of axis i."""
        e = theta_d[i] - theta[i]
        prev = self._prev_error[i]
        if prev is None or self.error_rate_source == 'velocity':
            return e, prev, omega_d[i] - omega[i]
        return e, prev, (e - prev) / T

    def _output(
        self,
        i: int,
        e: float,
        e_dot: float,
        E: float,
        DE: float,
        SE: float,
        U: float,
        fallback: bool,
        mode: int,
        mu: float,
    ) -> float:
        """Return the saturated torque of axis i, its diagnostics filled in."""
        u = U * self.axes[i].output_gain
        tau = saturate(u, self.torque_limits[i])
        d = self.diagnostics[i]
        d.mode, d.membership = mode, mu
        d.error, d.error_rate, d.error_integral = e, e_dot, self._integral[i]
        d.scaled_error, d.scaled_error_rate, d.scaled_error_integral = E, DE, SE
        d.output, d.torque, d.saturated, d.fallback = U, tau, tau != u, fallback
        return tau

    def step(self, theta, omega, theta_d, omega_d, dt=None) -> tuple[float, float]:
        if self.soft:
            return self._step_soft(theta, omega, theta_d, omega_d, dt)
        T = self.sample_time if dt is None else dt
        surface = self.surface
        out = [0.0, 0.0]
        for i in (0, 1):
            p = self.axes[i]
            e, prev, e_dot = self._error(i, theta, omega, theta_d, omega_d, T)
            # Steady-state detection needs e(k-1): never on the first sample.
            steady = (
                self.detects
                and prev is not None
                and abs(e - prev) < p.threshold
                and abs(e) < p.max_steady_state_error
            )
            if steady:
                self._integral[i] = self._integral[i] + e * T if self._flag[i] else e * T
                self._flag[i] = True
            else:
                self._flag[i] = False
                self._integral[i] = 0.0
            self._prev_error[i] = e if math.isfinite(e) else None
            E = _clip1(e / p.error_scale)
            DE = _clip1(e_dot / p.error_rate_scale)
            if steady:
                SE = _clip1(self._integral[i] / p.error_integral_scale)
                U, fallback = surface.pid(E, DE, SE)
            else:
                SE = 0.0
                U = surface.pd(E, DE)
                fallback = False
            out[i] = self._output(
                i,
                e,
                e_dot,
                E,
                DE,
                SE,
                U,
                fallback,
                MODE_PID if steady else MODE_PD,
                1.0 if steady else 0.0,
            )
        return out[0], out[1]

    def _step_soft(self, theta, omega, theta_d, omega_d, dt=None) -> tuple[float, float]:
        T = self.sample_time if dt is None else dt
        surface = self.surface
        out = [0.0, 0.0]
        for i in (0, 1):
            p = self.axes[i]
            e, prev, e_dot = self._error(i, theta, omega, theta_d, omega_d, T)
            mu = (
                0.0
                if prev is None
                else min(
                    _ramp_down(abs(e - prev), p.soft_rate_full, p.soft_rate_zero),
                    _ramp_down(abs(e), p.soft_error_full, p.soft_error_zero),
                )
            )
            integral = mu * (self._integral[i] + e * T)
            self._integral[i] = integral if math.isfinite(integral) else 0.0
            self._prev_error[i] = e if math.isfinite(e) else None
            E = _clip1(e / p.error_scale)
            DE = _clip1(e_dot / p.error_rate_scale)
            SE = _clip1(self._integral[i] / p.error_integral_scale)
            U = surface.pd(E, DE)
            fallback = False
            if mu > 0.0:
                U_pid, fallback = surface.pid(E, DE, SE)
                U = (1.0 - mu) * U + mu * U_pid
            out[i] = self._output(
                i, e, e_dot, E, DE, SE, U, fallback, MODE_PID if mu >= 0.5 else MODE_PD, mu
            )
        return out[0], out[1]


# ---- PID
# ------------------------------------------------------------------------------------------

DERIVATIVE_MODES = ('error', 'measurement')
ANTI_WINDUP_MODES = ('conditional', 'back_calculation', 'none')


@dataclass(frozen=True)
class AxisPidParams:
    """Gains of one axis: u = kp e + ki sum(e T) + kd d/dt(.) [N m/rad, N m/(rad s), N m s/rad]."""

    kp: float
    ki: float
    kd: float
    tracking_time: float = 0.05  # s, back-calculation time constant

    def __post_init__(self) -> None:
        for key in ('kp', 'ki', 'kd'):
            v = getattr(self, key)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f'{key} must be finite and >= 0, got {v}')
        if not (math.isfinite(self.tracking_time) and self.tracking_time > 0.0):
            raise ValueError(f'tracking_time must be > 0, got {self.tracking_time}')


class PidController(Controller):
    """
    Discrete PID per axis with output saturation and anti-windup.

    * derivative on ``'error'``: (e(k) - e(k-1)) / T, or on ``'measurement'``: -(theta(k) -
      theta(k-1)) / T plus the reference velocity theta_dot_d (so tracking keeps its feed-through
      but a step in the reference gives no derivative kick);
    * the integral is kept in torque units (sum of ki e T), so a change of ki is bumpless;
    * anti-windup ``'conditional'``: the integral does not grow while the output is saturated in
      the direction the error pushes; ``'back_calculation'``: the integral is bled by (tau_sat - u)
      T / tracking_time; ``'none'``.
    """

    name = 'pid'

    def __init__(
        self,
        gains: Sequence[AxisPidParams],
        sample_time: float,
        torque_limits: Sequence[float],
        *,
        derivative: str = 'error',
        anti_windup: str = 'conditional',
    ) -> None:
        super().__init__(sample_time, torque_limits)
        _check_choice('derivative', derivative, DERIVATIVE_MODES)
        _check_choice('anti_windup', anti_windup, ANTI_WINDUP_MODES)
        if len(gains) != 2:
            raise ValueError('two axes expected')
        self.gains = tuple(gains)
        self.derivative = derivative
        self.anti_windup = anti_windup
        self.reset()

    def reset(self) -> None:
        self._prev_error: list[float | None] = [None, None]
        self._prev_theta: list[float | None] = [None, None]
        self._integral = [0.0, 0.0]
        self.diagnostics = [AxisDiagnostics(), AxisDiagnostics()]

    def set_gains(self, gains: Sequence[AxisPidParams]) -> None:
        self.configure(gains=gains)

    def configure(
        self,
        *,
        gains: Sequence[AxisPidParams] | None = None,
        derivative: str | None = None,
        anti_windup: str | None = None,
    ) -> None:
        """
        Change settings between samples, validated as a whole (nothing changes on an error).

        The integral is kept in torque units, so a change of gains is bumpless.
        """
        _check_pair(gains, AxisPidParams)
        _check_choice('derivative', derivative, DERIVATIVE_MODES)
        _check_choice('anti_windup', anti_windup, ANTI_WINDUP_MODES)
        if gains is not None:
            self.gains = tuple(gains)
        if derivative is not None:
            self.derivative = derivative
        if anti_windup is not None:
            self.anti_windup = anti_windup

    def step(self, theta, omega, theta_d, omega_d, dt=None) -> tuple[float, float]:
        T = self.sample_time if dt is None else dt
        out = [0.0, 0.0]
        for i in (0, 1):
            g = self.gains[i]
            d = self.diagnostics[i]
            e = theta_d[i] - theta[i]
            prev_e, prev_th = self._prev_error[i], self._prev_theta[i]
            if prev_e is None:
                rate = omega_d[i] - omega[i]
            elif self.derivative == 'error':
                rate = (e - prev_e) / T
            else:
                rate = omega_d[i] - (theta[i] - prev_th) / T
            finite = math.isfinite(e) and math.isfinite(theta[i])
            self._prev_error[i], self._prev_theta[i] = (e, theta[i]) if finite else (None, None)
            integral = self._integral[i]
            candidate = integral + g.ki * e * T
            u = g.kp * e + candidate + g.kd * rate
            limit = self.torque_limits[i]
            tau = saturate(u, limit)
            saturated = tau != u
            if self.anti_windup == 'conditional':
                if not (saturated and e * u > 0.0):
                    integral = candidate
            elif self.anti_windup == 'back_calculation':
                integral = candidate + (tau - u) * T / g.tracking_time
            else:
                integral = candidate
            if math.isfinite(integral):  # an absurd input must not poison later samples
                self._integral[i] = integral
            d.mode = MODE_PD
            d.error, d.error_rate = e, rate
            d.error_integral = integral / g.ki if g.ki > 0.0 else 0.0  # rad s
            d.scaled_error = d.scaled_error_rate = d.scaled_error_integral = 0.0
            d.output = u / limit if math.isfinite(u) else tau / limit
            d.torque, d.saturated, d.fallback = tau, saturated, False
            out[i] = tau
        return out[0], out[1]
