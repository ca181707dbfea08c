"""
The bridge's drives above every backend: the drive logic, the torque limits and the brake law.

Pure: no clock, no I/O, no ROS; the bridge node adapts it to topics and services, a backend
(:mod:`scara_hardware.interface`) to a bus.

Samples in: a backend's :class:`~scara_hardware.interface.JointSample` (SI units), judged by
:class:`~scara_hardware.safety.DriveSafety`.  Torques out: saturated at the motors' limits here,
once, and handed to the backend in N m.  A controlled stop (``DriveSafety.output_mode ==
'brake'``) sends the torque of :class:`BrakeLaw` from every sample until standstill, unless the
drives brake on their own (then zero torque, powered).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Callable, Sequence

from scara_model import saturate
from scara_model.dynamics import rigid_body_terms

from .interface import JointSample
from .safety import BRAKE, TORQUE

__all__ = ['BrakeLaw', 'Drive', 'Judged']


@dataclass
class Judged:
    """What the drive rules made of one sample."""

    faults: list[str]  # fault kinds this sample latched
    first: bool  # the first sample since the drives became reachable


class BrakeLaw:
    """
    The board link's controlled stop (IEC 60204-1 category 1): a bounded deceleration to rest.

    Each joint is asked to decelerate as a first-order approach to zero speed with a bounded
    deceleration, ``alpha_j = -sat(omega_j / time_constant, deceleration_j)`` [rad/s^2], and the
    torque is what the model's rigid body needs for it, ``tau = M(theta) alpha + v(theta, omega)``
    (:func:`scara_model.dynamics.rigid_body_terms`, without payload; friction only helps).  The
    inertia coupling is in M: braking the base does not fling the weak upper joint.  When that
    torque exceeds a motor's limit, the deceleration vector is scaled down as a whole (same
    direction, every joint still slows) until every torque is within its limit.  The arm's energy
    only falls: every joint's torque opposes its motion as long as alpha does.

    ``time_constant`` [s] is the linear range's (above 2 samples: with the sample's delay the
    loop ``omega_k+1 = omega_k - T/time_constant omega_k-1`` stays well damped).  The defaults
    (30, 60) rad/s^2 and 20 ms stop the shipped paths' peak speeds within 0.1 s and 0.1 rad and
    the speed limits within 0.2 s and 0.35 rad (from each state: w T + w^2 / (2 s a) + a tc^2 with
    s = :meth:`scale` there; src/scara_sim/test/test_brake.py checks it on the plant).
    """

    def __init__(
        self,
        model,
        deceleration: Sequence[float] = (30.0, 60.0),
        time_constant: float = 0.02,
    ) -> None:
        if len(deceleration) != 2 or not all(
            math.isfinite(a) and a > 0.0 for a in deceleration
        ):
            raise ValueError(f'brake deceleration must be two values > 0, got {deceleration}')
        if not (math.isfinite(time_constant) and time_constant > 0.0):
            raise ValueError(f'brake time constant must be > 0 s, got {time_constant}')
        self.p1, self.p2, self.p3 = model.inertia_terms()
        self.torque_limits = tuple(model.torque_limits)
        self.deceleration = tuple(float(a) for a in deceleration)
        self.time_constant = float(time_constant)

    def deceleration_for(self, velocity: Sequence[float]) -> tuple[float, float]:
        """Return the deceleration [rad/s^2] asked of each joint at ``velocity`` [rad/s]."""
        return tuple(
            -saturate(velocity[j] / self.time_constant, self.deceleration[j]) for j in (0, 1)
        )

    def _terms(self, position: Sequence[float], velocity: Sequence[float]):
        """Return (inertial torque for the asked deceleration, bias torque v), both [N m]."""
        alpha = self.deceleration_for(velocity)
        m11, m12, m22, v1, v2 = rigid_body_terms(
            self.p1, self.p2, self.p3, position[1], velocity[0], velocity[1]
        )
        return (m11 * alpha[0] + m12 * alpha[1], m12 * alpha[0] + m22 * alpha[1]), (v1, v2)

    def scale(self, position: Sequence[float], velocity: Sequence[float]) -> float:
        """Return the fraction (0..1] of the asked deceleration the motors' limits allow here."""
        inertial, bias = self._terms(position, velocity)
        scale = 1.0
        for j in (0, 1):
            wanted = inertial[j] + bias[j]
            if abs(wanted) > self.torque_limits[j] and inertial[j] != 0.0:
                fit = (math.copysign(self.torque_limits[j], wanted) - bias[j]) / inertial[j]
                scale = min(scale, max(0.0, fit))
        return scale

    def torque(self, position: Sequence[float], velocity: Sequence[float]) -> tuple[float, float]:
        """Return the braking torques [N m] at ``position`` [rad] and ``velocity`` [rad/s]."""
        inertial, bias = self._terms(position, velocity)
        scale = self.scale(position, velocity)
        return tuple(
            saturate(scale * inertial[j] + bias[j], self.torque_limits[j]) for j in (0, 1)
        )


