"""
One fair tuner for every control law: the same objective, budget, trials and seed policy.

    ros2 run vsfuzzy_tuning tune --law vsfuzzy --trials 300 --jobs 2     (or scripts/tune)

What is tuned: see vsfuzzy_tuning.space (the variable-structure laws' boxes hold "never switch",
the fuzzy PD they contain).  What is scored and budgeted: see vsfuzzy_tuning.objective: the true
ISE over the exact floor of the reading on the training scenarios, worst of three friction plants,
plus the hold error beyond one count; the torque-rate RMS of what the law adds to the path's own
torque, over the run and over the hold, within a budget.  ``--feedforward model`` tunes the law
with the model's inverse dynamics added (the payload of each scenario in the model). ``--pareto``
tunes the objective against the torque-rate RMS (two objectives, Optuna's multi-objective TPE) and
keeps the front instead of one best.  A new study's first trial is its law's defaults (the paper's
Table 1 scales; the PID's shipped gains, themselves an earlier tuning); ``--warm-start LAW|FILE``
enqueues another law's best (its study in the same storage) or a params file next: a
variable-structure law started from the tuned fuzzy PD tries that fuzzy PD (switching ``never``),
so its best is never worse on the training objective.

With ``--tune-surface`` (fuzzy laws), as MATLAB's ``tunefis``, also the surface: the output
singletons NS / PS (odd-symmetric and monotone by construction: at -+c with 0 < c < 1) and the
inner breakpoints of E and DE (NS / PS at -+b, the partition reshaped to stay one); the tables are
rebuilt per trial (about 2 ms) and the shape becomes the controller's ``shape.*`` parameters.

Optuna, TPE by default (CMA-ES selectable, single objective); seeded, so a study with a seed and
one worker is reproducible (worker i samples with seed + i).  The study lives in an Optuna storage
(``--storage``, default a journal file in the output folder; see vsfuzzy_tuning.storage): the
trials run in ``--jobs`` worker processes; SIGINT, SIGTERM or SIGHUP keeps every finished trial
(the workers tell the trials under way failed and end, any still alive 12 s later is killed: none
is left running), a worker whose command is killed hears it at once (PR_SET_PDEATHSIG) and ends
as on SIGTERM, and the same command resumes, failing first the trials left running by a process
that is gone.  Several machines can share one study through one storage URL (a PostgreSQL
server: docs/tuning.md).
``--trials N`` is exactly N complete trials in the study, with any number of workers.  A study
remembers what it tunes — the law, the budget, the objective, the training set, feedforward and
Pareto — and a resume that asks for anything else is refused, naming both.

Exit codes: 0 tuned (the best feasible trial, or the front, written); 1 no trial met the budget,
or the storage failed mid-study (one line: which and why; the same command resumes once it
answers); 2 bad options, an unusable storage (unknown scheme, a missing driver, an unreachable
server) or a study made for other settings; 128 + N stopped by signal N (130 SIGINT, 143 SIGTERM,
129 SIGHUP; the finished trials kept).
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import os
from pathlib import Path
import shlex
import sys
import time

from scara_model import load_model

from .objective import (
    constraint_names,
    Evaluator,
    FEEDFORWARD,
    fixed_values,
    identification_values,
    PLANTS,
    Settings,
)
from .space import base_controller, controller_values, Dimension, LAWS, point_of, search_space
from .storage import (
    check_storage,
    failure_reason,
    GRACE_S,
    Heartbeat,
    owner,
    reclaim,
    storage_for,
    StorageError,
)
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


IDENTITY_KEY = 'vsfuzzy.settings'


OBJECTIVE = 'ise/exact floor + steady counts beyond 1; budget on tau - tau_path, run and hold'


def space_of(settings: TuneSettings) -> list[Dimension]:
    """Return the search space a study's settings describe."""
    return search_space(
        settings.law,
        load_model(),
        tune_surface=settings.tune_surface,
        feedforward=settings.feedforward == 'model',
        identification=settings.identification != 'none',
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
        'identification': settings.identification,
        'pareto': settings.pareto,
        'torque_rate_budget': list(settings.torque_rate_budget),
        'saturation_budget': settings.saturation_budget,
        'switch_budget': settings.switch_budget,
        'steady_weight': settings.steady_weight,
        'robust': settings.robust,
        'training': [list(t) for t in settings.training],
        'tune_surface': settings.tune_surface,
        'dimensions': [d.name for d in space_of(settings)],
        # Only when set: a study made before the impact budget existed resumes as it was.
        **(
            {'impact_budget': settings.impact_budget}
            if settings.impact_budget is not None
            else {}
        ),
        **({'fixed': fixed_values(settings)} if settings.fixed else {}),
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
        from vsfuzzy_params import ParameterError

        x = {d.name: d.suggest(trial) for d in dims}
        try:
            score = evaluator.score(controller_values(settings.law, dims, x))
        except ParameterError as exc:  # a point the controller refuses: a failed trial, said why
            trial.set_user_attr('refused', str(exc))
            return None
        constraints = score.constraints
        if settings.pareto:  # the torque rate is an objective: only saturation limits
            constraints = [
                c if not k.startswith(('torque_rate', 'hold_torque_rate')) else 0.0
                for k, c in zip(constraint_names(settings), constraints)
            ]
        for key, c in zip(constraint_names(settings), constraints):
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


STOP_SIGNALS = ('SIGINT', 'SIGTERM', 'SIGHUP')
STOP_BOUND_S = 10  # s a worker may take to end when asked (its trial told failed), then killed


class Stopped(Exception):
    """The command was asked to stop by a signal (SIGINT, SIGTERM, SIGHUP): exit 128 + it."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


class StorageFailure(Exception):
    """The storage failed mid-study; the message says, on one line, what failed and why."""


class WorkerFailure(Exception):
    """A worker process ended with an error that is not the storage's (its Traceback printed)."""


def _die_with_parent(parent_pid: int) -> None:
    """Have the kernel send this process SIGTERM when its parent ends (PR_SET_PDEATHSIG)."""
    import ctypes
    import signal

    pr_set_pdeathsig = 1
    ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, int(signal.SIGTERM), 0, 0, 0)
    if os.getppid() != parent_pid:  # the parent ended before the request
        os.kill(os.getpid(), signal.SIGTERM)


