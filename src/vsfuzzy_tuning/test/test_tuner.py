"""
The fair tuner.

Reproducible studies, the budget as a constraint, resume, shared storage, and the shipped tuned
configurations.
"""

import math
from pathlib import Path
import shlex

import pytest
from scara_model import load_model
from vsfuzzy_tuning.tuner import (
    best_feasible,
    controller_values,
    make_study,
    run_workers,
    search_space,
    TuneSettings,
    worker_main,
)

MODEL = load_model()
FAST = (('square_400', None),)  # one short scenario keeps these tests quick


def settings(**kw):
    base = {'law': 'vsfuzzy', 'trials': 4, 'jobs': 1, 'seed': 3, 'robust': False, 'training': FAST}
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
    worker_main(settings(trials=4), path, 'study', 0)  # the same command, more trials
    again = trials_of(make_study(settings(), path, 'study'))
    assert len(first) == 2 and len(again) == 4 and again[:2] == first


def test_two_workers_on_one_storage_share_the_study(tmp_path):
    s = settings(trials=6, jobs=2)
    run_workers(s, str(tmp_path / 's.journal'), 'study')
    study = make_study(s, str(tmp_path / 's.journal'), 'study')
    numbers = [n for n, _, _ in trials_of(study)]
    assert len(numbers) == len(set(numbers)) == 6  # exactly --trials, nothing twice
    assert not [t for t in study.trials if t.state.name == 'RUNNING']


@pytest.mark.parametrize('law', ['vsfuzzy', 'vsfuzzy_soft', 'fuzzy_pd', 'pid'])
def test_every_point_of_a_search_space_is_a_valid_controller(law):
    from vsfuzzy_controller.settings import build_controller

    dims = search_space(law, MODEL)
    for corner in (0, -1):
        point = {d.name: d.choices[corner] if d.choices else (d.lo, d.hi)[corner] for d in dims}
        values = controller_values(law, dims, point)
        controller = build_controller(values, MODEL)  # validated: raises on a bad value
        # And it controls: a finite torque within the motor limits, against the error.
        tau = controller.step((0.0, 0.0), (0.0, 0.0), (0.01, -0.01), (0.0, 0.0))
        assert all(math.isfinite(t) and abs(t) <= lim for t, lim in zip(tau, MODEL.torque_limits))
        assert tau[0] > 0.0 and tau[1] < 0.0, (law, corner, tau)


TUNED = Path(__file__).resolve().parents[2] / 'vsfuzzy_controller' / 'config' / 'tuned'


@pytest.mark.parametrize('ff', ['none', 'model'])
@pytest.mark.parametrize('law', ['vsfuzzy', 'vsfuzzy_soft', 'fuzzy_pd', 'pid'])
def test_shipped_tuned_files_say_how_and_load_in_the_controller(law, ff):
    from vsfuzzy_controller.settings import build_controller, SPECS
    from vsfuzzy_params import load_parameter_file, validate

    path = TUNED / (law + ('-feedforward' if ff == 'model' else '') + '.yaml')
    text = path.read_text()
    first = text.splitlines()[0]
    assert first.startswith(f'# Tuned {law} controller: scripts/tune --law {law}'), first
    assert f'--feedforward {ff}' in first and '--trials 300' in first, first
    assert 'seed 1' in text and 'budget' in text
    values = load_parameter_file(path, 'controller')
    validate(SPECS, values, require_all=False)
    build_controller(values, MODEL)


