"""The convex geometry of the float64 reference: a robot's Voronoi cell as the
environment clipped by its bisector half-planes, the cell's edges shared with
each neighbour, its area and centroid, and the chord each horizontal line cuts
from it.

Plain float64 arithmetic, no fixed point and nothing of the firmware's: the
cell is clipped in Python floats (Sutherland-Hodgman, a handful of vertices),
the rest is numpy over the vertices.  Where the result is an exact number
(an intersection on an axis-parallel edge, a chord at the cell's top or
bottom) it is computed exactly, so that the rows the integration rules
select are the ones an exact clipper (shapely, hil/reference/coverage_slow.py)
selects.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FArray = npt.NDArray[np.float64]
Ring = list[tuple[float, float]]

#: An edge midpoint this near a bisector (times max(1, distance)) lies on it.
ON_BISECTOR = 1e-7
#: Neighbours farther than twice the cell's radius (by this factor) cannot cut it.
PRUNE_MARGIN = 1.0 - 1e-9


def signed_area(ring: Ring) -> float:
    """Shoelace area (counter-clockwise positive), from the first vertex so
    the products stay at the ring's own scale."""
    ox, oy = ring[0]
    a2 = 0.0
    for (x0, y0), (x1, y1) in zip(ring, ring[1:] + ring[:1], strict=True):
        a2 += (x0 - ox) * (y1 - oy) - (x1 - ox) * (y0 - oy)
    return 0.5 * a2


def ccw(env: FArray) -> Ring:
    """The environment's vertices as a counter-clockwise ring (no repeat)."""
    pts = [(float(x), float(y)) for x, y in np.asarray(env, dtype=np.float64)]
    return pts if signed_area(pts) >= 0.0 else pts[::-1]


def _clip(ring: Ring, mx: float, my: float, nx: float, ny: float, s: list[float]) -> Ring:
    """The part of ring with (q - m) . n <= 0 (s holds that for each vertex).
    A crossing point on an axis-parallel edge is solved from the line's
    equation (exact where the line is, e.g. a diagonal bisector through a
    lattice of points), kept inside its edge's bounding box, and exactly on
    the line when the line is axis-parallel."""
    out: Ring = []
    k = len(ring)
    for i in range(k):
        ax, ay = ring[i]
        sa = s[i]
        if sa <= 0.0:
            out.append((ax, ay))
        j = i + 1 if i + 1 < k else 0
        sb = s[j]
        if (sa < 0.0 < sb) or (sb < 0.0 < sa):
            bx, by = ring[j]
            if ax == bx and ny != 0.0:  # on a vertical edge: solve the line for y
                x, y = ax, my - (ax - mx) * (nx / ny)
            elif ay == by and nx != 0.0:  # on a horizontal edge: for x
                x, y = mx - (ay - my) * (ny / nx), ay
            else:
                t = sa / (sa - sb)
                x, y = ax + t * (bx - ax), ay + t * (by - ay)
            x = min(max(x, min(ax, bx)), max(ax, bx))
            y = min(max(y, min(ay, by)), max(ay, by))
            if nx == 0.0:
                y = my
            if ny == 0.0:
                x = mx
            out.append((x, y))
    return out


def clip_cell(env: Ring, pos: FArray, nb: FArray) -> tuple[Ring, bool]:
    """V_i: env (counter-clockwise) clipped by the half-plane of points no
    farther from pos than from each neighbour (nearest first; a neighbour
    farther than twice the cell's radius cannot cut it and is passed over).
    A neighbour at pos itself is ignored; the second value says whether there
    was one.  An empty cell is an empty ring."""
    px, py = float(pos[0]), float(pos[1])
    d = nb - pos
    dist2 = (d * d).sum(axis=1)
    order = np.argsort(dist2, kind="stable").tolist()
    d2, q = dist2.tolist(), nb.tolist()
    coincident = 0.0 in d2
    ring = env
    r2 = max((x - px) ** 2 + (y - py) ** 2 for x, y in ring)
    for j in order:
        if d2[j] == 0.0:
            continue
        if 0.25 * d2[j] * PRUNE_MARGIN > r2:
            break
        qx, qy = q[j]
        dx, dy = qx - px, qy - py
        dist = math.hypot(dx, dy)
        nx, ny = dx / dist, dy / dist
        mx, my = 0.5 * (px + qx), 0.5 * (py + qy)
        s = [(x - mx) * nx + (y - my) * ny for x, y in ring]
        if max(s) <= 0.0:
            continue
        ring = _clip(ring, mx, my, nx, ny, s)
        if len(ring) < 3:
            return [], coincident
        r2 = max((x - px) ** 2 + (y - py) ** 2 for x, y in ring)
    return ring, coincident


@dataclass
class ConvexCell:
    """A convex cell: its vertices counter-clockwise (k x 2; k = 0 for the
    empty cell), its area, bounds (xmin, ymin, xmax, ymax), and its right
    and left chains, each from the
    cell's lowest y to its highest (y non-decreasing): the right one from the
    rightmost lowest vertex to the rightmost highest, the left one from the
    leftmost lowest to the leftmost highest."""

    v: FArray
    area: float
    bounds: tuple[float, float, float, float]
    right: FArray
    left: FArray

    @classmethod
    def of(cls, ring: Ring) -> ConvexCell:
        """From a ring of either orientation (no repeated closing vertex);
        fewer than three vertices or no area: the empty cell."""
        area = signed_area(ring) if len(ring) >= 3 else 0.0
        if area == 0.0:
            e = np.zeros((0, 2))
            return cls(e, 0.0, (np.nan,) * 4, e, e)
        if area < 0.0:
            ring = ring[::-1]
        k = len(ring)
        ys = [y for _, y in ring]
        lo, hi = min(ys), max(ys)
        # counter-clockwise, the bottom runs left to right and the top right to left
        b_last = next(i for i in range(k) if ys[i] == lo and ys[(i + 1) % k] > lo)
        b_first = next(i for i in range(k) if ys[i] == lo and ys[i - 1] > lo)
        t_first = next(i for i in range(k) if ys[i] == hi and ys[i - 1] < hi)
        t_last = next(i for i in range(k) if ys[i] == hi and ys[(i + 1) % k] < hi)
        right = [ring[i % k] for i in range(b_last, b_last + (t_first - b_last) % k + 1)]
        left = [ring[i % k] for i in range(t_last, t_last + (b_first - t_last) % k + 1)]
        xs = [x for x, _ in ring]
        return cls(np.array(ring), abs(area), (min(xs), lo, max(xs), hi), np.array(right),
                   np.array(left[::-1]))

    @property
    def empty(self) -> bool:
        return self.v.shape[0] == 0


