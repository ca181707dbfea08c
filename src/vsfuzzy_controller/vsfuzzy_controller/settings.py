"""
The controller's parameters.

(one list, with descriptions and ranges) and the factory that turns validated values into a control
law.  Shared by the node and the in-process experiment runner.
"""

from __future__ import annotations

from typing import Any, Mapping

from scara_model import load_model, ScaraModel
from vsfuzzy_inference.fuzzy import load_rule_base, reshape_knowledge, RuleBaseError
from vsfuzzy_inference.lut import make_surface, SURFACES
from vsfuzzy_params import packaged_parameters, ParameterError, ParamSpec, validate
from vsfuzzy_params.realtime import SPECS as REALTIME_SPECS

from .controllers import (
    ANTI_WINDUP_MODES,
    AxisFuzzyParams,
    AxisPidParams,
    Controller,
    DERIVATIVE_MODES,
    ERROR_RATE_SOURCES,
    FuzzyController,
    PidController,
    SWITCHING_MODES,
)
from .feedforward import INTERVAL_MODES
from .identification import OnlineIdentification
from .identification_specs import identification_settings, IDENTIFICATION_SPECS
from .pairing import InputGuard
from .reading import COUNTERS, ModelObserver, OBSERVERS, ReadingStage
from .stiffening import Stiffened, StiffeningSettings

__all__ = [
    'CONTROLLERS',
    'LAW_PARAMETERS',
    'SPECS',
    'unused_by_law',
    'RUNTIME_FIXED',
    'default_parameters',
    'build_controller',
    'build_reading',
    'identification_settings',
    'input_guard',
    'ParameterError',
]

CONTROLLERS = ('vsfuzzy', 'fuzzy_pd', 'pid')
# The model's named payloads (its YAML), the choices of feedforward.payload.
FEEDFORWARD_PAYLOADS = tuple(load_model().payloads)

