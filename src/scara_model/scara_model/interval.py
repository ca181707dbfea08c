"""
The desired trajectory over a zero-order-hold interval, as quadrature nodes, and the mean torque.

A torque held over one sample [t_k, t_k + T] that makes the arm follow the desired trajectory on
average is the mean of the continuous inverse dynamics over the interval:

    tau_k = 1/T * integral over [t_k, t_k + T] of ID(theta_d(t), omega_d(t), alpha_d(t)) dt
          ~ sum_i w_i ID(theta_i, omega_i, alpha_i)

The desired acceleration of an LSPB path steps where a blend starts or ends, so one evaluation
per sample (at the middle, with the mean acceleration) misses the steps that fall inside the
interval.  :func:`quadrature_nodes` cuts each interval at those breakpoints and puts ``points``
Gauss-Legendre nodes on each piece (exact for polynomials of degree 2 points - 1 on each piece);
:func:`interval_torque` sums the one inverse-dynamics kernel
(:func:`scara_model.dynamics.inverse_dynamics`) over them.  Times in s, angles in rad.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .dynamics import DynamicsParams, inverse_dynamics

__all__ = [
    'IntervalNodes',
    'MAX_POINTS',
    'gauss_legendre',
    'quadrature_nodes',
    'interval_torque',
]

# Gauss-Legendre points per piece at most (exact to degree 2 * 8 - 1 = 15: far beyond need).
MAX_POINTS = 8
# A breakpoint closer than this fraction of the interval to its start or end is taken as on it.
EDGE_TOLERANCE = 1e-9


@lru_cache(maxsize=None)
def gauss_legendre(points: int) -> tuple[np.ndarray, np.ndarray]:
    """Return (nodes, weights) of ``points``-point Gauss-Legendre on [0, 1]; weights sum to 1."""
    if not (isinstance(points, int) and 1 <= points <= MAX_POINTS):
        raise ValueError(f'points must be an integer in [1, {MAX_POINTS}], got {points!r}')
    x, w = np.polynomial.legendre.leggauss(points)
    nodes, weights = 0.5 * (x + 1.0), 0.5 * w
    nodes.setflags(write=False)
    weights.setflags(write=False)
    return nodes, weights


def quadrature_nodes(
    starts, duration: float, breakpoints, points: int = 3
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Return (offsets, times, weights): the nodes of every interval [s, s + duration] of ``starts``.

    Each interval is cut at the ``breakpoints`` inside it (not within ``EDGE_TOLERANCE`` of its
    edges) (times where the integrand may
    jump or kink, sorted or not) and every piece gets ``points`` Gauss-Legendre nodes.  Interval
    k's nodes are ``times[offsets[k]:offsets[k + 1]]`` (absolute times, ascending) with weights
    that sum to 1 (each piece's share of the interval).  Vectorised over the intervals.
    """
    starts = np.asarray(starts, dtype=float).reshape(-1)
    if not (np.isfinite(duration) and duration > 0.0):
        raise ValueError(f'duration must be > 0 s, got {duration}')
    if not np.all(np.isfinite(starts)):
        raise ValueError('interval starts must be finite')
    gx, gw = gauss_legendre(points)
    cuts = np.unique(np.asarray(breakpoints, dtype=float).reshape(-1))
    ends = starts + duration
    # Breakpoints inside each interval, cuts[lo[k]:hi[k]]: one within EDGE_TOLERANCE of an edge
    # is on it (a blend ending on a sample time computed in another order), cutting nothing.
    tol = EDGE_TOLERANCE * duration
    lo = np.searchsorted(cuts, starts + tol, side='right')
    hi = np.searchsorted(cuts, ends - tol, side='left')
    inner = np.maximum(hi - lo, 0)
    pieces = inner + 1
    piece_offsets = np.concatenate([[0], np.cumsum(pieces)])
    n_pieces = int(piece_offsets[-1])
    # Each piece's interval index and its rank inside the interval.
    owner = np.repeat(np.arange(len(starts)), pieces)
    rank = np.arange(n_pieces) - piece_offsets[owner]
    # Piece (k, r) runs from edge r to edge r + 1 of [0, its inner cuts..., duration], relative
    # to the interval's start (so that the weights telescope to 1 to within an ulp or two).
    padded = np.concatenate([cuts, [0.0]])  # a safe index for intervals without cuts
    first, last = rank == 0, rank == inner[owner]
    s0 = starts[owner]
    a = np.where(first, 0.0, padded[np.where(first, 0, lo[owner] + rank - 1)] - s0)
    b = np.where(last, duration, padded[np.where(last, 0, lo[owner] + rank)] - s0)
    times = (s0[:, None] + a[:, None] + (b - a)[:, None] * gx[None, :]).reshape(-1)
    weights = (((b - a) / duration)[:, None] * gw[None, :]).reshape(-1)
    offsets = piece_offsets * points
    return offsets, times, weights


@dataclass(frozen=True)
class IntervalNodes:
    """
    The desired state at the quadrature nodes of one hold interval (plain floats, 2 joints).

    ``time`` [s] after the sample's stamp, ``weight`` [-] (sum 1), and per node the desired
    ``position`` [rad], ``velocity`` [rad/s] and ``acceleration`` [rad/s^2], each a pair.
    """

    time: tuple[float, ...]
    weight: tuple[float, ...]
    position: tuple[tuple[float, float], ...]
    velocity: tuple[tuple[float, float], ...]
    acceleration: tuple[tuple[float, float], ...]

    @property
    def size(self) -> int:
        return len(self.weight)


def interval_torque(
    params: DynamicsParams, nodes: IntervalNodes, *, coulomb_band: float = 0.05
) -> tuple[float, float]:
    """
    Return the mean inverse-dynamics torque over the interval the nodes describe [N m].

    sum_i w_i ID(theta_i, omega_i, alpha_i) with :func:`inverse_dynamics` (the one kernel).
    """
    t0 = t1 = 0.0
    for w, th, om, al in zip(nodes.weight, nodes.position, nodes.velocity, nodes.acceleration):
        tau = inverse_dynamics(params, th, om, al, coulomb_band=coulomb_band)
        t0 += w * tau[0]
        t1 += w * tau[1]
    return t0, t1
