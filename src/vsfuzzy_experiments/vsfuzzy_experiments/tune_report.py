"""
The tuner's report.

Convergence, parameter importances, the training table and a held-out table (never tuned on), the
tuned law beside its default configuration.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scara_model import load_model

from .experiment import run_in_process
from .metrics import compute_metrics
from .report import write_report
from .tuner import base_controller, controller_values, HELD_OUT, scenario_for, TRAINING

__all__ = ['write_tune_report', 'evaluate_configuration']


def evaluate_configuration(controller: dict, cases=HELD_OUT, model=None) -> list[dict]:
    """ISE, final error [counts] and torque-rate RMS of one configuration on each case."""
    model = model or load_model()
    counts = np.array([j.radians_per_count for j in model.joints])
    rows = []
    for name, payload in cases:
        s = scenario_for(name, payload)
        s.controller = {**s.controller, **controller}
        run = run_in_process(s, model)
        m = compute_metrics(run, model)
        d = np.diff(run.torque, axis=0)
        rows.append(
            {
                'case': s.name,
                'ise': m.ise_mm2s,
                'final_counts': (np.abs(run.theta_ref[-1] - run.theta_true[-1]) / counts).tolist(),
                'torque_rate': np.sqrt(np.mean(d * d, axis=0)).tolist(),
            }
        )
    return rows


def _table(default: list[dict], tuned: list[dict]) -> list[list[str]]:
    rows = [
        [
            'case',
            'ISE default [mm^2 s]',
            'ISE tuned',
            'final error tuned [counts]',
            'torque-rate RMS tuned [N m]',
        ]
    ]
    for d, t in zip(default, tuned):
        rows.append(
            [
                t['case'],
                f'{d["ise"]:.4g}',
                f'{t["ise"]:.4g}',
                ' / '.join(f'{x:.2f}' for x in t['final_counts']),
                ' / '.join(f'{x:.3g}' for x in t['torque_rate']),
            ]
        )
    return rows


def _plots(study, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import optuna

    trials = [
        t for t in study.get_trials(deepcopy=False) if t.state == optuna.trial.TrialState.COMPLETE
    ]
    feasible = [all(c <= 0 for c in t.user_attrs.get('constraints', [1])) for t in trials]
    values = np.array([t.value for t in trials])
    best = np.minimum.accumulate(np.where(feasible, values, np.inf))
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.scatter(
        [t.number for t, f in zip(trials, feasible) if f],
        values[np.array(feasible, bool)],
        s=8,
        label='feasible trial',
    )
    ax.scatter(
        [t.number for t, f in zip(trials, feasible) if not f],
        values[~np.array(feasible, bool)],
        s=8,
        c='#bbb',
        label='beyond the budget',
    )
    ax.plot([t.number for t in trials], best, c='C3', label='best feasible')
    ax.set_yscale('log')
    ax.set_xlabel('trial')
    ax.set_ylabel('objective')
    ax.legend()
    ax.set_title('convergence')
    paths = [out / 'convergence.png']
    fig.tight_layout()
    fig.savefig(paths[0], dpi=110)
    plt.close(fig)
    try:
        imp = optuna.importance.get_param_importances(study)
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


def write_tune_report(study, settings, best, dims, out: Path, wall: float) -> Path:
    tuned = controller_values(settings.law, dims, best.params)
    default = base_controller(settings.law)
    training = [(n, p) for n, p in TRAINING]
    rows_train = _table(
        evaluate_configuration(default, training), evaluate_configuration(tuned, training)
    )
    rows_held = _table(evaluate_configuration(default), evaluate_configuration(tuned))
    params = [['parameter', 'tuned value']] + [
        [d.name, f'{best.params[d.name]:.6g}'] for d in dims
    ]
    intro = (
        f'{settings.law}: {settings.trials} trials, {settings.jobs} worker(s), seed '
        f'{settings.seed}, sampler '
        f'{settings.sampler}, {wall:.0f} s; best trial {best.number}, objective {best.value:.5g} '
        '(sum over '
        'the training scenarios of ISE / ISE of the paper-scaled vsfuzzy, worst of friction '
        'x0.7, x1, x1.3, '
        f'plus {settings.steady_weight} x the final error in counts).  Budget on every training '
        'run and '
        f'axis: torque-rate RMS <= {list(settings.torque_rate_budget)} N m, saturation <= '
        f'{settings.saturation_budget:.0%} of samples.'
    )
    paths = write_report(
        out,
        f'Tuning {settings.law}',
        [
            ('Convergence and importances', '', [], _plots(study, out)),
            ('Tuned parameters', '', params, []),
            ('Training set (what the tuner saw), nominal plant', '', rows_train, []),
            ('Held-out cases (never tuned on), nominal plant', '', rows_held, []),
        ],
        [],
        intro,
    )
    return paths['html']