SPECS = (
    ParamSpec(
        'controller',
        'string',
        'Control law: the proposed variable-structure fuzzy, the '
        'conventional two-input fuzzy PD, or the PID baseline',
        choices=CONTROLLERS,
    ),
    ParamSpec(
        'timing',
        'string',
        'lockstep pairs joint_states and joint_reference by stamp; realtime '
        'answers each joint_states with the freshest reference',
        choices=('lockstep', 'realtime'),
        read_only=True,
    ),
    ParamSpec(
        'max_reference_age',
        'double',
        'Realtime: a reference older than this [s] is refused and zero torque commanded',
        lo=0.0,
        hi=10.0,
        lo_exclusive=True,
    ),
    ParamSpec(
        'reference_interpolation',
        'bool',
        'Realtime: interpolate the reference at the stamp of '
        'each joint_states (else the latest reference at or before it)',
    ),
    ParamSpec(
        'pairing_window',
        'int',
        'Lockstep: samples kept while waiting for the partner message',
        lo=1,
        hi=100000,
    ),
    ParamSpec(
        'plausibility.position_margin',
        'double',
        'joint_states beyond the joint limits by more '
        'than this [rad] are rejected (zero torque); references must be within the limits',
        lo=0.0,
        hi=10.0,
    ),
    ParamSpec(
        'plausibility.speed_factor',
        'double',
        'joint_states and references faster than this '
        'multiple of the speed limits are rejected (zero torque)',
        lo=1.0,
        hi=100.0,
    ),
    ParamSpec(
        'scaling.error',
        'double_array',
        'Position error mapped to E = 1, per joint [rad] (Table 1)',
        lo=0.0,
        hi=10.0,
        length=2,
        lo_exclusive=True,
    ),
    ParamSpec(
        'scaling.error_rate',
        'double_array',
        'Error rate mapped to DE = 1, per joint [rad/s]',
        lo=0.0,
        hi=100.0,
        length=2,
        lo_exclusive=True,
    ),
    ParamSpec(
        'scaling.error_integral',
        'double_array',
        'Error integral mapped to SE = 1, per joint [rad s]',
        lo=0.0,
        hi=10.0,
        length=2,
        lo_exclusive=True,
    ),
    ParamSpec(
        'scaling.output',
        'double_array',
        'Torque for U = 1, per joint [N m] (paper: 145, 9.8)',
        lo=0.0,
        hi=1000.0,
        length=2,
        lo_exclusive=True,
    ),
    ParamSpec(
        'switching.threshold',
        'double_array',
        'Steady state needs |e(k) - e(k-1)| below this, per joint [rad]',
        lo=0.0,
        hi=1.0,
        length=2,
        lo_exclusive=True,
    ),
    ParamSpec(
        'switching.max_steady_state_error',
        'double_array',
        'Steady state needs |e(k)| below this, per joint [rad]',
        lo=0.0,
        hi=3.2,
        length=2,
        lo_exclusive=True,
    ),
    ParamSpec(
        'switching.mode',
        'string',
        "crisp: the paper's steady-state flag; soft: a membership of "
        'steady state blends the PD and PID surfaces and weights the integral (no jump at a '
        'switch); never: no steady state, the fuzzy PD the law contains',
        choices=SWITCHING_MODES,
    ),
    ParamSpec(
        'switching.soft.rate_full',
        'double_array',
        'Soft: |e(k) - e(k-1)| up to which the steady-state membership is 1, per joint [rad]',
        lo=0.0,
        hi=1.0,
        length=2,
        lo_exclusive=True,
    ),
    ParamSpec(
        'switching.soft.rate_zero',
        'double_array',
        'Soft: |e(k) - e(k-1)| from which it is 0, per joint [rad]',
        lo=0.0,
        hi=1.0,
        length=2,
        lo_exclusive=True,
    ),
    ParamSpec(
        'switching.soft.error_full',
        'double_array',
        'Soft: |e| up to which the membership is 1, per joint [rad]',
        lo=0.0,
        hi=3.2,
        length=2,
        lo_exclusive=True,
    ),
    ParamSpec(
        'switching.soft.error_zero',
        'double_array',
        'Soft: |e| from which it is 0, per joint [rad]',
        lo=0.0,
        hi=3.2,
        length=2,
        lo_exclusive=True,
    ),
    ParamSpec(
        'error_rate_source',
        'string',
        'difference: (e(k) - e(k-1)) / T as the paper; velocity: '
        'reference minus measured velocity',
        choices=ERROR_RATE_SOURCES,
    ),
    ParamSpec(
        'surface',
        'string',
        "Fuzzy surface: the paper's look-up tables, finer tables, or direct inference",
        choices=SURFACES,
        read_only=True,
    ),
    ParamSpec(
        'fine_step',
        'double',
        'Grid step of the fine tables (must divide 0.5)',
        lo=0.005,
        hi=0.1,
        read_only=True,
    ),
    ParamSpec('rules_file', 'string', "Rule base YAML; empty for the paper's", read_only=True),
    ParamSpec(
        'shape.output',
        'double',
        'Output singletons NS / PS at -+ this (NL -1, ZO 0, PL 1; '
        "the paper's 0.5); the tuner's --tune-surface",
        lo=0.0,
        hi=0.95,
        lo_exclusive=True,
        read_only=True,
    ),
    ParamSpec(
        'shape.error',
        'double',
        'Inner breakpoints of E: NS / PS centred at -+ this, the '
        "partition reshaped to stay one (the paper's 0.5)",
        lo=0.0,
        hi=0.95,
        lo_exclusive=True,
        read_only=True,
    ),
    ParamSpec(
        'shape.error_rate',
        'double',
        'Inner breakpoints of DE, likewise',
        lo=0.0,
        hi=0.95,
        lo_exclusive=True,
        read_only=True,
    ),
    ParamSpec(
        'pid.kp',
        'double_array',
        'PID proportional gain per joint [N m/rad]',
        lo=0.0,
        hi=1e7,
        length=2,
    ),
    ParamSpec(
        'pid.ki',
        'double_array',
        'PID integral gain per joint [N m/(rad s)]',
        lo=0.0,
        hi=1e8,
        length=2,
    ),
    ParamSpec(
        'pid.kd',
        'double_array',
        'PID derivative gain per joint [N m s/rad]',
        lo=0.0,
        hi=1e6,
        length=2,
    ),
    ParamSpec(
        'pid.derivative',
        'string',
        'PID derivative on the error or on the measurement',
        choices=DERIVATIVE_MODES,
    ),
    ParamSpec('pid.anti_windup', 'string', 'PID anti-windup scheme', choices=ANTI_WINDUP_MODES),
    ParamSpec(
        'pid.tracking_time',
        'double_array',
        'Back-calculation time constant per joint [s]',
        lo=0.0,
        hi=100.0,
        length=2,
        lo_exclusive=True,
    ),
    ParamSpec(
        'feedforward.mode',
        'string',
        "none: the law's feedback alone; model: plus the model's inverse dynamics of the desired "
        'trajectory at the middle of each sample (needs joint_reference_acceleration)',
        choices=('none', 'model'),
    ),
    ParamSpec(
        'feedforward.payload',
        'string',
        "The payload the feedforward model assumes (one of the robot model's named payloads)",
        choices=FEEDFORWARD_PAYLOADS,
    ),
    ParamSpec(
        'feedforward.interval',
        'string',
        'mean: the mean of the inverse dynamics over each hold interval, from the quadrature '
        'nodes on reference_interval (a step of the acceleration inside the sample integrated); '
        'mid_sample: once at the middle of the sample with the mean acceleration '
        '(joint_reference_acceleration)',
        choices=INTERVAL_MODES,
    ),
    ParamSpec(
        'resolver.counter',
        'string',
        'How the resolver counter reads an angle: floor (the last count passed, as the board and '
        'the simulator: the angle is in [reading, reading + q)) or round (the nearest count)',
        choices=COUNTERS,
    ),
    ParamSpec(
        'resolver.unbiased',
        'bool',
        'Take the middle of the count as the position (a floor reading + q/2; a rounding one '
        'as it is) instead of the reading itself; every law',
    ),
    ParamSpec(
        'observer.mode',
        'string',
        'none: the (unbiased) reading; model: position and velocity between counts predicted '
        "from the model and the commanded torque, each prediction projected into the reading's "
        'count interval',
        choices=OBSERVERS,
    ),
    ParamSpec(
        'observer.max_counts',
        'double',
        "Model observer: a prediction further than this many counts outside the reading's "
        'interval is not trusted: the unbiased reading instead (counted, logged)',
        lo=0.0,
        hi=1000.0,
        lo_exclusive=True,
    ),
    ParamSpec(
        'observer.velocity_gain',
        'double',
        'Model observer: the velocity corrected by this x (the projection) / T [-]',
        lo=0.0,
        hi=2.0,
    ),
    ParamSpec(
        'feedforward.coulomb_band',
        'double',
        "Speed [rad/s] over which the feedforward's Coulomb friction goes from 0 to its full "
        'value (tanh(omega / band))',
        lo=0.0,
        hi=10.0,
        lo_exclusive=True,
    ),
    ParamSpec(
        'stiffening.band',
        'double_array',
        'Per joint: the error [rad] within which the law acts alone; beyond it the stiffening PD '
        'acts on the part of the error beyond the band (every law)',
        lo=0.0,
        hi=1.0,
        lo_exclusive=True,
        length=2,
    ),
    ParamSpec(
        'stiffening.kp',
        'double_array',
        'Per joint: the stiffening proportional gain beyond the band [N m/rad] (0: off)',
        lo=0.0,
        hi=1e7,
        length=2,
    ),
    ParamSpec(
        'stiffening.kd',
        'double_array',
        'Per joint: the stiffening derivative gain beyond the band [N m s/rad] (0: off)',
        lo=0.0,
        hi=1e5,
        length=2,
    ),
    *IDENTIFICATION_SPECS,
    *REALTIME_SPECS,
)

