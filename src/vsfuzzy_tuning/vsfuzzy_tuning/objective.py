"""
What the tuner minimises and what it may not exceed, the same for every law.

Objective (minimised): over the training scenarios (square 200 and 400 mm/s, the joint move with
no payload and with 3.76 kg), each scenario's true ISE in multiples of its exact floor (the least
measured ISE any controller can show with the controller's reading: at every sample the Cartesian
error of the reading nearest the reference; vsfuzzy_analysis.metrics.exact_floor), plus
``steady_weight`` x the mean |e| over the
final hold in resolver counts beyond a one-count dead band (both joints; a law that stands within
a count pays nothing).  The ISE dominates: it is >= ~1 per scenario, the steady part is 0 unless
the arm stands more than a count off.  Robust: each scenario also runs on plants with the
Coulomb and viscous friction x0.7 and x1.3 and scores its worst plant.

Budget (what a law adds, not what the path needs): tau - tau_path, tau_path the inverse dynamics
of the desired trajectory with the arm's payload (the same for every law, with or without
feedforward); on every training run and joint its torque-rate RMS at most ``torque_rate_budget``
(default 5 N m base, 1 N m upper), over the whole run and over the hold alone (standstill
chatter), at most ``switch_budget`` PD <-> PID changes per second of hold (default 5: a law that
settles and integrates changes a few times, one that chatters a hundred), and the torque at its
limit on at most 1 % of the samples.  With ``pareto`` the torque-rate RMS (the
worst joint, over the budget) is a second objective instead of a limit.  With ``impact_budget``
(mm^2 s) the study also runs the ``impact`` scenario (a 100 N push for 20 ms at the tip, mid-way
along the square; one lap, the nominal plant, the study's feedforward and identification) and its
true ISE may not exceed the budget: the tracking cases alone reward feedback that an exact model
no longer needs, and a law tuned on them alone yields to a push (constraint ``impact_ise``).

With ``feedforward: model`` each run's law gets the model's feedforward with the payload of the
scenario in the model; the report adds the payload cases with the payload not in the model.  With
``identification`` (``payload`` or ``payload_friction``) too, the law identifies the model online
and every run starts with the payload unknown to the model.  An identifying law is judged on what
it tracks once it has identified: its training set is the repeated paths
(:data:`TRAINING_IDENTIFY`: the square at 200 mm/s without payload and at 400 mm/s with the
3.76 kg the model is not told of), each run ``laps`` (2) times round and scored on its last lap
(that lap's true ISE over its own exact floor), on the nominal plant and (robust) the friction
x0.7 and x1.3; the budget still covers every lap, the first (the learning) included.  The
one-shot joint move is left out there: its ISE would be the learning transient of a single move
(with 3.76 kg unknown 2-3 orders of magnitude above the tracking of a lap once identified), and
tuning for it stiffens the feedback that an identified model no longer needs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Any

import numpy as np
from scara_model import load_model, Payload, ScaraModel
from vsfuzzy_analysis.metrics import lap_figures, law_measures, LawMeasures, path_torque
from vsfuzzy_scenarios.in_process import run_in_process
from vsfuzzy_scenarios.scenario import Scenario

__all__ = [
    'TRAINING',
    'TRAINING_IDENTIFY',
    'HELD_OUT',
    'PLANTS',
    'FEEDFORWARD',
    'Settings',
    'constraint_names',
    'fixed_values',
    'Case',
    'Score',
    'scenario_for',
    'identification_values',
    'Evaluator',
]

TRAINING = (
    ('square_200', None),
    ('square_400', None),
    ('joint_move', 'none'),
    ('joint_move', 'paper'),
)
# An identifying law's training set: repeated paths, scored on the last of IDENTIFY_LAPS laps.
TRAINING_IDENTIFY = (
    ('square_200', None),
    ('square_400', 'paper'),
)
IDENTIFY_LAPS = 2
HELD_OUT = tuple(
    (f'{shape}_{speed}', payload)
    for shape in ('triangle', 'hexagon')
    for speed in (200, 400)
    for payload in ('none', 'paper')
) + (('impact', None),)
PLANTS = ((1.0, 1.0), (0.7, 0.7), (1.3, 1.3))  # (Coulomb, viscous) scale
FEEDFORWARD = ('none', 'model')
IMPACT = ('impact', None)  # the disturbance case of ``impact_budget``
CONSTRAINT_NAMES = (
    'torque_rate_base',
    'torque_rate_upper',
    'hold_torque_rate_base',
    'hold_torque_rate_upper',
    'hold_switches_base',
    'hold_switches_upper',
    'saturation_base',
    'saturation_upper',
)


@dataclass
class Settings:
    """What a study tunes: the law, the objective, the budget and the search (its identity)."""

    law: str = 'vsfuzzy'
    trials: int = 300
    jobs: int = 2
    seed: int = 1
    sampler: str = 'tpe'
    torque_rate_budget: tuple[float, float] = (5.0, 1.0)
    saturation_budget: float = 0.01
    switch_budget: float = 5.0  # PD <-> PID changes per second of hold
    steady_weight: float = 1.0
    robust: bool = True
    training: tuple | None = None  # None: TRAINING, or TRAINING_IDENTIFY when identifying
    tune_surface: bool = False
    feedforward: str = 'none'
    pareto: bool = False
    # With feedforward: the law identifies the model online (identification.mode) and every
    # training run starts with the payload unknown to the model (feedforward.payload 'none').
    identification: str = 'none'
    # Times round a closed path (the last lap scored); None: IDENTIFY_LAPS if identifying, else 1.
    laps: int | None = None
    # mm^2 s: the impact scenario's true ISE may not exceed it (None: not run, no constraint).
    impact_budget: float | None = None
    # Controller parameters held in every trial, not tuned (e.g. the stiffening): (key, value)s.
    fixed: tuple = ()

    def __post_init__(self) -> None:
        identifying = self.identification != 'none'
        if self.training is None:
            self.training = TRAINING_IDENTIFY if identifying else TRAINING
        if self.laps is None:
            self.laps = IDENTIFY_LAPS if identifying else 1
        if not (isinstance(self.laps, int) and self.laps >= 1):
            raise ValueError(f'laps must be an integer >= 1, got {self.laps}')
        self.fixed = tuple(sorted((str(k), _frozen(v)) for k, v in dict(self.fixed).items()))
        if self.fixed:
            from vsfuzzy_controller.settings import SPECS
            from vsfuzzy_params import validate

            validate(SPECS, {k: _thawed(v) for k, v in self.fixed}, require_all=False)
        if self.impact_budget is not None and not (
            math.isfinite(self.impact_budget) and self.impact_budget > 0.0
        ):
            raise ValueError(f'impact_budget must be > 0 mm^2 s, got {self.impact_budget}')


def _frozen(value):
    return tuple(value) if isinstance(value, list) else value


def _thawed(value):
    return list(value) if isinstance(value, tuple) else value


def fixed_values(settings: Settings) -> dict[str, Any]:
    """Return the study's fixed controller parameters as a params file holds them."""
    return {k: _thawed(v) for k, v in settings.fixed}


