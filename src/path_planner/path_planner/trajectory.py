"""
Paths, timing and joint references (the paper's Fig. 8 and Fig. 9 front end).

* Cartesian paths: straight sides between vertices (regular polygons or any list of points), each
  timed by an LSPB profile in path length — constant acceleration over the first ``accel_fraction``
  of the side, cruise at ``v_max``, constant deceleration over the last ``decel_fraction`` —
  stopping at every vertex, with an optional dwell.  With the paper's 1/6, 2/3, 1/6 a side of
  length d takes 4 d / (3 v_max).
* Joint-space moves: 7th-order polynomials (zero velocity, acceleration and jerk at both ends).
* References per sample: theta_d from the closed-form inverse kinematics (one elbow branch,
  unwrapped so it is continuous), theta_dot_d = J^-1 x_dot_d, the Cartesian point and velocity.
* Validation of every sample before anything moves: reachable, away from the singular boundary,
  joint angles and speeds within the motors' limits.  A failure is a :class:`PathError` naming the
  side / vertex / time and the limit; a path is never returned half-valid.

Times in s, lengths in m, angles in rad.  No ROS import.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
import math
from typing import Sequence

import numpy as np
from scara_model import IntervalNodes, quadrature_nodes, ScaraModel, Unreachable
from scara_model.kinematics import (
    cartesian_velocity,
    forward_kinematics,
    inverse_kinematics_array,
    joint_accelerations,
    joint_velocities,
    radial_margin,
)

__all__ = [
    'CartesianTimeline',
    'IntervalCache',
    'Intervals',
    'JointTimeline',
    'LspbProfile',
    'PathError',
    'Reference',
    'Timing',
    'regular_polygon',
    'PRESETS',
    'preset_vertices',
    'plan_cartesian',
    'plan_joint_moves',
    'poly7',
    'validate_reference',
]


class PathError(ValueError):
    """A path that cannot be executed; ``kind`` says which limit, the message where and why."""

    def __init__(
        self,
        kind: str,
        message: str,
        *,
        side: int | None = None,
        vertex: int | None = None,
        time: float | None = None,
    ) -> None:
        super().__init__(message)
        self.kind = kind
        self.side = side
        self.vertex = vertex
        self.time = time


# ---- geometry
# -------------------------------------------------------------------------------------


def regular_polygon(
    sides: int,
    centre: Sequence[float],
    *,
    side_length: float | None = None,
    circumradius: float | None = None,
    rotation: float = 0.0,
) -> np.ndarray:
    """
    Vertices (sides x 2) of a regular polygon, counter-clockwise.

    With ``rotation = 0`` the first side is horizontal at the bottom, run left to right (the square
    starts at its bottom-left corner).  Give exactly one of ``side_length`` or ``circumradius``.
    """
    if not (isinstance(sides, int) and sides >= 3):
        raise PathError('geometry', f'a polygon needs at least 3 sides, got {sides}')
    if (side_length is None) == (circumradius is None):
        raise PathError('geometry', 'give exactly one of side_length or circumradius')
    if side_length is not None:
        if not side_length > 0:
            raise PathError('geometry', f'side_length must be > 0, got {side_length}')
        circumradius = side_length / (2.0 * math.sin(math.pi / sides))
    elif not circumradius > 0:
        raise PathError('geometry', f'circumradius must be > 0, got {circumradius}')
    start = -math.pi / 2 - math.pi / sides + rotation
    angles = start + 2.0 * math.pi * np.arange(sides) / sides
    return np.column_stack(
        [centre[0] + circumradius * np.cos(angles), centre[1] + circumradius * np.sin(angles)]
    )


# The default scenarios: polygons centred at (0.35, 0.0) m.
PRESETS = {
    'square': {'sides': 4, 'side_length': 0.2},
    'triangle': {'sides': 3, 'side_length': 0.2},
    'hexagon': {'sides': 6, 'side_length': 0.1},
}
DEFAULT_CENTRE = (0.35, 0.0)


def preset_vertices(
    name: str, centre: Sequence[float] = DEFAULT_CENTRE, rotation: float = 0.0, scale: float = 1.0
) -> np.ndarray:
    try:
        spec = PRESETS[name]
    except KeyError:
        raise PathError(
            'geometry', f"unknown preset '{name}' (known: {', '.join(PRESETS)})"
        ) from None
    return regular_polygon(
        spec['sides'], centre, side_length=spec['side_length'] * scale, rotation=rotation
    )


# ---- timing
# -----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Timing:
    """LSPB settings: cruise speed [m/s], blend fractions of each side's length, dwell [s]."""

    v_max: float = 0.2
    accel_fraction: float = 1.0 / 6.0
    decel_fraction: float = 1.0 / 6.0
    dwell: float = 0.0  # at each vertex after a side
    end_hold: float = 0.5  # after the last side
    sample_time: float = 0.005

    def __post_init__(self) -> None:
        if not (math.isfinite(self.v_max) and self.v_max > 0):
            raise PathError('timing', f'v_max must be > 0, got {self.v_max}')
        fa, fd = self.accel_fraction, self.decel_fraction
        if not (0 < fa < 1 and 0 < fd < 1 and fa + fd <= 1.0 + 1e-12):
            raise PathError(
                'timing', f'blend fractions must be in (0, 1) with a sum <= 1, got {fa}, {fd}'
            )
        for key in ('dwell', 'end_hold'):
            v = getattr(self, key)
            if not (math.isfinite(v) and v >= 0):
                raise PathError('timing', f'{key} must be >= 0, got {v}')
        if not self.sample_time > 0:
            raise PathError('timing', f'sample_time must be > 0, got {self.sample_time}')