# Changing these at runtime would need a new surface or a jump in the law: refused while running.
RUNTIME_FIXED = frozenset(
    {
        'controller',
        'timing',
        'feedforward.mode',
        'feedforward.payload',
        'feedforward.coulomb_band',
        'feedforward.interval',
        'resolver.counter',
        'resolver.unbiased',
        'observer.mode',
        'observer.max_counts',
        'observer.velocity_gain',
        'identification.mode',
        'surface',
        'fine_step',
        'rules_file',
        'shape.output',
        'shape.error',
        'shape.error_rate',
    }
)


# Parameters only some laws read (every other one is common to all): a file that sets one for a law
# that ignores it is refused, naming it (a PID gain in a file for vsfuzzy was ignored silently).
_FUZZY = (
    'scaling.error',
    'scaling.error_rate',
    'scaling.output',
    'shape.',
    'surface',
    'fine_step',
    'rules_file',
    'error_rate_source',
)
LAW_PARAMETERS = {
    'pid': ('pid.',),
    'fuzzy_pd': _FUZZY,
    'vsfuzzy': (*_FUZZY, 'scaling.error_integral', 'switching.'),
}


def _matches(name: str, patterns) -> bool:
    return any(name == p or (p.endswith('.') and name.startswith(p)) for p in patterns)


