"""
The simulated SCARA: rigid-body dynamics with coupled 2-DOF stick-slip friction.

    M(theta) omega_dot + v(theta, omega) + B omega + f = tau + J^T F_tip

Friction, per joint i (paper §3, made exact):

* sliding (omega_i != 0, or breaking away): f_i = T_i * d_i, d_i the direction of motion;
* stuck (omega_i = 0): omega_i and omega_dot_i are held at 0 and f_i is whatever holds the joint —
  found from the constrained dynamics of BOTH joints (the other may be moving) — as long as
  |f_i| <= T_i.  When the holding friction would exceed T_i the joint breaks away in the direction
  of the excess.

Integration: the torque is held over the 5 ms sample (zero-order hold); the sample is split into
RK4 sub-steps.  Within a sub-step the contact state is fixed; a sliding joint whose velocity would
cross zero is stopped exactly at the crossing (located by the secant method on the RK4 step length)
and the contact state is decided again before integrating the rest of the sub-step.  A stuck joint
has exactly zero velocity and acceleration, so it cannot creep, and no sign(omega) ever chatters.

The class holds state and nothing else: no clock, no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Sequence

from scara_model import dynamics_params, Payload, saturate, ScaraModel
from scara_model.dynamics import kinetic_energy, rigid_body_terms
from scara_model.kinematics import forward_kinematics, jacobian_entries

__all__ = ['FRAMES', 'SimConfig', 'TipForce', 'ScaraPlant', 'VELOCITY_MEASUREMENTS']

VELOCITY_MEASUREMENTS = ('difference', 'true')


@dataclass(frozen=True)
class SimConfig:
    """Options of the plant model."""

    sub_steps: int = 4  # RK4 sub-steps per sample
    quantise: bool = True  # positions reported in whole resolver counts
    velocity_measurement: str = 'difference'  # 'difference' of reported positions / T, or 'true'
    coulomb: bool = True  # Coulomb friction and stiction
    viscous: bool = True  # viscous friction
    saturate: bool = True  # motor torque limits
    coulomb_scale: float = 1.0  # x the model's Coulomb / stiction levels (robustness studies)
    viscous_scale: float = 1.0  # x the model's viscous coefficients

    def __post_init__(self) -> None:
        for key in ('coulomb_scale', 'viscous_scale'):
            v = getattr(self, key)
            if not (math.isfinite(v) and 0.0 < v <= 100.0):
                raise ValueError(f'{key} must be in (0, 100], got {v}')
        if not (isinstance(self.sub_steps, int) and 1 <= self.sub_steps <= 10000):
            raise ValueError(f'sub_steps must be an integer in [1, 10000], got {self.sub_steps}')
        if self.velocity_measurement not in VELOCITY_MEASUREMENTS:
            raise ValueError(f'velocity_measurement must be one of {VELOCITY_MEASUREMENTS}')


FRAMES = ('base', 'link')


@dataclass(frozen=True)
class TipForce:
    """
    A force [N] at the tip of the upper link during [start, start + duration) [s].

    ``frame='base'``: (fx, fy) in the base frame.  ``frame='link'``: fx along the upper link (away
    from the elbow), fy perpendicular to it (counter-clockwise), so the force turns with the arm.
    """

    start: float
    duration: float
    fx: float = 0.0
    fy: float = 0.0
    frame: str = 'base'

    def __post_init__(self) -> None:
        if not all(math.isfinite(v) for v in (self.start, self.duration, self.fx, self.fy)):
            raise ValueError('a tip force needs finite start, duration and components')
        if self.duration <= 0.0:
            raise ValueError(f'a tip force needs a duration > 0, got {self.duration}')
        if self.frame not in FRAMES:
            raise ValueError(f"frame must be one of {FRAMES}, got '{self.frame}'")


@dataclass
class _State:
    theta1: float = 0.0
    theta2: float = 0.0
    omega1: float = 0.0
    omega2: float = 0.0


class ScaraPlant:
    """The arm, advanced one control sample at a time by :meth:`step`."""

    def __init__(
        self,
        model: ScaraModel,
        payload: Payload = Payload(),
        config: SimConfig = SimConfig(),
        initial: Sequence[float] = (0.0, 0.0),
    ) -> None:
        self.model = model
        self.config = config
        self.sample_time = model.sample_time
        self.disturbances: list[TipForce] = []
        self.reset(initial, payload)

    # ---- state ---------------------------------------------------------------------------------
    def reset(
        self, initial: Sequence[float], payload: Payload | None = None, *, keep_time: bool = False
    ) -> None:
        """
        At rest at ``initial`` [rad], disturbances cleared.

        Time and the sample counter go back to zero unless ``keep_time`` (the simulator node's
        reset service keeps its clock running).
        """
        if len(initial) != 2 or not all(math.isfinite(v) for v in initial):
            raise ValueError(f'initial pose must be two finite angles, got {initial!r}')
        if payload is not None:
            self.payload = payload
            self._derive()
        self.s = _State(float(initial[0]), float(initial[1]), 0.0, 0.0)
        if not keep_time:
            self.time = 0.0
            self.sample = 0
        self.applied = (0.0, 0.0)
        self.disturbances = []
        self.stuck = [True, True]
        self._prev_meas = self._reported_positions()
        self._fresh = True  # no previous sample to difference velocities against
        self.crossings = 0  # velocity zero crossings located (diagnostics)

    def _derive(self) -> None:
        """Return the constants the integrator uses, from the payload and the options."""
        p = self._params = dynamics_params(self.model, self.payload)
        self._p1, self._p2, self._p3 = p.p1, p.p2, p.p3
        c = self.config
        self._b = tuple(b * c.viscous_scale for b in p.viscous) if c.viscous else (0.0, 0.0)
        self._T = tuple(t * c.coulomb_scale for t in p.coulomb) if c.coulomb else (0.0, 0.0)
        self._limits = p.torque_limits

    def set_config(self, config: SimConfig) -> None:
        self.config = config
        self.reset((self.s.theta1, self.s.theta2), self.payload)

    def configure(self, config: SimConfig | None = None, payload: Payload | None = None) -> None:
        """
        Apply new options and/or a new payload from the next sample on; the motion carries on.

        Used for a runtime parameter change or a payload picked up.
        """
        if config is not None:
            self.config = config
        if payload is not None:
            self.payload = payload
        self._derive()

    @property
    def theta(self) -> tuple[float, float]:
        return (self.s.theta1, self.s.theta2)

    @property
    def omega(self) -> tuple[float, float]:
        return (self.s.omega1, self.s.omega2)

    def tool_position(self) -> tuple[float, float]:
        x, y = forward_kinematics(self.model, self.s.theta1, self.s.theta2)
        return float(x), float(y)

    def kinetic_energy(self) -> float:
        return kinetic_energy(self._params, self.s.theta2, self.s.omega1, self.s.omega2)

    # ---- measurement ---------------------------------------------------------------------------
    def _reported_positions(self) -> tuple[float, float]:
        if not self.config.quantise:
            return (self.s.theta1, self.s.theta2)
        return (self.model.quantise(0, self.s.theta1), self.model.quantise(1, self.s.theta2))

    def measure(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """(positions, velocities) as the resolver channel reports them at the current sample."""
        pos = self._reported_positions()
        if self.config.velocity_measurement == 'true':
            vel = (self.s.omega1, self.s.omega2)
        elif self._fresh:
            vel = (0.0, 0.0)
        else:
            T = self.sample_time
            vel = ((pos[0] - self._prev_meas[0]) / T, (pos[1] - self._prev_meas[1]) / T)
        return pos, vel

    # ---- disturbances ---------------------------------------------------------------------------
    def add_disturbance(self, force: TipForce) -> None:
        self.disturbances.append(force)

    def _tip_torques(self, t: float, th1: float, th2: float) -> tuple[float, float]:
        if not self.disturbances:
            return 0.0, 0.0
        fx = fy = 0.0
        for d in self.disturbances:
            if d.start <= t < d.start + d.duration:
                if d.frame == 'link':
                    c, s = math.cos(th1 + th2), math.sin(th1 + th2)
                    fx += c * d.fx - s * d.fy
                    fy += s * d.fx + c * d.fy
                else:
                    fx += d.fx
                    fy += d.fy
        if fx == 0.0 and fy == 0.0:
            return 0.0, 0.0
        j11, j12, j21, j22 = jacobian_entries(self.model.a1, self.model.a2, th1, th2)
        return j11 * fx + j21 * fy, j12 * fx + j22 * fy  # tau = J^T F

    # ---- dynamics -------------------------------------------------------------------------------
    def _accel(self, th2, w1, w2, tau1, tau2, mode, d1, d2):
        """
        Joint accelerations for a contact mode.

        0 both slide, 1 joint 1 stuck, 2 joint 2 stuck, 3 both stuck.  d_i is the sliding direction
        (+1 / -1) of a sliding joint.
        """
        if mode == 3:
            return 0.0, 0.0
        m11, m12, m22, v1, v2 = rigid_body_terms(self._p1, self._p2, self._p3, th2, w1, w2)
        b1, b2 = self._b
        T1, T2 = self._T
        r2 = tau2 - v2 - b2 * w2 - T2 * d2
        if mode == 1:  # w1 = 0
            return 0.0, r2 / m22
        r1 = tau1 - v1 - b1 * w1 - T1 * d1
        if mode == 2:  # w2 = 0
            return r1 / m11, 0.0
        det = m11 * m22 - m12 * m12
        return (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det

    def _holding(self, th2, w1, w2, tau1, tau2, stuck, d):
        """Friction needed to keep the stuck joints at rest, given the others slide with d."""
        m11, m12, m22, v1, v2 = rigid_body_terms(self._p1, self._p2, self._p3, th2, w1, w2)
        b1, b2 = self._b
        T1, T2 = self._T
        if stuck[0] and stuck[1]:
            return tau1 - v1, tau2 - v2  # w = 0: v = 0
        if stuck[0]:
            a2 = (tau2 - v2 - b2 * w2 - T2 * d[1]) / m22
            return tau1 - v1 - m12 * a2, 0.0
        a1 = (tau1 - v1 - b1 * w1 - T1 * d[0]) / m11
        return 0.0, tau2 - v2 - m12 * a1

    def _decide_contact(self, tau1, tau2, t):
        """
        Contact state at the current instant.

        Which resting joints stick, which break away (under the motor torque and any external push
        at the tip).
        """
        s = self.s
        e1, e2 = self._tip_torques(t, s.theta1, s.theta2)
        tau1, tau2 = tau1 + e1, tau2 + e2
        T = self._T
        w = (s.omega1, s.omega2)
        # Without Coulomb friction there is no stiction: such a joint always "slides" with d = 0.
        stuck = [w[0] == 0.0 and T[0] > 0.0, w[1] == 0.0 and T[1] > 0.0]
        d = [0.0 if stuck[i] or T[i] == 0.0 else (1.0 if w[i] > 0.0 else -1.0) for i in (0, 1)]
        for _ in range(3):
            if not (stuck[0] or stuck[1]):
                break
            f = self._holding(s.theta2, s.omega1, s.omega2, tau1, tau2, stuck, d)
            ratios = [abs(f[i]) / T[i] if stuck[i] else 0.0 for i in (0, 1)]
            i = 0 if ratios[0] >= ratios[1] else 1
            if ratios[i] <= 1.0:
                break
            stuck[i] = False
            d[i] = 1.0 if f[i] > 0.0 else -1.0
        mode = (1 if stuck[0] else 0) + (2 if stuck[1] else 0)
        if mode == 0 and ((w[0] == 0.0 and d[0] != 0.0) or (w[1] == 0.0 and d[1] != 0.0)):
            # Both break away from (partial) rest: a joint whose acceleration under the coupled
            # dynamics opposes its break-away direction stays stuck instead.
            a = self._accel(s.theta2, s.omega1, s.omega2, tau1, tau2, 0, d[0], d[1])
            for i in (0, 1):
                if w[i] == 0.0 and d[i] != 0.0 and a[i] * d[i] <= 0.0:
                    stuck[i] = True
                    d[i] = 0.0
                    break
            mode = (1 if stuck[0] else 0) + (2 if stuck[1] else 0)
        self.stuck = stuck
        return mode, d[0], d[1]

    def _rk4(self, x, h, tau1, tau2, mode, d1, d2, t):
        th1, th2, w1, w2 = x
        acc = self._accel
        tip = self._tip_torques
        e1, e2 = tip(t, th1, th2)
        k1 = acc(th2, w1, w2, tau1 + e1, tau2 + e2, mode, d1, d2)
        hh = 0.5 * h
        a1, a2 = th1 + hh * w1, th2 + hh * w2
        b1, b2 = w1 + hh * k1[0], w2 + hh * k1[1]
        e1, e2 = tip(t + hh, a1, a2)
        k2 = acc(a2, b1, b2, tau1 + e1, tau2 + e2, mode, d1, d2)
        c1, c2 = th1 + hh * b1, th2 + hh * b2
        g1, g2 = w1 + hh * k2[0], w2 + hh * k2[1]
        e1, e2 = tip(t + hh, c1, c2)
        k3 = acc(c2, g1, g2, tau1 + e1, tau2 + e2, mode, d1, d2)
        q1, q2 = th1 + h * g1, th2 + h * g2
        r1, r2 = w1 + h * k3[0], w2 + h * k3[1]
        e1, e2 = tip(t + h, q1, q2)
        k4 = acc(q2, r1, r2, tau1 + e1, tau2 + e2, mode, d1, d2)
        h6 = h / 6.0
        return (
            th1 + h6 * (w1 + 2.0 * b1 + 2.0 * g1 + r1),
            th2 + h6 * (w2 + 2.0 * b2 + 2.0 * g2 + r2),
            w1 + h6 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
            w2 + h6 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
        )

    def _crossing_time(self, x, h, tau1, tau2, mode, d1, d2, t, joint):
        """
        Return the step length in (0, h] at which the velocity of ``joint`` reaches zero.

        Secant / regula falsi on the RK4 step length, which is smooth in it.
        """
        idx = 2 + joint
        lo, f_lo = 0.0, x[idx]
        hi = h
        f_hi = self._rk4(x, h, tau1, tau2, mode, d1, d2, t)[idx]
        for _ in range(30):
            mid = lo - f_lo * (hi - lo) / (f_hi - f_lo)
            if not (lo < mid < hi):
                mid = 0.5 * (lo + hi)
            f_mid = self._rk4(x, mid, tau1, tau2, mode, d1, d2, t)[idx]
            if f_mid == 0.0 or (hi - lo) < 1e-12 * h:
                return mid
            if (f_mid > 0.0) == (f_lo > 0.0):
                lo, f_lo = mid, f_mid
            else:
                hi, f_hi = mid, f_mid
            if abs(f_mid) < 1e-13:
                return mid
        return hi

    def step(self, tau: Sequence[float]) -> None:
        """Apply torque [N m] (held, saturated at the motor limits) for one sample."""
        tau1, tau2 = float(tau[0]), float(tau[1])
        if not (math.isfinite(tau1) and math.isfinite(tau2)):
            raise ValueError(f'torque must be finite, got {tuple(tau)}')
        if self.config.saturate:
            l1, l2 = self._limits
            tau1, tau2 = saturate(tau1, l1), saturate(tau2, l2)
        self.applied = (tau1, tau2)
        self._prev_meas = self._reported_positions()
        self._fresh = False
        h_sub = self.sample_time / self.config.sub_steps
        t = self.time
        s = self.s
        for _ in range(self.config.sub_steps):
            remaining = h_sub
            for _guard in range(8):  # at most a few crossings per sub-step
                mode, d1, d2 = self._decide_contact(tau1, tau2, t)
                x = (s.theta1, s.theta2, s.omega1, s.omega2)
                x1 = self._rk4(x, remaining, tau1, tau2, mode, d1, d2, t)
                # A sliding joint whose velocity reversed crossed zero inside the step.
                cross = [i for i, d in ((0, d1), (1, d2)) if d != 0.0 and x1[2 + i] * d < 0.0]
                if not cross:
                    s.theta1, s.theta2, s.omega1, s.omega2 = x1
                    t += remaining
                    break
                times = [
                    (self._crossing_time(x, remaining, tau1, tau2, mode, d1, d2, t, i), i)
                    for i in cross
                ]
                tc, joint = min(times)
                xc = self._rk4(x, tc, tau1, tau2, mode, d1, d2, t)
                s.theta1, s.theta2, s.omega1, s.omega2 = xc
                if joint == 0:
                    s.omega1 = 0.0
                else:
                    s.omega2 = 0.0
                self.crossings += 1
                t += tc
                remaining -= tc
                if remaining <= 1e-15:
                    break
        self.sample += 1
        self.time = self.sample * self.sample_time
        # Mode at the end of the sample (for diagnostics): resting joints under the held torque.
        self._decide_contact(tau1, tau2, self.time)
