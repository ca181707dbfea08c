"""
One fair tuner for every control law: the same objective, budget, trials and seed policy.

    ros2 run vsfuzzy_tuning tune --law vsfuzzy --trials 300 --jobs 2     (or scripts/tune)

What is tuned: see vsfuzzy_tuning.space (the variable-structure laws' boxes hold "never switch",
the fuzzy PD they contain).  What is scored and budgeted: see vsfuzzy_tuning.objective: the ISE
over the resolver floor on the training scenarios, worst of three friction plants, plus the hold
error beyond one count; the torque-rate RMS of what the law adds to the path's own torque, over
the run and over the hold, within a budget.  ``--feedforward model`` tunes the law with the
model's inverse dynamics added (the payload of each scenario in the model).  ``--pareto`` tunes
the objective against the torque-rate RMS (two objectives, Optuna's multi-objective TPE) and
keeps the front instead of one best.  A new study's first trial is its law's defaults (the
paper's Table 1 scales; the PID's shipped gains, themselves an earlier tuning);
``--warm-start LAW|FILE`` enqueues another law's best (its study in the same storage) or a params
file next: a variable-structure law started from the tuned fuzzy PD tries that fuzzy PD
(switching ``never``), so its best is never worse on the training objective.

With ``--tune-surface`` (fuzzy laws), as MATLAB's ``tunefis``, also the surface: the output
singletons NS / PS (odd-symmetric and monotone by construction: at -+c with 0 < c < 1) and the
inner breakpoints of E and DE (NS / PS at -+b, the partition reshaped to stay one); the tables are
rebuilt per trial (about 2 ms) and the shape becomes the controller's ``shape.*`` parameters.

Optuna, TPE by default (CMA-ES selectable, single objective); seeded, so a study with a seed and
one worker is reproducible (worker i samples with seed + i).  The study lives in an Optuna storage
(``--storage``, default a journal file in the output folder): Ctrl-C keeps every finished trial
(the trials under way are marked failed on the way out: none is left running), the same command
resumes, and several machines can share one study through one storage URL (a PostgreSQL server:
docs/tuning.md).  ``--trials N`` is exactly N complete trials in the study, with any number of
workers.  A study remembers what it tunes — the law, the budget, the objective, the training set,
feedforward and Pareto — and a resume that asks for anything else is refused, naming both.

Exit codes: 0 tuned (the best feasible trial, or the front, written); 1 no trial met the budget;
2 bad options, an unusable storage (unknown scheme, a missing driver, an unreachable server) or a
study made for other settings; 130 interrupted (the finished trials kept).
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import os
from pathlib import Path
import sys
import time

from scara_model import load_model

from .objective import CONSTRAINT_NAMES, Evaluator, FEEDFORWARD, PLANTS, Settings
from .space import base_controller, controller_values, Dimension, LAWS, point_of, search_space
from .trials import best_feasible, pareto_front

__all__ = [
    'TuneSettings',
    'study_name',
    'make_study',
    'check_storage',
    'StorageError',
    'StudyMismatch',
    'run_workers',
    'best_feasible',
    'params_file_text',
    'main',
]

TuneSettings = Settings  # the name the tuner's callers know


# ---- the study
# ------------------------------------------------------------------------------------


def _sampler(settings: TuneSettings, worker: int):
    import optuna

    seed = settings.seed + worker
    if settings.sampler == 'cmaes' and settings.pareto:
        raise ValueError('--pareto needs the tpe sampler (CMA-ES has one objective)')
    if settings.sampler == 'tpe':
        # Constrained TPE (c-TPE): the constraints each trial sets (Trial.set_constraint).
        return optuna.samplers.TPESampler(seed=seed, multivariate=True)
    if settings.sampler == 'cmaes':
        return optuna.samplers.CmaEsSampler(seed=seed)
    raise ValueError(f"sampler must be 'tpe' or 'cmaes', got '{settings.sampler}'")


def database_url(url: str) -> str:
    """
    Return a storage URL with this project's PostgreSQL driver (psycopg2, pinned).

    ``postgresql://`` names no driver and SQLAlchemy 2.1 picks psycopg 3 for it, which is not
    installed; ``postgresql+DRIVER://`` is kept as given.
    """
    if url.startswith(('postgresql://', 'postgres://')):
        return 'postgresql+psycopg2://' + url.split('://', 1)[1]
    return url


def storage_for(url: str):
    """Return the Optuna storage: a journal file (a path), or any storage URL (sqlite:///...)."""
    import optuna

    if '://' in url:
        return database_url(url)
    from optuna.storages.journal import JournalFileBackend

    return optuna.storages.JournalStorage(JournalFileBackend(str(url)))


class StorageError(ValueError):
    """A storage that cannot be used; the message is one line a user can act on."""


def check_storage(url: str) -> None:
    """
    Raise StorageError (one line) unless ``url`` is a usable storage.

    A journal file path whose folder can be written, or a database URL with a known scheme, an
    installed driver and a server that answers (checked with one connection).
    """
    if '://' not in url:
        folder = Path(url).expanduser().resolve().parent
        if not folder.is_dir() or not os.access(folder, os.W_OK):
            raise StorageError(
                f'storage {url}: the folder {folder} does not exist or is read-only'
            )
        return
    import sqlalchemy
    from sqlalchemy.exc import ArgumentError, NoSuchModuleError, SQLAlchemyError

    try:
        engine = sqlalchemy.create_engine(database_url(url))
    except NoSuchModuleError:
        raise StorageError(
            f"storage {url}: unknown database scheme '{url.split('://')[0]}' (a journal file "
            'path, sqlite:///FILE or postgresql://USER@HOST:PORT/DB)'
        ) from None
    except ArgumentError as exc:
        raise StorageError(f'storage {url}: not a database URL ({exc})') from None
    except ImportError as exc:
        raise StorageError(
            f'storage {url}: its database driver is not installed ({exc.name or exc}; for '
            'PostgreSQL: psycopg2-binary)'
        ) from None
    try:
        with engine.connect():
            pass
    except SQLAlchemyError as exc:
        reason = str(getattr(exc, 'orig', None) or exc).strip().splitlines()[0]
        raise StorageError(f'storage {url}: cannot connect: {reason}') from None
    finally:
        engine.dispose()


IDENTITY_KEY = 'vsfuzzy.settings'


OBJECTIVE = 'ise/floor + steady counts beyond 1; budget on tau - tau_path, run and hold'


def space_of(settings: TuneSettings) -> list[Dimension]:
    """Return the search space a study's settings describe."""
    return search_space(
        settings.law,
        load_model(),
        tune_surface=settings.tune_surface,
        feedforward=settings.feedforward == 'model',
    )


def study_name(settings: TuneSettings) -> str:
    """Return a study's default name: the law, -feedforward, -pareto."""
    return (
        settings.law
        + ('-feedforward' if settings.feedforward == 'model' else '')
        + ('-pareto' if settings.pareto else '')
    )


def study_identity(settings: TuneSettings) -> dict:
    """Return what a study is about (law, budget, objective, training set, search space)."""
    return {
        'law': settings.law,
        'objective': OBJECTIVE,
        'feedforward': settings.feedforward,
        'pareto': settings.pareto,
        'torque_rate_budget': list(settings.torque_rate_budget),
        'saturation_budget': settings.saturation_budget,
        'switch_budget': settings.switch_budget,
        'steady_weight': settings.steady_weight,
        'robust': settings.robust,
        'training': [list(t) for t in settings.training],
        'tune_surface': settings.tune_surface,
        'dimensions': [d.name for d in space_of(settings)],
    }


class StudyMismatch(ValueError):
    """Resuming a study with other settings than it was made with."""


def make_study(settings: TuneSettings, storage: str, name: str, worker: int = 0):
    """
    Create or load the study, which must be about what ``settings`` tune (StudyMismatch).

    A new study records its identity (:func:`study_identity`); a resumed one is checked against it.
    """
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(
        study_name=name,
        storage=storage_for(storage),
        directions=['minimize', 'minimize'] if settings.pareto else ['minimize'],
        sampler=_sampler(settings, worker),
        load_if_exists=True,
    )
    wanted = study_identity(settings)
    have = study.user_attrs.get(IDENTITY_KEY)
    if have is None:
        study.set_user_attr(IDENTITY_KEY, wanted)
    elif have != wanted:
        diff = sorted(k for k in set(have) | set(wanted) if have.get(k) != wanted.get(k))
        if len(diff) > 1 and 'dimensions' in diff:  # follows from the others: not repeated
            diff.remove('dimensions')
        raise StudyMismatch(
            f"study '{name}' in {storage} tunes "
            + ', '.join(f'{k}={have.get(k)}' for k in diff)
            + '; this command asks for '
            + ', '.join(f'{k}={wanted.get(k)}' for k in diff)
            + ': resume it with its own settings, or use another --study-name or --storage'
        )
    return study


def _objective(settings: TuneSettings, evaluator: Evaluator, dims: list[Dimension]):
    def objective(trial):
        x = {d.name: d.suggest(trial) for d in dims}
        score = evaluator.score(controller_values(settings.law, dims, x))
        constraints = score.constraints
        if settings.pareto:  # the torque rate is an objective: only saturation limits
            constraints = [
                c if not k.startswith(('torque_rate', 'hold_torque_rate')) else 0.0
                for k, c in zip(CONSTRAINT_NAMES, constraints)
            ]
        for key, c in zip(CONSTRAINT_NAMES, constraints):
            trial.set_constraint(key, c)
        trial.set_user_attr('constraints', constraints)
        trial.set_user_attr('details', score.details)
        trial.set_user_attr('torque_rate_ratio', score.torque_rate_ratio)
        if settings.pareto:
            return score.objective, score.torque_rate_ratio
        # CMA-ES has no constraints: an infeasible point still may not win (best_feasible skips
        # it), and its value is pushed up so the search leaves it.
        feasible = all(c <= 0.0 for c in constraints)
        return (
            score.objective
            if feasible or settings.sampler == 'tpe'
            else score.objective + 100.0 * (1 + max(constraints))
        )

    return objective


def _finished(study) -> int:
    import optuna

    return sum(
        1 for t in study.get_trials(deepcopy=False) if t.state == optuna.trial.TrialState.COMPLETE
    )


def _counts(study) -> tuple[int, list[int]]:
    """Return (complete trials, numbers of the running ones)."""
    import optuna

    states = optuna.trial.TrialState
    trials = study.get_trials(deepcopy=False, states=(states.COMPLETE, states.RUNNING))
    complete = sum(1 for t in trials if t.state == states.COMPLETE)
    return complete, [t.number for t in trials if t.state == states.RUNNING]


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def worker_main(settings: TuneSettings, storage: str, name: str, worker: int) -> None:
    """
    One worker process: trials until the study holds exactly ``settings.trials`` complete ones.

    A trial is asked for first (the storage numbers it atomically), then counted: one beyond the
    N slots (another worker took the last) is marked failed without being run.  SIGINT or SIGTERM
    mark the trial under way failed before the worker ends: none is left running.
    """
    import signal

    import optuna

    os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
    if mp.parent_process() is not None:  # a spawned worker: SIGTERM ends it as SIGINT does
        signal.signal(signal.SIGTERM, _interrupt)
    study = make_study(settings, storage, name, worker)
    dims = space_of(settings)
    evaluator = Evaluator(settings)
    objective = _objective(settings, evaluator, dims)
    fail = optuna.trial.TrialState.FAIL
    try:
        while True:
            complete, running = _counts(study)
            if complete >= settings.trials:
                return
            if complete + len(running) >= settings.trials:
                time.sleep(0.2)  # the last slots are under way in other workers
                continue
            trial = study.ask()
            complete, running = _counts(study)
            if complete + sum(1 for n in running if n < trial.number) >= settings.trials:
                trial.set_user_attr('not_run', 'the study had its trials')
                study.tell(trial, state=fail)
                continue
            try:
                value = objective(trial)
            except BaseException:
                study.tell(trial, state=fail)
                raise
            study.tell(trial, value)
    except KeyboardInterrupt:
        if mp.parent_process() is None:
            raise  # the command's own process: it says it was interrupted


def fail_abandoned(study) -> list[int]:
    """
    Mark trials left RUNNING by a process that died (kill -9, a power cut) failed.

    Only for a study no other process works on (a journal file of this machine): a RUNNING
    trial of a live worker elsewhere would be cut short.
    """
    import optuna

    numbers = _counts(study)[1]
    for n in numbers:
        study.tell(n, state=optuna.trial.TrialState.FAIL)
    return numbers


def run_workers(settings: TuneSettings, storage: str, name: str, progress=None) -> None:
    """``settings.jobs`` worker processes on one study; ``progress(study)`` every second."""
    import signal

    study = make_study(settings, storage, name)
    if settings.jobs == 1:
        worker_main(settings, storage, name, 0)
        return
    ctx = mp.get_context('spawn')
    procs = [
        ctx.Process(target=worker_main, args=(settings, storage, name, w), daemon=True)
        for w in range(settings.jobs)
    ]
    for p in procs:
        p.start()
    try:
        while any(p.is_alive() for p in procs):
            if progress is not None:
                progress(study)
            time.sleep(1.0)
    except KeyboardInterrupt:
        # Each worker finishes its trial as failed and releases the storage's lock; only one
        # that does not end in time is killed.
        for p in procs:
            if p.is_alive():
                os.kill(p.pid, signal.SIGINT)
        for p in procs:
            p.join(timeout=30)
            if p.is_alive():
                p.terminate()
        raise
    finally:
        for p in procs:
            p.join(timeout=10)
    if progress is not None:
        progress(study)


def warm_start_point(source: str, settings: TuneSettings, storage: str, dims) -> dict:
    """
    Return the point a study starts from: another law's best, or a params file's values.

    ``source``: a law (its study in ``storage``, with this study's feedforward, single-objective)
    or a controller --params-file.  StudyMismatch (one line) when there is none.
    """
    import optuna
    from vsfuzzy_params import load_parameter_file, ParameterError

    if source in LAWS:
        other = TuneSettings(**{**settings.__dict__, 'law': source, 'pareto': False})
        name = study_name(other)
        try:
            study = optuna.load_study(study_name=name, storage=storage_for(storage))
        except KeyError:
            raise StudyMismatch(f"--warm-start {source}: no study '{name}' in {storage}") from None
        best = best_feasible(study)
        if best is None:
            raise StudyMismatch(f"--warm-start {source}: study '{name}' has no feasible trial")
        other_dims = space_of(other)
        values = controller_values(source, other_dims, best.params)
    else:
        try:
            values = load_parameter_file(source, 'controller')
        except (ParameterError, OSError) as exc:
            raise StudyMismatch(f'--warm-start {source}: {exc}') from None
    return point_of(settings.law, dims, values)


def params_file_text(settings: TuneSettings, trial, command: str, dims: list[Dimension]) -> str:
    """
    Return a controller --params-file.

    The law and only the tuned keys, with a header saying how.
    """
    import yaml

    values = controller_values(settings.law, dims, trial.params)
    header = (
        f'# Tuned {settings.law} controller: {command}\n'
        f'# seed {settings.seed}, {settings.trials} trials, sampler {settings.sampler}, trial '
        f'{trial.number}, objective {trial.values[0]:.6g} (sum of ISE / resolver floor + hold '
        'counts beyond 1)\n'
        f'# budget: torque-rate RMS of tau - tau_path <= {list(settings.torque_rate_budget)} N m '
        f'(run and hold), <= {settings.switch_budget:g} PD <-> PID per s of hold, saturation <= '
        f'{settings.saturation_budget:.0%} of samples; robust over '
        f'friction x{[p[0] for p in PLANTS]}\n'
    )
    if settings.feedforward == 'model':
        values['feedforward.mode'] = 'model'
        header += (
            "# with the model's feedforward: set feedforward.payload to the payload in the arm "
            "(the model's named payloads; tuned with each scenario's own)\n"
        )
    tree: dict = {}
    for key, value in values.items():
        node = tree
        *parents, leaf = key.split('.')
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    return header + yaml.safe_dump({'/**': {'ros__parameters': tree}}, sort_keys=False)


# ---- command line
# ---------------------------------------------------------------------------------


def portable_command(argv) -> str:
    """
    Return the command as a tuned file's header says it: without this machine's paths.

    ``--out`` and ``--storage`` are left out; a ``--warm-start`` file is named by its file name.
    """
    out, skip = [], None
    for a in argv:
        if skip == 'drop':
            skip = None
            continue
        if skip == 'name':
            skip = None
            out.append(Path(a).name if a not in LAWS else a)
            continue
        if a in ('--out', '--storage'):
            skip = 'drop'
            continue
        if a.startswith(('--out=', '--storage=')):
            continue
        if a == '--warm-start':
            skip = 'name'
        elif a.startswith('--warm-start='):
            a = '--warm-start=' + Path(a.split('=', 1)[1]).name
        out.append(a)
    return ' '.join(['scripts/tune', *out])


class Progress:
    def __init__(self, total: int) -> None:
        self.total, self.t0, self.first = total, time.monotonic(), None

    def __call__(self, study) -> None:
        done = _finished(study)
        if self.first is None:
            self.first = done
        best = best_feasible(study)
        rate = (done - self.first) / max(time.monotonic() - self.t0, 1e-9) * 60.0
        eta = (self.total - done) / rate * 60.0 if rate > 0 else math.inf
        width = 30
        bar = '#' * int(width * min(done, self.total) / self.total)
        print(
            f'\r  [{bar:<{width}}] {done}/{self.total} trials, best '
            f'{"-" if best is None else f"{best.values[0]:.4f}"}, {rate:5.1f} trials/min, ETA '
            f'{"-" if not math.isfinite(eta) else f"{eta / 60:4.1f} min"}   ',
            end='',
            file=sys.stderr,
            flush=True,
        )


def main(args=None) -> int:
    from vsfuzzy_params.cli import number

    parser = argparse.ArgumentParser(
        prog='tune',
        description=__doc__.split('\n\n')[0],
        epilog='\n\n'.join(__doc__.split('\n\n')[1:]),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument('--law', choices=LAWS, default='vsfuzzy', help='the control law to tune')
    parser.add_argument(
        '--trials',
        type=number(1, 100000, integer=True),
        default=300,
        help='finished trials the study should hold (default 300)',
    )
    parser.add_argument(
        '--jobs',
        type=number(1, 64, integer=True),
        default=os.cpu_count() or 1,
        help='trial worker processes (default: the cores)',
    )
    parser.add_argument(
        '--seed',
        type=number(0, 2**31, integer=True),
        default=1,
        help='worker i samples with seed + i (one worker: reproducible)',
    )
    parser.add_argument('--sampler', choices=('tpe', 'cmaes'), default='tpe')
    parser.add_argument(
        '--torque-rate-budget',
        type=number(0.0, 1000.0, lo_exclusive=True),
        nargs=2,
        default=(5.0, 1.0),
        metavar=('BASE', 'UPPER'),
        help='N m (default 5 1)',
    )
    parser.add_argument(
        '--switch-budget',
        type=number(0.0, 1000.0),
        default=5.0,
        help='most PD <-> PID changes per second of hold, per joint (default 5)',
    )
    parser.add_argument(
        '--steady-weight',
        type=number(0.0, 100.0),
        default=1.0,
        help='weight of the mean hold error in resolver counts beyond one count, against the '
        'ISE in resolver floors (default 1)',
    )
    parser.add_argument(
        '--feedforward',
        choices=FEEDFORWARD,
        default='none',
        help="model: the law with the model's inverse dynamics added (each scenario's payload "
        'in the model)',
    )
    parser.add_argument(
        '--pareto',
        action='store_true',
        help='tune the objective against the torque-rate RMS (two objectives; the front is kept '
        'and reported, the torque rate is no longer a limit)',
    )
    parser.add_argument(
        '--warm-start',
        metavar='LAW|FILE',
        default=None,
        help="start from another law's best (its study in the same storage) or a controller "
        'params file: the first trial (a new study only)',
    )
    parser.add_argument('--no-robust', action='store_true', help='the nominal plant only')
    parser.add_argument(
        '--tune-surface',
        action='store_true',
        help='fuzzy laws: also tune the surface (output singletons NS/PS, kept odd-symmetric '
        'and monotone, and the inner breakpoints of E and DE, kept symmetric; the '
        'tables are rebuilt per trial and become the shape.* controller parameters)',
    )
    parser.add_argument(
        '--out', type=Path, default=None, help='output folder (default bags/tune-LAW)'
    )
    parser.add_argument(
        '--storage',
        default=None,
        help='an Optuna storage URL or a journal file path (default OUT/study.journal)',
    )
    parser.add_argument('--study-name', default=None, help='default: the law')
    parser.add_argument(
        '--no-report', action='store_true', help='skip the held-out runs and the report'
    )
    o = parser.parse_args(sys.argv[1:] if args is None else args)
    settings = TuneSettings(
        law=o.law,
        trials=o.trials,
        jobs=o.jobs,
        seed=o.seed,
        sampler=o.sampler,
        torque_rate_budget=tuple(o.torque_rate_budget),
        steady_weight=o.steady_weight,
        switch_budget=o.switch_budget,
        robust=not o.no_robust,
        tune_surface=o.tune_surface,
        feedforward=o.feedforward,
        pareto=o.pareto,
    )
    if o.pareto and o.sampler == 'cmaes':
        parser.error('--pareto needs --sampler tpe (CMA-ES tunes one objective)')
    if o.tune_surface and o.law == 'pid':
        parser.error(
            '--tune-surface tunes a fuzzy surface: use it with vsfuzzy, vsfuzzy_soft or fuzzy_pd'
        )
    name = o.study_name or study_name(settings)
    out = o.out or Path(os.environ.get('VSFUZZY_BAGS', 'bags')) / f'tune-{name}'
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        print(f'error: cannot create {out}: {exc.strerror}', file=sys.stderr)
        return 2
    storage = o.storage or str(out / 'study.journal')
    dims = space_of(settings)
    try:
        check_storage(storage)
        study = make_study(settings, storage, name)
        if not study.trials:  # a new study: the law's defaults first, then a warm start
            study.enqueue_trial(point_of(o.law, dims, base_controller(o.law)), skip_if_exists=True)
            if o.warm_start is not None:
                start = warm_start_point(o.warm_start, settings, storage, dims)
                study.enqueue_trial(start, skip_if_exists=True)
                print(f'warm start from {o.warm_start}: {start}', file=sys.stderr)
    except (StorageError, StudyMismatch) as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    if '://' not in storage:
        left = fail_abandoned(study)
        if left:
            print(
                f'trial(s) {left} were left running by a process that died: marked failed',
                file=sys.stderr,
            )
    command = portable_command(sys.argv[1:] if args is None else args)
    print(
        f'tune {o.law}: {o.trials} trials, {o.jobs} worker(s), seed {o.seed}, {o.sampler}; study '
        f"'{name}' in {storage}",
        file=sys.stderr,
    )
    t0 = time.monotonic()
    try:
        run_workers(settings, storage, name, Progress(o.trials))
    except KeyboardInterrupt:
        print(
            f'\ninterrupted: the finished trials are kept in {storage}; the same command resumes',
            file=sys.stderr,
        )
        return 130
    wall = time.monotonic() - t0
    study = make_study(settings, storage, name)
    best = best_feasible(study)
    print(f'\n{_finished(study)} trials in {wall:.0f} s', file=sys.stderr)
    if best is None:
        print('error: no trial met the budget', file=sys.stderr)
        return 1
    params = out / f'{study_name(TuneSettings(law=o.law, feedforward=o.feedforward))}.yaml'
    params.write_text(params_file_text(settings, best, command, dims))
    print(f'best trial {best.number}: objective {best.values[0]:.4f} -> {params}')
    if settings.pareto:
        front = pareto_front(study)
        print(
            f'Pareto front: {len(front)} trials, torque-rate ratio '
            f'{front[0].values[1]:.3g} .. {front[-1].values[1]:.3g}, objective '
            f'{front[0].values[0]:.4g} .. {front[-1].values[0]:.4g}'
        )
    if not o.no_report:
        from .report import write_tune_report

        print(f'report: {write_tune_report(study, settings, best, dims, out, wall)}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