@dataclass(frozen=True)
class LspbProfile:
    """Path length s(t) along one side of length d: accelerate, cruise, decelerate, stop."""

    length: float
    v_max: float
    accel_fraction: float
    decel_fraction: float

    @property
    def t_accel(self) -> float:
        return 2.0 * self.accel_fraction * self.length / self.v_max

    @property
    def t_cruise(self) -> float:
        return (1.0 - self.accel_fraction - self.decel_fraction) * self.length / self.v_max

    @property
    def t_decel(self) -> float:
        return 2.0 * self.decel_fraction * self.length / self.v_max

    @property
    def duration(self) -> float:
        return self.t_accel + self.t_cruise + self.t_decel

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(s, s_dot) at times t (clipped to [0, duration])."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        v, d = self.v_max, self.length
        ta, tc, td = self.t_accel, self.t_cruise, self.t_decel
        a_acc = v / ta
        a_dec = v / td
        s_a = self.accel_fraction * d
        s_c = s_a + (1.0 - self.accel_fraction - self.decel_fraction) * d
        t1, t2 = ta, ta + tc
        s = np.where(
            t < t1,
            0.5 * a_acc * t * t,
            np.where(t < t2, s_a + v * (t - t1), s_c + v * (t - t2) - 0.5 * a_dec * (t - t2) ** 2),
        )
        sd = np.where(t < t1, a_acc * t, np.where(t < t2, v, v - a_dec * (t - t2)))
        # At rest from the end on (v - a_dec t_decel may round to a few 1e-17 m/s).
        sd = np.where(t >= self.duration, 0.0, sd)
        return np.minimum(s, d), np.maximum(sd, 0.0)

    def acceleration(self, t: np.ndarray) -> np.ndarray:
        """s_ddot at times t: a_acc, 0, -a_dec on the three phases, 0 outside [0, duration)."""
        t = np.asarray(t, dtype=float)
        t1, t2 = self.t_accel, self.t_accel + self.t_cruise
        return np.where(
            (t >= 0.0) & (t < t1),
            self.v_max / self.t_accel,
            np.where((t >= t2) & (t < self.duration), -self.v_max / self.t_decel, 0.0),
        )

    @property
    def breakpoints(self) -> tuple[float, float, float, float]:
        """Return the times [s] after the side's start where s_ddot steps."""
        return (0.0, self.t_accel, self.t_accel + self.t_cruise, self.duration)


