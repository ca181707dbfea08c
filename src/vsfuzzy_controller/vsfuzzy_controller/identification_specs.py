"""
The controller's ``identification.*`` parameters (descriptions, ranges) and their settings object.

Kept beside :mod:`vsfuzzy_controller.settings` (which lists them among the node's parameters) so
the identification's plumbing is one screen.
"""

from __future__ import annotations

from typing import Any, Mapping

from vsfuzzy_params import ParameterError, ParamSpec

from .identification import IDENTIFICATION_MODES, IdentificationSettings, SIGNALS

__all__ = ['IDENTIFICATION_SPECS', 'identification_settings', 'MIN_SPEED_PER_BAND']

IDENTIFICATION_SPECS = (
    ParamSpec(
        'identification.mode',
        'string',
        'Online identification for the feedforward (needs feedforward.mode: model): none; payload '
        "(mass and inertia); payload_friction (also each joint's Coulomb and viscous "
        'coefficients).  Estimates on model_estimates, ~/reset_estimates restores the nominal',
        choices=IDENTIFICATION_MODES,
    ),
    ParamSpec(
        'identification.signal',
        'string',
        'The states the regressor is evaluated on: measured (the readings; speeds from count '
        'differences) or desired (the reference, noise-free while the arm tracks)',
        choices=SIGNALS,
    ),
    ParamSpec(
        'identification.forgetting',
        'double',
        'RLS forgetting factor per updating sample (1: none; 0.998 forgets with a time '
        'constant of 500 updating samples)',
        lo=0.9,
        hi=1.0,
    ),
    ParamSpec(
        'identification.initial_std',
        'double_array',
        'Initial standard deviation of each estimate (payload_mass kg, payload_inertia kg m^2, '
        'coulomb_1, coulomb_2 N m, viscous_1, viscous_2 N m s/rad): P0 = diag(std^2); a new '
        'value restarts the covariance there',
        lo=0.0,
        hi=1000.0,
        length=6,
        lo_exclusive=True,
    ),
    ParamSpec(
        'identification.filter_bandwidth',
        'double',
        'Cut-off of the low-pass (two first-order sections) on the torque and the regressor [Hz]',
        lo=0.1,
        hi=50.0,
    ),
    ParamSpec(
        'identification.min_speed',
        'double',
        "A joint's equation is used only while |omega| is at least this [rad/s] (at rest "
        'stiction holds it; at least 2 x feedforward.coulomb_band)',
        lo=0.0,
        hi=10.0,
        lo_exclusive=True,
    ),
    ParamSpec(
        'identification.excitation_threshold',
        'double',
        'An equation updates only when the torque the initial uncertainty makes in it, '
        "||Y_j initial_std||, is at least this fraction of the joint's torque limit",
        lo=0.0,
        hi=0.99,
    ),
    ParamSpec(
        'identification.torque_noise',
        'double_array',
        'Standard deviation of the filtered torque residual per joint [N m] (weights the '
        'joints; scales the covariance)',
        lo=0.0,
        hi=100.0,
        length=2,
        lo_exclusive=True,
    ),
    ParamSpec(
        'identification.max_payload_mass',
        'double',
        'Upper bound of the payload mass estimate [kg] (lower bound 0)',
        lo=0.0,
        hi=50.0,
        lo_exclusive=True,
    ),
    ParamSpec(
        'identification.max_payload_inertia',
        'double',
        'Upper bound of the payload inertia estimate [kg m^2] (lower bound 0)',
        lo=0.0,
        hi=5.0,
        lo_exclusive=True,
    ),
    ParamSpec(
        'identification.friction_factor',
        'double',
        "Friction estimates bounded to [0, this x the model's value]",
        lo=1.0,
        hi=10.0,
    ),
)


# A joint's equation needs the feedforward's smooth Coulomb law at nearly its full value,
# tanh(min_speed / band) >= tanh(2) = 0.96, or the estimates absorb the difference.
MIN_SPEED_PER_BAND = 2.0


def identification_settings(values: Mapping[str, Any]) -> IdentificationSettings:
    """
    Return the settings of validated parameter values (mode 'none': the payload's defaults).

    A ParameterError names what is inconsistent.
    """
    mode = values['identification.mode']
    band = values['feedforward.coulomb_band']
    if mode != 'none' and values['identification.min_speed'] < MIN_SPEED_PER_BAND * band:
        raise ParameterError(
            'identification.min_speed',
            f"{values['identification.min_speed']:g} rad/s is below {MIN_SPEED_PER_BAND:g} x "
            f'feedforward.coulomb_band ({band:g} rad/s): inside the band the modelled Coulomb '
            'friction is not yet at its level and the estimates would absorb the difference',
        )
    try:
        return IdentificationSettings(
            mode='payload' if mode == 'none' else mode,
            signal=values['identification.signal'],
            forgetting=values['identification.forgetting'],
            initial_std=tuple(values['identification.initial_std']),
            filter_bandwidth=values['identification.filter_bandwidth'],
            min_speed=values['identification.min_speed'],
            excitation_threshold=values['identification.excitation_threshold'],
            torque_noise=tuple(values['identification.torque_noise']),
            max_payload_mass=values['identification.max_payload_mass'],
            max_payload_inertia=values['identification.max_payload_inertia'],
            friction_factor=values['identification.friction_factor'],
        )
    except ValueError as exc:
        raise ParameterError('identification', str(exc)) from exc
