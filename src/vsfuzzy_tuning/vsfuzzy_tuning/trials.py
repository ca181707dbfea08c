"""
A study's trials as the tuner reads them: the feasible ones, the best, the Pareto front.

Feasible: complete and within every constraint the trial recorded (``constraints`` user
attribute, <= 0 each).
"""

from __future__ import annotations

import math

__all__ = ['feasible_trials', 'best_feasible', 'pareto_front']


def feasible_trials(study) -> list:
    import optuna

    return [
        t
        for t in study.get_trials(deepcopy=False)
        if t.state == optuna.trial.TrialState.COMPLETE
        and all(c <= 0.0 for c in t.user_attrs.get('constraints', [1.0]))
    ]


def best_feasible(study):
    """
    Return the best trial within the budget, or None.

    A Pareto study: the best objective at a torque-rate ratio of at most 1 (within the budget).
    """
    done = [t for t in feasible_trials(study) if len(t.values) == 1 or t.values[1] <= 1.0]
    return min(done, key=lambda t: t.values[0]) if done else None


def pareto_front(study) -> list:
    """Return the feasible trials no other feasible trial dominates, by torque-rate ratio."""
    done = sorted(feasible_trials(study), key=lambda t: (t.values[-1], t.values[0]))
    front, best = [], math.inf
    for t in done:
        if t.values[0] < best:
            front.append(t)
            best = t.values[0]
    return front
