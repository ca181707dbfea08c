"""
Stiffening outside an error band, for every law: a PD on the part of the error beyond the band.

Within ``band_j`` of the reference the law acts alone, to the bit; beyond it its torque gets

    kp_j (e_j - band_j sign(e_j)) + kd_j (omega_d_j - omega_j),        e_j = theta_d_j - theta_j

(continuous in e at the band's edge), and the sum is saturated at the joint's limit.  A law tuned
to track with an exact model is soft (the resolver's noise sets its gains), and a push then costs
it one to two orders of magnitude more than a stiff law; a band a few counts wide is never left
while such a law tracks and always when the arm is pushed.  ``kp`` = ``kd`` = 0 (the default):
off.  With the model's feedforward the stiffening is part of the feedback the feedforward is
added to (an online identification sees the torque commanded, stiffening included).
"""

from __future__ import annotations

from dataclasses import dataclass
import math

__all__ = ['StiffeningSettings', 'Stiffened', 'feedback_law', 'stiffening_of']


@dataclass(frozen=True)
class StiffeningSettings:
    """Per joint: the band [rad] and the PD beyond it [N m/rad, N m s/rad] (validated here)."""

    band: tuple[float, float] = (0.001, 0.001)
    kp: tuple[float, float] = (0.0, 0.0)
    kd: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ('band', 'kp', 'kd'):
            values = getattr(self, name)
            if len(values) != 2 or not all(math.isfinite(v) and v >= 0.0 for v in values):
                raise ValueError(f'stiffening.{name} needs 2 finite values >= 0, got {values}')
        if not all(b > 0.0 for b in self.band):
            raise ValueError(f'stiffening.band must be > 0 rad, got {list(self.band)}')


class Stiffened:
    """
    A feedback law with the stiffening added; everything else (name, diagnostics...) the law's.

    ``engaged``: per joint, whether the last sample was beyond the band; ``engagements``: how many
    times each joint left it.
    """

    def __init__(self, law, settings: StiffeningSettings, torque_limits) -> None:
        self.law = law
        self.settings = settings
        self.torque_limits = tuple(torque_limits)
        self.engaged = [False, False]
        self.engagements = [0, 0]

    def __getattr__(self, name):
        return getattr(self.law, name)

    def configure_stiffening(self, settings: StiffeningSettings) -> None:
        """Use other settings from the next sample."""
        self.settings = settings

    def step(self, theta, omega, theta_d, omega_d, dt=None) -> tuple[float, float]:
        tau = self.law.step(theta, omega, theta_d, omega_d, dt)
        s = self.settings
        out = []
        for j in (0, 1):
            e = theta_d[j] - theta[j]
            beyond = abs(e) - s.band[j]
            engaged = beyond > 0.0 and (s.kp[j] > 0.0 or s.kd[j] > 0.0)
            if engaged and not self.engaged[j]:
                self.engagements[j] += 1
            self.engaged[j] = engaged
            if not engaged:
                out.append(tau[j])
                continue
            extra = s.kp[j] * math.copysign(beyond, e) + s.kd[j] * (omega_d[j] - omega[j])
            limit = self.torque_limits[j]
            out.append(min(limit, max(-limit, tau[j] + extra)))
        return out[0], out[1]

    def reset(self) -> None:
        self.law.reset()
        self.engaged = [False, False]


def feedback_law(law):
    """Return the feedback law inside the feedforward and stiffening wrappers."""
    from .feedforward import WithFeedforward

    while isinstance(law, (WithFeedforward, Stiffened)):
        law = law.law
    return law


def stiffening_of(law) -> Stiffened | None:
    """Return the stiffening wrapper of a built law (None: it has none)."""
    from .feedforward import WithFeedforward

    while isinstance(law, WithFeedforward):
        law = law.law
    return law if isinstance(law, Stiffened) else None
