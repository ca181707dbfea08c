"""
Metrics of a run: pure functions on arrays (no bag, no ROS).

Definitions (the paper's where it has one):

* joint error e = theta_d - theta (true position when the run has it, else measured), rad;
* steady-state error: e at the last sample (the paper's Table 3);
* Cartesian error: x_d - FK(theta), m;
* ISE = sum over samples of ||x_d - x||^2 [mm^2] * T [s], in mm^2 s (paper §4);
* IAE = sum |e| T, RMS and maximum of ||x_d - x||;
* corner error: the largest Cartesian error within +-``window`` of each moment the reference comes
  to rest at a vertex;
* settling: time from the end of the reference motion until the Cartesian error stays below a band;
* switches: PD -> PID transitions per joint; time in each mode and in torque saturation;
* true and measured ISE: from the true position (``true_joint_states``) and from the position the
  controller measured (its own view: the middle of the count when it reads unbiased);
* the exact floor of a reading whose values lie on the grid ``(k + offset) q`` (offset 0: whole
  counts, the floor counter's; 1/2: their middles, an unbiased reading): per sample, the Cartesian
  error of the reading nearest the reference, summed as the ISE.  No controller can show a
  MEASURED ISE below it; the TRUE ISE has no floor (the true angle can sit between counts), and
  the exact floor on whole counts (the resolver's own, the same for every controller) is the
  scale it is reported against.  To first order it is sum ||J d||^2 T, d
  each joint's distance from theta_d to the nearest reading, mean square q^2 / 12 (not q^2 / 4:
  half a count on each joint is three times the floor and bounds nothing);
* laps: with a repeated path, each lap's true and measured ISE and floor, and the model
  estimates at its end;
* the hold: the samples from the reference's last change to the end (the arm asked to stand);
* what a law adds to the torque: tau - tau_path, tau_path the mid-sample inverse dynamics of the
  desired trajectory (the same for every law, with or without feedforward); its torque-rate RMS is
  the RMS of its sample-to-sample change.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
import hashlib

import numpy as np
from scara_model import forward_kinematics, Payload, ScaraModel

from .runs import Run

__all__ = [
    'ise_mm2s',
    'cartesian_error',
    'corner_indices',
    'corner_errors',
    'settling_time',
    'switch_count',
    'counts_of',
    'grid_offset',
    'floor_readings',
    'exact_floor',
    'run_floors',
    'measured_view',
    'Lap',
    'lap_figures',
    'estimates_at',
    'hold_start',
    'path_torque',
    'torque_rate_rms',
    'LawMeasures',
    'law_measures',
    'Metrics',
    'compute_metrics',
]


def ise_mm2s(error_xy_m: np.ndarray, sample_time: float) -> float:
    """Sum of squared Cartesian errors [mm^2] times T [s]."""
    e = np.asarray(error_xy_m, dtype=float) * 1e3
    return float(np.sum(e * e) * sample_time)


def cartesian_error(model: ScaraModel, xy_ref: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """x_d - FK(theta) per sample, shape (N, 2) [m]."""
    x, y = forward_kinematics(model, theta[:, 0], theta[:, 1])
    return np.asarray(xy_ref) - np.column_stack([x, y])


def corner_indices(xy_ref: np.ndarray, *, rest_fraction: float = 0.02) -> np.ndarray:
    """
    Return the samples at which the reference stops at a vertex.

    Local minima of its speed below ``rest_fraction`` of the peak speed (the LSPB profile stops at
    every vertex), one per stop.
    """
    step = np.hypot(*np.diff(xy_ref, axis=0).T)
    if len(step) < 3 or step.max() == 0.0:
        return np.zeros(0, dtype=int)
    slow = step <= rest_fraction * step.max()
    corners = []
    k = 0
    while k < len(step):
        if slow[k]:
            j = k
            while j + 1 < len(step) and slow[j + 1]:
                j += 1
            # A stop after motion; the sample where the reference is slowest within it.
            if k > 0:
                stop = j + 1
                corners.append(k + int(np.argmin(step[k:stop])) + 1)
            k = j + 1
        else:
            k += 1
    return np.asarray(corners, dtype=int)


def corner_errors(error_norm: np.ndarray, corners: np.ndarray, window: int) -> np.ndarray:
    """Return the largest error within +-window samples of each corner (unit of error_norm)."""
    n = len(error_norm)
    spans = [(max(0, k - window), min(n, k + window + 1)) for k in corners]
    return np.array([error_norm[a:b].max() for a, b in spans])


def settling_time(error_norm: np.ndarray, t: np.ndarray, motion_end: float, band: float) -> float:
    """Time after ``motion_end`` until the error stays below ``band``; NaN if it never does."""
    after = t >= motion_end
    outside = np.nonzero(after & (error_norm >= band))[0]
    if len(outside) == 0:
        return 0.0
    last = outside[-1]
    if last == len(t) - 1:
        return float('nan')
    return float(t[last + 1] - motion_end)


def switch_count(mode: np.ndarray) -> int:
    """Return number of PD -> PID transitions in a 0/1 sequence."""
    m = np.asarray(mode, dtype=np.int8)
    return int(np.sum((m[1:] == 1) & (m[:-1] == 0)))


def counts_of(model: ScaraModel) -> np.ndarray:
    """Return the resolver's count q [rad] per joint, shape (2,)."""
    return np.array([j.radians_per_count for j in model.joints])