def _stop_worker_on_signals() -> None:
    """
    SIGINT, SIGTERM, SIGHUP end a worker: KeyboardInterrupt once (its trial told failed).

    Whatever the worker then waits for, SIGALRM ends it STOP_BOUND_S later.
    """
    import signal

    def stop(signum, frame):
        for name in STOP_SIGNALS:
            signal.signal(getattr(signal, name), signal.SIG_IGN)
        signal.alarm(STOP_BOUND_S)
        raise KeyboardInterrupt

    for name in STOP_SIGNALS:
        signal.signal(getattr(signal, name), stop)


def _worker_process(settings, storage: str, name: str, worker: int, parent: int, errors) -> None:
    """
    Run a spawned worker: trials until the study is full, ended by a signal or its parent's end.

    A storage failure is sent to the parent as one line (``errors``) and ends it with exit 1.
    Once stopped (its trial told, every write of the storage made) it ends at once, without the
    interpreter's clean-up.
    """
    _stop_worker_on_signals()
    _die_with_parent(parent)
    try:
        worker_main(settings, storage, name, worker)
    except KeyboardInterrupt:
        _end_now(0)
    except Exception as exc:
        reason = failure_reason(exc)
        if reason is None:
            raise
        try:
            errors.put(reason)
        except OSError:
            pass  # the parent is gone
        _end_now(1)


def _end_now(code: int) -> None:
    sys.stderr.flush()
    os._exit(code)


def _tell_failed(study, trial) -> None:
    import optuna

    study.tell(trial, state=optuna.trial.TrialState.FAIL)


def _run_trial(study, trial, objective, settings: TuneSettings) -> None:
    """
    Run one asked trial with its heartbeat; one beyond the N slots is told failed, not run.

    Who runs it is recorded (user attribute ``worker``) after its first beat.
    """
    beat = Heartbeat(study, trial)
    try:
        trial.set_user_attr('worker', owner())
        complete, running = _counts(study)
        if complete + sum(1 for n in running if n < trial.number) >= settings.trials:
            trial.set_user_attr('not_run', 'the study had its trials')
            value = None
        else:
            value = objective(trial)
    except BaseException:
        beat.stop()
        _tell_failed(study, trial)
        raise
    beat.stop()
    if value is None:
        _tell_failed(study, trial)
    else:
        study.tell(trial, value)