# ---- the continuous trajectory (for the hold intervals' quadrature nodes)
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class CartesianTimeline:
    """
    The planned Cartesian path as a function of time: straight legs, each an LSPB in length.

    Leg i starts at ``starts[i]`` from ``origins[i]`` along the unit vector ``directions[i]``;
    before the first leg the tool is at ``origins[0]``, after a leg (a dwell, the end hold) at
    its end.  The joint state follows from the closed-form inverse kinematics on ``elbow``.
    """

    starts: np.ndarray  # (L,) s
    origins: np.ndarray  # (L, 2) m
    directions: np.ndarray  # (L, 2)
    profiles: tuple[LspbProfile, ...]
    elbow: int

    @property
    def breakpoints(self) -> np.ndarray:
        """Every time [s] where the desired acceleration steps (a blend starts or ends)."""
        return np.concatenate(
            [t0 + np.asarray(p.breakpoints) for t0, p in zip(self.starts, self.profiles)]
        )

    def cartesian(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(xy, xy_dot, xy_ddot) at ascending times ``t`` [s], each (M, 2)."""
        t = np.asarray(t, dtype=float)
        xy = np.empty((len(t), 2))
        xy[:] = self.origins[0]
        vxy, axy = np.zeros((len(t), 2)), np.zeros((len(t), 2))
        bounds = np.searchsorted(t, np.append(self.starts, np.inf), 'left')
        for i, (prof, a, u) in enumerate(zip(self.profiles, self.origins, self.directions)):
            window = slice(bounds[i], bounds[i + 1])
            local = t[window] - self.starts[i]
            s, sd = prof.evaluate(local)
            xy[window] = a + np.outer(s, u)
            vxy[window] = np.outer(sd, u)
            axy[window] = np.outer(prof.acceleration(local), u)
        return xy, vxy, axy

    def joint_state(
        self, model: ScaraModel, t: np.ndarray, near: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """
        (theta, omega, alpha) at ascending times ``t``, each (M, 2) [rad, rad/s, rad/s^2].

        theta from the IK, on the turn of ``near`` (M, 2: the sample's unwrapped angles);
        omega = J^-1 x_dot; alpha = J^-1 (x_ddot - J_dot omega).
        """
        xy, vxy, axy = self.cartesian(t)
        th1, th2, _ = inverse_kinematics_array(model, xy[:, 0], xy[:, 1], self.elbow)
        theta = np.column_stack([th1, th2])
        theta += 2.0 * np.pi * np.round((near - theta) / (2.0 * np.pi))
        w1, w2 = joint_velocities(model, theta[:, 0], theta[:, 1], vxy[:, 0], vxy[:, 1])
        a1, a2 = joint_accelerations(
            model, theta[:, 0], theta[:, 1], w1, w2, axy[:, 0], axy[:, 1]
        )
        return theta, np.column_stack([w1, w2]), np.column_stack([a1, a2])


@dataclass(frozen=True)
class JointTimeline:
    """Joint-space moves as a function of time: (start, move time, from, to) 7th-order blends."""

    pieces: tuple[tuple[float, float, np.ndarray, np.ndarray], ...]

    @property
    def breakpoints(self) -> np.ndarray:
        return np.array([t for t0, dur, _, _ in self.pieces for t in (t0, t0 + dur)])

    def joint_state(
        self, model: ScaraModel, t: np.ndarray, near: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(theta, omega, alpha) at times ``t``, each (M, 2); ``near`` is not needed here."""
        t = np.asarray(t, dtype=float)
        theta = np.empty((len(t), 2))
        theta[:] = self.pieces[0][2]
        omega, alpha = np.zeros((len(t), 2)), np.zeros((len(t), 2))
        for t0, dur, a, b in self.pieces:
            after = t >= t0
            moving = after & (t < t0 + dur)
            s, ds, dds, _ = poly7((t[after] - t0) / dur)
            theta[after] = a + np.outer(s, b - a)
            omega[after] = np.outer(ds / dur, b - a)
            alpha[after] = np.outer(np.where(moving[after], dds, 0.0) / dur**2, b - a)
        return theta, omega, alpha


@dataclass(frozen=True)
class Intervals:
    """
    The quadrature nodes of the hold intervals of samples ``first`` ... ``first + len - 1``.

    Node arrays are flat over all samples; sample k's are ``offsets[k - first]`` up to
    ``offsets[k - first + 1]``.  ``time`` is absolute [s]; :meth:`nodes` gives one sample's as
    :class:`scara_model.IntervalNodes` (time after the sample's stamp).
    """

    first: int
    sample_time: float
    t: np.ndarray  # (K,) the samples' times [s]
    offsets: np.ndarray  # (K + 1,)
    time: np.ndarray  # (M,)
    weight: np.ndarray  # (M,)
    theta: np.ndarray  # (M, 2)
    omega: np.ndarray  # (M, 2)
    alpha: np.ndarray  # (M, 2)

    def __contains__(self, k: int) -> bool:
        return self.first <= k < self.first + len(self.t)

    def nodes(self, k: int) -> IntervalNodes:
        """Return sample k's nodes as plain floats (what the controller gets, either way)."""
        i = k - self.first
        rows = slice(int(self.offsets[i]), int(self.offsets[i + 1]))
        t0 = float(self.t[i])

        def pairs(a):
            return tuple((float(x), float(y)) for x, y in a[rows])

        return IntervalNodes(
            tuple(float(x) - t0 for x in self.time[rows]),
            tuple(float(w) for w in self.weight[rows]),
            pairs(self.theta),
            pairs(self.omega),
            pairs(self.alpha),
        )


# Gauss-Legendre points on each piece of a hold interval between the acceleration's steps (3:
# exact for the quintic acceleration of a joint move, and far below the model's own error on the
# IK-curved Cartesian legs).
INTERVAL_POINTS = 3


# Samples whose nodes are computed at once, in chunks aligned to multiples of it: the planner node
# and the in-process runner compute the very same arrays (a vectorised sin may round an element
# differently with its place in the array), and a 600-lap path never holds all its nodes.
INTERVAL_CHUNK = 2000


class IntervalCache:
    """One reference's interval nodes, sample by sample, one aligned chunk held at a time."""

    def __init__(self, ref: 'Reference') -> None:
        self.ref = ref
        self._chunk: Intervals | None = None

    def nodes(self, k: int) -> IntervalNodes:
        if self._chunk is None or k not in self._chunk:
            first = (k // INTERVAL_CHUNK) * INTERVAL_CHUNK
            self._chunk = self.ref.intervals(first, first + INTERVAL_CHUNK)
        return self._chunk.nodes(k)


def hold_interval(theta, sample_time: float) -> IntervalNodes:
    """Return the nodes of an interval held at rest at ``theta`` (one node, weight 1)."""
    pose = (float(theta[0]), float(theta[1]))
    return IntervalNodes((0.5 * sample_time,), (1.0,), (pose,), ((0.0, 0.0),), ((0.0, 0.0),))


# ---- references
# ------------------------------------------------------------------------------------


@dataclass
class Reference:
    """The planned references, one row per control sample k (t = k T)."""

    name: str
    t: np.ndarray  # (N,) s
    theta: np.ndarray  # (N, 2) rad
    omega: np.ndarray  # (N, 2) rad/s
    xy: np.ndarray  # (N, 2) m, tool position (FK of theta for joint moves)
    vxy: np.ndarray  # (N, 2) m/s
    segment: np.ndarray  # (N,) int: side index (-1 before the path / in the end hold)
    vertices: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    vertex_times: np.ndarray = field(default_factory=lambda: np.zeros(0))  # arrival times [s]
    sample_time: float = 0.005
    # The continuous trajectory the samples are taken from (CartesianTimeline / JointTimeline).
    timeline: CartesianTimeline | JointTimeline | None = None
    model: ScaraModel | None = field(default=None, repr=False)

    @property
    def samples(self) -> int:
        return len(self.t)

    @cached_property
    def alpha(self) -> np.ndarray:
        """
        (N, 2) rad/s^2: the mean acceleration over each sample, (omega[k+1] - omega[k]) / T.

        What a torque held over [kT, (k+1)T] must produce; 0 at the last sample (it holds).
        """
        out = np.zeros_like(self.omega)
        out[:-1] = np.diff(self.omega, axis=0) / self.sample_time
        return out

    @property
    def duration(self) -> float:
        return float(self.t[-1]) if len(self.t) else 0.0

    def intervals(
        self, start: int = 0, stop: int | None = None, points: int = INTERVAL_POINTS
    ) -> Intervals:
        """
        Return the quadrature nodes of the hold intervals [t_k, t_k + T] of samples start..stop-1.

        Each interval is cut where the desired acceleration steps and each piece gets ``points``
        Gauss-Legendre nodes; the desired state at every node comes from the continuous
        trajectory (Cartesian legs through the closed-form IK), not from the samples.  After the
        path's end the trajectory holds its last pose.
        """
        if self.timeline is None or self.model is None:
            raise ValueError(f'reference {self.name!r} carries no continuous trajectory')
        stop = self.samples if stop is None else min(stop, self.samples)
        if not 0 <= start < stop:
            raise ValueError(f'no samples in [{start}, {stop}) of {self.samples}')
        t = self.t[start:stop]
        offsets, times, weights = quadrature_nodes(
            t, self.sample_time, self.timeline.breakpoints, points
        )
        near = np.repeat(self.theta[start:stop], np.diff(offsets), axis=0)
        theta, omega, alpha = self.timeline.joint_state(self.model, times, near)
        return Intervals(
            start, self.sample_time, t, offsets, times, weights, theta, omega, alpha
        )


def _sample_times(duration: float, T: float) -> np.ndarray:
    n = int(math.ceil(duration / T - 1e-9)) + 1
    return np.arange(n) * T


def plan_cartesian(
    model: ScaraModel,
    vertices: Sequence[Sequence[float]],
    timing: Timing,
    *,
    closed: bool = True,
    elbow: int = 1,
    repeat: int = 1,
    start: Sequence[float] | None = None,
    name: str = 'path',
    singularity_margin: float = 0.01,
    speed_fraction: float = 1.0,
) -> Reference:
    """
    Plan and validate a Cartesian path through ``vertices`` (m).

    ``closed`` returns to the first vertex; ``repeat`` runs the loop that many times; ``start`` is
    the tool position the arm is at (a straight LSPB move to the first vertex is prepended when it
    is elsewhere).  Raises :class:`PathError` unless every sample passes
    :func:`validate_reference`.
    """
    pts = _checked_vertices(vertices, repeat)
    legs = _legs(pts, closed, repeat, start)
    starts, profiles, vertex_times, total = _leg_timing(legs, timing)
    ts = _sample_times(total, timing.sample_time)
    xy, vxy, segment = _sample_legs(legs, starts, profiles, ts)
    theta = _joint_path(model, xy, ts, segment, elbow)
    w1, w2 = joint_velocities(model, theta[:, 0], theta[:, 1], vxy[:, 0], vxy[:, 1])
    ref = Reference(
        name,
        ts,
        theta,
        np.column_stack([w1, w2]),
        xy,
        vxy,
        segment,
        vertices=pts,
        vertex_times=np.asarray(vertex_times),
        sample_time=timing.sample_time,
        timeline=CartesianTimeline(
            np.asarray(starts),
            np.array([leg[0] for leg in legs]),
            np.array([(leg[1] - leg[0]) / leg[2] for leg in legs]),
            tuple(profiles),
            elbow,
        ),
        model=model,
    )
    validate_reference(
        model, ref, singularity_margin=singularity_margin, speed_fraction=speed_fraction
    )
    return ref


def _checked_vertices(vertices: Sequence[Sequence[float]], repeat: int) -> np.ndarray:
    """Return the vertices as an (n, 2) array, or a :class:`PathError` for bad geometry."""
    pts = np.asarray(vertices, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2:
        raise PathError('geometry', f'need at least two (x, y) vertices, got shape {pts.shape}')
    if not np.all(np.isfinite(pts)):
        raise PathError('geometry', 'vertices must be finite numbers')
    if not (isinstance(repeat, int) and repeat >= 1):
        raise PathError('geometry', f'repeat must be an integer >= 1, got {repeat}')
    return pts


def _legs(
    pts: np.ndarray, closed: bool, repeat: int, start: Sequence[float] | None
) -> list[tuple[np.ndarray, np.ndarray, float, int]]:
    """
    Return the straight legs (from, to, length, side index; -1 = the approach move) in order.

    The approach from ``start`` comes first when it is elsewhere, then the loop ``repeat`` times.
    A zero-length leg is an input error (two equal vertices).
    """
    loop = list(pts) + ([pts[0]] if closed else [])
    waypoints = []
    labels = []  # side index of each leg; -1 = approach move
    if start is not None and math.hypot(start[0] - pts[0][0], start[1] - pts[0][1]) > 1e-9:
        waypoints.append(np.asarray(start, dtype=float))
        labels.append(-1)
    waypoints.append(loop[0])
    n_sides = len(loop) - 1
    for r in range(repeat):
        for i in range(1, len(loop)):
            waypoints.append(loop[i])
            labels.append(i - 1)
    legs = []
    for j, label in enumerate(labels):
        a, b = waypoints[j], waypoints[j + 1]
        d = float(np.hypot(*(b - a)))
        if d < 1e-9:
            raise PathError(
                'geometry',
                f'side {label} has zero length (repeated vertex)',
                side=label,
                vertex=(label + 1) % max(n_sides, 1),
            )
        legs.append((a, b, d, label))
    return legs


def _leg_timing(legs, timing: Timing) -> tuple[list[float], list[LspbProfile], list[float], float]:
    """Return each leg's start time and LSPB profile, the vertex arrival times and the duration."""
    starts, profiles = [], []
    t = 0.0
    vertex_times = []
    for a, b, d, label in legs:
        prof = LspbProfile(d, timing.v_max, timing.accel_fraction, timing.decel_fraction)
        starts.append(t)
        profiles.append(prof)
        t += prof.duration
        vertex_times.append(t)
        t += timing.dwell
    return starts, profiles, vertex_times, t - timing.dwell + timing.end_hold


def _sample_legs(
    legs, starts: list[float], profiles: list[LspbProfile], ts: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Return the tool position, velocity and side index at the sample times ``ts``.

    Each leg fills the samples from its start to the next leg's start (its dwell holds its end);
    every later sample belongs to a later leg.  (Linear in the samples: a 600-lap path plans too.)
    """
    xy = np.empty((len(ts), 2))
    vxy = np.zeros((len(ts), 2))
    segment = np.full(len(ts), -1, dtype=int)
    xy[:] = legs[0][0]
    ends = starts[1:] + [math.inf]
    for (a, b, d, label), t0, t_next, prof in zip(legs, starts, ends, profiles):
        u = (b - a) / d
        i0, i1 = np.searchsorted(ts, t0, 'left'), np.searchsorted(ts, t_next, 'left')
        window = slice(i0, i1)
        s, sd = prof.evaluate(ts[window] - t0)
        xy[window] = a + np.outer(s, u)
        vxy[window] = np.outer(sd, u)
        i_end = np.searchsorted(ts, t0 + prof.duration, 'left')
        i1 = max(i0, i_end)
        segment[i0:i1] = label
    return xy, vxy, segment


def _joint_path(
    model: ScaraModel, xy: np.ndarray, ts: np.ndarray, segment: np.ndarray, elbow: int
) -> np.ndarray:
    """Return the joint angles (N, 2) of the tool positions, unwrapped; unreachable: PathError."""
    theta1, theta2, codes = inverse_kinematics_array(model, xy[:, 0], xy[:, 1], elbow)
    bad = np.nonzero(codes != Unreachable.OK)[0]
    if len(bad):
        k = int(bad[0])
        raise PathError(
            'reach',
            f'{_where(segment[k], ts[k])}: point ({xy[k, 0]:.4f}, {xy[k, 1]:.4f}) m '
            f'is unreachable: {Unreachable.TEXT[int(codes[k])]}',
            side=int(segment[k]),
            time=float(ts[k]),
        )
    return np.column_stack([np.unwrap(theta1), np.unwrap(theta2)])


def poly7(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Return the 7th-order rest-to-rest blend s(tau) on [0, 1] and its first three derivatives."""
    tau = np.clip(tau, 0.0, 1.0)
    s = tau**4 * (35 - 84 * tau + 70 * tau**2 - 20 * tau**3)
    ds = 140 * tau**3 * (1 - tau) ** 3
    dds = 420 * tau**2 * (1 - tau) ** 2 * (1 - 2 * tau)
    ddds = 840 * tau * (1 - tau) * (5 * tau**2 - 5 * tau + 1)
    return s, ds, dds, ddds


# Peaks of the blend's derivatives in tau (ds at tau = 1/2; |dds| at tau = (1 -+ 1/sqrt(5)) / 2).
POLY7_PEAK_RATE = 35.0 / 16.0
POLY7_PEAK_ACCEL = float(np.max(np.abs(poly7(np.linspace(0.0, 1.0, 200_001))[2])))


def acceleration_limits(model: ScaraModel) -> tuple[float, float]:
    """
    Return the acceleration each motor reaches at its torque limit [rad/s^2].

    Against the largest inertia it sees without payload: base tau_1 / (p3 + 2 p1), upper
    tau_2 / p2.  A move asking more cannot be followed by any controller.
    """
    p1, p2, p3 = model.inertia_terms()
    return (model.joints[0].torque_limit / (p3 + 2.0 * p1), model.joints[1].torque_limit / p2)


def plan_joint_moves(
    model: ScaraModel,
    start: Sequence[float],
    moves: Sequence[tuple[Sequence[float], float, float]],
    sample_time: float,
    *,
    name: str = 'joint_move',
    speed_fraction: float = 1.0,
) -> Reference:
    """
    Joint-space moves from ``start``: each (goal [rad], move time [s], hold after it [s]).

    The paper's test is ``[((1.0, 1.0), 1.5, 2.0)]`` from (0, 0): 0 -> 1 rad in 1.5 s, hold to 3.5
    s.
    """
    _check_speed_fraction(speed_fraction)
    pieces, duration = _joint_pieces(model, start, moves, speed_fraction)
    ts = _sample_times(duration, sample_time)
    theta, omega, segment = _sample_pieces(pieces, ts)
    x, y = forward_kinematics(model, theta[:, 0], theta[:, 1])
    vx, vy = cartesian_velocity(model, theta[:, 0], theta[:, 1], omega[:, 0], omega[:, 1])
    ref = Reference(
        name,
        ts,
        theta,
        omega,
        np.column_stack([x, y]),
        np.column_stack([vx, vy]),
        segment,
        vertex_times=np.array([p[0] + p[1] for p in pieces]),
        sample_time=sample_time,
        timeline=JointTimeline(tuple((p[0], p[1], p[2], p[3]) for p in pieces)),
        model=model,
    )
    validate_reference(model, ref, singularity_margin=None, speed_fraction=speed_fraction)
    return ref


def _joint_pieces(
    model: ScaraModel,
    start: Sequence[float],
    moves: Sequence[tuple[Sequence[float], float, float]],
    speed_fraction: float,
) -> tuple[list[tuple[float, float, np.ndarray, np.ndarray, int]], float]:
    """
    Return the checked moves as (start time, move time, from, to, index) and the total duration.

    Each move is refused (:class:`PathError`) for a bad goal or time, or when its blend would peak
    above a joint's speed limit or above the acceleration its motor reaches.
    """
    if not moves:
        raise PathError('geometry', 'a joint-space plan needs at least one move')
    q0 = np.asarray(start, dtype=float)
    if q0.shape != (2,) or not np.all(np.isfinite(q0)):
        raise PathError('geometry', f'start must be two finite angles, got {start!r}')
    pieces = []
    t = 0.0
    for i, (goal, move_time, hold) in enumerate(moves):
        q1 = np.asarray(goal, dtype=float)
        if q1.shape != (2,) or not np.all(np.isfinite(q1)):
            raise PathError('geometry', f'move {i}: goal must be two finite angles, got {goal!r}')
        if not (move_time > 0 and hold >= 0):
            raise PathError('timing', f'move {i}: move time must be > 0 and hold >= 0')
        _check_move_peaks(model, i, q0, q1, move_time, speed_fraction, t)
        pieces.append((t, move_time, q0, q1, i))
        t += move_time + hold
        q0 = q1
    return pieces, t


def _check_move_peaks(
    model: ScaraModel,
    i: int,
    q0: np.ndarray,
    q1: np.ndarray,
    move_time: float,
    speed_fraction: float,
    t: float,
) -> None:
    """
    Refuse move ``i`` (q0 -> q1 in ``move_time``) if a joint's blend peaks above its limits.

    The blend's peaks, not the samples: a move shorter than a sample has no sample at its peak.
    """
    for j, spec in enumerate(model.joints):
        dq = abs(float(q1[j] - q0[j]))
        peak_v, peak_a = POLY7_PEAK_RATE * dq / move_time, POLY7_PEAK_ACCEL * dq / move_time**2
        v_lim, a_lim = spec.speed_limit * speed_fraction, acceleration_limits(model)[j]
        if peak_v > v_lim:
            raise PathError(
                'speed',
                f'move {i}: {spec.name} would peak at {peak_v:.4g} rad/s, above its '
                f'limit {v_lim:.4g} rad/s: give the move at least '
                f'{POLY7_PEAK_RATE * dq / v_lim:.4g} s',
                time=t,
            )
        if peak_a > a_lim:
            raise PathError(
                'acceleration',
                f'move {i}: {spec.name} would peak at {peak_a:.4g} rad/s^2, '
                f'above what its motor reaches ({a_lim:.4g} rad/s^2): give the move at least '
                f'{math.sqrt(POLY7_PEAK_ACCEL * dq / a_lim):.4g} s',
                time=t,
            )


def _sample_pieces(pieces, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return the joint angles, speeds and move index at the sample times ``ts``."""
    theta = np.empty((len(ts), 2))
    omega = np.zeros((len(ts), 2))
    segment = np.full(len(ts), -1, dtype=int)
    theta[:] = pieces[0][2]
    for t0, dur, a, b, i in pieces:
        after = ts >= t0
        s, ds, _, _ = poly7((ts[after] - t0) / dur)
        theta[after] = a + np.outer(s, b - a)
        omega[after] = np.outer(ds / dur, b - a)
        segment[after & (ts < t0 + dur)] = i
    return theta, omega, segment


def _where(segment: int, t: float) -> str:
    return f'side {segment} at t = {t:.3f} s' if segment >= 0 else f'at t = {t:.3f} s'


def _check_speed_fraction(speed_fraction: float) -> None:
    """Refuse a fraction of the joints' speed limits outside (0, 1] (NaN included)."""
    if not (0 < speed_fraction <= 1.0):
        raise PathError('timing', f'speed_fraction must be in (0, 1], got {speed_fraction}')


def validate_reference(
    model: ScaraModel,
    ref: Reference,
    *,
    singularity_margin: float | None = 0.01,
    speed_fraction: float = 1.0,
) -> None:
    """Every sample within the limits, or a :class:`PathError` for the first that is not."""
    _check_speed_fraction(speed_fraction)
    if not (np.all(np.isfinite(ref.theta)) and np.all(np.isfinite(ref.omega))):
        k = int(np.nonzero(~(np.isfinite(ref.theta).all(1) & np.isfinite(ref.omega).all(1)))[0][0])
        raise PathError(
            'singularity',
            f'{_where(ref.segment[k], ref.t[k])}: joint rates are not finite '
            '(the path passes through the singularity)',
            side=int(ref.segment[k]),
            time=float(ref.t[k]),
        )
    if singularity_margin is not None:
        margin = radial_margin(model, ref.xy[:, 0], ref.xy[:, 1])
        bad = np.nonzero(margin < singularity_margin)[0]
        if len(bad):
            k = int(bad[0])
            raise PathError(
                'singularity',
                f'{_where(ref.segment[k], ref.t[k])}: point '
                f'({ref.xy[k, 0]:.4f}, {ref.xy[k, 1]:.4f}) m is {margin[k] * 1e3:.1f} mm from '
                f'the singular workspace boundary (margin {singularity_margin * 1e3:.1f} mm)',
                side=int(ref.segment[k]),
                time=float(ref.t[k]),
            )
    for j, spec in enumerate(model.joints):
        lo, hi = spec.position_limits
        bad = np.nonzero((ref.theta[:, j] < lo) | (ref.theta[:, j] > hi))[0]
        if len(bad):
            k = int(bad[0])
            raise PathError(
                'position',
                f'{_where(ref.segment[k], ref.t[k])}: {spec.name} at '
                f'{ref.theta[k, j]:.4f} rad is outside its limits [{lo:.4f}, {hi:.4f}] rad',
                side=int(ref.segment[k]),
                time=float(ref.t[k]),
            )
        limit = spec.speed_limit * speed_fraction
        bad = np.nonzero(np.abs(ref.omega[:, j]) > limit)[0]
        if len(bad):
            k = int(bad[0])
            raise PathError(
                'speed',
                f'{_where(ref.segment[k], ref.t[k])}: {spec.name} needs '
                f'{abs(ref.omega[k, j]):.2f} rad/s, above its limit {limit:.2f} rad/s'
                + (
                    f' ({speed_fraction:.0%} of {spec.speed_limit:.2f})'
                    if speed_fraction < 1
                    else ''
                ),
                side=int(ref.segment[k]),
                time=float(ref.t[k]),
            )
