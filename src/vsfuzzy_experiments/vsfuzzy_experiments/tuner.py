"""
One fair tuner for every control law: the same objective, budget, trials and seed policy.

    ros2 run vsfuzzy_experiments tune --law vsfuzzy --trials 300 --jobs 2     (or scripts/tune)

What is tuned (per axis): ``vsfuzzy`` the four scales of ``scaling`` (Table 1's e, e_dot, integral
and output), the switching ``threshold`` and ``max_steady_state_error``; ``vsfuzzy_soft`` the same
with ``switching.mode: soft`` and its four breakpoints instead of the crisp pair; ``fuzzy_pd`` its
three scales; ``pid`` kp, ki, kd.  Ranges are log-uniform, around the paper's values (or the
Ziegler-Nichols gains) by one to two decades either way.

Objective (minimised, printed in the report): over the training scenarios (square 200 and 400 mm/s,
the joint move with no payload and with 3.76 kg) the sum of each scenario's ISE divided by the ISE
of the paper-scaled ``vsfuzzy`` on it, plus ``--steady-weight`` x the final error in resolver
counts (both axes, at the end of the hold).  Robust: each trial also runs on plants with the
Coulomb and viscous friction x0.7 and x1.3 and every scenario scores its worst plant.

Budget (the same for every law): on every training run and axis, the RMS of the sample-to-sample
torque change at most ``--torque-rate-budget`` (default 5 N m base, 1 N m upper) and saturation on
at most 1 % of the samples.  A trial beyond it is infeasible (Optuna constraints), never the best.

With ``--tune-surface`` (fuzzy laws), as MATLAB's ``tunefis``, also the surface: the output
singletons NS / PS (odd-symmetric and monotone by construction: at -+c with 0 < c < 1) and the
inner breakpoints of E and DE (NS / PS at -+b, the partition reshaped to stay one); the tables are
rebuilt per trial (about 2 ms) and the shape becomes the controller's ``shape.*`` parameters.

Optuna, TPE by default (CMA-ES selectable); seeded, so a study with a seed and one worker is
reproducible (worker i samples with seed + i).  The study lives in an Optuna storage
(``--storage``, default a journal file in the output folder): Ctrl-C keeps every finished trial
(the trials under way are marked failed on the way out: none is left running), the same command
resumes, and several machines can share one study through one storage URL.  ``--trials N`` is
exactly N complete trials in the study, with any number of workers.  A study remembers what it
tunes — the law, the budget, the objective and the training set — and a resume that asks for
anything else is refused, naming both.

Exit codes: 0 tuned (the best feasible trial written); 1 no trial met the budget; 2 bad options,
an unusable storage (unknown scheme, a missing driver, an unreachable server) or a study made for
other settings; 130 interrupted (the finished trials kept).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
import math
import multiprocessing as mp
import os
from pathlib import Path
import sys
import time
from typing import Any

import numpy as np
from scara_model import load_model, ScaraModel

from .experiment import run_in_process, Scenario
from .metrics import compute_metrics

__all__ = [
    'LAWS',
    'TuneSettings',
    'Dimension',
    'search_space',
    'Evaluator',
    'make_study',
    'check_storage',
    'StorageError',
    'StudyMismatch',
    'run_workers',
    'best_feasible',
    'params_file_text',
    'main',
]

LAWS = ('vsfuzzy', 'vsfuzzy_soft', 'fuzzy_pd', 'pid')
TRAINING = (
    ('square_200', None),
    ('square_400', None),
    ('joint_move', 'none'),
    ('joint_move', 'paper'),
)
HELD_OUT = tuple(
    (f'{shape}_{speed}', payload)
    for shape in ('triangle', 'hexagon')
    for speed in (200, 400)
    for payload in ('none', 'paper')
) + (('impact', None),)
PLANTS = ((1.0, 1.0), (0.7, 0.7), (1.3, 1.3))  # (Coulomb, viscous) scale
CONSTRAINT_NAMES = ('torque_rate_base', 'torque_rate_upper', 'saturation_base', 'saturation_upper')


@dataclass(frozen=True)
class Dimension:
    """One tuned number: ``param`` (a controller parameter, an array) at ``axis``, in [lo, hi]."""

    param: str
    axis: int  # -1: a scalar parameter (the surface's shape, shared by both axes)
    lo: float
    hi: float
    log: bool = True

    @property
    def name(self) -> str:
        return self.param if self.axis < 0 else f'{self.param}[{self.axis}]'


SURFACE_DIMS = (
    Dimension('shape.output', -1, 0.1, 0.9, log=False),
    Dimension('shape.error', -1, 0.1, 0.9, log=False),
    Dimension('shape.error_rate', -1, 0.1, 0.9, log=False),
)


def search_space(law: str, model: ScaraModel, *, tune_surface: bool = False) -> list[Dimension]:
    """
    Return the dimensions of a law (see the module docstring).

    With ``tune_surface`` (fuzzy laws) also the surface's shape: the output singletons and the
    inner breakpoints of E and DE.
    """
    if tune_surface and law == 'pid':
        raise ValueError('--tune-surface tunes a fuzzy surface: not for the pid law')
    dims = list(SURFACE_DIMS) if tune_surface else []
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
        elif law == 'vsfuzzy_soft':
            dims += scales + [
                Dimension('scaling.error_integral', j, 1e-6, 1e-2),
                Dimension('switching.soft.rate_full', j, 3e-6, 1e-4),
                Dimension('switching.soft.rate_zero', j, 3e-5, 3e-3),
                Dimension('switching.soft.error_full', j, 2e-4, 0.01),
                Dimension('switching.soft.error_zero', j, 5e-4, 0.05),
            ]
        else:
            raise ValueError(f"law must be one of {', '.join(LAWS)}, got '{law}'")
    return dims


def base_controller(law: str) -> dict[str, Any]:
    return {
        'controller': 'vsfuzzy' if law.startswith('vsfuzzy') else law,
        **({'switching.mode': 'soft'} if law == 'vsfuzzy_soft' else {}),
    }


def controller_values(law: str, dims: list[Dimension], x: dict[str, float]) -> dict[str, Any]:
    """Return the controller parameters at a point of the search space (defaults elsewhere)."""
    from vsfuzzy_controller.settings import default_parameters

    defaults = default_parameters()
    values = base_controller(law)
    for d in dims:
        if d.axis < 0:
            values[d.param] = float(x[d.name])
        else:
            values.setdefault(d.param, list(defaults[d.param]))[d.axis] = float(x[d.name])
    if law == 'vsfuzzy_soft':
        for j in (0, 1):  # each "full" below its "zero": sampled as a fraction
            for kind in ('rate', 'error'):
                full, zero = f'switching.soft.{kind}_full', f'switching.soft.{kind}_zero'
                values[full][j] = min(values[full][j], 0.9 * values[zero][j])
    return values


@dataclass
class TuneSettings:
    law: str = 'vsfuzzy'
    trials: int = 300
    jobs: int = 2
    seed: int = 1
    sampler: str = 'tpe'
    torque_rate_budget: tuple[float, float] = (5.0, 1.0)
    saturation_budget: float = 0.01
    steady_weight: float = 0.05
    robust: bool = True
    training: tuple = TRAINING
    tune_surface: bool = False


def scenario_for(name: str, payload: str | None) -> Scenario:
    s = Scenario.load(name)
    return s.with_overrides(payload=payload) if payload else s


class Evaluator:
    """Scores controller parameters on the training set (pure computation, in-process runs)."""

    def __init__(self, settings: TuneSettings, model: ScaraModel | None = None) -> None:
        from vsfuzzy_controller.controllers import make_surface
        from vsfuzzy_controller.fuzzy import load_rule_base

        self.settings = settings
        self.model = model or load_model()
        self.knowledge = load_rule_base(None)
        self.surface = make_surface(self.knowledge, 'paper')
        self.scenarios = [scenario_for(n, p) for n, p in settings.training]
        self.counts = np.array([j.radians_per_count for j in self.model.joints])
        self.reference = [
            self._run(s, {'controller': 'vsfuzzy'}, PLANTS[0])[0] for s in self.scenarios
        ]

    def surface_for(self, controller: dict):
        """
        Return the tables of a configuration.

        The paper's, or rebuilt for a reshaped surface (~2 ms).
        """
        from vsfuzzy_controller.controllers import make_surface
        from vsfuzzy_controller.fuzzy import reshape_knowledge

        shape = {k.split('.')[1]: v for k, v in controller.items() if k.startswith('shape.')}
        return (
            make_surface(reshape_knowledge(self.knowledge, **shape), 'paper')
            if shape
            else self.surface
        )

    def _run(self, scenario: Scenario, controller: dict, plant: tuple[float, float], surface=None):
        s = Scenario(
            scenario.name,
            planner=scenario.planner,
            sim={
                **scenario.sim,
                'friction_scale.coulomb': plant[0],
                'friction_scale.viscous': plant[1],
            },
            controller={**scenario.controller, **controller},
        )
        run = run_in_process(
            s,
            self.model,
            surface=None if controller.get('controller') == 'pid' else (surface or self.surface),
        )
        m = compute_metrics(run, self.model)
        d = np.diff(run.torque, axis=0)
        rate = np.sqrt(np.mean(d * d, axis=0))
        saturated = np.mean(run.saturated, axis=0)
        final = np.abs(run.theta_ref[-1] - run.theta_true[-1]) / self.counts
        return m.ise_mm2s, rate, saturated, final

    def score(self, controller: dict) -> tuple[float, list[float], dict]:
        """(objective, constraint values (<= 0 feasible), per-scenario details)."""
        st = self.settings
        plants = PLANTS if st.robust else PLANTS[:1]
        objective, worst_rate, worst_sat, details = 0.0, np.zeros(2), np.zeros(2), {}
        surface = None if controller.get('controller') == 'pid' else self.surface_for(controller)
        for scenario, ref_ise in zip(self.scenarios, self.reference):
            worst = 0.0
            for plant in plants:
                ise, rate, sat, final = self._run(scenario, controller, plant, surface)
                term = (
                    ise / ref_ise if ise is not None and math.isfinite(ise) else 1e6
                ) + st.steady_weight * float(final.sum())
                worst = max(worst, term)
                worst_rate, worst_sat = np.maximum(worst_rate, rate), np.maximum(worst_sat, sat)
            details[scenario.name] = worst
            objective += worst
        constraints = [float(worst_rate[j] - st.torque_rate_budget[j]) for j in (0, 1)] + [
            float(worst_sat[j] - st.saturation_budget) for j in (0, 1)
        ]
        return objective, constraints, details


# ---- the study
# ------------------------------------------------------------------------------------


def _sampler(settings: TuneSettings, worker: int):
    import optuna

    seed = settings.seed + worker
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


def study_identity(settings: TuneSettings) -> dict:
    """Return what a study is about (law, budget, objective, training set, search space)."""
    return {
        'law': settings.law,
        'torque_rate_budget': list(settings.torque_rate_budget),
        'saturation_budget': settings.saturation_budget,
        'steady_weight': settings.steady_weight,
        'robust': settings.robust,
        'training': [list(t) for t in settings.training],
        'tune_surface': settings.tune_surface,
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
        direction='minimize',
        sampler=_sampler(settings, worker),
        load_if_exists=True,
    )
    wanted = study_identity(settings)
    have = study.user_attrs.get(IDENTITY_KEY)
    if have is None:
        study.set_user_attr(IDENTITY_KEY, wanted)
    elif have != wanted:
        diff = sorted(k for k in set(have) | set(wanted) if have.get(k) != wanted.get(k))
        raise StudyMismatch(
            f"study '{name}' in {storage} tunes "
            + ', '.join(f'{k}={have.get(k)}' for k in diff)
            + '; this command asks for '
            + ', '.join(f'{k}={wanted.get(k)}' for k in diff)
            + ': resume it with its own settings, or use another --study-name or --storage'
        )
    return study


def _objective(settings: TuneSettings, evaluator: Evaluator, dims: list[Dimension]):
    def objective(trial) -> float:
        x = {d.name: trial.suggest_float(d.name, d.lo, d.hi, log=d.log) for d in dims}
        value, constraints, details = evaluator.score(controller_values(settings.law, dims, x))
        for key, c in zip(CONSTRAINT_NAMES, constraints):
            trial.set_constraint(key, c)
        trial.set_user_attr('constraints', constraints)
        trial.set_user_attr('details', details)
        # CMA-ES has no constraints: an infeasible point still may not win (best_feasible skips
        # it), and its value is pushed up so the search leaves it.
        feasible = all(c <= 0.0 for c in constraints)
        return (
            value
            if feasible or settings.sampler == 'tpe'
            else value + 100.0 * (1 + max(constraints))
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
    dims = search_space(settings.law, load_model(), tune_surface=settings.tune_surface)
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


def best_feasible(study):
    import optuna

    done = [
        t
        for t in study.get_trials(deepcopy=False)
        if t.state == optuna.trial.TrialState.COMPLETE
        and all(c <= 0.0 for c in t.user_attrs.get('constraints', [1.0]))
    ]
    return min(done, key=lambda t: t.value) if done else None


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
        f'{trial.number}, objective {trial.value:.6g}\n'
        f'# budget: torque-rate RMS <= {list(settings.torque_rate_budget)} N m, saturation <= '
        f'{settings.saturation_budget:.0%} of samples; robust over friction '
        f'x{[p[0] for p in PLANTS]}\n'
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
    """Return the command as a tuned file's header says it: without this machine's paths."""
    out, skip = [], False
    for a in argv:
        if skip:
            skip = False
            continue
        if a in ('--out', '--storage'):
            skip = True
            continue
        if a.startswith(('--out=', '--storage=')):
            continue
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
            f'{"-" if best is None else f"{best.value:.4f}"}, {rate:5.1f} trials/min, ETA '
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
        '--steady-weight',
        type=number(0.0, 100.0),
        default=0.05,
        help='weight of the final error in resolver counts in the objective',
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
        robust=not o.no_robust,
        tune_surface=o.tune_surface,
    )
    if o.tune_surface and o.law == 'pid':
        parser.error(
            '--tune-surface tunes a fuzzy surface: use it with vsfuzzy, vsfuzzy_soft or fuzzy_pd'
        )
    out = o.out or Path(os.environ.get('VSFUZZY_BAGS', 'bags')) / f'tune-{o.law}'
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        print(f'error: cannot create {out}: {exc.strerror}', file=sys.stderr)
        return 2
    storage = o.storage or str(out / 'study.journal')
    name = o.study_name or o.law
    try:
        check_storage(storage)
        study = make_study(settings, storage, name)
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
    dims = search_space(o.law, load_model(), tune_surface=o.tune_surface)
    params = out / f'{o.law}.yaml'
    params.write_text(params_file_text(settings, best, command, dims))
    print(f'best trial {best.number}: objective {best.value:.4f} -> {params}')
    if not o.no_report:
        from .tune_report import write_tune_report

        print(f'report: {write_tune_report(study, settings, best, dims, out, wall)}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
