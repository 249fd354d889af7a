"""Geometry the console draws: Voronoi cells of the robots it knows (shapely),
a quad-rotor's field of view (circular, thesis (6.2), or rectangular turned
by the robot's yaw, (6.18)), the estimated sensory function
phi_hat(q) = K(q)^T a_hat and the coverage cost H."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import shapely
from shapely.geometry import MultiPoint, Point, Polygon

FArray = npt.NDArray[np.float64]


def voronoi_cells(env: Polygon, points: FArray) -> list[Polygon]:
    """The Voronoi cell of each point (n x 2) clipped to ``env``, in input
    order; coincident points share their cell (the first keeps it, the others
    get an empty polygon)."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    n = pts.shape[0]
    if n == 0:
        return []
    if n == 1:
        return [env]
    minx, miny, maxx, maxy = env.bounds
    span = max(maxx - minx, maxy - miny, float(np.ptp(pts, axis=0).max()), 1.0)
    frame = shapely.box(min(minx, pts[:, 0].min()) - 10 * span,
                        min(miny, pts[:, 1].min()) - 10 * span,
                        max(maxx, pts[:, 0].max()) + 10 * span,
                        max(maxy, pts[:, 1].max()) + 10 * span)
    regions = shapely.get_parts(shapely.voronoi_polygons(
        MultiPoint([tuple(p) for p in pts]), extend_to=frame, ordered=True))
    cells: list[Polygon] = [Polygon() for _ in range(n)]
    if len(regions) != n:  # coincident points: match regions to points by location
        tree = shapely.STRtree(regions)
        owner = tree.query(shapely.points(pts), predicate="intersects")
        seen: set[int] = set()
        for i, k in zip(owner[0], owner[1], strict=True):
            if int(k) in seen or not cells[int(i)].is_empty:
                continue
            seen.add(int(k))
            clipped = regions[int(k)].intersection(env)
            cells[int(i)] = clipped if isinstance(clipped, Polygon) else Polygon()
        return cells
    clipped = shapely.intersection(regions, env)
    for i in range(n):
        c = clipped[i]
        cells[i] = c if isinstance(c, Polygon) else Polygon()
    return cells


def voronoi_neighbours(cells: Sequence[Polygon], min_edge: float = 1e-3) -> list[list[int]]:
    """Pairs of cells sharing an edge longer than ``min_edge`` (the firmware's
    1 mm rule), as neighbour lists."""
    n = len(cells)
    out: list[list[int]] = [[] for _ in range(n)]
    live = [i for i in range(n) if not cells[i].is_empty]
    if len(live) < 2:
        return out
    geoms = np.array([cells[i] for i in live], dtype=object)
    tree = shapely.STRtree(geoms)
    a, b = tree.query(geoms, predicate="intersects")
    keep = a < b
    a, b = a[keep], b[keep]
    bounds = shapely.boundary(geoms)
    shared = shapely.length(shapely.intersection(bounds[a], bounds[b]))
    for i, j, length in zip(a, b, shared, strict=True):
        if length > min_edge:
            out[live[int(i)]].append(live[int(j)])
            out[live[int(j)]].append(live[int(i)])
    for lst in out:
        lst.sort()
    return out


def fov_radius(z: float, half_angle: float) -> float:
    """Radius on the ground of a downward camera's circular field of view at
    height z (thesis Sec. 6.3: r = z tan(theta))."""
    return max(0.0, z) * math.tan(half_angle)


def fov_disc(x: float, y: float, z: float, half_angle: float) -> Polygon:
    return Point(x, y).buffer(fov_radius(z, half_angle), quad_segs=32)


@dataclass(frozen=True)
class FieldOfView:
    """A downward camera's field of view as its node reports it (CAM_FOV,
    CAM_THETA1, CAM_THETA2): a circle of half-angle ``theta1`` (Sec. 6.3,
    r = z tan theta1) or, with ``rect``, the rectangle |R(psi)(q - c)| <=
    z [tan theta1, tan theta2] of (6.18), its first axis at the robot's yaw
    psi counter-clockwise from East."""

    rect: bool
    theta1: float
    theta2: float = 0.0

    def half_sizes(self, z: float) -> tuple[float, float]:
        """Half sizes on the ground at height z (a circle: its radius twice)."""
        h1 = fov_radius(z, self.theta1)
        return (h1, fov_radius(z, self.theta2)) if self.rect else (h1, h1)

    def polygon(self, x: float, y: float, z: float, psi: float) -> Polygon:
        """The field of view over the ground (a circle as a 128-gon)."""
        if not self.rect:
            return fov_disc(x, y, z, self.theta1)
        h1, h2 = self.half_sizes(z)
        c, s = math.cos(psi), math.sin(psi)
        corners = ((h1, h2), (-h1, h2), (-h1, -h2), (h1, -h2))
        return Polygon([(x + c * u - s * v, y + s * u + c * v) for u, v in corners])

    def boundary_distance(self, q: FArray, x: float, y: float, z: float,
                          psi: float) -> FArray:
        """Distance of each point of q (n x 2) to the field of view's boundary
        (the circle, or the rectangle's edges, inside and out)."""
        dx, dy = q[:, 0] - x, q[:, 1] - y
        if not self.rect:
            return np.asarray(np.abs(np.hypot(dx, dy) - fov_radius(z, self.theta1)))
        h1, h2 = self.half_sizes(z)
        c, s = math.cos(psi), math.sin(psi)
        au = np.abs(c * dx + s * dy) - h1  # camera frame (R(psi) of (6.17))
        av = np.abs(-s * dx + c * dy) - h2
        outside = np.hypot(np.maximum(au, 0.0), np.maximum(av, 0.0))
        inside = -np.maximum(au, av)
        return np.asarray(np.where((au > 0.0) | (av > 0.0), outside, inside))


def basis(mu: FArray, sigma: FArray, q: FArray) -> FArray:
    """Gaussian basis K(q) (n x m), thesis form exp(-d^2 / 2 s^2) / (2 pi s^2)."""
    d2 = ((q[:, None, :] - mu[None, :, :]) ** 2).sum(axis=2)
    s2 = sigma[None, :] ** 2
    return np.asarray(np.exp(-d2 / (2.0 * s2)) / (2.0 * np.pi * s2))


def phi_hat(mu: FArray, sigma: FArray, a: FArray, q: FArray) -> FArray:
    return basis(mu, sigma, q) @ a


def grid(env: Polygon, nx: int, ny: int) -> tuple[FArray, FArray, float]:
    """Cell centres of an nx x ny grid over env's bounds, the mask of those in
    env, and the area of one grid cell."""
    minx, miny, maxx, maxy = env.bounds
    dx, dy = (maxx - minx) / nx, (maxy - miny) / ny
    xs = minx + (np.arange(nx) + 0.5) * dx
    ys = miny + (np.arange(ny) + 0.5) * dy
    gx, gy = np.meshgrid(xs, ys)
    q = np.column_stack([gx.ravel(), gy.ravel()])
    inside = shapely.contains_xy(env, q[:, 0], q[:, 1])
    return q, np.asarray(inside, dtype=np.float64), dx * dy


def coverage_cost(q: FArray, weight: FArray, positions: FArray) -> float:
    """H = sum over the Voronoi partition of 1/2 |q - p_i|^2 phi(q) dq: each
    grid point belongs to its nearest robot; ``weight`` is phi(q) dA (0
    outside the environment)."""
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    if p.shape[0] == 0:
        return float("nan")
    d2 = ((q[:, None, :] - p[None, :, :]) ** 2).sum(axis=2).min(axis=1)
    return float(0.5 * (d2 * weight).sum())
