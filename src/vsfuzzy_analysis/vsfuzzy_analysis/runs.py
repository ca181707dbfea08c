"""
A run as arrays (one row per control sample), from a bag or from an in-process simulation.

The loader reads a rosbag2 bag — the project's recorder, ``ros2 bag record -s mcap`` with the same
topics, or an MCAP file whose recorder was killed — and aligns every topic on the sample stamp of
``joint_states`` (the sample-stamp pairing of docs/timing.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from rosbags.typesys import get_typestore, Stores
from vsfuzzy_bag.bagio import add_types, BagError, RUN_DESCRIPTION_KEY, type_disagreements

__all__ = [
    'Completeness',
    'Run',
    'TopicTiming',
    'bag_problems',
    'describe_from_scenario',
    'lap_starts',
    'load_bag',
    'plant_truth',
    'REQUIRED_TOPICS',
]

REQUIRED_TOPICS = ('/joint_states', '/joint_reference')
# Topics published when something happens, not every sample: no period statistics for them
# (model_estimates: at the controller's rate, only while it identifies; its losses are still
# counted by the recorder).
EVENT_TOPICS = ('/planned_path', '/planner_status', '/disturbance', '/model_estimates')


@dataclass
class TopicTiming:
    """Sample-period health of one topic, from its header stamps."""

    topic: str
    count: int
    period_median: float  # s
    period_min: float
    period_max: float
    gaps: int  # periods above 1.5 T
    lost: int  # samples missing between first and last stamp

    def as_dict(self) -> dict:
        return self.__dict__.copy()


@dataclass
class Completeness:
    """What a bag says about the run it claims to hold (see :meth:`problems`)."""

    closed: bool = True  # metadata.yaml readable: the recorder closed the bag
    read_error: str = ''  # the stream ended early (a truncated or killed file)
    planner_state: int | None = None  # the last vsfuzzy_msgs/PlannerStatus state, if any
    planner_sample: int = 0
    planned_samples: int = 0  # the path's length per the planner
    lost: dict[str, int] = field(default_factory=dict)  # messages the recorder found lost
    # topic: ['node (type)', ...] publishers of another type the recorder refused
    foreign: dict[str, list[str]] = field(default_factory=dict)
    # topic: {'publishers': [...], 'dropped': n, 'mixed': m}: nodes not of the run (the recorder's
    # allowed_publishers) that published on it
    unlisted: dict[str, dict] = field(default_factory=dict)
    samples: int = 0  # paired samples in the bag
    # one line per topic whose metadata.yaml type is not its MCAP schema's
    type_disagreements: list[str] = field(default_factory=list)
    # topic: (first, last) wall-clock reception [ns] per the recorder (bags it wrote)
    reception_spans: dict[str, tuple[int, int]] = field(default_factory=dict)
    # the scenario as run (RUN_DESCRIPTION_KEY), {} when the bag does not say; why it could not
    # be used (planned again), '' when it could
    run_description: dict = field(default_factory=dict)
    run_description_error: str = ''

    def problems(self) -> list[str]:
        """Why the bag is not a complete, loss-free record of its run (empty when it is)."""
        from vsfuzzy_msgs.msg import PlannerStatus as PS

        out = []
        if not self.closed:
            out.append(
                'the bag was not closed (no usable metadata.yaml or MCAP summary: a killed '
                'recorder, or a truncated file)'
            )
        if self.read_error:
            out.append(f'the recording cannot be read whole ({self.read_error})')
        out += [f'the types disagree on {line}' for line in self.type_disagreements]
        if self.planner_state is None:
            out.append('no planner_status recorded: the end of the run is unknown')
        elif self.planner_state != PS.STATE_DONE:
            names = {PS.STATE_IDLE: 'IDLE', PS.STATE_RUNNING: 'RUNNING', PS.STATE_FAILED: 'FAILED'}
            out.append(
                'the planner never reported DONE (last: '
                f'{names.get(self.planner_state, self.planner_state)} '
                f'at sample {self.planner_sample} of {self.planned_samples})'
            )
        if self.planned_samples and self.samples < self.planned_samples:
            out.append(
                f'{self.samples} paired samples, the planned path has {self.planned_samples}'
            )
        if any(self.lost.values()):
            out.append(f'the recorder lost {sum(self.lost.values())} messages ({self.lost})')
        for topic, who in sorted(self.foreign.items()):
            out.append(
                f'strangers published another type on {topic}: {", ".join(who)} (refused, '
                'not recorded)'
            )
        for topic, entry in sorted(self.unlisted.items()):
            out.append(
                f'publishers not of this run on {topic}: {", ".join(entry["publishers"])} '
                f'({entry["dropped"]} messages refused, {entry["mixed"]} recorded while they '
                "published beside the run's own: not attributable)"
            )
        return out


@dataclass
class Run:
    """
    Aligned arrays of one run; optional parts are None when the source lacked them.

    Filled the same by the bag loader and by an in-process runner:

    * ``theta_ctrl`` (N, 2) rad: the position the controller used (controller_state's
      ``measured_position``; in-process theta_d - e), which the measured ISE is computed from;
    * ``laps`` (L,) int: the first sample of each lap of a repeated path, ``laps[0] == 0``
      (:func:`describe_from_scenario`: from the planner's own trajectory);
    * ``estimates``: parameter name (as vsfuzzy_msgs/ModelEstimates names it: payload_mass,
      payload_inertia, coulomb_1, ...) -> (M,) values in SI units, at ``estimates_t`` (M,) s on
      this run's time base (t[0] = 0), one entry per published estimate (NaN where a message
      lacked the name); ``estimates_nominal``: name -> the model's value; ``truth``: name -> the
      plant's true value where the run knows it (a simulated plant, :func:`plant_truth`).
    """

    name: str
    t: np.ndarray  # (N,) s, sample times
    theta_ref: np.ndarray  # (N, 2) rad
    omega_ref: np.ndarray  # (N, 2) rad/s
    theta_meas: np.ndarray  # (N, 2) rad (resolver)
    theta_true: np.ndarray | None = None  # (N, 2) rad
    torque: np.ndarray | None = None  # (N, 2) N m, commanded (after the controller's saturation)
    mode: np.ndarray | None = None  # (N, 2) 0 PD / 1 PID
    saturated: np.ndarray | None = None  # (N, 2) bool
    xy_ref: np.ndarray | None = None  # (N, 2) m
    # Online identification: parameter name -> (N,) estimate after each sample (SI units).
    estimates: dict[str, np.ndarray] | None = None
    controller: str = ''
    sample_time: float = 0.005
    timing: list[TopicTiming] = field(default_factory=list)
    source: str = ''
    # Bags: the stamps' span of joint_states over its wall-clock reception span (the recorder's).
    real_time_factor: float | None = None
    republished: int = 0  # bags: joint_states published again for the same sample (losses)
    completeness: Completeness | None = None  # bags only
    # The controller's own view of the position, (N, 2) rad: controller_state's measured_position
    # in a bag, theta_d - e in-process (the middle of the count when it reads unbiased).
    theta_ctrl: np.ndarray | None = None
    # First sample of each lap of a repeated path (planner ``repeat: N``), (L,) int, laps[0] == 0;
    # None: not known (one lap).
    laps: np.ndarray | None = None
    # The controller's model estimates (vsfuzzy_msgs/ModelEstimates on model_estimates): name ->
    # (M,) values in SI units, at the times estimates_t (M,) s on this run's time base (t[0] = 0);
    # empty when the run has none.  estimates_nominal: name -> the model's value.
    estimates: dict[str, np.ndarray] = field(default_factory=dict)
    estimates_t: np.ndarray | None = None
    estimates_nominal: dict[str, float] = field(default_factory=dict)
    # The true values of the estimated parameters where the run knows them (the scenario's payload
    # and the plant's friction: payload_mass, payload_inertia, coulomb_1, ...): name -> SI value.
    truth: dict[str, float] = field(default_factory=dict)

    @property
    def samples(self) -> int:
        return len(self.t)


def _stamp(msg) -> int:
    st = msg.header.stamp
    return st.sec * 1_000_000_000 + st.nanosec


def _iter_messages(path: Path, completeness: Completeness):
    """
    Yield (topic, msgtype, log_time, message) of every intact message of a bag or .mcap file.

    Read chunk by chunk, each checked before any of its messages is used
    (:func:`~vsfuzzy_bag.bagio.iter_intact_messages`): damaged chunks and messages the
    file's statistics count but that could not be read make ``completeness.read_error``.  A bag
    without usable metadata (a recorder killed before it closed it) is read the same way and
    marked not closed.
    """
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.rosbag2 import ReaderError

    if not path.exists():
        raise BagError(f'bag {path} does not exist')
    cause = None
    try:
        reader = AnyReader([path])
        reader.open()
        reader.close()
    except (AnyReaderError, ReaderError, OSError, ValueError, KeyError) as exc:
        completeness.closed = False
        cause = exc
    else:
        _read_custom_data(path, completeness)
        completeness.type_disagreements = type_disagreements(path)
    yield from _iter_mcap_stream(path, cause, completeness)


def _read_custom_data(path: Path, completeness: Completeness) -> None:
    import json

    import yaml

    meta = path / 'metadata.yaml' if path.is_dir() else None
    if meta is None or not meta.exists():
        return
    try:
        info = yaml.safe_load(meta.read_text())['rosbag2_bagfile_information']
        custom = info.get('custom_data') or {}
        lost = custom.get('vsfuzzy.lost_messages')
        completeness.lost = {str(k): int(v) for k, v in json.loads(lost).items()} if lost else {}
        foreign = custom.get('vsfuzzy.foreign_publishers')
        completeness.foreign = (
            {str(k): [str(x) for x in v] for k, v in json.loads(foreign).items()}
            if foreign
            else {}
        )
        unlisted = custom.get('vsfuzzy.unlisted_publishers')
        completeness.unlisted = {
            str(k): {
                'publishers': [str(x) for x in v['publishers']],
                'dropped': int(v['dropped']),
                'mixed': int(v['mixed']),
            }
            for k, v in (json.loads(unlisted) if unlisted else {}).items()
        }
        spans = custom.get('vsfuzzy.reception_span_ns')
        completeness.reception_spans = {
            str(k): (int(v[0]), int(v[1])) for k, v in (json.loads(spans) if spans else {}).items()
        }
        described = custom.get(RUN_DESCRIPTION_KEY)
        completeness.run_description = dict(json.loads(described)) if described else {}
    except (yaml.YAMLError, KeyError, TypeError, ValueError):
        pass


def _iter_mcap_stream(path: Path, cause: Exception | None, completeness: Completeness):
    from vsfuzzy_bag.bagio import iter_intact_messages, StreamCheck

    mcaps = [path] if path.suffix == '.mcap' else sorted(path.glob('*.mcap'))
    if not mcaps:
        raise BagError(f'{path} is not a readable bag ({cause}) and holds no .mcap file')
    n = 0
    problems = []
    for mcap in mcaps:
        # Decode with the definitions the file carries (a bag of an older message version reads
        # right); the installed ones only where the file has none.
        store, registered = get_typestore(Stores.ROS2_JAZZY), set()
        check = StreamCheck()
        for topic, msgtype, log_time, data in iter_intact_messages(mcap, check):
            if msgtype not in registered:
                registered.add(msgtype)
                _register(store, msgtype, check.schemas.get(msgtype, ''))
            if msgtype not in store.types:
                continue
            n += 1
            yield topic, msgtype, log_time, store.deserialize_cdr(data, msgtype)
        problems += [p for p in check.problems() if 'no statistics' not in p]
    if problems:
        completeness.read_error = '; '.join(problems)
    if n == 0:
        raise BagError(f'{path}: no readable message' + (f' ({cause})' if cause else ''))


def _register(store, msgtype: str, text: str) -> None:
    """Return a type from the definition the file carries, else from the installed .msg files."""
    from rosbags.typesys import get_types_from_msg

    if msgtype in store.types:
        return
    try:
        types = get_types_from_msg(text, msgtype) if text else {}
        store.register({k: v for k, v in types.items() if k not in store.types})
    except Exception:  # noqa: BLE001 - an unparsable definition: fall back to the installed one
        pass
    if msgtype not in store.types:
        try:
            add_types(store, [msgtype])
        except Exception:  # noqa: BLE001 - unknown here: its messages are skipped
            pass


def _timing(topic: str, stamps: list[int], T: float) -> TopicTiming:
    s = np.unique(np.asarray(stamps, dtype=np.int64))  # a sample published again counts once
    if len(s) < 2:
        return TopicTiming(topic, len(s), 0.0, 0.0, 0.0, 0, 0)
    d = np.diff(s) * 1e-9
    expected = int(round((s[-1] - s[0]) * 1e-9 / T)) + 1
    return TopicTiming(
        topic,
        len(s),
        float(np.median(d)),
        float(d.min()),
        float(d.max()),
        int(np.sum(d > 1.5 * T)),
        max(expected - len(s), 0),
    )


# The per-sample topics a run is built from: topic -> the _BagMessages field keyed by stamp.
_SAMPLE_TOPICS = {
    '/joint_states': 'states',
    '/joint_reference': 'refs',
    '/controller_state': 'ctrl',
    '/cartesian_reference': 'xy',
    '/model_estimates': 'estimates',
}


@dataclass
class _BagMessages:
    """A bag's stamped messages: per sample topic, stamp -> message (the last one of a stamp)."""

    states: dict[int, object] = field(default_factory=dict)
    refs: dict[int, object] = field(default_factory=dict)
    true: dict[int, object] = field(default_factory=dict)
    ctrl: dict[int, object] = field(default_factory=dict)
    xy: dict[int, object] = field(default_factory=dict)
    estimates: dict[int, object] = field(default_factory=dict)
    stamps: dict[str, list[int]] = field(default_factory=dict)  # every stamp of every topic
    status: object = None  # the last planner_status