def unused_by_law(law: str, names) -> list[str]:
    """Return the parameters of ``names`` that the law ``law`` never reads (sorted)."""
    specific = [p for patterns in LAW_PARAMETERS.values() for p in patterns]
    own = LAW_PARAMETERS.get(law, ())
    return sorted(n for n in names if _matches(n, specific) and not _matches(n, own))


def default_parameters() -> dict:
    """Return the packaged ``controller.yaml`` as a flat dict (the node's defaults)."""
    return packaged_parameters('vsfuzzy_controller', 'controller.yaml')


def fuzzy_axes(values: Mapping[str, Any]) -> list[AxisFuzzyParams]:
    return [
        AxisFuzzyParams(
            error_scale=values['scaling.error'][i],
            error_rate_scale=values['scaling.error_rate'][i],
            error_integral_scale=values['scaling.error_integral'][i],
            output_gain=values['scaling.output'][i],
            threshold=values['switching.threshold'][i],
            max_steady_state_error=values['switching.max_steady_state_error'][i],
            soft_rate_full=values['switching.soft.rate_full'][i],
            soft_rate_zero=values['switching.soft.rate_zero'][i],
            soft_error_full=values['switching.soft.error_full'][i],
            soft_error_zero=values['switching.soft.error_zero'][i],
        )
        for i in (0, 1)
    ]


def input_guard(values: Mapping[str, Any], model: ScaraModel) -> InputGuard:
    return InputGuard(
        [j.position_limits for j in model.joints],
        model.speed_limits,
        position_margin=values['plausibility.position_margin'],
        speed_factor=values['plausibility.speed_factor'],
    )


def stiffening_settings(values: Mapping[str, Any]) -> StiffeningSettings:
    return StiffeningSettings(*(tuple(values[f'stiffening.{k}']) for k in ('band', 'kp', 'kd')))


def pid_gains(values: Mapping[str, Any]) -> list[AxisPidParams]:
    return [
        AxisPidParams(
            values['pid.kp'][i],
            values['pid.ki'][i],
            values['pid.kd'][i],
            values['pid.tracking_time'][i],
        )
        for i in (0, 1)
    ]