def grid_offset(theta: np.ndarray, counts: np.ndarray, *, tol: float = 1e-6) -> float | None:
    """
    Return the grid a reading takes its values on, in counts: 0.0, 0.5 or None.

    0.0 when every sample of ``theta`` [rad] is a whole number of counts (the floor counter's
    reading ``floor(theta / q) q``), 0.5 when every one is at the middle of a count (an unbiased
    reading, ``(k + 1/2) q``), None when the values are on neither (no quantisation, an observer's
    estimate): such a reading has no floor.  ``tol`` in counts.
    """
    u = np.asarray(theta, float) / counts
    if u.size == 0 or not np.all(np.isfinite(u)):
        return None
    for offset in GRID_OFFSETS:
        frac = u - offset
        if np.all(np.abs(frac - np.round(frac)) <= tol):
            return offset
    return None


# The grids a reading can take its values on, in counts: whole counts, or their middles.
GRID_OFFSETS = (0.0, 0.5)


def floor_readings(
    model: ScaraModel,
    theta_ref: np.ndarray,
    *,
    offset: float = 0.0,
    xy_ref: np.ndarray | None = None,
) -> np.ndarray:
    """
    Return, per sample, the reading nearest the reference: (N, 2) rad on the grid (k + offset) q.

    "Nearest" in the Cartesian error ``||x_d - FK(r)||`` over every reading r the grid holds
    (``x_d`` is ``xy_ref``, else FK(theta_d)), not joint by joint: through the Jacobian the
    squared error is ``d^T J^T J d``, whose cross term can make a neighbour of the per-joint
    nearest count nearer (at 13-16 % of the polygons' samples).  Searched exactly: any r nearer
    than the per-joint nearest one r0 has ``sigma_min(J) |theta_d - r| <= ||x_d - FK(r0)||``, so
    the search covers that many counts around r0 on each joint (plus one for the curvature of
    FK, second order in a count): 2-3 counts on the polygons.  Near the straight-arm singularity
    (sigma_min -> 0: the joint move's start) that bound grows without limit; there the search
    stops at ``MAX_FLOOR_SPAN`` counts and the reading is the nearest within them.
    """
    if offset not in GRID_OFFSETS:
        raise ValueError(f'offset must be one of {GRID_OFFSETS} counts, got {offset!r}')
    from scara_model import jacobian_entries

    q = counts_of(model)
    th = np.asarray(theta_ref, float)
    if th.ndim != 2 or th.shape[1] != 2 or not np.all(np.isfinite(th)):
        raise ValueError(f'theta_ref must be finite, shape (N, 2), got shape {th.shape}')
    if xy_ref is None:
        xy_ref = np.column_stack(forward_kinematics(model, th[:, 0], th[:, 1]))
    r0 = (np.round(th / q - offset) + offset) * q
    e0 = np.sum(cartesian_error(model, xy_ref, r0) ** 2, axis=1)
    j11, j12, j21, j22 = jacobian_entries(
        model.a1, model.a2, th[:, 0], th[:, 1], sin=np.sin, cos=np.cos
    )
    # The least singular value of J: the square root of J^T J's least eigenvalue.
    a, c, b = j11 * j11 + j21 * j21, j12 * j12 + j22 * j22, j11 * j12 + j21 * j22
    sigma_min = np.sqrt(np.maximum((a + c) / 2 - np.hypot((a - c) / 2, b), 0.0))
    with np.errstate(divide='ignore', invalid='ignore'):
        # rad on each joint; inf at the singularity, 0 where the per-joint nearest is exact
        reach = np.where(e0 > 0.0, np.sqrt(e0) / sigma_min, 0.0)
    need = np.max(reach[:, None] / q, axis=0) if len(th) else np.zeros(2)
    span = np.minimum(np.ceil(np.minimum(need, MAX_FLOOR_SPAN)) + 1, MAX_FLOOR_SPAN).astype(int)
    best, best_e = r0, e0
    for k1 in range(-span[0], span[0] + 1):
        for k2 in range(-span[1], span[1] + 1):
            if k1 == 0 and k2 == 0:
                continue
            r = r0 + np.array([k1, k2]) * q
            e = np.sum(cartesian_error(model, xy_ref, r) ** 2, axis=1)
            nearer = e < best_e
            best = np.where(nearer[:, None], r, best)
            best_e = np.where(nearer, e, best_e)
    return best