def area_centroid(v: FArray) -> tuple[float, FArray]:
    """Area and centroid of a simple polygon (either orientation), from its
    first vertex so the products stay at the cell's own scale."""
    o = v[0]
    x, y = (v - o).T
    x1, y1 = np.roll(x, -1), np.roll(y, -1)
    cross = x * y1 - x1 * y
    a2 = float(cross.sum())
    if a2 == 0.0:
        return 0.0, v.mean(axis=0)
    c = np.array([((x + x1) * cross).sum(), ((y + y1) * cross).sum()]) / (3.0 * a2)
    return abs(0.5 * a2), o + c


def edge_lengths(cells: list[FArray], pos: FArray, nbs: list[FArray]) -> list[FArray]:
    """For each cell b (vertices k x 2, k = 0 for the empty cell) and each of
    its robot's neighbours, the length of the cell's boundary on their
    bisector (edges whose midpoint is within ON_BISECTOR of it, times max(1,
    distance)); 0 for a neighbour at pos[b].  All cells at once: vertices
    padded by repeating the last (edges of length 0), neighbours by the
    robot's own position."""
    nb_ = len(cells)
    if nb_ == 1:  # nothing to pad
        if cells[0].shape[0] == 0 or nbs[0].shape[0] == 0:
            return [np.zeros(nbs[0].shape[0])]
        v, q = cells[0][None], nbs[0][None]
    else:
        nv = max(1, max(v.shape[0] for v in cells))
        nn = max(1, max(q.shape[0] for q in nbs))
        v = np.zeros((nb_, nv, 2))
        q = np.repeat(pos[:, None, :], nn, axis=1)
        for b in range(nb_):
            k = cells[b].shape[0]
            if k:
                v[b, :k], v[b, k:] = cells[b], cells[b][-1]
            q[b, :nbs[b].shape[0]] = nbs[b]
    e = np.roll(v, -1, axis=1) - v
    mids = v + 0.5 * e
    lens = np.hypot(e[..., 0], e[..., 1])  # B x V
    d = q - pos[:, None, :]
    dist = np.hypot(d[..., 0], d[..., 1])  # B x N
    with np.errstate(invalid="ignore", divide="ignore"):
        n = d / dist[..., None]
    off = np.abs(mids @ n.transpose(0, 2, 1)
                 - ((pos[:, None, :] + 0.5 * d) * n).sum(axis=2)[:, None])
    on = (off < ON_BISECTOR * np.maximum(1.0, dist)[:, None, :]) & (dist > 0.0)[:, None, :]
    out = (lens[:, None, :] @ on)[:, 0, :]
    return [out[b, :nbs[b].shape[0]] for b in range(nb_)]


def chords(cell: ConvexCell, ys: FArray) -> tuple[FArray, FArray]:
    """The x-extent [xl, xr] of the cell along each horizontal line y in ys
    (xl = +inf, xr = -inf where the line misses it), interpolated along its
    left and right chains: along the cell's lowest and highest y, the extent
    of the vertices there (one vertex: a point), as an exact clipper finds
    it."""
    r, lft = cell.right, cell.left
    xr = np.interp(ys, r[:, 1], r[:, 0])
    xl = np.interp(ys, lft[:, 1], lft[:, 0])
    out = (ys < r[0, 1]) | (ys > r[-1, 1])
    xl[out], xr[out] = np.inf, -np.inf
    return xl, xr


def covers(v: FArray, qx: FArray, qy: FArray) -> npt.NDArray[np.bool_]:
    """Whether each point lies in the convex cell v (counter-clockwise),
    boundary included: on the
    inner side of (or on) every edge's line, by the edge's orientation
    determinant (exactly 0 for a point on an edge whenever the products are
    exact, as for lattice points on a diagonal bisector)."""
    b = np.roll(v, -1, axis=0)
    e = b - v
    det = (e[None, :, 0] * (qy[:, None] - v[None, :, 1])
           - e[None, :, 1] * (qx[:, None] - v[None, :, 0]))
    return np.all(det >= 0.0, axis=1)


def segment_distance(v: FArray, qx: FArray, qy: FArray) -> FArray:
    """Distance of each point (qx, qy) from the cell's boundary."""
    a = v
    b = np.roll(v, -1, axis=0)
    e = b - a
    ee = (e * e).sum(axis=1)
    px = qx[:, None] - a[None, :, 0]
    py = qy[:, None] - a[None, :, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.clip((px * e[None, :, 0] + py * e[None, :, 1]) / ee[None, :], 0.0, 1.0)
    t = np.where(ee[None, :] > 0.0, t, 0.0)
    dx = px - t * e[None, :, 0]
    dy = py - t * e[None, :, 1]
    return np.sqrt((dx * dx + dy * dy).min(axis=1))
