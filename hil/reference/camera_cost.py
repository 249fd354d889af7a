"""The information-per-pixel cost H of thesis eq. (6.6), two ways.

``H(p_1..p_n) = int_Q g_q phi(q) dq`` with ``g_q`` of eq. (6.5).

* :func:`cost_grid`: midpoint rule on the grid squares of side ``pitch``
  anchored at Q's bounding corner (:meth:`Environment.lattice`). This is the
  numerical H of the brief and of the run records.
* :func:`cost_exact`: an independent evaluation. ``g_q`` is piecewise constant
  on the arrangement of Q and the fields of view, so H is the sum over the
  arrangement's faces of ``g_face * int_face phi``; the faces are built with
  shapely overlays and ``phi`` is integrated exactly over each face
  (:meth:`Importance.integrate`). Circles are ``n_arc``-gons of equal area.
  H computed this way is a smooth function of the states (it has no lattice
  jitter), which the finite-difference tests and the brute-force minimiser
  rely on.

Also :func:`covered_fraction`, the area of ``Q ∩ (union of B_i)`` over the area of Q.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import shapely
from shapely.geometry.base import BaseGeometry

from hil.reference.camera_fov import fov_contains, fov_polygon
from hil.reference.camera_model import Camera, Environment, FloatArray, Importance, mix

__all__ = ["cost_exact", "cost_grid", "covered_fraction", "pointwise_g"]


def pointwise_g(states: npt.ArrayLike, camera: Camera, x: FloatArray, y: FloatArray) -> FloatArray:
    """``g_q`` of eq. (6.5) at points ``(x, y)`` for the given robot states."""
    st = np.asarray(states, dtype=np.float64).reshape(-1, camera.state_dim)
    if st.shape[0] == 0:
        return np.full(x.shape, camera.w)
    inside = fov_contains(st, camera, x, y)  # (M, P)
    inv_f = 1.0 / camera.area_per_pixel(st[:, 2])  # (M,)
    return mix(inv_f @ inside, camera.w)


def cost_grid(
    states: npt.ArrayLike,
    env: Environment,
    camera: Camera,
    phi: Importance,
    pitch: float,
    region: tuple[float, float, float, float] | None = None,
) -> float:
    """Eq. (6.6) by the midpoint rule on grid squares of side ``pitch``.

    Args:
        states: ``(N, d)`` states of the robots taking part (failed robots
            simply left out).
        region: optional ``(xmin, ymin, xmax, ymax)``; only the grid squares
            whose centres lie in it are summed (the same squares as in the
            full sum, so differences of H under changes of one robot whose
            field of view stays inside ``region`` are exact).
    """
    x, y = env.lattice(pitch, region)
    if x.size == 0:
        return 0.0
    total = 0.0
    chunk = 1 << 18
    for s in range(0, x.size, chunk):
        xs, ys = x[s : s + chunk], y[s : s + chunk]
        total += float(np.sum(pointwise_g(states, camera, xs, ys) * phi(xs, ys)))
    return total * pitch * pitch


def _faces(
    states: FloatArray, env: Environment, camera: Camera, n_arc: int
) -> list[tuple[BaseGeometry, float]]:
    """Faces of the arrangement of Q with the fields of view and, for each,
    ``sum_{j covering the face} 1 / f_j``."""
    faces: list[tuple[BaseGeometry, float]] = [(env.geometry, 0.0)]
    for p in states:
        fov = fov_polygon(p, camera, n_arc)
        inv_f = 1.0 / float(camera.area_per_pixel(p[2]))
        nxt: list[tuple[BaseGeometry, float]] = []
        for geom, s in faces:
            if not geom.intersects(fov):
                nxt.append((geom, s))
                continue
            inter = shapely.intersection(geom, fov)
            diff = shapely.difference(geom, fov)
            if inter.area > 0.0:
                nxt.append((inter, s + inv_f))
            if diff.area > 0.0:
                nxt.append((diff, s))
        faces = nxt
    return faces


def cost_exact(
    states: npt.ArrayLike,
    env: Environment,
    camera: Camera,
    phi: Importance,
    n_arc: int = 1024,
) -> float:
    """Eq. (6.6) evaluated exactly on the polygonal arrangement (see module doc)."""
    st = np.asarray(states, dtype=np.float64).reshape(-1, camera.state_dim)
    total = 0.0
    for geom, s in _faces(st, env, camera, n_arc):
        g = float(mix(s, camera.w))
        total += g * phi.integrate(geom)
    return total


def covered_fraction(
    states: npt.ArrayLike, env: Environment, camera: Camera, n_arc: int = 256
) -> float:
    """Fraction of the area of Q inside at least one field of view."""
    st = np.asarray(states, dtype=np.float64).reshape(-1, camera.state_dim)
    if st.shape[0] == 0:
        return 0.0
    union = shapely.union_all([fov_polygon(p, camera, n_arc) for p in st])
    return float(shapely.intersection(env.geometry, union).area) / env.area