def _collect(path: Path, completeness: Completeness) -> _BagMessages:
    """Return the bag's stamped messages, sorted by topic and stamp."""
    found = _BagMessages()
    for topic, _, _, msg in _iter_messages(path, completeness):
        if not hasattr(msg, 'header'):
            continue
        if topic == '/planner_status':
            found.status = msg
        stamp = _stamp(msg)
        found.stamps.setdefault(topic, []).append(stamp)
        if topic in _SAMPLE_TOPICS:
            getattr(found, _SAMPLE_TOPICS[topic])[stamp] = msg
        elif topic.endswith('/true_joint_states'):
            found.true[stamp] = msg
    required = (('/joint_states', found.states), ('/joint_reference', found.refs))
    missing = [topic for topic, by_stamp in required if not by_stamp]
    if missing:
        raise BagError(
            f'{path} lacks the topic(s) {", ".join(missing)} (found: '
            f'{", ".join(sorted(found.stamps)) or "no stamped messages"})'
        )
    return found


def _pair_samples(path: Path, states: dict, refs: dict) -> tuple[list[int], dict[int, int]]:
    """
    Return the samples' stamps and, per sample, the stamp of the reference it was controlled on.

    Lock-step: the same sample stamp; real time: the freshest reference at or before the state.
    """
    keys = sorted(k for k in states if k in refs)
    if len(keys) >= 0.9 * len(states):
        ref_of = {k: k for k in keys}  # lock-step: the same sample stamp
    else:
        # Real time: the controller used the freshest reference at or before each state.
        ref_stamps = np.asarray(sorted(refs), dtype=np.int64)
        state_stamps = np.asarray(sorted(states), dtype=np.int64)
        idx = np.searchsorted(ref_stamps, state_stamps, side='right') - 1
        ref_of = {int(s): int(ref_stamps[i]) for s, i in zip(state_stamps, idx) if i >= 0}
        keys = sorted(ref_of)
    if not keys:
        raise BagError(
            f'{path}: no joint_states sample has a joint_reference of the same or an earlier stamp'
        )
    return keys, ref_of