class Drive:
    """
    The drives as the bridge runs them: the safety rules, the torque limits, every command sent.

    Pure: ``send(torque, enable)`` hands torques [N m] to the backend, which converts them for its
    bus (:meth:`~scara_hardware.interface.Backend.command`); the motors' ``torque_limits`` [N m]
    are applied here and nowhere else.  What goes out follows
    :attr:`DriveSafety.output_mode <scara_hardware.safety.DriveSafety.output_mode>`, after every
    event that may have changed it and on every sample while not ``'torque'``:

    * ``'torque'``: a fresh command's torque (enable on), when it arrives;
    * ``'brake'``: ``brake``'s torque from the latest sample (enable on); without a brake law
      (CiA 402 drives: their own quick stop brakes) zero torque, enable on;
    * ``'off'``: zero torque with enable off.
    """

    def __init__(
        self,
        safety,
        send: Callable[[tuple[float, float], bool], None],
        torque_limits: Sequence[float],
        brake: BrakeLaw | None = None,
    ) -> None:
        self.safety, self._send_command, self.brake = safety, send, brake
        self.torque_limits = tuple(float(t) for t in torque_limits)
        self.last_sample: tuple[list[float], list[float]] | None = None  # (rad, rad/s)

    def braking_torque(self) -> tuple[float, float]:
        """Return the torque [N m] a controlled stop sends now (zero without a law or sample)."""
        if self.brake is None or self.last_sample is None:
            return (0.0, 0.0)
        return self.brake.torque(*self.last_sample)

    def limited(self, torque: Sequence[float]) -> tuple[float, float]:
        """Return ``torque`` [N m] saturated at the motors' limits (NaN: 0)."""
        return tuple(saturate(torque[j], self.torque_limits[j]) for j in (0, 1))

    def _send(self, torque: Sequence[float]) -> None:
        mode = self.safety.output_mode
        if mode == TORQUE:
            self._send_command(self.limited(torque), True)
        elif mode == BRAKE:
            self._send_command(self.limited(self.braking_torque()), True)
        else:
            self._send_command((0.0, 0.0), False)

    def zero(self) -> None:
        """Send what the mode allows without a command: the brake's torque, or none."""
        self._send((0.0, 0.0))

    def command(self, torque: Sequence[float], stamp: int) -> bool:
        """
        Take a joint_commands torque answering the sample stamped ``stamp`` [ns].

        A fresh one feeds the watchdog and goes out while the mode is 'torque'; returns whether
        it was fresh (a stale or early one is counted by the safety rules and dropped).
        """
        fresh = self.safety.on_command(stamp)
        if fresh and self.safety.output_mode == TORQUE:
            self._send(torque)
        return fresh

    def on_sample(self, sample: JointSample) -> Judged:
        """Take a backend's sample: the faults it latched, whether it is the first one."""
        first = not self.safety.connected
        if first:
            self.safety.link_up()
        self.last_sample = (sample.position, sample.velocity)
        faults = self.safety.on_sample(sample.position, sample.velocity, sample.stamp)
        if self.safety.output_mode != TORQUE:
            self.zero()
        return Judged(faults, first)

    def latch(self, kind: str, why: str) -> bool:
        """Latch a fault (a controlled stop or 0 V); True when it is new."""
        new = self.safety.latch(kind, why)
        self.zero()
        return new

    def enable(self, on: bool) -> tuple[bool, str]:
        ok, message = self.safety.request_enable(on)
        if self.safety.output_mode != TORQUE:
            self.zero()
        return ok, message

    def estop(self) -> bool:
        """Latch the e-stop (a controlled stop or 0 V); True when it is new."""
        new = self.safety.request_estop()
        self.zero()
        return new

    def shutdown(self) -> None:
        """Disable the outputs and send zero a few times (a datagram may be lost)."""
        self.safety.enabled = False
        self.safety.braking = False
        for _ in range(3):
            self.zero()