@pytest.mark.e2e
def test_a_bad_value_in_a_tuned_file_is_a_startup_error_naming_the_key(tmp_path):
    import subprocess

    from vsfuzzy_ros.processes import executable_path
    import yaml

    tree = yaml.safe_load((TUNED / 'vsfuzzy.yaml').read_text())
    tree['/**']['ros__parameters']['scaling']['error_rate'] = [-4.0, 4.0]  # a negative scale
    bad = tmp_path / 'bad.yaml'
    bad.write_text(yaml.safe_dump(tree))
    res = subprocess.run(
        [
            str(executable_path('vsfuzzy_controller', 'controller')),
            '--ros-args',
            '--params-file',
            str(bad),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 2 and 'scaling.error_rate' in res.stderr + res.stdout, (
        res.stderr + res.stdout
    )


def test_steady_state_survives_tuning():
    """
    Joint move with 3.76 kg: the tuned proposed law ends within 2 resolver counts on both axes.

    (The issue expected the tuned conventional fuzzy PD not to; it does, within one count: tuned to
    millimetre-scale error scales its gain near zero is high enough that stiction no longer locks
    an error of more than a count.  Printed here, reported in the README, not asserted either way.)
    """
    import numpy as np
    from vsfuzzy_scenarios.in_process import run_in_process
    from vsfuzzy_scenarios.scenario import Scenario

    counts = np.array([j.radians_per_count for j in MODEL.joints])
    final = {}
    for law in ('vsfuzzy', 'fuzzy_pd'):
        s = (
            Scenario.load('joint_move')
            .with_overrides(payload='paper')
            .with_controller_params(TUNED / f'{law}.yaml')
        )
        run = run_in_process(s, MODEL)
        final[law] = np.abs(run.theta_ref[-1] - run.theta_true[-1]) / counts
    print(
        f'final error [counts]: tuned vsfuzzy {final["vsfuzzy"]}, tuned fuzzy_pd '
        f'{final["fuzzy_pd"]}'
    )
    assert np.all(final['vsfuzzy'] <= 2.0)


@pytest.mark.e2e
@pytest.mark.parametrize('tuned', ['vsfuzzy', 'fuzzy_pd-feedforward'])
def test_a_tuned_law_over_dds_gives_the_in_process_ise_bit_for_bit(tmp_path, tuned):
    from vsfuzzy_analysis.metrics import compute_metrics
    from vsfuzzy_bringup.runner import run_over_dds
    from vsfuzzy_ros.testing import fresh_domain_ids
    from vsfuzzy_scenarios.in_process import run_in_process
    from vsfuzzy_scenarios.scenario import Scenario

    s = Scenario.load('square_200').with_controller_params(TUNED / f'{tuned}.yaml')
    dds = run_over_dds(s, MODEL, tmp_path / 'bag', domain_id=next(fresh_domain_ids()))
    assert (
        compute_metrics(dds, MODEL).ise_mm2s
        == compute_metrics(run_in_process(s, MODEL), MODEL).ise_mm2s
    )


def test_tune_surface_tunes_the_shape_and_its_result_is_a_controller(tmp_path):
    from vsfuzzy_controller.settings import build_controller

    s = settings(trials=3, tune_surface=True)
    worker_main(s, str(tmp_path / 's.journal'), 'study', 0)
    study = make_study(s, str(tmp_path / 's.journal'), 'study')
    trial = min((t for t in study.trials if t.value is not None), key=lambda t: t.value)
    assert {'shape.output', 'shape.error', 'shape.error_rate'} <= set(trial.params)
    dims = search_space('vsfuzzy', MODEL, tune_surface=True)
    values = controller_values('vsfuzzy', dims, trial.params)
    assert 0.1 <= values['shape.output'] <= 0.9
    build_controller(values, MODEL)
    with pytest.raises(ValueError):
        search_space('pid', MODEL, tune_surface=True)


def tune_main(tmp_path, law, storage, *more):
    """Run the tune command in-process: one trial, one worker, no report; returns its exit code."""
    from vsfuzzy_tuning.tuner import main

    return main(
        [
            '--law',
            law,
            '--trials',
            '1',
            '--jobs',
            '1',
            '--out',
            str(tmp_path),
            '--storage',
            storage,
            '--no-report',
            *more,
        ]
    )


@pytest.mark.parametrize(
    'url, expected',
    [
        ('garbage://nowhere', "unknown database scheme 'garbage'"),
        ('sqlite:////nonexistent/x.db', 'cannot connect'),
        # No driver installed: says which; with one, nothing listens on port 1: cannot connect.
        ('postgresql://tuner@127.0.0.1:1/study', ('driver is not installed', 'cannot connect')),
        ('/nonexistent/folder/study.journal', 'does not exist or is read-only'),
    ],
)
def test_an_unusable_storage_is_one_line_and_exit_2(tmp_path, capsys, url, expected):
    code = tune_main(tmp_path, 'pid', url)
    err = capsys.readouterr().err
    assert code == 2, err
    assert any(e in err for e in ([expected] if isinstance(expected, str) else expected)), err
    assert 'Traceback' not in err, err
    assert len([line for line in err.splitlines() if line.startswith('error:')]) == 1


def test_a_study_resumed_with_another_law_is_refused_naming_both(tmp_path, capsys):
    from vsfuzzy_tuning.tuner import StudyMismatch

    path = str(tmp_path / 's.journal')
    worker_main(settings(law='pid', trials=1), path, 'study', 0)
    with pytest.raises(StudyMismatch, match='law=pid; this command asks for law=vsfuzzy'):
        make_study(settings(law='vsfuzzy'), path, 'study')
    code = tune_main(tmp_path, 'vsfuzzy', path, '--study-name', 'study')
    assert code == 2 and 'law=pid' in capsys.readouterr().err
    make_study(settings(law='pid'), path, 'study')  # its own settings resume it


@pytest.mark.e2e
@pytest.mark.parametrize('sig', ['SIGINT', 'SIGTERM', 'SIGHUP', 'SIGKILL', 'SIGINT to the group'])
def test_a_signal_to_tune_ends_every_worker_and_the_resume_is_exact(
    tmp_path, tune_command, processes, sig
):
    """
    A signal to ``tune`` alone (as ``kill`` sends it) mid-study, two workers on a journal.

    'SIGINT to the group': to ``tune`` and its workers at once, as a terminal's Ctrl-C.

    Within 5 s no worker remains (SIGKILL: they notice their parent's end); the command exits
    128 + N, no trial left RUNNING but by SIGKILL's; the same command then holds exactly N
    complete trials, none RUNNING.
    """
    import os
    import signal
    import subprocess
    import time

    n = 20
    journal = tmp_path / 'study.journal'
    command = tune_command(tmp_path, '--trials', str(n), '--storage', str(journal), jobs=2)
    group = sig.endswith('to the group')
    signum = getattr(signal, sig.split()[0])
    tune = subprocess.Popen(command, stderr=subprocess.PIPE, text=True, start_new_session=group)
    pid_settings = TuneSettings(law='pid', trials=n, jobs=2, robust=False)
    try:
        deadline = time.monotonic() + 120
        complete = 0
        while complete < 2:
            assert time.monotonic() < deadline and tune.poll() is None
            time.sleep(0.2)
            if journal.exists():
                study = make_study(pid_settings, str(journal), 'pid')
                complete = sum(t.state.name == 'COMPLETE' for t in study.trials)
        workers = processes.children(tune.pid)
        everyone = workers + [(tune.pid, processes.start(tune.pid))]
        if group:
            os.killpg(tune.pid, signum)
        else:
            tune.send_signal(signum)
        gone_s = processes.wait_gone(everyone, timeout=5.0)  # the done-when's bound
        _, err = tune.communicate(timeout=30)
    finally:
        if tune.poll() is None:
            tune.kill()
    print(f'{sig}: tune and its {len(workers)} children gone {gone_s:.2f} s after the signal')
    assert tune.returncode in (128 + signum, -signal.SIGKILL), err
    assert 'Traceback' not in err, err
    assert len(workers) >= 2
    study = make_study(pid_settings, str(journal), 'pid')
    states = [t.state.name for t in study.trials]
    assert states.count('COMPLETE') < n, 'the study ended before the signal: nothing tested'
    if sig != 'SIGKILL':
        assert 'RUNNING' not in states, states
    t0 = time.monotonic()
    again = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0 and 'Traceback' not in again.stderr, again.stderr
    states = [t.state.name for t in make_study(pid_settings, str(journal), 'pid').trials]
    assert states.count('COMPLETE') == n and 'RUNNING' not in states, states
    print(f'{sig}: resume {time.monotonic() - t0:.1f} s; {again.stderr.splitlines()[:1]}')


def test_a_tuned_files_command_names_no_path_of_this_machine():
    from vsfuzzy_tuning.tuner import portable_command

    argv = [
        '--law',
        'pid',
        '--out',
        'runs/x',
        '--storage=runs/s.journal',
        '--warm-start',
        'runs/w/pid-feedforward.yaml',
        '--trials',
        '300',
    ]
    assert portable_command(argv) == (
        'scripts/tune --law pid --warm-start pid-feedforward.yaml --trials 300'
    )
    assert portable_command(['--warm-start', 'fuzzy_pd']) == 'scripts/tune --warm-start fuzzy_pd'
    # A value with a space stays one argument when the line is pasted into a shell.
    fixed = portable_command(['--fixed', 'stiffening.kp=[5000.0, 1000.0]'])
    assert fixed == "scripts/tune --fixed 'stiffening.kp=[5000.0, 1000.0]'"
    assert shlex.split(fixed)[2] == 'stiffening.kp=[5000.0, 1000.0]'


def test_reclaim_fails_the_trials_of_gone_processes_only(tmp_path):
    """
    This machine: a trial of an ended process is failed at once, one of a live process is not.

    Another machine: its trial is failed once its heartbeat is older than the grace period (a
    journal: the ``heartbeat`` attribute; a database, SQLite here: Optuna's heartbeat, 1 s beats,
    2 s grace); a trial that never said who runs it, once it started the grace period ago.
    """
    import subprocess
    import time

    import optuna
    from vsfuzzy_tuning.storage import Heartbeat, owner, reclaim, storage_for

    ended = subprocess.Popen(['true'])
    ended.wait()
    elsewhere = {'machine': 'another-host/boot', 'pid': 1, 'start': 0}
    for url in (str(tmp_path / 'study.journal'), f'sqlite:///{tmp_path / "study.db"}'):
        study = optuna.create_study(storage=storage_for(url, heartbeat=(1, 2)))
        mine, gone, remote, anonymous = (study.ask() for _ in range(4))
        mine.set_user_attr('worker', owner())
        gone.set_user_attr('worker', {**owner(), 'pid': ended.pid})
        beat = Heartbeat(study, remote)
        remote.set_user_attr('worker', elsewhere)
        beat.stop()  # the other machine's worker is gone: its beats stop
        t0 = time.monotonic()
        first = reclaim(study, grace=2.0)
        assert first.failed == [gone.number], (url, first)
        assert set(first.running) == {mine.number, remote.number, anonymous.number}
        while remote.number in reclaim(study, grace=2.0).running:
            assert time.monotonic() - t0 < 20.0, f'{url}: the silent trial was never failed'
            time.sleep(0.1)
        assert time.monotonic() - t0 >= 1.0  # not before the grace period (2 s since the beat)
        states = {t.number: t.state.name for t in study.trials}
        assert states[mine.number] == 'RUNNING' and states[remote.number] == 'FAIL', states
        assert states[anonymous.number] == 'FAIL'  # started > 2 s ago, nobody said it runs it


def test_a_point_the_controller_refuses_is_a_failed_trial_with_its_reason():
    """A refused configuration fails its trial (said why), it never ends the worker."""
    import optuna
    from vsfuzzy_tuning.objective import Evaluator
    from vsfuzzy_tuning.space import Dimension
    from vsfuzzy_tuning.tuner import _objective

    s = settings(trials=1, jobs=1)
    evaluator = Evaluator(s, MODEL)
    # pid.kp must be > 0: a dimension reaching below it is refused by the controller's specs.
    dims = [Dimension('pid.kp', -1, -5.0, -1.0, log=False)]
    trial = optuna.trial.FixedTrial({'pid.kp': -2.0})
    assert _objective(s, evaluator, dims)(trial) is None
    assert 'pid.kp' in trial.user_attrs['refused']