def _controller_into(run: Run, ctrl: dict, keys: list[int]) -> None:
    """Fill the run's torque, modes and saturation from controller_state (when it answered)."""
    answered = [k for k in keys if k in ctrl]
    if not answered or len(answered) < 0.5 * len(keys):
        return
    # Real time: a sample the controller refused (no reference yet, or a stale one after the
    # path ended) has a zero-torque command but no controller_state; it counts as torque 0, PD
    # mode.

    def column(field, missing):
        return [
            [getattr(j, field) for j in ctrl[k].joints] if k in ctrl else [missing, missing]
            for k in keys
        ]

    run.torque = np.array(column('torque', 0.0))
    run.mode = np.array(column('mode', 0), dtype=np.int8)
    run.saturated = np.array(column('saturated', False))
    run.controller = ctrl[answered[0]].controller
    if len(answered) == len(keys):
        run.theta_ctrl = np.array(column('measured_position', 0.0))


def _cartesian_into(run: Run, xy: dict, ref_of: dict[int, int], keys: list[int]) -> None:
    """Fill the run's Cartesian reference from cartesian_reference (FK of the rest)."""
    if not xy:
        return
    # A reference whose cartesian_reference is missing (a recorder that discovered that
    # publisher a moment late) gets FK(theta_d): the planner's own IK round trip is exact to
    # 1e-12 m.
    from scara_model import forward_kinematics, load_model

    fx, fy = forward_kinematics(load_model(), run.theta_ref[:, 0], run.theta_ref[:, 1])
    run.xy_ref = np.array(
        [
            [xy[ref_of[k]].point.x, xy[ref_of[k]].point.y] if ref_of[k] in xy else [fx[i], fy[i]]
            for i, k in enumerate(keys)
        ]
    )


