"""
Tracking against the exact floor, the model right and wrong (``scripts/bench --only tracking``).

For every case — a path (the training square 200 mm/s and hexagon 400 mm/s, the held-out
triangle 400 mm/s and octagon 400 mm/s) on a plant (nominal; the paper's 3.76 kg payload the
model is not told of; the plant's Coulomb friction x1.3 and viscous x0.7, and x0.7 / x1.3, the
model nominal) — and every shipped tuned law with feedforward (``LAW-feedforward``), in-process:
the true ISE (from the true position) and the measured ISE (from the position the controller
used) beside the exact floor of the reading, and their ratio; with the model wrong the path runs
``laps`` times and the last lap is given on its own (what online identification is for).

Each controller option (:data:`OPTIONS`: a name and the parameter overrides it sets, one
parameter's values one at a time and their combinations) runs over the tuned file; an option
naming a parameter the controller does not know is skipped and said so.  The rows are data
(:func:`tracking_rows`), printed by :func:`print_rows`.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
import math
from typing import Any, Callable

from scara_model import ScaraModel
from vsfuzzy_analysis.metrics import compute_metrics
from vsfuzzy_scenarios.in_process import run_in_process
from vsfuzzy_scenarios.scenario import Scenario, ScenarioError, tuned_params_file

__all__ = ['CASES', 'OPTIONS', 'PLANTS', 'LAWS', 'TrackingRow', 'tracking_rows', 'print_rows']

# (label, scenario, planner overrides, training?)
PATHS = (
    ('square 200', 'square_200', {}, True),
    ('hexagon 400', 'hexagon_400', {}, True),
    ('triangle 400', 'triangle_400', {}, False),
    ('octagon 400', 'hexagon_400', {'path': 'polygon', 'sides': 8, 'circumradius': 0.1}, False),
)
# (label, sim overrides, whether the model is wrong: then the path runs several laps)
PLANTS = (
    ('nominal', {}, False),
    ('payload 3.76 kg not in the model', {'payload_mass': 3.76, 'payload_inertia': 0.012}, True),
    (
        'Coulomb x1.3, viscous x0.7',
        {'friction_scale.coulomb': 1.3, 'friction_scale.viscous': 0.7},
        True,
    ),
    (
        'Coulomb x0.7, viscous x1.3',
        {'friction_scale.coulomb': 0.7, 'friction_scale.viscous': 1.3},
        True,
    ),
)
CASES = [(p, q) for p in PATHS for q in PLANTS]
LAWS = ('fuzzy_pd', 'vsfuzzy', 'vsfuzzy_soft', 'pid')
# The controller options compared on and off: (name, parameter overrides).  Parameters of later
# streams are listed before they exist: the bench skips them, saying so, until the controller has
# them.  Add a row to compare another option or combination.
SINGLE = (
    ('resolver.unbiased', (False, True)),
    ('feedforward.interval', ('mean', 'mid_sample')),
    ('observer', ('none', 'model')),
    ('identification', ('none', 'payload', 'payload_friction')),
)
OPTIONS: tuple[tuple[str, dict[str, Any]], ...] = tuple(
    (f'{p}={v}', {p: v}) for p, values in SINGLE for v in values
) + (
    (
        'unbiased + mean interval + identification',
        {
            'resolver.unbiased': True,
            'feedforward.interval': 'mean',
            'identification': 'payload_friction',
        },
    ),
)


@dataclass
class TrackingRow:
    """One run: a case, a law, an option (None: the tuned file as shipped) and its figures."""

    path: str
    plant: str
    training: bool
    law: str
    option: str  # 'as shipped' or 'PARAMETER=VALUE'
    ise_true: float
    ise_measured: float
    floor: float  # on whole counts: the true ISE's scale
    measured_floor: float | None = None  # on the grid of the controller's reading (None: none)
    laps: int = 1
    last_lap: dict[str, float] = field(default_factory=dict)  # true, measured, floor (laps > 1)
    # the model estimates at the end of each lap (runs that identify), and the plant's truth
    estimates: list[dict[str, float]] = field(default_factory=list)
    truth: dict[str, float] = field(default_factory=dict)
    error: str = ''  # why the run could not be made (the other fields NaN)

    @property
    def ratio(self) -> float:
        return self.ise_true / self.floor if self.floor else math.nan


def known_options(options=OPTIONS) -> tuple[list[tuple[str, dict]], list[str]]:
    """Return (the options the controller knows, a line for each it does not: why)."""
    from vsfuzzy_controller.settings import SPECS

    names = {spec.name for spec in SPECS}
    known, skipped = [], []
    for label, override in options:
        unknown = [p for p in override if p not in names]
        if unknown:
            skipped.append(f'{label} (no parameter {", ".join(unknown)})')
        else:
            known.append((label, dict(override)))
    return known, skipped


def _scenario(path, plant, law: str, laps: int) -> Scenario:
    label, name, planner, _ = path
    s = Scenario.load(name)
    s.planner.update(planner)
    if laps > 1:
        s.planner['repeat'] = laps
    s.sim.update(plant[1])
    s = s.with_controller_params(tuned_params_file(f'{law}-feedforward'))
    s.controller['feedforward.mode'] = 'model'
    s.controller['feedforward.payload'] = 'none'  # the model's payload: none in every case
    s.name = f'{label}, {plant[0]}'
    return s


def _run(scenario: Scenario, model: ScaraModel, row: TrackingRow) -> TrackingRow:
    try:
        run = run_in_process(scenario, model)
        m = compute_metrics(run, model)
    except (ScenarioError, ValueError) as exc:
        row.error = str(exc)
        return row
    row.estimates = [lap.estimates for lap in m.laps if lap.estimates]
    row.truth = {k: v for k, v in run.truth.items() if row.estimates and k in row.estimates[-1]}
    row.ise_true, row.ise_measured, row.floor = m.ise_true_mm2s, m.ise_measured_mm2s, m.floor_mm2s
    row.measured_floor = m.measured_floor_mm2s
    if row.laps > 1 and m.laps:
        last = m.laps[-1]
        row.last_lap = {
            'true': last.ise_true_mm2s,
            'measured': last.ise_measured_mm2s,
            'floor': last.floor_mm2s,
        }
    return row


def tracking_rows(
    model: ScaraModel,
    *,
    cases=CASES,
    laws=LAWS,
    options=OPTIONS,
    laps: int = 2,
    progress: Callable[[str], None] | None = None,
) -> tuple[list[TrackingRow], list[str]]:
    """Return every run's row and the options skipped (the controller lacks a parameter)."""
    known, skipped = known_options(options)
    variants = [('as shipped', {})] + known
    rows = []
    for path, plant in cases:
        n = laps if plant[2] else 1
        for law in laws:
            try:
                base = _scenario(path, plant, law, n)
            except ScenarioError as exc:
                rows.append(_failed(path, plant, law, 'as shipped', n, str(exc)))
                continue
            for option, override in variants:
                if progress:
                    progress(f'{base.name}, {law}, {option}')
                s = copy.deepcopy(base)
                s.controller.update(override)
                row = _failed(path, plant, law, option, n, '')
                rows.append(_run(s, model, row))
    return rows, skipped