def worker_main(settings: TuneSettings, storage: str, name: str, worker: int) -> None:
    """
    One worker: trials until the study holds exactly ``settings.trials`` complete ones.

    A trial is asked for first (the storage numbers it atomically), then counted: one beyond the
    N slots (another worker took the last) is marked failed without being run.  While the last
    slots are under way elsewhere it waits, failing every HEARTBEAT_S the trials of processes
    that are gone (:func:`vsfuzzy_tuning.storage.reclaim`).  An exception (KeyboardInterrupt too)
    marks the trial under way failed first.
    """
    import warnings

    from .storage import HEARTBEAT_S

    # The heartbeat is beaten here (storage.Heartbeat), not by Study.optimize.
    warnings.filterwarnings('ignore', message='Heartbeat of storage is supposed to be used')
    os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
    study = make_study(settings, storage, name, worker)
    dims = space_of(settings)
    objective = _objective(settings, Evaluator(settings), dims)
    next_reclaim = 0.0
    while True:
        complete, running = _counts(study)
        if complete >= settings.trials:
            return
        if complete + len(running) >= settings.trials:  # the last slots are under way
            if time.monotonic() >= next_reclaim:
                reclaim(study)
                next_reclaim = time.monotonic() + HEARTBEAT_S
            time.sleep(0.2)
            continue
        _run_trial(study, study.ask(), objective, settings)


class _Signals:
    """
    While active, SIGINT / SIGTERM / SIGHUP are recorded (``signum``) instead of acting.

    ``raising``: the first one also raises Stopped (outside the loop that polls ``signum``);
    later ones are only recorded, so the stop they asked for is not cut short.
    """

    def __init__(self, raising: bool = True) -> None:
        self.signum: int | None = None
        self.raising = raising
        self._old: dict = {}

    def _handler(self, signum, frame) -> None:
        first = self.signum is None
        if first:
            self.signum = signum
        if first and self.raising:
            self.raising = False
            raise Stopped(signum)

    def __enter__(self) -> '_Signals':
        import signal

        for name in STOP_SIGNALS:
            sig = getattr(signal, name)
            self._old[sig] = signal.signal(sig, self._handler)
        return self

    def __exit__(self, *exc) -> None:
        import signal

        for sig, old in self._old.items():
            signal.signal(sig, old)


def _stop_workers(procs) -> None:
    """SIGTERM every live worker; kill any still alive STOP_BOUND_S + 2 s later."""
    import signal

    for p in procs:
        if p.is_alive():
            os.kill(p.pid, signal.SIGTERM)
    deadline = time.monotonic() + STOP_BOUND_S + 2.0
    for p in procs:
        p.join(timeout=max(deadline - time.monotonic(), 0.0))
    for p in procs:
        if p.is_alive():
            p.kill()
            p.join(timeout=5.0)


def _watch(procs, errors, signals: _Signals, study, progress) -> None:
    """Until every worker has ended: progress each second; raise at a signal or a failure."""
    from multiprocessing.connection import wait

    last = 0.0
    while any(p.is_alive() for p in procs):
        wait([p.sentinel for p in procs if p.is_alive()], timeout=0.25)
        if signals.signum is not None:
            raise Stopped(signals.signum)
        if not errors.empty():
            raise StorageFailure(errors.get())
        for w, p in enumerate(procs):
            if p.exitcode not in (None, 0):
                raise WorkerFailure(f'worker {w} ended with exit code {p.exitcode}')
        if progress is not None and time.monotonic() - last >= 1.0:
            last = time.monotonic()
            try:
                progress(study)
            except Exception as exc:
                reason = failure_reason(exc)
                if reason is None:
                    raise
                raise StorageFailure(reason) from None
    if signals.signum is not None:  # the workers had it too (a terminal's Ctrl-C, its hang-up)
        raise Stopped(signals.signum)
    if not errors.empty():
        raise StorageFailure(errors.get())