def _described_into(run: Run, completeness: Completeness) -> None:
    """Give the run the laps and the truth of the scenario its bag describes (if it does)."""
    if not completeness.run_description:
        return
    from scara_model import load_model

    try:
        describe_from_scenario(run, completeness.run_description, load_model())
    except (ValueError, KeyError, TypeError) as exc:  # a description this version cannot plan
        run.laps = None
        completeness.run_description_error = f'{type(exc).__name__}: {exc}'


def _status_into(completeness: Completeness, status) -> None:
    if status is not None:
        completeness.planner_state = int(status.state)
        completeness.planner_sample = int(status.sample)
        completeness.planned_samples = int(status.total_samples)


def load_bag(path: str | Path, *, name: str | None = None, sample_time: float = 0.005) -> Run:
    """Load a bag into a :class:`Run`; a missing file or topic is a :class:`BagError` naming it."""
    path = Path(path)
    completeness = Completeness()
    found = _collect(path, completeness)
    states, refs = found.states, found.refs
    keys, ref_of = _pair_samples(path, states, refs)
    t0 = keys[0]

    def pair(d, field):
        return np.array([list(getattr(d[k], field)) for k in keys])

    def ref_pair(field):
        return np.array([list(getattr(refs[ref_of[k]], field)) for k in keys])

    run = Run(
        name or path.name,
        (np.asarray(keys, dtype=np.int64) - t0) * 1e-9,
        ref_pair('position'),
        ref_pair('velocity'),
        pair(states, 'position'),
        sample_time=sample_time,
        source=str(path),
    )
    run.republished = len(found.stamps['/joint_states']) - len(states)
    span = completeness.reception_spans.get('/joint_states')
    if span and span[1] > span[0]:
        run.real_time_factor = (max(states) - min(states)) / (span[1] - span[0])
    if all(k in found.true for k in keys):
        run.theta_true = pair(found.true, 'position')
    _controller_into(run, found.ctrl, keys)
    _cartesian_into(run, found.xy, ref_of, keys)
    run.timing = [
        _timing(topic, s, sample_time)
        for topic, s in sorted(found.stamps.items())
        if topic not in EVENT_TOPICS
    ]
    _estimates_into(run, found.estimates, t0)
    _described_into(run, completeness)
    _status_into(completeness, found.status)
    completeness.samples = run.samples
    run.completeness = completeness
    return run


