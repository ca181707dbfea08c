"""
Model-based feedforward, an option of every law (pure: no rclpy).

The torque the arm needs to follow the desired trajectory, from the one robot model
(:func:`scara_model.mid_sample_torque`: inertia, Coriolis and centrifugal terms, viscous
friction and Coulomb friction smoothed over ``coulomb_band``), evaluated at the middle of the
sample with the
mean desired acceleration over it — the value a zero-order hold needs — is added to the law's
feedback torque; the sum is limited to the torque limits.  The payload the model assumes is one of
the model's named payloads (a controller parameter): a payload in the arm but not in the model is
left to the feedback.
"""

from __future__ import annotations

from typing import Sequence

from scara_model import (
    dynamics_params,
    DynamicsParams,
    mid_sample_torque,
    saturate,
    ScaraModel,
)

__all__ = ['ModelFeedforward', 'WithFeedforward']


class ModelFeedforward:
    """tau_ff(theta_d, omega_d, alpha_d) at the middle of a sample of ``sample_time`` s."""

    def __init__(
        self, model: ScaraModel, payload: str = 'none', coulomb_band: float = 0.05
    ) -> None:
        if payload not in model.payloads:
            raise ValueError(
                f"payload '{payload}' is not one of the model's ({', '.join(model.payloads)})"
            )
        if not coulomb_band > 0.0:
            raise ValueError(f'coulomb_band must be > 0 rad/s, got {coulomb_band}')
        self.params = dynamics_params(model, model.payload(payload))
        self.payload = payload
        self.coulomb_band = coulomb_band
        self.sample_time = model.sample_time

    def torque(
        self, theta_d: Sequence[float], omega_d: Sequence[float], alpha_d: Sequence[float]
    ) -> tuple[float, float]:
        return mid_sample_torque(
            self.params,
            theta_d,
            omega_d,
            alpha_d,
            self.sample_time,
            coulomb_band=self.coulomb_band,
        )

    def set_params(self, params: DynamicsParams) -> None:
        """Use the model with other parameters from the next torque (online identification)."""
        self.params = params


class WithFeedforward:
    """
    A law with the model's feedforward added: ``step`` takes the desired acceleration too.

    Everything else (``name``, ``diagnostics``, ``configure``) is the law's.  With an online
    identification attached (:meth:`attach_identification`) each sample first updates the estimates
    from the reading and the torque this object commanded before it, and the feedforward uses
    them.
    """

    def __init__(self, law, feedforward: ModelFeedforward, torque_limits) -> None:
        self.law = law
        self.feedforward = feedforward
        self.torque_limits = tuple(torque_limits)
        self.last_feedforward = (0.0, 0.0)
        self.identification = None
        self._applied = None  # the torque commanded at the last sample (held since)

    def __getattr__(self, name):
        return getattr(self.law, name)

    def step(self, theta, omega, theta_d, omega_d, dt=None, alpha_d=(0.0, 0.0)):
        if self.identification is not None:
            self._identify(theta, omega, theta_d, omega_d, dt)
        feedback = self.law.step(theta, omega, theta_d, omega_d, dt)
        ff = self.feedforward.torque(theta_d, omega_d, alpha_d)
        self.last_feedforward = ff
        limits = self.torque_limits
        self._applied = (
            saturate(feedback[0] + ff[0], limits[0]),
            saturate(feedback[1] + ff[1], limits[1]),
        )
        return self._applied

    def reset(self) -> None:
        """Restart the law; an identification keeps its estimates but not its signal history."""
        self.law.reset()
        self._applied = None
        if self.identification is not None:
            self.identification.restart()

    def attach_identification(self, identification) -> None:
        """Identify online (:class:`~vsfuzzy_controller.identification.OnlineIdentification`)."""
        self.identification = identification
        self.feedforward.set_params(identification.dynamics_params())

    def reset_estimates(self) -> None:
        """Return the estimates to nominal and the covariance to its initial value."""
        self.identification.reset()
        self.feedforward.set_params(self.identification.dynamics_params())

    def configure_identification(self, settings) -> None:
        """Apply new identification settings (from the next sample; the estimates re-bounded)."""
        self.identification.configure(settings)
        self.feedforward.set_params(self.identification.dynamics_params())

    def _identify(self, theta, omega, theta_d, omega_d, dt) -> None:
        ident = self.identification
        if ident.settings.signal == 'desired':
            ident.observe(theta_d, omega_d, self._applied, dt)
        else:
            ident.observe(theta, omega, self._applied, dt)
        if ident.updating:
            self.feedforward.set_params(ident.dynamics_params())