def run_workers(settings: TuneSettings, storage: str, name: str, progress=None) -> None:
    """
    ``settings.jobs`` worker processes on one study; ``progress(study)`` every second.

    Stopped (a signal), StorageFailure (one line) or WorkerFailure end every worker first
    (SIGTERM: each tells its trial failed; killed after STOP_BOUND_S).  A worker notices its
    parent's end (PR_SET_PDEATHSIG) and ends as on SIGTERM.
    """
    study = make_study(settings, storage, name)
    ctx = mp.get_context('spawn')
    errors = ctx.SimpleQueue()
    procs = [
        ctx.Process(
            target=_worker_process,
            args=(settings, storage, name, w, os.getpid(), errors),
            daemon=True,
        )
        for w in range(settings.jobs)
    ]
    with _Signals(raising=False) as signals:
        try:
            for p in procs:
                p.start()
            _watch(procs, errors, signals, study, progress)
        except BaseException:
            _stop_workers(procs)
            raise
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

    values = {**fixed_values(settings), **controller_values(settings.law, dims, trial.params)}
    header = (
        f'# Tuned {settings.law} controller: {command}\n'
        f'# seed {settings.seed}, {settings.trials} trials, sampler {settings.sampler}, trial '
        f'{trial.number}, objective {trial.values[0]:.6g} (sum of ISE / exact floor + hold '
        'counts beyond 1)\n'
        f'# budget: torque-rate RMS of tau - tau_path <= {list(settings.torque_rate_budget)} N m '
        f'(run and hold), <= {settings.switch_budget:g} PD <-> PID per s of hold, saturation <= '
        f'{settings.saturation_budget:.0%} of samples; robust over '
        f'friction x{[p[0] for p in PLANTS]}'
        + (
            f'; impact ISE <= {settings.impact_budget:g} mm^2 s'
            if settings.impact_budget is not None
            else ''
        )
        + '\n'
    )
    if settings.feedforward == 'model' and settings.identification != 'none':
        values['feedforward.mode'] = 'model'
        values.update(identification_values(settings, values))
        header += (
            "# with the model's feedforward and online identification "
            f'({settings.identification}): tuned with the payload unknown to the model\n'
        )
    elif settings.feedforward == 'model':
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
    return ' '.join(['scripts/tune', *(shlex.quote(a) for a in out)])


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
    parser = _parser()
    o = parser.parse_args(sys.argv[1:] if args is None else args)
    settings = _settings(o, parser)
    name = o.study_name or study_name(settings)
    out = o.out or Path(os.environ.get('VSFUZZY_BAGS', 'bags')) / f'tune-{name}'
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        print(f'error: cannot create {out}: {exc.strerror}', file=sys.stderr)
        return 2
    storage = o.storage or str(out / 'study.journal')
    command = portable_command(sys.argv[1:] if args is None else args)
    with _Signals() as signals:
        try:
            return _tune(o, settings, name, out, storage, command)
        except Stopped as stop:
            signals.raising = False  # a second signal does not cut the stop short
            return _stopped(stop.signum, settings, storage, name)
        except (StorageFailure, WorkerFailure) as exc:
            signals.raising = False
            return _failed(storage, exc)
        except Exception as exc:
            signals.raising = False
            if failure_reason(exc) is None:
                raise
            return _failed(storage, exc)


def _parser() -> argparse.ArgumentParser:
    """Return the command line of ``tune``: the study, the objective, the law, the output."""
    parser = argparse.ArgumentParser(
        prog='tune',
        description=__doc__.split('\n\n')[0],
        epilog='\n\n'.join(__doc__.split('\n\n')[1:]),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _study_arguments(parser)
    _objective_arguments(parser)
    _law_arguments(parser)
    _output_arguments(parser)
    return parser


def _study_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the law, the number of trials, the workers, the seed and the sampler."""
    from vsfuzzy_params.cli import number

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


def _objective_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the budgets and the weight of the steady-state error in the objective."""
    from vsfuzzy_params.cli import number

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
        '--fixed',
        action='append',
        default=[],
        metavar='KEY=VALUE',
        help='a controller parameter held in every trial and written into the file, not tuned '
        "(VALUE as YAML, e.g. 'stiffening.kp=[5000, 1000]'); repeatable",
    )
    parser.add_argument(
        '--impact-budget',
        type=number(0.0, 1e6, lo_exclusive=True),
        default=None,
        metavar='MM2S',
        help='also run the impact scenario (a 100 N push for 20 ms) and keep its true ISE at '
        'most MM2S mm^2 s (default: not run)',
    )
    parser.add_argument(
        '--steady-weight',
        type=number(0.0, 100.0),
        default=1.0,
        help='weight of the mean hold error in resolver counts beyond one count, against the '
        'ISE in exact floors (default 1)',
    )