def _estimates_into(run: Run, by_stamp: dict[int, object], t0: int) -> None:
    """Fill run.estimates from model_estimates messages (a parameter missing from one: NaN)."""
    if not by_stamp:
        return
    stamps = sorted(by_stamp)
    names: list[str] = []
    for k in stamps:
        names += [n for n in by_stamp[k].name if n not in names]
    values = {n: np.full(len(stamps), np.nan) for n in names}
    for i, k in enumerate(stamps):
        msg = by_stamp[k]
        for n, v in zip(msg.name, msg.value):
            values[n][i] = v
        for n, v in zip(msg.name, msg.nominal):
            run.estimates_nominal.setdefault(n, float(v))
    run.estimates = values
    run.estimates_t = (np.asarray(stamps, dtype=np.int64) - t0) * 1e-9


def bag_problems(run: Run) -> list[str]:
    """
    Why a run's bag is not a complete, clean record (empty when it is, or for in-process runs).

    The completeness problems (not closed, cut short, planner not DONE, samples missing, messages
    lost, strangers' publishers) and timing gaps; ``analyse`` and ``experiment`` exit 3 on any.
    """
    problems = run.completeness.problems() if run.completeness else []
    bad = [t.topic for t in run.timing if t.gaps or t.lost]
    if bad:
        problems.append(f'timing gaps or missing samples on {len(bad)} topic(s): {", ".join(bad)}')
    return problems


