"""
What the tuner scores and budgets.

The nested search spaces, warm starts, Pareto fronts and the comparison of the tuned laws too.
"""

from pathlib import Path

import numpy as np
import pytest
from scara_model import load_model
from vsfuzzy_params import load_parameter_file
from vsfuzzy_tuning.objective import Evaluator, HELD_OUT, Settings
from vsfuzzy_tuning.space import controller_values, point_of, search_space
from vsfuzzy_tuning.tuner import make_study, TuneSettings, worker_main

MODEL = load_model()
FAST = (('square_400', None),)
TUNED = Path(__file__).resolve().parents[2] / 'vsfuzzy_controller' / 'config' / 'tuned'


def settings(**kw):
    base = {
        'law': 'fuzzy_pd',
        'trials': 3,
        'jobs': 1,
        'seed': 3,
        'robust': False,
        'training': FAST,
    }
    return TuneSettings(**{**base, **kw})


def test_the_objective_is_the_ise_in_exact_floors_plus_counts_beyond_one():
    ev = Evaluator(Settings(training=FAST, robust=False))
    scales = {'controller': 'fuzzy_pd', 'scaling.error': [0.02, 0.05]}
    score = ev.score(scales)
    d = score.details['square_400']
    assert d['ise_over_floor'] == pytest.approx(d['ise'] / d['floor'])
    # The exact floor of the reading on whole counts (the floor counter's; the old figure, half a
    # count on each joint through J, was 0.00571: q^2 / 4 where a rounding has q^2 / 12, and
    # joint by joint where a neighbouring count can be nearer).
    assert d['floor'] == pytest.approx(0.00180, rel=0.01)
    # The controller reads the middle of the count (resolver.unbiased, the default): its measured
    # ISE is bounded by the floor of that grid, not of whole counts.
    assert d['measured_floor'] == pytest.approx(0.00141, rel=0.01)
    assert d['ise_measured'] >= d['measured_floor']
    expected = sum(max(0.0, c - 1.0) for c in d['hold_error_counts'])
    assert d['steady_counts'] == pytest.approx(expected)
    assert score.objective == pytest.approx(d['ise_over_floor'] + 1.0 * expected)


def test_the_budget_measures_what_the_law_adds_not_what_the_path_needs():
    """
    The model's feedforward alone (the feedback scaled to nothing) adds almost nothing.

    The 400 mm/s hexagon with 3.76 kg: tau_path itself has a torque-rate RMS of 4.2 / 1.08 N m.
    """
    ev = Evaluator(
        Settings(training=(('hexagon_400', 'paper'),), robust=False, feedforward='model')
    )
    quiet = {
        'controller': 'pid',
        'pid.kp': [1e-9, 1e-9],
        'pid.ki': [0.0, 0.0],
        'pid.kd': [0.0, 0.0],
    }
    case = ev.cases[0]
    m = ev.run(case, quiet)
    raw = np.sqrt(np.mean(np.diff(case.tau_path, axis=0) ** 2, axis=0))
    print(f'feedforward alone: tau_path rate RMS {raw}, tau - tau_path {m.torque_rate}')
    assert raw[1] > 1.0  # the path itself is over the 1 N m budget of the upper joint
    assert np.all(np.asarray(m.torque_rate) < 0.05 * raw)


def test_the_variable_structure_box_holds_the_fuzzy_pd_it_contains():
    ev = Evaluator(Settings(training=FAST, robust=False))
    fpd = {'controller': 'fuzzy_pd', 'scaling.error': [0.03, 0.04], 'scaling.output': [90.0, 7.0]}
    for law in ('vsfuzzy', 'vsfuzzy_soft'):
        dims = search_space(law, MODEL)
        point = point_of(law, dims, fpd)
        assert point['switching.mode'] == 'never'
        values = controller_values(law, dims, point)
        assert ev.score(values).objective == ev.score(fpd).objective  # the same law, bit for bit