MAX_FLOOR_SPAN = 8  # counts searched around the per-joint nearest reading, at most


def exact_floor(
    model: ScaraModel,
    theta_ref: np.ndarray,
    sample_time: float,
    *,
    offset: float = 0.0,
    xy_ref: np.ndarray | None = None,
) -> float:
    """
    Return the exact floor [mm^2 s] of a reading on the grid ``(k + offset) q``.

    The ISE of the reading nearest the reference at every sample (:func:`floor_readings`): the
    least MEASURED ISE (from positions on that grid) any controller can show on the path.  The
    true position has no such floor (it can sit between counts); the exact floor is the scale the
    true ISE is reported against.  To first order it is ``sum ||J d||^2 T`` with ``d`` the
    distance from theta_d to the nearest reading; ``d`` of a path that crosses many counts is
    close to uniform on [-q/2, q/2], mean square ``q^2 / 12``.
    """
    th = np.ascontiguousarray(theta_ref, dtype=float)
    if xy_ref is None:
        xy_ref = np.column_stack(forward_kinematics(model, th[:, 0], th[:, 1]))
    xy = np.ascontiguousarray(xy_ref, dtype=float)
    # The same path is scored again and again (a tuner's every trial): remembered by its bytes.
    arm = (model.a1, model.a2, *counts_of(model).tolist(), float(offset), float(sample_time))
    digest = hashlib.blake2b(
        repr((arm, th.shape)).encode() + th.tobytes() + xy.tobytes(), digest_size=16
    ).digest()
    if digest not in _FLOORS:
        r = floor_readings(model, th, offset=offset, xy_ref=xy)
        if len(_FLOORS) >= 256:
            _FLOORS.pop(next(iter(_FLOORS)))
        _FLOORS[digest] = ise_mm2s(cartesian_error(model, xy, r), sample_time)
    return _FLOORS[digest]


_FLOORS: dict[bytes, float] = {}  # exact floors of the paths seen, oldest first


def hold_start(theta_ref: np.ndarray) -> int:
    """Return the first sample of the final hold (the reference at its last value from it on)."""
    th = np.asarray(theta_ref)
    moving = np.nonzero(np.any(th != th[-1], axis=1))[0]
    return int(moving[-1]) + 1 if len(moving) else 0


