"""
Pre-computed look-up tables of the fuzzy surfaces and their interpolation (paper §3, Fig. 5).

The paper's tables:

* 2-D, 21 x 21: SE = 0, E and DE over [-1, 1] in steps of 0.1 (the fuzzy PD surface);
* 3-D, 11 x 11 x 21: E and DE over [-0.5, 0.5], SE over [-1, 1], steps of 0.1 (the fuzzy PID
  surface near the origin, where steady state lives).

Together 441 + 2541 = 2982 entries instead of 9261 for a full 21^3 table (67.8 % saved).

Domain policy: the 2-D table covers the whole (clipped) input square.  The 3-D table is used only
inside its domain |E| <= 0.5, |DE| <= 0.5; outside it the three-input output comes from direct
inference (exact, and rare: the steady-state flag needs |e| < e_ss_max, far inside the domain with
the default parameters).

Interpolation is the paper's multilinear formula.  Lookups are pure Python on flat lists: one
sample for two joints must cost a few microseconds.

The surface a law evaluates (:func:`make_surface`, one of :data:`SURFACES`): the paper's tables,
finer tables, or direct inference without a table (:class:`DirectSurface`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .fuzzy import FuzzyKnowledge

__all__ = [
    'DirectSurface',
    'FuzzyTables',
    'Grid',
    'SURFACES',
    'Table2D',
    'Table3D',
    'TableMemory',
    'build_tables',
    'make_surface',
]

SURFACES = ('paper', 'fine', 'direct')


@dataclass(frozen=True)
class Grid:
    """Equally spaced points start, start + step, ..., start + (count - 1) step."""

    start: float
    step: float
    count: int

    @property
    def stop(self) -> float:
        return self.start + self.step * (self.count - 1)

    def points(self) -> np.ndarray:
        # Integer multiples of the step, so 0.1 * 3 is the same float as the input 0.3 would be
        # after rounding to 12 decimals: grid nodes hit the exact set corners.
        return np.round(self.start + self.step * np.arange(self.count), 12)

    @classmethod
    def over(cls, lo: float, hi: float, step: float) -> 'Grid':
        count = int(round((hi - lo) / step)) + 1
        if count < 2 or abs(lo + step * (count - 1) - hi) > 1e-9:
            raise ValueError(f'step {step} does not divide [{lo}, {hi}]')
        return cls(lo, step, count)


def _locate(x: float, start: float, inv_step: float, last: int) -> tuple[int, float]:
    """Cell index and fraction in it for x, clipped to the grid."""
    f = (x - start) * inv_step
    if f <= 0.0:
        return 0, 0.0
    if f >= last:
        return last - 1, 1.0
    i = int(f)
    return i, f - i


class Table2D:
    """U on a 2-D grid, bilinear interpolation; inputs are clipped to the grid."""

    def __init__(self, gx: Grid, gy: Grid, values: np.ndarray) -> None:
        if values.shape != (gx.count, gy.count):
            raise ValueError(f'values shape {values.shape} does not match the grids')
        self.gx, self.gy = gx, gy
        self.array = values
        self._v = values.ravel().tolist()
        self._ny = gy.count
        self._x0, self._ix, self._lx = gx.start, 1.0 / gx.step, gx.count - 1
        self._y0, self._iy, self._ly = gy.start, 1.0 / gy.step, gy.count - 1

    @property
    def entries(self) -> int:
        return self.array.size

    def __call__(self, x: float, y: float) -> float:
        i, tx = _locate(x, self._x0, self._ix, self._lx)
        j, ty = _locate(y, self._y0, self._iy, self._ly)
        v = self._v
        b = i * self._ny + j
        c = b + self._ny
        return (1.0 - tx) * ((1.0 - ty) * v[b] + ty * v[b + 1]) + tx * (
            (1.0 - ty) * v[c] + ty * v[c + 1]
        )


class Table3D:
    """U on a 3-D grid, trilinear interpolation (the paper's formula with U1..U8)."""

    def __init__(self, gx: Grid, gy: Grid, gz: Grid, values: np.ndarray) -> None:
        if values.shape != (gx.count, gy.count, gz.count):
            raise ValueError(f'values shape {values.shape} does not match the grids')
        self.gx, self.gy, self.gz = gx, gy, gz
        self.array = values
        self._v = values.ravel().tolist()
        self._sy = gz.count  # stride of y in the flat list
        self._sx = gy.count * gz.count  # stride of x
        self._x0, self._ix, self._lx = gx.start, 1.0 / gx.step, gx.count - 1
        self._y0, self._iy, self._ly = gy.start, 1.0 / gy.step, gy.count - 1
        self._z0, self._iz, self._lz = gz.start, 1.0 / gz.step, gz.count - 1

    @property
    def entries(self) -> int:
        return self.array.size

    def contains(self, x: float, y: float) -> bool:
        return (self.gx.start <= x <= self.gx.stop) and (self.gy.start <= y <= self.gy.stop)

    def __call__(self, x: float, y: float, z: float) -> float:
        i, fx = _locate(x, self._x0, self._ix, self._lx)
        j, fy = _locate(y, self._y0, self._iy, self._ly)
        k, fz = _locate(z, self._z0, self._iz, self._lz)
        v = self._v
        b = i * self._sx + j * self._sy + k
        # Corners as in the paper's Fig. 5 / formula: U1 = (0,0,0), U2 = (0,0,1), U3 = (0,1,1),
        # U4 = (0,1,0), U5 = (1,1,1), U6 = (1,0,0), U7 = (1,1,0), U8 = (1,0,1) in (x, y, z) steps.
        u1, u2 = v[b], v[b + 1]
        u4, u3 = v[b + self._sy], v[b + self._sy + 1]
        bx = b + self._sx
        u6, u8 = v[bx], v[bx + 1]
        u7, u5 = v[bx + self._sy], v[bx + self._sy + 1]
        gx, gy, gz = 1.0 - fx, 1.0 - fy, 1.0 - fz
        return (
            gx * gy * gz * u1
            + gx * gy * fz * u2
            + gx * fy * fz * u3
            + gx * fy * gz * u4
            + fx * fy * fz * u5
            + fx * gy * gz * u6
            + fx * fy * gz * u7
            + fx * fz * gy * u8
        )


@dataclass(frozen=True)
class TableMemory:
    """Entries of the 2-D + 3-D tables against one full 3-D table of the same step."""

    entries_2d: int
    entries_3d: int
    entries_full: int

    @property
    def entries(self) -> int:
        return self.entries_2d + self.entries_3d

    @property
    def saving(self) -> float:
        """Fraction of memory saved against the full table."""
        return 1.0 - self.entries / self.entries_full

    def size_bytes(self, itemsize: int = 8) -> int:
        return self.entries * itemsize


class FuzzyTables:
    """The PD (2-D) and PID (3-D) surfaces as tables; direct inference outside the 3-D domain."""

    def __init__(self, knowledge: FuzzyKnowledge, pd: Table2D, pid: Table3D) -> None:
        self.knowledge = knowledge
        self.pd_table = pd
        self.pid_table = pid
        self._x_lo, self._x_hi = pid.gx.start, pid.gx.stop
        self._y_lo, self._y_hi = pid.gy.start, pid.gy.stop

    def pd(self, e: float, de: float) -> float:
        return self.pd_table(e, de)

    def pid(self, e: float, de: float, se: float) -> tuple[float, bool]:
        """(U, fallback) — fallback is True where direct inference found no rule firing."""
        if self._x_lo <= e <= self._x_hi and self._y_lo <= de <= self._y_hi:
            return self.pid_table(e, de, se), False
        res = self.knowledge.pid(e, de, se)
        return res.output, res.fallback

    def memory(self) -> TableMemory:
        step = self.pid_table.gz.step
        n_full = int(round(2.0 / step)) + 1
        return TableMemory(self.pd_table.entries, self.pid_table.entries, n_full**3)


def build_tables(
    knowledge: FuzzyKnowledge, step: float = 0.1, pid_half_range: float = 0.5
) -> FuzzyTables:
    """Generate the tables from direct inference: the paper's at ``step=0.1``; finer on request."""
    g2 = Grid.over(-1.0, 1.0, step)
    g3 = Grid.over(-pid_half_range, pid_half_range, step)
    gs = Grid.over(-1.0, 1.0, step)
    e2, de2 = np.meshgrid(g2.points(), g2.points(), indexing='ij')
    u2, den2 = knowledge.two_input.infer_array(e2, de2)
    if not np.all(den2 > 0.0):
        raise ValueError('the two-input rule base leaves grid points without a firing rule')
    e3, de3, se3 = np.meshgrid(g3.points(), g3.points(), gs.points(), indexing='ij')
    u3 = knowledge.pid_array(e3, de3, se3)
    return FuzzyTables(knowledge, Table2D(g2, g2, u2), Table3D(g3, g3, gs, u3))


class DirectSurface:
    """Direct inference in place of the tables (same interface as :class:`FuzzyTables`)."""

    def __init__(self, knowledge: FuzzyKnowledge) -> None:
        self.knowledge = knowledge

    def pd(self, e: float, de: float) -> float:
        return self.knowledge.pd(e, de)

    def pid(self, e: float, de: float, se: float) -> tuple[float, bool]:
        res = self.knowledge.pid(e, de, se)
        return res.output, res.fallback


def make_surface(knowledge: FuzzyKnowledge, surface: str = 'paper', fine_step: float = 0.02):
    """'paper': the paper's 0.1 tables; 'fine': tables at ``fine_step``; 'direct': no table."""
    if surface == 'paper':
        return build_tables(knowledge, 0.1)
    if surface == 'fine':
        return build_tables(knowledge, fine_step)
    if surface == 'direct':
        return DirectSurface(knowledge)
    raise ValueError(f"surface must be one of {', '.join(SURFACES)}, got '{surface}'")
