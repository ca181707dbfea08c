"""The fair tuner: reproducible studies, the budget as a constraint, resume, shared storage, and the
shipped tuned configurations."""

from pathlib import Path

import pytest

from scara_model import load_model
from vsfuzzy_experiments.tuner import (
    TuneSettings,
    best_feasible,
    controller_values,
    make_study,
    run_workers,
    search_space,
    worker_main,
)

MODEL = load_model()
FAST = (('square_400', None),)          # one short scenario keeps these tests quick


def settings(**kw):
    base = dict(law='vsfuzzy', trials=4, jobs=1, seed=3, robust=False, training=FAST)
    return TuneSettings(**{**base, **kw})


def trials_of(study):
    return [(t.number, t.params, t.value) for t in study.get_trials() if t.value is not None]


def test_a_seeded_single_worker_study_is_reproducible(tmp_path):
    s = settings()
    for k in (0, 1):
        worker_main(s, str(tmp_path / f'{k}.journal'), 'study', 0)
    a = trials_of(make_study(s, str(tmp_path / '0.journal'), 'study'))
    b = trials_of(make_study(s, str(tmp_path / '1.journal'), 'study'))
    assert len(a) == 4 and a == b


def test_a_trial_beyond_the_budget_is_infeasible_never_the_best(tmp_path):
    s = settings(torque_rate_budget=(1e-6, 1e-6), trials=3)
    worker_main(s, str(tmp_path / 's.journal'), 'study', 0)
    study = make_study(s, str(tmp_path / 's.journal'), 'study')
    assert all(max(t.user_attrs['constraints']) > 0 for t in study.trials)
    assert best_feasible(study) is None


def test_an_interrupted_study_resumes_with_its_trials(tmp_path):
    path = str(tmp_path / 's.journal')
    worker_main(settings(trials=2), path, 'study', 0)
    first = trials_of(make_study(settings(), path, 'study'))
    worker_main(settings(trials=4), path, 'study', 0)          # the same command, more trials
    again = trials_of(make_study(settings(), path, 'study'))
    assert len(first) == 2 and len(again) == 4 and again[:2] == first


def test_two_workers_on_one_storage_share_the_study(tmp_path):
    s = settings(trials=6, jobs=2)
    run_workers(s, str(tmp_path / 's.journal'), 'study')
    numbers = [n for n, _, _ in trials_of(make_study(s, str(tmp_path / 's.journal'), 'study'))]
    assert len(numbers) == len(set(numbers)) and 6 <= len(numbers) <= 7
    assert sorted(numbers) == list(range(len(numbers)))       # nothing lost, nothing twice


@pytest.mark.parametrize('law', ['vsfuzzy', 'vsfuzzy_soft', 'fuzzy_pd', 'pid'])
def test_every_point_of_a_search_space_is_a_valid_controller(law):
    from vsfuzzy_controller.settings import build_controller
    dims = search_space(law, MODEL)
    for corner in ('lo', 'hi'):
        values = controller_values(law, dims, {d.name: getattr(d, corner) for d in dims})
        build_controller(values, MODEL)                       # validated: raises on a bad value