def path_torque(
    model: ScaraModel,
    theta_ref: np.ndarray,
    omega_ref: np.ndarray,
    sample_time: float,
    payload: Payload = Payload(),
    *,
    coulomb_band: float = 0.05,
) -> np.ndarray:
    """Return tau_path [N m], (N, 2): the mid-sample inverse dynamics of the desired trajectory."""
    from scara_model import dynamics_params, mid_sample_inverse_dynamics

    return mid_sample_inverse_dynamics(
        dynamics_params(model, payload),
        theta_ref,
        omega_ref,
        sample_time,
        coulomb_band=coulomb_band,
    )


def torque_rate_rms(torque: np.ndarray) -> np.ndarray:
    """Return the RMS of the sample-to-sample change of a torque history, per axis [N m]."""
    d = np.diff(np.asarray(torque, float), axis=0)
    return np.sqrt(np.mean(d * d, axis=0)) if len(d) else np.zeros(2)


def run_floors(
    model: ScaraModel,
    theta_ref: np.ndarray,
    sample_time: float,
    xy_ref: np.ndarray | None,
    grid: float | None,
) -> tuple[float, float | None]:
    """
    Return (the exact floor on whole counts, the exact floor of the controller's reading) [mm^2 s].

    The first is the scale of the TRUE ISE, the same for every controller on a path (the
    resolver's own counts, the floor counter's grid); the second bounds the MEASURED ISE, on the
    grid the controller's reading lies on (``grid``: 0, 0.5; None: on none, no bound).
    """
    counts = exact_floor(model, theta_ref, sample_time, offset=0.0, xy_ref=xy_ref)
    if grid is None or grid == 0.0:
        return counts, counts if grid is not None else None
    return counts, exact_floor(model, theta_ref, sample_time, offset=grid, xy_ref=xy_ref)


def measured_view(run: Run, model: ScaraModel) -> tuple[np.ndarray, float | None]:
    """
    Return the position the controller measured, (N, 2) rad, and the grid it lies on.

    The controller's own view where the run has it (``run.theta_ctrl``: controller_state's
    measured_position in a bag, theta_d - e in-process), which is the middle of the count when the
    controller reads unbiased; else the reading as published (``joint_states``).  The grid in
    counts (:func:`grid_offset`): 0.0, 0.5, or None (not on a grid: no floor for it).
    """
    view = run.theta_ctrl if run.theta_ctrl is not None else run.theta_meas
    return view, grid_offset(view, counts_of(model))


@dataclass
class Lap:
    """One lap of a repeated path (``repeat: N``): its samples and its figures."""

    lap: int  # 1-based
    start: float  # s, the lap's first sample
    end: float  # s, after its last sample
    ise_true_mm2s: float | None
    ise_measured_mm2s: float | None
    floor_mm2s: float | None  # exact floor on whole counts: the true ISE's scale
    measured_floor_mm2s: float | None  # on the grid of the controller's reading: its bound
    # the last published at or before the lap's last sample
    estimates: dict[str, float] = field(default_factory=dict)

    def as_dict(self) -> dict:
        return asdict(self)


def lap_figures(run: Run, model: ScaraModel) -> list[Lap]:
    """
    Return each lap's true and measured ISE, exact floor and the estimates at its end.

    Laps from ``run.laps`` (first sample of each); a run without them is one lap.  Both floors of
    :func:`run_floors`.  Needs ``run.xy_ref``.
    """
    if run.xy_ref is None:
        return []
    T = run.sample_time
    starts = [0] if run.laps is None or len(run.laps) == 0 else [int(k) for k in run.laps]
    bounds = list(zip(starts, starts[1:] + [run.samples]))
    view, grid = measured_view(run, model)
    out = []
    for i, (a, b) in enumerate(bounds):
        part = slice(a, b)
        xy = run.xy_ref[part]
        true = run.theta_true[part] if run.theta_true is not None else None
        end = float(run.t[b - 1]) + T
        floor, measured_floor = run_floors(model, run.theta_ref[part], T, xy, grid)
        out.append(
            Lap(
                lap=i + 1,
                start=float(run.t[a]),
                end=end,
                ise_true_mm2s=ise_mm2s(cartesian_error(model, xy, true), T)
                if true is not None
                else None,
                ise_measured_mm2s=ise_mm2s(cartesian_error(model, xy, view[part]), T),
                floor_mm2s=floor,
                measured_floor_mm2s=measured_floor,
                estimates=estimates_at(run, float(run.t[b - 1])),  # of the lap's last sample
            )
        )
    return out


