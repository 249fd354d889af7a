"""The integration rules of the float64 reference as numpy array sums.

Every rule counts points on a tensor grid (column centres x_c, row centres
y_r) with weights f_rc: the pitch lattice by strips or centres, or the cell
grid of Sec. 4.8 (coverage.py's docstrings say which points and weights).
The weights come from each row's chord of the convex cell
(coverage_cell.chords), the basis factors by rows and columns,

    K_j(x_c, y_r) = exp(-(x_c - mu_jx)^2 / 2 s_j^2) exp(-(y_r - mu_jy)^2 / 2 s_j^2) / (2 pi s_j^2),

so the sums over all points of f K_j, f K_j q and f K_j (q - p) are one
matrix product over the columns and a dot product over the rows; the
support cut (K_j = 0 where |q - mu_j|^2 / 2 s_j^2 >= 22) is applied point by
point, for the basis functions whose cut reaches into the grid.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import numpy.typing as npt

from hil.problem.coverage_params import SUPPORT_U, CoverageParams, Integration
from hil.reference.coverage_cell import ConvexCell, chords, covers, segment_distance

FArray = npt.NDArray[np.float64]

#: Midpoints this close to the cell count as on its boundary (so in it): an
#: edge through two corners of the box (a triangle's diagonal edge) passes
#: exactly through n of them, which float rounding would scatter to either
#: side (the firmware decides them exactly).
CELL_GRID_EDGE_TOL_M = 1e-9
#: Bound on a chord end's rounding (an interpolation inside an edge of a
#: cell a few metres wide): lattice centres this near one are tested exactly.
CHORD_ROUNDING_M = 1e-12


@dataclass
class TensorGrid:
    """Points (xs[c], ys[r]) with weights w[r, c] (0: not counted) and the
    area element dq."""

    xs: FArray
    ys: FArray
    w: FArray
    dq: float

    @cached_property
    def count(self) -> int:
        """How many points count (weight > 0)."""
        return int(np.count_nonzero(self.w))

    def points(self) -> tuple[FArray, FArray]:
        """The counted points (n x 2, row by row) and their weights."""
        r, c = np.nonzero(self.w)
        return np.column_stack([self.xs[c], self.ys[r]]), self.w[r, c]


@dataclass
class BasisSums:
    """Sums over a grid's points of f K_j (m), f K_j q and f K_j (q - p) (m x 2),
    without the area element (for many grids: B x m, B x m x 2)."""

    k: FArray
    kq: FArray
    kqp: FArray


def lattice_range(corner: float, h: float, lo: float, hi: float) -> tuple[int, int]:
    """Indices k with corner + (k + 1/2) h in [lo, hi]."""
    return math.ceil((lo - corner) / h - 0.5), math.floor((hi - corner) / h - 0.5)


def square(corner: float, h: float, x: float) -> int:
    """Index of the lattice square [corner + k h, corner + (k + 1) h) holding x."""
    return math.floor((x - corner) / h)


def lattice_grid(params: CoverageParams, cell: ConvexCell, corner: tuple[float, float],
                 h: float, rlo: int, rhi: int) -> TensorGrid:
    """The pitch-h lattice squares of rows rlo..rhi counted in the cell by
    params.integration: centres, the squares whose centre is in the cell
    (boundary included), weight 1; strips, each square along the row's chord
    (the chord of the row's centre line, clamped into the cell's y-extent)
    weighted by the fraction of its width the chord covers times the fraction
    of the row's height inside the cell's y-extent.  corner: the lattice's
    (the environment's lower-left bounding corner)."""
    x0, y0 = corner
    xmin, ymin, xmax, ymax = cell.bounds
    ys = np.asarray(y0 + (np.arange(rlo, rhi + 1) + 0.5) * h, dtype=np.float64)
    if params.integration == Integration.CENTRES:
        klo, khi = lattice_range(x0, h, xmin, xmax)
        xs = np.asarray(x0 + (np.arange(klo, khi + 1) + 0.5) * h, dtype=np.float64)
        xl, xr = chords(cell, ys)
        w = ((xl[:, None] <= xs) & (xs <= xr[:, None])).astype(np.float64)
        # a centre within rounding of a chord's end is decided on the edges
        edge = np.nonzero((np.abs(xs - xl[:, None]) <= CHORD_ROUNDING_M)
                          | (np.abs(xs - xr[:, None]) <= CHORD_ROUNDING_M))
        if edge[0].size:
            w[edge] = covers(cell.v, xs[edge[1]], ys[edge[0]])
        return TensorGrid(xs, ys, w, h * h)
    # (np.minimum / np.maximum: np.clip's Python layers cost more than its work here)
    fy = np.minimum(np.maximum(np.minimum(ys + 0.5 * h, ymax) - np.maximum(ys - 0.5 * h, ymin),
                               0.0), h) / h
    xl, xr = chords(cell, np.minimum(np.maximum(ys, ymin), ymax))
    left = np.asarray(x0 + np.arange(square(x0, h, xmin), square(x0, h, xmax) + 1) * h,
                      dtype=np.float64)
    f = np.minimum(xr[:, None], left + h)
    f -= np.maximum(xl[:, None], left)
    np.maximum(f, 0.0, out=f)
    np.minimum(f, h, out=f)
    f /= h
    f *= fy[:, None]
    return TensorGrid(left + 0.5 * h, ys, f, h * h)


def cell_grid(params: CoverageParams, cell: ConvexCell) -> TensorGrid:
    """The n x n midpoints of the cell's bounding box (n = params.cell_grid),
    area element bbox area / n^2: by centres, those in the cell or within
    CELL_GRID_EDGE_TOL_M of it, weight 1; by strips, each rectangle the row's
    centre line meets inside the cell, with the fraction of its width
    covered."""
    n = params.cell_grid
    xmin, ymin, xmax, ymax = cell.bounds
    w = (xmax - xmin) / n
    xs = np.asarray(xmin + (np.arange(n) + 0.5) * w, dtype=np.float64)
    ys = np.asarray(ymin + (np.arange(n) + 0.5) * (ymax - ymin) / n, dtype=np.float64)
    dq = float((xmax - xmin) * (ymax - ymin) / (n * n))
    xl, xr = chords(cell, ys)
    if params.integration == Integration.CENTRES:
        inside = (xl[:, None] <= xs) & (xs <= xr[:, None])
        gx, gy = np.meshgrid(xs, ys)
        near = segment_distance(cell.v, gx.ravel(), gy.ravel()).reshape(n, n) \
            <= CELL_GRID_EDGE_TOL_M
        return TensorGrid(xs, ys, (inside | near).astype(np.float64), dq)
    if w <= 0.0:
        return TensorGrid(xs, ys, np.zeros((n, n)), dq)
    lo, hi = xs - w / 2, xs + w / 2
    f = (np.clip(xr[:, None], lo, hi) - np.clip(xl[:, None], lo, hi)) / w
    return TensorGrid(xs, ys, np.where(f > 0.0, f, 0.0), dq)


def _axes(grids: Sequence[TensorGrid]) -> tuple[FArray, FArray]:
    """The grids' columns (B x C) and rows (B x R), padded to the largest with
    the last column's or row's centre (so that padding adds no new extreme)."""
    nb = len(grids)
    if nb == 1 and grids[0].xs.size and grids[0].ys.size:  # nothing to pad
        return grids[0].xs[None], grids[0].ys[None]
    xs = np.zeros((nb, max(1, max(g.xs.size for g in grids))))
    ys = np.zeros((nb, max(1, max(g.ys.size for g in grids))))
    for b, g in enumerate(grids):
        if g.xs.size and g.ys.size:
            xs[b, :g.xs.size], xs[b, g.xs.size:] = g.xs, g.xs[-1]
            ys[b, :g.ys.size], ys[b, g.ys.size:] = g.ys, g.ys[-1]
    return xs, ys


def basis_sums(params: CoverageParams, grids: Sequence[TensorGrid], pos: FArray) -> BasisSums:
    """The basis sums of each grid b about pos[b], for all grids at once (the
    BasisSums arrays get a leading axis, one entry per grid); the sums of
    f K (q - p) as those of f K q less p times those of f K."""
    m = params.m
    s2 = 2.0 * params.sigma**2
    den = 2.0 * np.pi * params.sigma**2
    xs, ys = _axes(grids)
    nb, nr = ys.shape
    dx2 = (xs[:, None, :] - params.mu[None, :, 0:1]) ** 2  # B x m x C
    dy2 = (ys[:, None, :] - params.mu[None, :, 1:2]) ** 2  # B x m x R
    ex = np.exp(-dx2 / s2[None, :, None])
    ey = np.exp(-dy2 / s2[None, :, None])
    cols = np.concatenate([ex, ex * xs[:, None, :]], axis=1)
    # each row's sums of f times K's x-factor, and times it and x: B x R x 2m
    a = np.empty((nb, nr, 2 * m))
    for b, g in enumerate(grids):
        a[b, :g.ys.size] = g.w @ cols[b, :, :g.xs.size].T
        a[b, g.ys.size:] = 0.0
    # the support cut, point by point in the rows of a grid it reaches
    bs, js = np.nonzero((dx2.max(axis=2) + dy2.max(axis=2)) / s2[None, :] >= SUPPORT_U)
    for b, j in zip(bs.tolist(), js.tolist(), strict=True):
        g = grids[b]
        d2x, d2y = dx2[b, j, :g.xs.size], dy2[b, j, :g.ys.size]
        rows = np.flatnonzero((d2x.max() + d2y) / s2[j] >= SUPPORT_U)
        keep = (d2x[None, :] + d2y[rows, None]) / s2[j] < SUPPORT_U
        sel = [j, m + j]
        a[b, rows[:, None], sel] = (g.w[rows] * keep) @ cols[b, sel, :g.xs.size].T
    a2 = a.reshape(nb, nr, 2, m).transpose(0, 2, 3, 1)  # B x 2 x m x R
    e0 = ey * a2[:, 0]
    k = e0.sum(axis=2) / den
    kq = np.stack([(ey * a2[:, 1]).sum(axis=2), np.einsum("bjr,br->bj", e0, ys)], axis=2) \
        / den[None, :, None]
    return BasisSums(k, kq, kq - pos[:, None, :] * k[:, :, None])