def constraint_names(settings: Settings) -> tuple[str, ...]:
    """Return the names of a study's constraints, in the order of :attr:`Score.constraints`."""
    return CONSTRAINT_NAMES + (('impact_ise',) if settings.impact_budget is not None else ())


def identification_values(settings: Settings, controller: dict) -> dict:
    """
    Return the identification parameters a study's law runs with.

    The mode, and the speed above which a joint's equation is used at least twice the Coulomb
    band the law was given (the controller refuses less: inside the band the smoothed Coulomb
    friction is not at its level), with the controller's default as the least.
    """
    from vsfuzzy_controller.settings import default_parameters

    defaults = default_parameters()
    band = float(controller.get('feedforward.coulomb_band', defaults['feedforward.coulomb_band']))
    least = float(defaults['identification.min_speed'])
    return {
        'identification.mode': settings.identification,
        'identification.min_speed': max(least, round(2.0 * band * 1.01, 6)),
    }


def scenario_for(name: str, payload: str | None) -> Scenario:
    s = Scenario.load(name)
    return s.with_overrides(payload=payload) if payload else s


@dataclass
class Case:
    """One scenario as the tuner runs it: its tau_path and the payload the model may know."""

    scenario: Scenario
    payload: Payload
    model_payload: str  # the model's name of the arm's payload ('none' when it has none)
    tau_path: np.ndarray

    @property
    def name(self) -> str:
        return self.scenario.name

    @classmethod
    def make(cls, scenario: Scenario, model: ScaraModel, model_payload: str | None = None):
        """``model_payload``: what the feedforward assumes (default: the arm's, by its name)."""
        payload = Payload(
            float(scenario.sim.get('payload_mass', 0.0)),
            float(scenario.sim.get('payload_inertia', 0.0)),
        )
        if model_payload is None:
            named = [n for n, p in model.payloads.items() if p == payload]
            if not named:
                raise ValueError(f"{scenario.name}: its payload is none of the model's named ones")
            model_payload = named[0]
        ref = scenario.plan(model)
        tau = path_torque(model, ref.theta, ref.omega, ref.sample_time, payload)
        return cls(scenario, payload, model_payload, tau)