def estimates_at(run: Run, t: float) -> dict[str, float]:
    """Return the last published estimate of each parameter at or before time ``t`` [s]."""
    if not run.estimates or run.estimates_t is None or len(run.estimates_t) == 0:
        return {}
    k = int(np.searchsorted(run.estimates_t, t + 1e-9, side='right')) - 1
    if k < 0:
        return {}
    return {name: float(v[k]) for name, v in run.estimates.items()}


@dataclass
class LawMeasures:
    """What a tuner scores and budgets of one run (see the module docstring)."""

    ise: float  # mm^2 s, true
    floor: float  # mm^2 s, the exact floor on whole counts (the true ISE's scale, run_floors)
    ise_measured: float  # mm^2 s, the controller's own view of the position
    measured_floor: float | None  # mm^2 s, its bound: the floor of the controller's reading
    floor_grid: float | None  # the controller's reading's grid in counts (0, 0.5, None: no grid)
    hold_error_counts: list[float]  # mean |e| over the hold, resolver counts per joint
    final_error_counts: list[float]  # |e| at the last sample, counts per joint
    torque_rate: list[float]  # torque-rate RMS of tau - tau_path over the run, N m per joint
    hold_torque_rate: list[float]  # the same over the hold
    hold_switches_per_s: list[float]  # PD <-> PID changes per second of hold, per joint
    saturation: list[float]  # fraction of samples at the torque limit, per joint

    def as_dict(self) -> dict:
        return asdict(self)


def law_measures(
    run: Run, model: ScaraModel, payload: Payload = Payload(), tau_path: np.ndarray | None = None
) -> LawMeasures:
    """
    Return the measures of a run with true positions (a simulation) on a Cartesian path.

    ``payload``: the one in the arm (tau_path's); ``tau_path`` may be given (the same path's).
    """
    T = run.sample_time
    counts = np.array([j.radians_per_count for j in model.joints])
    e = np.abs(run.theta_ref - run.theta_true) / counts
    k = min(hold_start(run.theta_ref), run.samples - 2)
    if tau_path is None:
        tau_path = path_torque(model, run.theta_ref, run.omega_ref, T, payload)
    added = run.torque - tau_path
    hold_s = (run.samples - k) * T
    mode = run.mode if run.mode is not None else np.zeros((run.samples, 2), np.int8)
    changes = np.sum(mode[k + 1 :] != mode[k:-1], axis=0)  # noqa: E203
    view, grid = measured_view(run, model)
    floor, measured_floor = run_floors(model, run.theta_ref, T, run.xy_ref, grid)
    return LawMeasures(
        ise=ise_mm2s(cartesian_error(model, run.xy_ref, run.theta_true), T),
        floor=floor,
        ise_measured=ise_mm2s(cartesian_error(model, run.xy_ref, view), T),
        measured_floor=measured_floor,
        floor_grid=grid,
        hold_error_counts=np.mean(e[k:], axis=0).tolist(),
        final_error_counts=e[-1].tolist(),
        torque_rate=torque_rate_rms(added).tolist(),
        hold_torque_rate=torque_rate_rms(added[k:]).tolist(),
        hold_switches_per_s=(changes / hold_s).tolist(),
        saturation=np.mean(run.saturated, axis=0).tolist(),
    )


