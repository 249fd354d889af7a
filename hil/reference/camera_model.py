"""Camera coverage model of thesis Chapter 6: camera, importance and environment.

This module holds the *data* of the information-per-pixel problem (thesis §6.2)
and its two pointwise functions:

* the area per pixel of one downward camera, eq. (6.3),
  ``f(p_i, q) = a (b - z_i)^2`` for ``q`` in the field of view ``B_i``
  (and infinite outside it);
* the mixing of the cameras with the prior ``w``, eq. (6.5)/(6.8),
  ``g_q = (sum_{i in N_q} 1/f_i + 1/w)^-1``, the alpha = -1 mixing function of
  §3.2 (eq. (3.2)) with one extra "prior camera".

Units. Lengths are metres in an East-North frame. ``a`` is the pixel area
divided by the squared focal length (dimensionless), ``b`` is the focal length
in metres and ``w`` the prior area per pixel in m^2, so ``f``, ``g`` and ``w``
are areas per pixel in m^2. :meth:`Camera.scaled` returns the same camera in
*prior units* (areas per pixel divided by ``w``; ``a`` becomes ``a/w`` in 1/m^2
and ``w`` becomes 1). Every equation in this package is homogeneous of degree
one in (a^-1, w), so costs and gradients computed with the scaled camera are the
SI ones divided by ``w``: the same directions, the same equilibria.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
import shapely
from scipy.special import erf
from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry.base import BaseGeometry

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

__all__ = [
    "Camera",
    "CircularFov",
    "Environment",
    "FloatArray",
    "Importance",
    "RectangularFov",
    "mix",
]


@dataclass(frozen=True)
class CircularFov:
    """Circular field of view, eq. (6.2): ``||q - c|| <= z tan(theta)``.

    ``theta`` is the half-angle of view in radians. The robot state is
    ``p = [x, y, z]`` (centre of the field of view and height above Q).
    """

    theta: float

    def __post_init__(self) -> None:
        if not 0.0 < self.theta < math.pi / 2:
            raise ValueError(f"theta must be in (0, pi/2), got {self.theta}")


@dataclass(frozen=True)
class RectangularFov:
    """Rectangular field of view with yaw, eq. (6.18).

    ``|R(psi) (q - c)| <= z [tan(theta1), tan(theta2)]`` element-wise, with
    ``R(psi)`` of eq. (6.17). ``theta1`` is the half-angle along the camera's
    first axis, which points at angle ``psi`` counter-clockwise from East
    (``R(psi)^T [1, 0] = [cos psi, sin psi]``); ``theta2`` along the second
    axis. The robot state is ``p = [x, y, z, psi]``.
    """

    theta1: float
    theta2: float

    def __post_init__(self) -> None:
        for t in (self.theta1, self.theta2):
            if not 0.0 < t < math.pi / 2:
                raise ValueError(f"half-angles must be in (0, pi/2), got {t}")


Fov = CircularFov | RectangularFov


@dataclass(frozen=True)
class Camera:
    """One (identical for all robots) downward-facing camera, thesis §6.2.

    Attributes:
        a: pixel area divided by the square of the focal length (SI:
            dimensionless; prior units: 1/m^2). §6.4 uses 1e-6.
        b: focal length in metres (§6.4: 1e-2).
        w: prior area per pixel (SI: m^2; prior units: 1). §6.4 uses 1e-6.
        fov: :class:`CircularFov` (state ``[x, y, z]``) or
            :class:`RectangularFov` (state ``[x, y, z, psi]``).
    """

    a: float
    b: float
    w: float
    fov: Fov

    def __post_init__(self) -> None:
        if self.a <= 0.0 or self.w <= 0.0 or self.b < 0.0:
            raise ValueError("need a > 0, w > 0, b >= 0")

    @property
    def state_dim(self) -> int:
        """3 for a circular field of view, 4 (with yaw) for a rectangular one."""
        return 3 if isinstance(self.fov, CircularFov) else 4

    def area_per_pixel(self, z: npt.ArrayLike) -> FloatArray:
        """Eq. (6.3) inside the field of view: ``f = a (b - z)^2``."""
        zz = np.asarray(z, dtype=np.float64)
        return np.asarray(self.a * (self.b - zz) ** 2, dtype=np.float64)

    def scaled(self) -> Camera:
        """The same camera in prior units: areas per pixel divided by ``w``.

        ``a -> a / w`` and ``w -> 1``; ``b`` and the field of view are lengths
        and angles and do not change. Costs and gradients come out divided by
        the original ``w``.
        """
        return Camera(a=self.a / self.w, b=self.b, w=1.0, fov=self.fov)

    def half_widths(self, z: float) -> FloatArray:
        """Field-of-view half sizes at height ``z``: ``[r]`` or ``[h1, h2]``."""
        if isinstance(self.fov, CircularFov):
            return np.array([z * math.tan(self.fov.theta)])
        return np.array([z * math.tan(self.fov.theta1), z * math.tan(self.fov.theta2)])


def mix(inv_sum: npt.ArrayLike, w: float) -> FloatArray:
    """Eq. (6.5): ``g = (inv_sum + 1/w)^-1`` with ``inv_sum = sum_i 1/f_i``."""
    s = np.asarray(inv_sum, dtype=np.float64)
    return np.asarray(1.0 / (s + 1.0 / w), dtype=np.float64)


# Gauss-Legendre nodes on [0, 1] for the edge integrals of Importance.integrate.
_GL_X, _GL_W = np.polynomial.legendre.leggauss(8)
_GL_T = 0.5 * (_GL_X + 1.0)
_GL_WT = 0.5 * _GL_W


@dataclass(frozen=True)
class Importance:
    """Information per area ``phi(q)`` (thesis §6.2), strictly positive.

    ``phi(q) = constant + sum_j weights_j K_j(q)`` with the normalised
    Gaussians of eq. (4.57), ``K_j(q) = exp(-|q - mu_j|^2 / (2 sigma_j^2)) /
    (2 pi sigma_j^2)``. §6.4 and §6.5 use the constant ``phi = 1``.
    """

    constant: float = 1.0
    centers: tuple[tuple[float, float], ...] = ()
    sigma: tuple[float, ...] = ()
    weights: tuple[float, ...] = ()
    _mu: FloatArray = field(init=False, repr=False, compare=False)
    _sig: FloatArray = field(init=False, repr=False, compare=False)
    _wt: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        mu = np.asarray(self.centers, dtype=np.float64).reshape(-1, 2)
        sig = np.asarray(self.sigma, dtype=np.float64).reshape(-1)
        wt = np.asarray(self.weights, dtype=np.float64).reshape(-1)
        if not mu.shape[0] == sig.shape[0] == wt.shape[0]:
            raise ValueError("centers, sigma and weights must have equal lengths")
        if np.any(sig <= 0.0) or np.any(wt < 0.0) or self.constant < 0.0:
            raise ValueError("need sigma > 0, weights >= 0, constant >= 0")
        if self.constant == 0.0 and wt.size == 0:
            raise ValueError("phi must be positive")
        object.__setattr__(self, "_mu", mu)
        object.__setattr__(self, "_sig", sig)
        object.__setattr__(self, "_wt", wt)

    @property
    def is_constant(self) -> bool:
        """True when ``phi`` has no Gaussian terms."""
        return self._wt.size == 0

    def __call__(self, x: npt.ArrayLike, y: npt.ArrayLike) -> FloatArray:
        """``phi`` at points ``(x, y)`` (arrays of equal shape)."""
        xx = np.asarray(x, dtype=np.float64)
        yy = np.asarray(y, dtype=np.float64)
        out = np.full(np.broadcast(xx, yy).shape, self.constant, dtype=np.float64)
        for (mx, my), s, wt in zip(self._mu, self._sig, self._wt, strict=True):
            d2 = (xx - mx) ** 2 + (yy - my) ** 2
            out += wt * np.exp(-d2 / (2.0 * s * s)) / (2.0 * math.pi * s * s)
        return out

    def integrate(self, geom: BaseGeometry) -> float:
        """Exact integral of ``phi`` over a (multi)polygon, holes allowed.

        The constant part is ``constant * area``. Each Gaussian is integrated
        by Green's theorem, ``iint phi dA = oint F dy`` with
        ``F(x, y) = int_{-inf}^x K(s, y) ds`` (an erf times a Gaussian in y),
        using 8-point Gauss-Legendre on edges cut to at most ``sigma / 4``:
        the integrand is analytic along each edge, so this is exact to about
        machine precision.
        """
        total = self.constant * float(geom.area)
        if self.is_constant:
            return total
        for poly in shapely.get_parts(shapely.get_parts(geom)):
            if not isinstance(poly, Polygon) or poly.is_empty:
                continue  # overlays can leave zero-area lines and points
            rings = [poly.exterior, *poly.interiors]
            for k, ring in enumerate(rings):
                xy = np.asarray(ring.coords, dtype=np.float64)
                signed_area = 0.5 * float(np.sum(xy[:-1, 0] * xy[1:, 1] - xy[1:, 0] * xy[:-1, 1]))
                orient = 1.0 if signed_area > 0.0 else -1.0
                val = orient * self._green(xy)
                total += val if k == 0 else -val
        return total

    def _green(self, xy: FloatArray) -> float:
        """``oint sum_j w_j F_j dy`` along the closed ring ``xy`` as given."""
        p0 = xy[:-1]
        p1 = xy[1:]
        total = 0.0
        for (mx, my), s, wt in zip(self._mu, self._sig, self._wt, strict=True):
            seg = np.linalg.norm(p1 - p0, axis=1)
            nsub = np.maximum(1, np.ceil(seg / (0.25 * s))).astype(np.int64)
            # Split every edge into nsub equal pieces.
            idx = np.repeat(np.arange(p0.shape[0]), nsub)
            first = np.cumsum(nsub) - nsub
            j = np.arange(idx.size) - np.repeat(first, nsub)
            t0 = j / nsub[idx]
            t1 = (j + 1) / nsub[idx]
            d = p1[idx] - p0[idx]
            a0 = p0[idx] + t0[:, None] * d
            a1 = p0[idx] + t1[:, None] * d
            qx = a0[:, 0:1] + _GL_T[None, :] * (a1[:, 0:1] - a0[:, 0:1])
            qy = a0[:, 1:2] + _GL_T[None, :] * (a1[:, 1:2] - a0[:, 1:2])
            fx = 0.5 * (1.0 + erf((qx - mx) / (math.sqrt(2.0) * s)))
            fy = np.exp(-((qy - my) ** 2) / (2.0 * s * s)) / (math.sqrt(2.0 * math.pi) * s)
            dy = a1[:, 1] - a0[:, 1]
            total += wt * float(np.sum((fx * fy) @ _GL_WT * dy))
        return total


class Environment:
    """The environment Q: a union of simple polygons (nonconvex, disconnected).

    Args:
        polygons: ``[[[x, y], ...], ...]``, each a simple polygon's vertices
            in metres (East, North), either orientation, not closed. Holes are
            not supported; overlapping polygons are merged (their union is Q).
    """

    def __init__(self, polygons: Sequence[Sequence[Sequence[float]]]) -> None:
        if len(polygons) == 0:
            raise ValueError("need at least one polygon")
        parts: list[Polygon] = []
        verts: list[FloatArray] = []
        for pts in polygons:
            arr = np.asarray(pts, dtype=np.float64)
            if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] < 3:
                raise ValueError("each polygon needs >= 3 vertices [x, y]")
            poly = Polygon(arr)
            if not poly.is_valid or poly.area <= 0.0:
                raise ValueError(f"polygon is not simple: {arr.tolist()}")
            parts.append(poly)
            verts.append(arr)
        union = shapely.union_all(parts)
        geom = union if isinstance(union, MultiPolygon) else MultiPolygon([union])
        shapely.prepare(geom)
        self.geometry: MultiPolygon = geom
        self.polygons: tuple[FloatArray, ...] = tuple(verts)

    @property
    def area(self) -> float:
        """Area of Q in m^2."""
        return float(self.geometry.area)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """``(xmin, ymin, xmax, ymax)`` of Q."""
        b = self.geometry.bounds
        return (float(b[0]), float(b[1]), float(b[2]), float(b[3]))

    def contains(self, x: npt.ArrayLike, y: npt.ArrayLike) -> BoolArray:
        """Point-in-Q test (vectorised; points on the boundary count as in)."""
        xx = np.asarray(x, dtype=np.float64)
        yy = np.asarray(y, dtype=np.float64)
        return np.asarray(shapely.intersects_xy(self.geometry, xx, yy), dtype=np.bool_)

    def lattice(
        self, pitch: float, region: tuple[float, float, float, float] | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """Centres of the grid squares of side ``pitch`` that lie in Q.

        The lattice is anchored at Q's lower-left bounding corner (cell
        centres at ``xmin + (i + 1/2) pitch``), so clipping it to a
        ``region = (xmin, ymin, xmax, ymax)`` returns a subset of the same
        cells. Returns the x and y arrays of the centres.
        """
        x0, y0, x1, y1 = self.bounds
        lo_x, lo_y, hi_x, hi_y = (x0, y0, x1, y1) if region is None else region
        lo_x, lo_y = max(lo_x, x0), max(lo_y, y0)
        hi_x, hi_y = min(hi_x, x1), min(hi_y, y1)
        if hi_x <= lo_x or hi_y <= lo_y:
            empty = np.zeros(0, dtype=np.float64)
            return empty, empty.copy()
        i0 = max(0, math.floor((lo_x - x0) / pitch - 0.5))
        i1 = math.ceil((hi_x - x0) / pitch - 0.5)
        j0 = max(0, math.floor((lo_y - y0) / pitch - 0.5))
        j1 = math.ceil((hi_y - y0) / pitch - 0.5)
        xs = x0 + (np.arange(i0, i1 + 1) + 0.5) * pitch
        ys = y0 + (np.arange(j0, j1 + 1) + 0.5) * pitch
        xs = xs[(xs >= lo_x) & (xs <= hi_x)]
        ys = ys[(ys >= lo_y) & (ys <= hi_y)]
        gx, gy = np.meshgrid(xs, ys, indexing="xy")
        gx = gx.ravel()
        gy = gy.ravel()
        inside = self.contains(gx, gy)
        return gx[inside], gy[inside]