@dataclass
class Score:
    """A configuration on the training set: objective, torque-rate ratio, constraints, details."""

    objective: float
    torque_rate_ratio: float  # the worst joint's torque-rate RMS over its budget
    constraints: list[float]  # <= 0: within the budget (constraint_names)
    details: dict[str, Any] = field(default_factory=dict)  # per scenario: its parts, worst plant

    @property
    def feasible(self) -> bool:
        return all(c <= 0.0 for c in self.constraints)


def term(m: LawMeasures, steady_weight: float) -> tuple[float, float, float]:
    """Return (term, true ISE / exact floor, counts beyond the dead band) of one run."""
    tracking = m.ise / m.floor if m.ise is not None and math.isfinite(m.ise) else 1e6
    steady = float(sum(max(0.0, c - 1.0) for c in m.hold_error_counts))
    if not math.isfinite(steady):
        steady = 1e6
    return tracking + steady_weight * steady, tracking, steady


class Evaluator:
    """Scores controller parameters on the training set (pure computation, in-process runs)."""

    def __init__(self, settings: Settings, model: ScaraModel | None = None) -> None:
        from vsfuzzy_inference.fuzzy import load_rule_base
        from vsfuzzy_inference.lut import make_surface

        self.settings = settings
        self.model = model or load_model()
        self.knowledge = load_rule_base(None)
        self.surface = make_surface(self.knowledge, 'paper')
        self.cases = [Case.make(scenario_for(n, p), self.model) for n, p in settings.training]
        self.impact = (
            Case.make(scenario_for(*IMPACT), self.model)
            if settings.impact_budget is not None
            else None
        )

    def surface_for(self, controller: dict):
        """Return the tables of a configuration: the paper's, or rebuilt for a reshaped one."""
        from vsfuzzy_inference.fuzzy import reshape_knowledge
        from vsfuzzy_inference.lut import make_surface

        if controller.get('controller') == 'pid':
            return None
        shape = {k.split('.')[1]: v for k, v in controller.items() if k.startswith('shape.')}
        if not shape:
            return self.surface
        return make_surface(reshape_knowledge(self.knowledge, **shape), 'paper')

    def scenario_of(
        self,
        case: Case,
        controller: dict,
        plant: tuple[float, float] = PLANTS[0],
        feedforward: str | None = None,
        laps: int | None = None,
    ) -> Scenario:
        """Return the scenario one run of a case is (``feedforward``, ``laps``: the study's)."""
        ff = self.settings.feedforward if feedforward is None else feedforward
        scenario = case.scenario
        extra = (
            {'feedforward.mode': 'model', 'feedforward.payload': case.model_payload}
            if ff == 'model'
            else {}
        )
        if ff == 'model' and self.settings.identification != 'none':
            extra.update(identification_values(self.settings, controller))
            extra['feedforward.payload'] = 'none'  # the payload unknown: the law identifies it
        planner = dict(scenario.planner)
        laps = self.settings.laps if laps is None else laps
        if laps > 1 and planner.get('path') != 'joint':
            planner['repeat'] = laps
        return Scenario(
            scenario.name,
            planner=planner,
            sim={
                **scenario.sim,
                'friction_scale.coulomb': plant[0],
                'friction_scale.viscous': plant[1],
            },
            controller={
                **scenario.controller,
                **fixed_values(self.settings),
                **controller,
                **extra,
            },
        )

    def run(
        self,
        case: Case,
        controller: dict,
        plant: tuple[float, float] = PLANTS[0],
        surface=None,
        feedforward: str | None = None,
        laps: int | None = None,
    ) -> LawMeasures:
        """Return one case's measures on one plant (``feedforward``, ``laps``: the study's)."""
        s = self.scenario_of(case, controller, plant, feedforward, laps)
        if surface is None:
            surface = self.surface_for(controller)
        run = run_in_process(s, self.model, surface=surface)
        tau_path = case.tau_path if int(s.planner.get('repeat', 1)) == 1 else None
        m = law_measures(run, self.model, case.payload, tau_path)
        if run.laps is not None and len(run.laps) > 1:  # scored on the last lap
            last = lap_figures(run, self.model)[-1]
            m.ise, m.floor = last.ise_true_mm2s, last.floor_mm2s
            m.ise_measured, m.measured_floor = last.ise_measured_mm2s, last.measured_floor_mm2s
        return m

    def score(self, controller: dict, cases: list[Case] | None = None) -> Score:
        """Return how the configuration does on the training set (see the module docstring)."""
        st = self.settings
        plants = PLANTS if st.robust else PLANTS[:1]
        budget = np.asarray(st.torque_rate_budget, float)
        surface = self.surface_for(controller)
        objective = 0.0
        rate, hold_rate, switches, sat = np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2)
        details = {}
        for case in cases or self.cases:
            worst = None
            for plant in plants:
                m = self.run(case, controller, plant, surface)
                t = term(m, st.steady_weight)
                if worst is None or t[0] > worst[0]:
                    worst = (*t, m)
                rate = np.maximum(rate, m.torque_rate)
                hold_rate = np.maximum(hold_rate, m.hold_torque_rate)
                switches = np.maximum(switches, m.hold_switches_per_s)
                sat = np.maximum(sat, m.saturation)
            value, tracking, steady, m = worst
            details[case.name] = {
                'term': value,
                'ise_over_floor': tracking,
                'steady_counts': steady,
                'ise': m.ise,
                'ise_measured': m.ise_measured,
                'floor': m.floor,
                'measured_floor': m.measured_floor,
                'hold_error_counts': m.hold_error_counts,
                'torque_rate': m.torque_rate,
                'hold_torque_rate': m.hold_torque_rate,
                'hold_switches_per_s': m.hold_switches_per_s,
            }
            objective += value
        constraints = (
            [float(rate[j] - budget[j]) for j in (0, 1)]
            + [float(hold_rate[j] - budget[j]) for j in (0, 1)]
            + [float(switches[j] - st.switch_budget) for j in (0, 1)]
            + [float(sat[j] - st.saturation_budget) for j in (0, 1)]
        )
        if self.impact is not None:
            m = self.run(self.impact, controller, surface=surface, laps=1)
            ise = m.ise if m.ise is not None and math.isfinite(m.ise) else 1e6
            details['impact'] = {
                'ise': ise,
                'ise_measured': m.ise_measured,
                'budget': st.impact_budget,
            }
            constraints.append(float(ise - st.impact_budget))
        ratio = float(np.max(np.maximum(rate, hold_rate) / budget))
        return Score(objective, ratio, constraints, details)
