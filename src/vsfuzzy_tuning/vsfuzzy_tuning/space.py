"""
The search spaces of the laws: what the tuner may change, and how a point becomes parameters.

Per axis: ``fuzzy_pd`` its three scales (Table 1's e, e_dot and output); ``vsfuzzy`` the same
three, the integral's scale, the switching ``threshold`` and ``max_steady_state_error``, and the
switching mode ``crisp`` or ``never`` (the box holds the fuzzy PD the law contains: with ``never``
it is that fuzzy PD, to the bit); ``vsfuzzy_soft`` the same with ``soft`` or ``never`` and its
four breakpoints; ``pid`` kp, ki, kd.  Ranges are log-uniform, around the paper's values (or the
Ziegler-Nichols gains) by one to two decades either way.  With the surface tuned (fuzzy laws),
also the output singletons NS / PS and the inner breakpoints of E and DE.  With the model's
feedforward, also the band over which its Coulomb friction is smoothed
(``feedforward.coulomb_band``, 2 mrad/s to 0.5 rad/s: the square at 200 mm/s tracks 0.0228
mm^2 s with 0.01 rad/s, 0.0253 with the default 0.05).  With online identification, also its
filter's bandwidth (0.5-20 Hz) and forgetting factor (0.99-0.99995): how fast the estimates
follow the data against how much they wander with its noise on a model that is right (the
hexagon at 400 mm/s, nominal, with a PID tuned for the exact feedforward: 0.0012 mm^2 s with
8 Hz and 0.998, 0.00065 with 2 Hz and 0.9995, 0.00029 identifying nothing).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from scara_model import ScaraModel

__all__ = [
    'LAWS',
    'Dimension',
    'search_space',
    'base_controller',
    'controller_values',
    'point_of',
]

LAWS = ('vsfuzzy', 'vsfuzzy_soft', 'fuzzy_pd', 'pid')


@dataclass(frozen=True)
class Dimension:
    """
    One tuned value: ``param`` (a controller parameter) at ``axis``.

    A number in [lo, hi], or one of ``choices`` (a string parameter).  ``axis`` -1: a scalar
    parameter shared by both axes.
    """

    param: str
    axis: int
    lo: float = 0.0
    hi: float = 0.0
    log: bool = True
    choices: tuple[str, ...] = ()

    @property
    def name(self) -> str:
        return self.param if self.axis < 0 else f'{self.param}[{self.axis}]'

    def suggest(self, trial) -> float | str:
        """Return the trial's value of this dimension (Optuna's suggest_*)."""
        if self.choices:
            return trial.suggest_categorical(self.name, self.choices)
        return trial.suggest_float(self.name, self.lo, self.hi, log=self.log)

    def clip(self, value):
        """Return ``value`` moved into the dimension (a choice it lacks: the first choice)."""
        if self.choices:
            return value if value in self.choices else self.choices[0]
        return min(max(float(value), self.lo), self.hi)


SURFACE_DIMS = (
    Dimension('shape.output', -1, 0.1, 0.9, log=False),
    Dimension('shape.error', -1, 0.1, 0.9, log=False),
    Dimension('shape.error_rate', -1, 0.1, 0.9, log=False),
)
NEVER = 'never'


def search_space(
    law: str,
    model: ScaraModel,
    *,
    tune_surface: bool = False,
    feedforward: bool = False,
    identification: bool = False,
) -> list[Dimension]:
    """Return the dimensions of a law (see the module docstring)."""
    if law not in LAWS:
        raise ValueError(f"law must be one of {', '.join(LAWS)}, got '{law}'")
    if tune_surface and law == 'pid':
        raise ValueError('--tune-surface tunes a fuzzy surface: not for the pid law')
    dims = list(SURFACE_DIMS) if tune_surface else []
    if feedforward:
        dims.append(Dimension('feedforward.coulomb_band', -1, 0.002, 0.5))
    if identification:
        if not feedforward:
            raise ValueError('identification tunes the model the feedforward uses: needs it')
        dims += [
            Dimension('identification.filter_bandwidth', -1, 0.5, 20.0),
            Dimension('identification.forgetting', -1, 0.99, 0.99995, log=False),
        ]
    if law == 'vsfuzzy':
        dims.append(Dimension('switching.mode', -1, choices=('crisp', NEVER)))
    elif law == 'vsfuzzy_soft':
        dims.append(Dimension('switching.mode', -1, choices=('soft', NEVER)))
    for j in (0, 1):
        limit = model.torque_limits[j]
        scales = [
            Dimension('scaling.error', j, 0.003, 1.0),
            Dimension('scaling.error_rate', j, 0.05, 40.0),
            Dimension('scaling.output', j, 0.2 * limit, limit),
        ]
        if law == 'pid':
            dims += [
                Dimension('pid.kp', j, 1.0, 1e5),
                Dimension('pid.ki', j, 0.1, 1e5),
                Dimension('pid.kd', j, 0.01, 1e3),
            ]
        elif law == 'fuzzy_pd':
            dims += scales
        elif law == 'vsfuzzy':
            dims += scales + [
                Dimension('scaling.error_integral', j, 1e-6, 1e-2),
                Dimension('switching.threshold', j, 3e-6, 3e-4),
                Dimension('switching.max_steady_state_error', j, 5e-4, 0.05),
            ]
        else:
            dims += scales + [
                Dimension('scaling.error_integral', j, 1e-6, 1e-2),
                Dimension('switching.soft.rate_full', j, 3e-6, 1e-4),
                Dimension('switching.soft.rate_zero', j, 3e-5, 3e-3),
                Dimension('switching.soft.error_full', j, 2e-4, 0.01),
                Dimension('switching.soft.error_zero', j, 5e-4, 0.05),
            ]
    return dims


def base_controller(law: str) -> dict[str, Any]:
    """Return the parameters that make the controller this law (everything else defaults)."""
    return {
        'controller': 'vsfuzzy' if law.startswith('vsfuzzy') else law,
        **({'switching.mode': 'soft'} if law == 'vsfuzzy_soft' else {}),
    }


def controller_values(law: str, dims: list[Dimension], x: dict[str, Any]) -> dict[str, Any]:
    """Return the controller parameters at a point of the search space (defaults elsewhere)."""
    from vsfuzzy_controller.settings import default_parameters

    defaults = default_parameters()
    values = base_controller(law)
    for d in dims:
        if d.choices:
            values[d.param] = str(x[d.name])
        elif d.axis < 0:
            values[d.param] = float(x[d.name])
        else:
            values.setdefault(d.param, list(defaults[d.param]))[d.axis] = float(x[d.name])
    if law == 'vsfuzzy_soft':
        for j in (0, 1):  # each "full" below its "zero"
            for kind in ('rate', 'error'):
                full, zero = f'switching.soft.{kind}_full', f'switching.soft.{kind}_zero'
                values[full][j] = min(values[full][j], 0.9 * values[zero][j])
    return values


def point_of(law: str, dims: list[Dimension], values: dict[str, Any]) -> dict[str, Any]:
    """
    Return the point of ``law``'s space nearest to controller parameters (a warm start).

    What ``values`` lacks is the default; every value is clipped into its range.  Parameters of a
    fuzzy PD (``controller: fuzzy_pd``) given to a variable-structure law: switching ``never``,
    so the point is that fuzzy PD.
    """
    from vsfuzzy_controller.settings import default_parameters

    defaults = {**default_parameters(), **base_controller(law)}
    merged = {**defaults, **{k: v for k, v in values.items() if k != 'controller'}}
    never = values.get('controller') == 'fuzzy_pd' and law.startswith('vsfuzzy')
    x: dict[str, Any] = {}
    for d in dims:
        if d.choices:
            x[d.name] = NEVER if never else d.clip(merged.get(d.param, d.choices[0]))
        else:
            value = merged[d.param] if d.axis < 0 else merged[d.param][d.axis]
            x[d.name] = d.clip(value)
    return x