@dataclass
class Metrics:
    """The numbers of one run (SI units unless the name says otherwise)."""

    name: str
    controller: str
    samples: int
    duration: float
    steady_state_error: list[float]  # rad per joint, at the last sample
    max_joint_error: list[float]  # rad per joint
    rms_joint_error: list[float]  # rad per joint
    iae_joint: list[float]  # rad s per joint
    ise_mm2s: float | None = None
    cart_rms_mm: float | None = None
    cart_max_mm: float | None = None
    iae_cart_mm_s: float | None = None
    corner_errors_mm: list[float] = field(default_factory=list)
    final_cart_error_mm: float | None = None
    settling_time: float | None = None  # s after the motion ends, band 0.1 mm
    switches: list[int] = field(default_factory=list)
    time_in_pid: list[float] = field(default_factory=list)  # s per joint
    time_saturated: list[float] = field(default_factory=list)  # s per joint
    uses_true_position: bool = True
    # Both errors beside the exact floor (Cartesian paths): the true ISE (true_joint_states) over
    # the floor on whole counts (run_floors), the measured one (the controller's view, see
    # measured_view) beside the floor of that view's grid, which bounds it.
    ise_true_mm2s: float | None = None
    ise_measured_mm2s: float | None = None
    floor_mm2s: float | None = None
    measured_floor_mm2s: float | None = None
    floor_grid: float | None = None  # counts: 0 whole counts, 0.5 their middles, None no grid
    measured_from: str = ''  # 'controller' (its own view) or 'reading' (joint_states)
    laps: list[Lap] = field(default_factory=list)

    def as_dict(self) -> dict:
        return asdict(self)


def compute_metrics(
    run: Run, model: ScaraModel, *, corner_window: float = 0.05, settling_band: float = 1e-4
) -> Metrics:
    T = run.sample_time
    theta = run.theta_true if run.theta_true is not None else run.theta_meas
    e = run.theta_ref - theta
    m = Metrics(
        name=run.name,
        controller=run.controller,
        samples=run.samples,
        duration=run.samples * T,
        steady_state_error=e[-1].tolist(),
        max_joint_error=np.max(np.abs(e), axis=0).tolist(),
        rms_joint_error=np.sqrt(np.mean(e * e, axis=0)).tolist(),
        iae_joint=(np.sum(np.abs(e), axis=0) * T).tolist(),
        uses_true_position=run.theta_true is not None,
    )
    if run.xy_ref is not None:
        ec = cartesian_error(model, run.xy_ref, theta)
        norm = np.hypot(ec[:, 0], ec[:, 1])
        m.ise_mm2s = ise_mm2s(ec, T)
        m.cart_rms_mm = float(np.sqrt(np.mean(norm**2)) * 1e3)
        m.cart_max_mm = float(norm.max() * 1e3)
        m.iae_cart_mm_s = float(norm.sum() * T * 1e3)
        m.final_cart_error_mm = float(norm[-1] * 1e3)
        corners = corner_indices(run.xy_ref)
        m.corner_errors_mm = (
            corner_errors(norm, corners, int(round(corner_window / T))) * 1e3
        ).tolist()
        motion_end = float(run.t[corners[-1]]) if len(corners) else float(run.t[-1])
        m.settling_time = settling_time(norm, run.t, motion_end, settling_band)
        _add_floor_figures(m, run, model)
    if run.mode is not None:
        m.switches = [switch_count(run.mode[:, j]) for j in (0, 1)]
        m.time_in_pid = (np.sum(run.mode == 1, axis=0) * T).tolist()
    if run.saturated is not None:
        m.time_saturated = (np.sum(run.saturated, axis=0) * T).tolist()
    return m


def _add_floor_figures(m: Metrics, run: Run, model: ScaraModel) -> None:
    """Fill the true and measured ISE, the exact floor and the laps of a Cartesian run."""
    T = run.sample_time
    view, grid = measured_view(run, model)
    if run.theta_true is not None:
        m.ise_true_mm2s = ise_mm2s(cartesian_error(model, run.xy_ref, run.theta_true), T)
    m.ise_measured_mm2s = ise_mm2s(cartesian_error(model, run.xy_ref, view), T)
    m.floor_grid = grid
    m.floor_mm2s, m.measured_floor_mm2s = run_floors(model, run.theta_ref, T, run.xy_ref, grid)
    m.measured_from = 'controller' if run.theta_ctrl is not None else 'reading'
    m.laps = lap_figures(run, model)