def test_a_warm_started_vs_study_begins_at_the_fuzzy_pds_best_and_is_never_worse(tmp_path):
    from vsfuzzy_tuning.trials import best_feasible
    from vsfuzzy_tuning.tuner import main

    storage = str(tmp_path / 's.journal')
    common = [
        '--trials',
        '3',
        '--jobs',
        '1',
        '--seed',
        '3',
        '--no-robust',
        '--no-report',
        '--storage',
        storage,
        '--out',
        str(tmp_path),
    ]
    assert main(['--law', 'fuzzy_pd', *common]) == 0
    assert main(['--law', 'vsfuzzy', '--warm-start', 'fuzzy_pd', *common]) == 0
    fpd = best_feasible(
        make_study(TuneSettings(law='fuzzy_pd', trials=3, robust=False), storage, 'fuzzy_pd')
    )
    study = make_study(TuneSettings(law='vsfuzzy', trials=3, robust=False), storage, 'vsfuzzy')
    assert study.trials[0].params['switching.mode'] == 'crisp'  # the law's defaults first
    first = study.trials[1]
    assert first.params['switching.mode'] == 'never'
    assert first.value == fpd.value
    assert best_feasible(study).value <= fpd.value


def test_a_warm_start_from_nothing_is_one_line_and_exit_2(tmp_path, capsys):
    from vsfuzzy_tuning.tuner import main

    code = main(
        [
            '--law',
            'vsfuzzy',
            '--warm-start',
            'fuzzy_pd',
            '--trials',
            '1',
            '--jobs',
            '1',
            '--storage',
            str(tmp_path / 's.journal'),
            '--out',
            str(tmp_path),
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and "no study 'fuzzy_pd'" in err and 'Traceback' not in err, err


def test_a_pareto_study_keeps_a_front_of_tracking_against_torque_rate(tmp_path):
    from vsfuzzy_tuning.trials import pareto_front

    s = settings(pareto=True, trials=6)
    worker_main(s, str(tmp_path / 's.journal'), 'study', 0)
    study = make_study(s, str(tmp_path / 's.journal'), 'study')
    assert len(study.directions) == 2
    front = pareto_front(study)
    done = [t for t in study.trials if t.values is not None]
    assert front and len(done) == 6
    for f in front:  # nothing complete and feasible dominates a point of the front
        assert not any(
            t.values[0] <= f.values[0] and t.values[1] <= f.values[1] and t.values != f.values
            for t in done
            if max(t.user_attrs['constraints']) <= 0
        )


def test_the_report_flags_a_held_out_case_beyond_the_budget():
    from vsfuzzy_tuning.report import evaluate_configuration

    ev = Evaluator(Settings(training=(), torque_rate_budget=(0.01, 0.01)))
    rows = evaluate_configuration({'controller': 'fuzzy_pd'}, HELD_OUT[-1:], evaluator=ev)
    assert rows[0]['case'] == 'impact' and 'rate 0' in rows[0]['over_budget']
    rows = evaluate_configuration(
        {'controller': 'fuzzy_pd'},
        (('hexagon_200', 'paper'),),
        feedforward='model',
        evaluator=ev,
    )
    assert [r['case'] for r in rows] == [
        'hexagon_200_payload3.76',
        'hexagon_200_payload3.76, payload not in the model',
    ]


def test_the_ranking_calls_a_difference_below_the_noise_a_tie():
    from vsfuzzy_tuning.compare import dominance, rank

    rows = rank(
        [
            {'label': 'a', 'objective': 10.0, 'noise': 0.3},
            {'label': 'b', 'objective': 10.2, 'noise': 0.3},
            {'label': 'c', 'objective': 12.0, 'noise': 0.3},
        ]
    )
    assert [r[1] for r in rows[1:]] == ['a', 'b', 'c']
    assert rows[2][-1] == 'tie' and rows[3][-1] == 'worse'
    lead = dominance({'x': [(0.1, 9.0), (1.0, 5.0)], 'y': [(0.5, 4.0)]})
    assert [k for *_, k in lead] == ['x', 'y']


def test_the_shipped_vs_laws_are_not_worse_than_the_shipped_fuzzy_pd_beyond_the_noise():
    """On the training objective, with and without feedforward: the nested box and warm start."""
    from vsfuzzy_tuning.report import objective_noise

    for ff, suffix in (('none', ''), ('model', '-feedforward')):
        files = {
            law: load_parameter_file(TUNED / f'{law}{suffix}.yaml', 'controller')
            for law in ('fuzzy_pd', 'vsfuzzy')
        }
        # Both tuned with the same identification (or none): the same objective.
        (ident,) = {v.get('identification.mode', 'none') for v in files.values()}
        ev = Evaluator(Settings(feedforward=ff, identification=ident))
        result = {}
        for law, values in files.items():
            values.pop('feedforward.mode', None)
            dims = search_space(
                law, MODEL, feedforward=ff == 'model', identification=ident != 'none'
            )
            noise = objective_noise(ev, law, dims, point_of(law, dims, values), draws=5)
            result[law] = (ev.score(values).objective, float(np.std(noise)))
        (vs, vs_noise), (pd, pd_noise) = result['vsfuzzy'], result['fuzzy_pd']
        print(
            f'feedforward {ff}: vsfuzzy {vs:.4g} +- {vs_noise:.2g}, fuzzy_pd {pd:.4g} +- '
            f'{pd_noise:.2g}'
        )
        assert vs <= pd + np.hypot(vs_noise, pd_noise)


def test_compare_ranks_the_configurations_of_a_folder(tmp_path, capsys):
    import shutil

    from vsfuzzy_tuning.compare import main

    for name in ('fuzzy_pd.yaml', 'pid-feedforward.yaml'):
        shutil.copy(TUNED / name, tmp_path / name)
    assert main(['--configs', str(tmp_path), '--no-held-out', '--out', str(tmp_path / 'r')]) == 0
    out = capsys.readouterr().out
    assert 'fuzzy_pd' in out and 'pid + feedforward' in out
    assert (tmp_path / 'r' / 'report.html').exists()
    assert main(['--configs', str(tmp_path / 'nothing')]) == 2


def test_an_identifying_study_runs_every_case_with_the_payload_unknown_to_the_model():
    known = Evaluator(Settings(training=(('joint_move', 'paper'),), feedforward='model'))
    case = known.cases[0]
    assert known.scenario_of(case, {}).controller['feedforward.payload'] == 'paper'
    assert 'identification.mode' not in known.scenario_of(case, {}).controller
    ident = Evaluator(
        Settings(
            training=(('joint_move', 'paper'),),
            feedforward='model',
            identification='payload_friction',
        )
    )
    s = ident.scenario_of(ident.cases[0], {'controller': 'pid'}, (1.3, 0.7))
    assert s.controller['feedforward.payload'] == 'none'  # the arm carries 3.76 kg
    assert s.controller['identification.mode'] == 'payload_friction'
    assert s.sim['payload_mass'] == 3.76
    assert (s.sim['friction_scale.coulomb'], s.sim['friction_scale.viscous']) == (1.3, 0.7)


def test_an_identifying_study_scores_the_repeated_squares_on_their_last_lap():
    from vsfuzzy_tuning.objective import IDENTIFY_LAPS, TRAINING, TRAINING_IDENTIFY

    assert Settings().training == TRAINING and Settings().laps == 1
    ident = Settings(feedforward='model', identification='payload', robust=False)
    assert ident.training == TRAINING_IDENTIFY and ident.laps == IDENTIFY_LAPS == 2
    assert all(name != 'joint_move' for name, _ in ident.training)
    with pytest.raises(ValueError, match='laps'):
        Settings(laps=0)
    ev = Evaluator(
        Settings(
            training=(('square_400', 'paper'),),
            feedforward='model',
            identification='payload',
            robust=False,
        )
    )
    case = ev.cases[0]
    controller = load_parameter_file(TUNED / 'pid-feedforward.yaml', 'controller')
    assert ev.scenario_of(case, controller).planner['repeat'] == 2
    last = ev.run(case, controller)
    whole = Evaluator(
        Settings(
            training=(('square_400', 'paper'),),
            feedforward='model',
            identification='payload',
            robust=False,
            laps=1,
        )
    ).run(case, controller)
    # One lap's floor (the laps are the same path but for the start and the final hold), and the
    # second lap, the 3.76 kg identified, tracks better than the first, which learns it.
    assert last.floor == pytest.approx(whole.floor, rel=0.1)  # not two laps' (2x)
    assert last.ise < 0.5 * whole.ise


def test_an_impact_budget_adds_the_push_as_a_constraint_on_one_whole_lap():
    from vsfuzzy_analysis.metrics import compute_metrics
    from vsfuzzy_scenarios.in_process import run_in_process
    from vsfuzzy_tuning.objective import CONSTRAINT_NAMES, constraint_names

    with pytest.raises(ValueError, match='impact_budget'):
        Settings(impact_budget=0.0)
    assert constraint_names(Settings()) == CONSTRAINT_NAMES
    study = Settings(
        training=FAST,
        robust=False,
        feedforward='model',
        identification='payload_friction',
        impact_budget=18.2,
    )
    assert constraint_names(study) == CONSTRAINT_NAMES + ('impact_ise',)
    controller = load_parameter_file(TUNED / 'pid-feedforward.yaml', 'controller')
    ev = Evaluator(study)
    score = ev.score(controller)
    assert len(score.constraints) == len(constraint_names(study))
    # One lap with the push in it (an identifying study runs its training paths twice, scored
    # on the second: the push, at 2 s, would fall in the first), the study's identification on.
    s = ev.scenario_of(ev.impact, controller, laps=1)
    assert 'repeat' not in s.planner and s.controller['identification.mode'] == 'payload_friction'
    whole = compute_metrics(run_in_process(s, MODEL), MODEL).ise_true_mm2s
    assert score.details['impact']['ise'] == pytest.approx(whole)
    assert score.constraints[-1] == pytest.approx(whole - 18.2)
    assert whole > 10.0  # the push dominates: the square alone is ~0.002 mm^2 s


def test_a_study_with_an_impact_budget_is_another_study_and_an_old_one_resumes_as_it_was():
    from vsfuzzy_tuning.tuner import study_identity

    assert 'impact_budget' not in study_identity(settings())  # made before the budget existed
    assert study_identity(settings(impact_budget=18.2))['impact_budget'] == 18.2


def test_fixed_parameters_are_in_every_trial_and_the_file_and_a_bad_one_is_exit_2(capsys):
    import argparse

    from vsfuzzy_tuning.objective import fixed_values
    from vsfuzzy_tuning.tuner import _parser, _settings

    fixed = {'stiffening.kp': [5000.0, 1000.0], 'stiffening.band': [0.0008, 0.001]}
    study = Settings(training=FAST, robust=False, fixed=fixed)
    assert fixed_values(study) == fixed
    ev = Evaluator(study)
    s = ev.scenario_of(ev.cases[0], {'controller': 'pid', 'pid.kp': [1.0, 1.0]})
    assert s.controller['stiffening.kp'] == [5000.0, 1000.0] and s.controller['pid.kp'] == [1, 1]
    parser = _parser()
    for bad, why in (
        (['--fixed', 'stiffening.kp=[-1, 0]'], 'stiffening.kp'),
        (['--fixed', 'stiffening.kp'], 'KEY=VALUE'),
        (['--law', 'pid', '--fixed', 'pid.kp=[1, 1]'], 'the study sets it'),
    ):
        with pytest.raises(SystemExit) as exit_:
            _settings(parser.parse_args(bad), parser)
        assert exit_.value.code == 2 and why in capsys.readouterr().err, bad
    assert isinstance(parser, argparse.ArgumentParser)
