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
* the resolver floor: the ISE of a perfect controller, half a resolver count on each joint mapped
  through the Jacobian at the desired pose;
* the hold: the samples from the reference's last change to the end (the arm asked to stand);
* what a law adds to the torque: tau - tau_path, tau_path the mid-sample inverse dynamics of the
  desired trajectory (the same for every law, with or without feedforward); its torque-rate RMS is
  the RMS of its sample-to-sample change.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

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
    'resolver_floor',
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


def resolver_floor(model: ScaraModel, theta_ref: np.ndarray, sample_time: float) -> float:
    """
    Return the ISE [mm^2 s] of a perfect controller: half a resolver count on each joint.

    Mapped through the Jacobian at the desired pose (the two joints' errors independent:
    |J1|^2 h1^2 + |J2|^2 h2^2), summed over the whole path.
    """
    from scara_model import jacobian_entries

    th = np.asarray(theta_ref, float)
    h1, h2 = (0.5 * j.radians_per_count for j in model.joints)
    j11, j12, j21, j22 = jacobian_entries(
        model.a1, model.a2, th[:, 0], th[:, 1], sin=np.sin, cos=np.cos
    )
    col1, col2 = j11 * j11 + j21 * j21, j12 * j12 + j22 * j22  # |dx/dtheta_i|^2
    return float(np.sum(col1 * h1 * h1 + col2 * h2 * h2) * 1e6 * sample_time)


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


@dataclass
class LawMeasures:
    """What a tuner scores and budgets of one run (see the module docstring)."""

    ise: float  # mm^2 s
    floor: float  # mm^2 s, the resolver floor of the path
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
    return LawMeasures(
        ise=ise_mm2s(cartesian_error(model, run.xy_ref, run.theta_true), T),
        floor=resolver_floor(model, run.theta_ref, T),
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
    if run.mode is not None:
        m.switches = [switch_count(run.mode[:, j]) for j in (0, 1)]
        m.time_in_pid = (np.sum(run.mode == 1, axis=0) * T).tolist()
    if run.saturated is not None:
        m.time_saturated = (np.sum(run.saturated, axis=0) * T).tolist()
    return m
