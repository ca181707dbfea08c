"""
The tuner's report, and the measures it and the comparison of laws share.

Convergence (or the Pareto front), parameter importances, the objective's noise, the training
table (every part per scenario) and a held-out table (never tuned on), each case checked against
the budget and flagged where it is exceeded.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from scara_model import load_model
from vsfuzzy_analysis.report import write_report

from .objective import Case, Evaluator, HELD_OUT, IMPACT, scenario_for, Settings, term
from .space import base_controller, controller_values
from .trials import pareto_front

__all__ = [
    'evaluate_configuration',
    'measure_table',
    'objective_noise',
    'write_tune_report',
]


def evaluate_configuration(
    controller: dict,
    cases=HELD_OUT,
    *,
    feedforward: str = 'none',
    evaluator: Evaluator | None = None,
    unknown_payload: bool = True,
) -> list[dict]:
    """
    Return each case's measures on the nominal plant, as rows (the budget's flags included).

    With feedforward, the payload cases run with the payload in the model and, with
    ``unknown_payload``, also with it not in the model (the arm's payload unknown to the law).
    """
    evaluator = evaluator or Evaluator(Settings(training=()))
    model = evaluator.model
    budget = np.asarray(evaluator.settings.torque_rate_budget)
    sat_budget = evaluator.settings.saturation_budget
    switch_budget = evaluator.settings.switch_budget
    rows = []
    for name, payload in cases:
        scenario = scenario_for(name, payload)
        variants = [(Case.make(scenario, model), '')]
        if feedforward == 'model' and unknown_payload and variants[0][0].model_payload != 'none':
            variants.append((Case.make(scenario, model, 'none'), ', payload not in the model'))
        for case, tag in variants:
            # The impact once round: the push is in the first lap, a study's second would miss it.
            laps = 1 if (name, payload) == IMPACT else None
            m = evaluator.run(case, controller, feedforward=feedforward, laps=laps)
            over = [
                f'{what} {j}'
                for what, values, limit in (
                    ('rate', m.torque_rate, budget),
                    ('hold rate', m.hold_torque_rate, budget),
                    ('switches', m.hold_switches_per_s, (switch_budget, switch_budget)),
                    ('saturation', m.saturation, (sat_budget, sat_budget)),
                )
                for j, (v, lim) in enumerate(zip(values, limit))
                if v > lim
            ]
            rows.append(
                {
                    'case': case.name + tag,
                    'term': term(m, evaluator.settings.steady_weight)[0],
                    **m.as_dict(),
                    'over_budget': over,
                }
            )
    return rows


def measure_table(rows: list[dict], baseline: list[dict] | None = None) -> list[list[str]]:
    """Return a table of measure rows (with a baseline: its ISE beside)."""
    head = ['case']
    if baseline is not None:
        head.append('ISE default [mm^2 s]')
    head += [
        'ISE [mm^2 s]',
        'exact floor',
        'x floor',
        'measured ISE',
        'its floor',
        'hold error [counts]',
        'torque-rate RMS of tau - tau_path [N m]',
        'hold torque-rate RMS [N m]',
        'PD<->PID per s of hold',
        'budget',
    ]
    out = [head]
    default = {b['case']: b['ise'] for b in baseline or []}
    for r in rows:
        line = [r['case']]
        if baseline is not None:  # a variant ('..., payload not in the model'): its case's
            line.append(f'{default.get(r["case"].split(",")[0], math.nan):.4g}')
        line += [
            f'{r["ise"]:.4g}',
            f'{r["floor"]:.4g}',
            f'{r["ise"] / r["floor"]:.3g}',
            f'{r["ise_measured"]:.4g}',
            _maybe(r['measured_floor']),
            ' / '.join(f'{x:.2f}' for x in r['hold_error_counts']),
            ' / '.join(f'{x:.3g}' for x in r['torque_rate']),
            ' / '.join(f'{x:.3g}' for x in r['hold_torque_rate']),
            ' / '.join(f'{x:.2g}' for x in r['hold_switches_per_s']),
            'EXCEEDED: ' + ', '.join(r['over_budget']) if r['over_budget'] else 'within',
        ]
        out.append(line)
    return out


def _maybe(value: float | None) -> str:
    return '—' if value is None else f'{value:.4g}'


def objective_noise(
    evaluator: Evaluator,
    law: str,
    dims,
    point: dict,
    *,
    draws: int = 10,
    spread: float = 0.01,
    seed: int = 0,
) -> list[float]:
    """
    Return the objective at ``draws`` perturbations of a point (each number x U(1 -+ spread)).

    Its spread is the objective's noise: a difference between laws smaller than it is a tie.
    """
    rng = np.random.default_rng(seed)
    values = []
    for _ in range(draws):
        x = {
            d.name: point[d.name]
            if d.choices
            else d.clip(point[d.name] * (1.0 + rng.uniform(-spread, spread)))
            for d in dims
        }
        values.append(evaluator.score(controller_values(law, dims, x)).objective)
    return values


def _plots(study, out: Path, pareto: bool) -> list[Path]:
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import optuna

    trials = [
        t for t in study.get_trials(deepcopy=False) if t.state == optuna.trial.TrialState.COMPLETE
    ]
    feasible = np.array(
        [all(c <= 0 for c in t.user_attrs.get('constraints', [1])) for t in trials]
    )
    values = np.array([t.values[0] for t in trials])
    fig, ax = plt.subplots(figsize=(8, 4))
    if pareto:
        rates = np.array([t.values[1] for t in trials])
        ax.scatter(rates[feasible], values[feasible], s=8, label='trial')
        front = pareto_front(study)
        ax.plot(
            [t.values[1] for t in front],
            [t.values[0] for t in front],
            'o-',
            c='C3',
            ms=4,
            label='Pareto front',
        )
        ax.axvline(1.0, c='#888', ls=':', label='the budget')
        ax.set_xlabel('torque-rate RMS of tau - tau_path, worst joint / its budget')
        ax.set_xscale('log')
        ax.set_title('objective against torque rate')
        name = 'front.png'
    else:
        best = np.minimum.accumulate(np.where(feasible, values, np.inf))
        numbers = np.array([t.number for t in trials])
        ax.scatter(numbers[feasible], values[feasible], s=8, label='feasible trial')
        ax.scatter(numbers[~feasible], values[~feasible], s=8, c='#bbb', label='beyond the budget')
        ax.plot(numbers, best, c='C3', label='best feasible')
        ax.set_xlabel('trial')
        ax.set_title('convergence')
        name = 'convergence.png'
    ax.set_yscale('log')
    ax.set_ylabel('objective (sum of ISE / floor + hold counts)')
    ax.legend()
    paths = [out / name]
    fig.tight_layout()
    fig.savefig(paths[0], dpi=110)
    plt.close(fig)
    try:
        imp = {} if pareto else optuna.importance.get_param_importances(study)
    except (RuntimeError, ValueError):
        imp = {}
    if imp:
        fig, ax = plt.subplots(figsize=(8, 0.3 * len(imp) + 1))
        names = list(imp)[::-1]
        ax.barh(names, [imp[n] for n in names])
        ax.set_xlabel('importance (fANOVA)')
        ax.set_title('parameter importances')
        fig.tight_layout()
        paths.append(out / 'importances.png')
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)
    return paths


def write_tune_report(study, settings: Settings, best, dims, out: Path, wall: float) -> Path:
    """Write the report of a finished study into ``out``; return its HTML file."""
    tuned = controller_values(settings.law, dims, best.params)
    default = base_controller(settings.law)
    evaluator = Evaluator(settings, load_model())
    ff = settings.feedforward
    noise = objective_noise(evaluator, settings.law, dims, best.params)
    rows_train = measure_table(
        evaluate_configuration(tuned, settings.training, feedforward=ff, evaluator=evaluator),
        evaluate_configuration(default, settings.training, evaluator=evaluator),
    )
    rows_held = measure_table(
        evaluate_configuration(tuned, HELD_OUT, feedforward=ff, evaluator=evaluator),
        evaluate_configuration(default, HELD_OUT, evaluator=evaluator),
    )
    params = [['parameter', 'tuned value']] + [
        [d.name, str(best.params[d.name]) if d.choices else f'{best.params[d.name]:.6g}']
        for d in dims
    ]
    intro = (
        f'{settings.law}{" with the model feedforward" if ff == "model" else ""}: '
        f'{settings.trials} trials, {settings.jobs} worker(s), seed {settings.seed}, sampler '
        f'{settings.sampler}, {wall:.0f} s; best trial {best.number}, objective '
        f'{best.values[0]:.5g} (sum over the training scenarios of ISE / exact floor plus '
        f'{settings.steady_weight} x the mean hold error in counts beyond one, worst of friction '
        'x0.7, x1, x1.3'
        + (
            f'; each run {settings.laps} laps, the last scored, the payload unknown to the '
            f'model, identification {settings.identification}'
            if settings.laps > 1
            else ''
        )
        + ').  Its noise: re-evaluated at 10 points within +-1 % of the best '
        f'parameters, {np.mean(noise):.5g} +- {np.std(noise):.2g} (range {min(noise):.5g} .. '
        f'{max(noise):.5g}).  Budget on every run and joint: torque-rate RMS of tau - tau_path '
        f'<= {list(settings.torque_rate_budget)} N m over the run and over the hold, at most '
        f'{settings.switch_budget:g} PD <-> PID changes per second of hold, saturation '
        f'<= {settings.saturation_budget:.0%} of samples'
        + ('; Pareto: the torque rate is the second objective.' if settings.pareto else '.')
    )
    (out / 'noise.json').write_text(json.dumps({'objective': best.values[0], 'perturbed': noise}))
    paths = write_report(
        out,
        f'Tuning {settings.law}' + (' with feedforward' if ff == 'model' else ''),
        [
            (
                'Pareto front' if settings.pareto else 'Convergence and importances',
                '',
                [],
                _plots(study, out, settings.pareto),
            ),
            ('Tuned parameters', '', params, []),
            ('Training set (what the tuner saw), nominal plant', '', rows_train, []),
            ('Held-out cases (never tuned on), nominal plant', '', rows_held, []),
        ],
        [],
        intro,
    )
    return paths['html']