def lap_starts(ref, repeat: int) -> np.ndarray:
    """
    Return the first sample of each lap of a planned path, (repeat,) int, the first 0.

    From the planner's own trajectory (``path_planner.trajectory.Reference``): its legs are an
    optional approach move, then ``repeat`` times the polygon's sides; lap r + 1 starts at the
    sample the arm is due back at the first vertex after lap r (the approach belongs to lap 1, the
    end hold to the last).  A ValueError when the legs do not make ``repeat`` laps.
    """
    if not (isinstance(repeat, int) and repeat >= 1):
        raise ValueError(f'repeat must be an integer >= 1, got {repeat!r}')
    legs = len(ref.vertex_times)
    per_lap, approach = divmod(legs, repeat)
    if repeat > 1 and (approach > 1 or per_lap < 1):
        raise ValueError(f'{legs} legs do not make {repeat} laps of one polygon')
    if repeat == 1:
        return np.zeros(1, dtype=int)
    ends = [float(ref.vertex_times[approach + r * per_lap - 1]) for r in range(1, repeat)]
    later = np.searchsorted(ref.t, np.asarray(ends) - 1e-9, side='left')
    return np.concatenate([[0], later]).astype(int)


# The parameters model_estimates names, and where the plant's true value of each comes from.
_FRICTION_TRUTH = (
    ('coulomb', 'coulomb_friction', 'friction_scale.coulomb'),
    ('viscous', 'viscous_friction', 'friction_scale.viscous'),
)


def plant_truth(sim: dict, model) -> dict[str, float]:
    """
    Return the true value of each estimated parameter of a simulated plant: name -> SI value.

    ``sim``: the simulator's parameters (a scenario's sim block; defaults for the rest): the
    payload's mass and inertia, each joint's Coulomb and viscous coefficient times the plant's
    friction scale (0 with that friction off).
    """
    from scara_sim.settings import default_parameters

    v = {**default_parameters(), **sim}
    truth = {
        'payload_mass': float(v['payload_mass']),
        'payload_inertia': float(v['payload_inertia']),
    }
    nominal = {'coulomb': model.coulomb_friction, 'viscous': model.viscous_friction}
    for kind, switch, scale in _FRICTION_TRUTH:
        for j in (0, 1):
            on = bool(v[switch])
            truth[f'{kind}_{j + 1}'] = float(nominal[kind][j] * v[scale]) if on else 0.0
    return truth


def describe_from_scenario(run: Run, description: dict, model, ref=None) -> None:
    """
    Give a run the laps and the plant's truth of the scenario it ran (``{planner, sim, ...}``).

    The path is planned again from the planner block (or ``ref``, the plan itself) and found in
    the run by its reference (the first sample that moves, then every sample compared): a run
    whose reference is not that path gets no laps.  The truth only where the plant is the
    simulator's (a sim block).
    """
    from path_planner.settings import default_parameters, plan_from_parameters

    planner = dict(description.get('planner') or {})
    repeat = int({**default_parameters(), **planner}['repeat'])
    if 'sim' in description:
        run.truth = plant_truth(dict(description.get('sim') or {}), model)
    if repeat == 1:
        run.laps = np.zeros(1, dtype=int)
        return
    ref = ref if ref is not None else plan_from_parameters(planner, model)
    offset = _offset_in(run.theta_ref, ref.theta)
    if offset is None:
        return
    starts = lap_starts(ref, repeat) + offset
    starts[0] = 0
    run.laps = starts[(starts >= 0) & (starts < run.samples)]


def _offset_in(recorded: np.ndarray, planned: np.ndarray) -> int | None:
    """Return k such that recorded[i + k] == planned[i] where both exist, or None."""

    def first_move(th):
        moving = np.nonzero(np.any(th != th[0], axis=1))[0]
        return int(moving[0]) if len(moving) else None

    a, b = first_move(recorded), first_move(planned)
    if a is None or b is None:
        return None
    k = a - b
    lo, hi = max(0, -k), min(len(planned), len(recorded) - k)
    if hi - lo < 2:
        return None
    if not np.allclose(recorded[lo + k : hi + k], planned[lo:hi], atol=1e-9):  # noqa: E203
        return None
    return k
