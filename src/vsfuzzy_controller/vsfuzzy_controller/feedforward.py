"""
Model-based feedforward, an option of every law (pure: no rclpy).

The torque the arm needs to follow the desired trajectory over the sample's zero-order hold, from
the one robot model (inertia, Coriolis and centrifugal terms, viscous friction and Coulomb
friction smoothed over ``coulomb_band``), is added to the law's feedback torque; the sum is limited
to the torque limits.  Two ways to evaluate it (``feedforward.interval``):

* ``mean``: the mean of the continuous inverse dynamics over the hold interval,
  :func:`scara_model.interval_torque` over the quadrature nodes the planner publishes
  (``reference_interval``): a step of the LSPB acceleration inside the interval is integrated;
* ``mid_sample``: :func:`scara_model.mid_sample_torque`, one evaluation at the middle of the
  sample with the mean desired acceleration over it (``joint_reference_acceleration``); also the
  fall-back when a sample's interval is missing (real time).

The payload the model assumes is one of the model's named payloads (a controller parameter): a
payload in the arm but not in the model is left to the feedback.
"""

from __future__ import annotations

from typing import Sequence

from scara_model import (
    dynamics_params,
    DynamicsParams,
    interval_torque,
    IntervalNodes,
    mid_sample_torque,
    saturate,
    ScaraModel,
)

__all__ = ['INTERVAL_MODES', 'ModelFeedforward', 'WithFeedforward']

INTERVAL_MODES = ('mean', 'mid_sample')


class ModelFeedforward:
    """
    tau_ff over one sample of ``sample_time`` s: the interval mean, or at the middle of it.

    ``self.params`` (the DynamicsParams the torque uses) is one attribute that may be replaced
    between samples.  ``interval`` says which evaluation the caller feeds (``mean``: it passes
    each sample's :class:`scara_model.IntervalNodes`).
    """

    def __init__(
        self,
        model: ScaraModel,
        payload: str = 'none',
        coulomb_band: float = 0.05,
        interval: str = 'mid_sample',
    ) -> None:
        if payload not in model.payloads:
            raise ValueError(
                f"payload '{payload}' is not one of the model's ({', '.join(model.payloads)})"
            )
        if not coulomb_band > 0.0:
            raise ValueError(f'coulomb_band must be > 0 rad/s, got {coulomb_band}')
        if interval not in INTERVAL_MODES:
            raise ValueError(
                f"interval must be one of {', '.join(INTERVAL_MODES)}, got {interval!r}"
            )
        self.interval = interval
        self.params = dynamics_params(model, model.payload(payload))
        self.payload = payload
        self.coulomb_band = coulomb_band
        self.sample_time = model.sample_time

    def torque(
        self,
        theta_d: Sequence[float],
        omega_d: Sequence[float],
        alpha_d: Sequence[float],
        interval: IntervalNodes | None = None,
    ) -> tuple[float, float]:
        """Return the mean over ``interval`` when given, else the mid-sample torque [N m]."""
        if interval is not None:
            return interval_torque(self.params, interval, coulomb_band=self.coulomb_band)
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

    ``interval``: the sample's quadrature nodes (``feedforward.interval: mean``); without them the
    mid-sample torque of ``alpha_d``.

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

    def step(self, theta, omega, theta_d, omega_d, dt=None, alpha_d=(0.0, 0.0), *, interval=None):
        if self.identification is not None:
            self._identify(theta, omega, theta_d, omega_d, dt)
        feedback = self.law.step(theta, omega, theta_d, omega_d, dt)
        ff = self.feedforward.torque(theta_d, omega_d, alpha_d, interval)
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