def _failed(path, plant, law, option, laps, error) -> TrackingRow:
    nan = math.nan
    row = TrackingRow(path[0], plant[0], path[3], law, option, nan, nan, nan, nan, laps)
    row.error = error
    return row


def print_rows(rows: list[TrackingRow], skipped: list[str], out=print) -> None:
    """Print the rows grouped by case, each law's options beneath it."""
    for line in skipped:
        out(f'  skipped option {line}: the controller does not know it (rows once it does)')
    case = None
    for r in rows:
        if (r.path, r.plant) != case:
            case = (r.path, r.plant)
            kind = 'training' if r.training else 'held out'
            out(f'\n  {r.path} ({kind}), {r.plant}' + (f', {r.laps} laps' if r.laps > 1 else ''))
            out(
                f'    {"law":13s} {"option":44s} {"true ISE":>9s} {"floor":>8s} {"x floor":>7s} '
                f'{"measured":>9s} {"its floor":>9s}'
                + ('   last lap: true ISE, x its floor' if r.laps > 1 else '')
            )
        if r.error:
            out(f'    {r.law:13s} {r.option:44s} not run: {r.error}')
            continue
        bound = f'{r.measured_floor:9.5f}' if r.measured_floor is not None else f'{"none":>9s}'
        line = (
            f'    {r.law:13s} {r.option:44s} {r.ise_true:9.5f} {r.floor:8.5f} {r.ratio:7.2f} '
            f'{r.ise_measured:9.5f} {bound}'
        )
        if r.last_lap:
            lap = r.last_lap
            line += f'   {lap["true"]:9.5f}, {lap["true"] / lap["floor"]:6.2f}x'
        out(line)
        for i, estimates in enumerate(r.estimates):
            out(
                f'      estimates at the end of lap {i + 1}: '
                + ', '.join(
                    f'{k} {v:.4g}' + (f' (truth {r.truth[k]:.4g})' if k in r.truth else '')
                    for k, v in estimates.items()
                )
            )