def _law_arguments(parser: argparse.ArgumentParser) -> None:
    """Add what the law includes: feedforward, identification, Pareto, warm start, surface."""
    parser.add_argument(
        '--feedforward',
        choices=FEEDFORWARD,
        default='none',
        help="model: the law with the model's inverse dynamics added (each scenario's payload "
        'in the model)',
    )
    parser.add_argument(
        '--identification',
        choices=('none', 'payload', 'payload_friction'),
        default='none',
        help='with --feedforward model: the law identifies the payload (and the friction) online, '
        'every training run with the payload unknown to the model (default none)',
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


def _output_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the output folder, the storage, the study's name and the report switch."""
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


def _fixed(items: list[str], parser: argparse.ArgumentParser) -> dict:
    """Return --fixed KEY=VALUE items as parameters; exit 2 naming a malformed one."""
    import yaml

    fixed = {}
    for item in items:
        key, sep, text = item.partition('=')
        try:
            value = yaml.safe_load(text) if sep else None
        except yaml.YAMLError:
            value = None
        if not key or value is None:
            parser.error(f'--fixed {item!r}: KEY=VALUE is needed, VALUE as YAML')
        fixed[key.strip()] = value
    return fixed


def _settings(o: argparse.Namespace, parser: argparse.ArgumentParser) -> TuneSettings:
    """Return the study's settings from the command line; exit 2 for options that conflict."""
    if o.identification != 'none' and o.feedforward != 'model':
        parser.error('--identification needs --feedforward model (it identifies what it feeds)')
    if o.pareto and o.sampler == 'cmaes':
        parser.error('--pareto needs --sampler tpe (CMA-ES tunes one objective)')
    if o.tune_surface and o.law == 'pid':
        parser.error(
            '--tune-surface tunes a fuzzy surface: use it with vsfuzzy, vsfuzzy_soft or fuzzy_pd'
        )
    try:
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
            identification=o.identification,
            impact_budget=o.impact_budget,
            fixed=_fixed(o.fixed, parser),
        )
    except ValueError as exc:  # a --fixed parameter the controller refuses (ParameterError)
        parser.error(f'--fixed: {exc}')
    tuned = {d.param for d in space_of(settings)} | {'controller', 'feedforward.mode'}
    for key, _ in settings.fixed:
        if key in tuned or key.startswith('identification.'):
            parser.error(f'--fixed {key}: the study sets it (a tuned dimension or the law itself)')
    return settings


def _failed(storage: str, exc: Exception) -> int:
    """Say on one line that the storage (or a worker) failed mid-study; return 1."""
    if isinstance(exc, WorkerFailure):
        print(f'\nerror: {exc}', file=sys.stderr)
        return 1
    reason = str(exc) if isinstance(exc, StorageFailure) else failure_reason(exc)
    print(
        f'\nerror: storage {storage} failed: {reason}; the finished trials are kept: '
        'the same command resumes once it answers (and fails the trials that were under way)',
        file=sys.stderr,
    )
    return 1


def _stopped(signum: int, settings: TuneSettings, storage: str, name: str) -> int:
    """After a signal (the workers ended): fail what they left running; return 128 + signum."""
    import signal

    try:
        reclaim(make_study(settings, storage, name))
    except Exception as exc:
        if failure_reason(exc) is None:
            raise  # the storage failing too: its trials are failed on resume
    print(
        f'\ninterrupted ({signal.Signals(signum).name}): the finished trials are kept in '
        f'{storage}; the same command resumes',
        file=sys.stderr,
    )
    return 128 + signum


def _start(o, settings: TuneSettings, name: str, storage: str, dims):
    """Check the storage, open the study (a new one: its first trials), fail what was left."""
    check_storage(storage)
    study = make_study(settings, storage, name)
    if not study.trials:  # a new study: the law's defaults first, then a warm start
        study.enqueue_trial(point_of(o.law, dims, base_controller(o.law)), skip_if_exists=True)
        if o.warm_start is not None:
            start = warm_start_point(o.warm_start, settings, storage, dims)
            study.enqueue_trial(start, skip_if_exists=True)
            print(f'warm start from {o.warm_start}: {start}', file=sys.stderr)
    left = reclaim(study)
    if left.failed:
        print(
            f'trial(s) {left.failed} were left running by a process that is gone: marked failed',
            file=sys.stderr,
        )
    if left.running:
        where = ', '.join(f'{n} ({w})' for n, w in sorted(left.running.items()))
        print(
            f'trial(s) {where} are under way in other processes: counted; one whose process is '
            f'gone is failed once its heartbeat is {GRACE_S} s old',
            file=sys.stderr,
        )
    return study


def _tune(o, settings: TuneSettings, name: str, out: Path, storage: str, command: str) -> int:
    """Run the command after its options: the workers, then the best and the report."""
    dims = space_of(settings)
    try:
        _start(o, settings, name, storage, dims)
    except (StorageError, StudyMismatch) as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    print(
        f'tune {o.law}: {o.trials} trials, {o.jobs} worker(s), seed {o.seed}, {o.sampler}; study '
        f"'{name}' in {storage}",
        file=sys.stderr,
    )
    t0 = time.monotonic()
    run_workers(settings, storage, name, Progress(o.trials))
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