def build_controller(values: Mapping[str, Any], model: ScaraModel, *, surface=None) -> Controller:
    """
    Return a control law from parameter values (validated here).

    ``surface`` reuses prebuilt tables.
    """
    values = validate(SPECS, {**default_parameters(), **values})
    identify = values['identification.mode'] != 'none'
    if identify and values['feedforward.mode'] != 'model':
        raise ParameterError(
            'identification.mode',
            f"'{values['identification.mode']}' identifies the model the feedforward uses: it "
            "needs feedforward.mode: model (it is 'none')",
        )
    if identify and values['observer.mode'] != 'none':
        raise ParameterError(
            'identification.mode',
            f"'{values['identification.mode']}' fits the model to the readings: with "
            f"observer.mode: {values['observer.mode']} the law gets the observer's predictions "
            'from that same model instead, and the estimates would be fitted to themselves',
        )
    law = Stiffened(
        _feedback_law(values, model, surface), stiffening_settings(values), model.torque_limits
    )
    if values['feedforward.mode'] == 'model':
        from .feedforward import ModelFeedforward, WithFeedforward

        ff = ModelFeedforward(
            model,
            values['feedforward.payload'],
            values['feedforward.coulomb_band'],
            values['feedforward.interval'],
        )
        law = WithFeedforward(law, ff, model.torque_limits)
        if identify:
            law.attach_identification(_identification(values, model))
    return law


def build_reading(values: Mapping[str, Any], model: ScaraModel) -> ReadingStage:
    """
    Return the reading stage (resolver semantics, the optional model observer) before the law.

    The observer's model is the feedforward's: the payload ``feedforward.payload``, Coulomb
    friction smoothed over ``feedforward.coulomb_band``.
    """
    values = validate(SPECS, {**default_parameters(), **values})
    observer = None
    if values['observer.mode'] == 'model':
        from scara_model import dynamics_params

        observer = ModelObserver(
            dynamics_params(model, model.payload(values['feedforward.payload'])),
            model.sample_time,
            coulomb_band=values['feedforward.coulomb_band'],
            max_counts=values['observer.max_counts'],
            velocity_gain=values['observer.velocity_gain'],
        )
    return ReadingStage(
        [j.radians_per_count for j in model.joints],
        model.sample_time,
        counter=values['resolver.counter'],
        unbiased=values['resolver.unbiased'],
        observer=observer,
    )


def _identification(values: Mapping[str, Any], model: ScaraModel) -> OnlineIdentification:
    return OnlineIdentification(
        model,
        identification_settings(values),
        model.payload(values['feedforward.payload']),
        values['feedforward.coulomb_band'],
    )


def _feedback_law(values: Mapping[str, Any], model: ScaraModel, surface) -> Controller:
    name = values['controller']
    limits = model.torque_limits
    if name == 'pid':
        return PidController(
            pid_gains(values),
            model.sample_time,
            limits,
            derivative=values['pid.derivative'],
            anti_windup=values['pid.anti_windup'],
        )
    if surface is None:
        try:
            knowledge = load_rule_base(values['rules_file'] or None)
        except RuleBaseError as exc:
            raise ParameterError('rules_file', str(exc)) from exc
        try:
            knowledge = reshape_knowledge(
                knowledge,
                output=values['shape.output'],
                error=values['shape.error'],
                error_rate=values['shape.error_rate'],
            )
        except ValueError as exc:  # a rules_file whose variables are not the paper's five sets
            raise ParameterError(
                'rules_file', f"the shape.* parameters need the paper's sets: {exc}"
            ) from exc
        try:
            surface = make_surface(knowledge, values['surface'], values['fine_step'])
        except ValueError as exc:
            raise ParameterError('fine_step', str(exc)) from exc
    return FuzzyController(
        surface,
        fuzzy_axes(values),
        model.sample_time,
        limits,
        switching=(name == 'vsfuzzy'),
        error_rate_source=values['error_rate_source'],
        switching_mode=values['switching.mode'],
    )
