"""Field-of-view geometry of thesis §6.2-§6.3: membership, boundary, cells.

For one robot state ``p = [x, y, z]`` (circular field of view, eq. (6.2)) or
``p = [x, y, z, psi]`` (rectangular, eq. (6.18)) this module gives

* :func:`fov_contains`: which points lie in which fields of view (closed sets,
  so ``q`` on the boundary of ``B_i`` belongs to ``N_q``);
* :func:`boundary_samples`: the discretised boundary ``∂B_i`` of Algorithm 2
  (points spaced by at most ``dq``, each carrying its arc length) and, at each
  point, the normal velocity of the boundary with respect to each state
  component (``dq/dp . n``), the factor that multiplies ``(g_q - g_q,i)`` in
  eqs. (6.9)-(6.10) and (6.19)-(6.21);
* :func:`interior_cells`: the grid squares of ``B_i`` (in the camera's own
  frame), each with its area, for the area integral of (6.10)/(6.20);
* :func:`fov_polygon`: ``B_i`` as a shapely polygon (for exact costs).

Normal velocities (derived in the proofs of Theorems 6.1 and 6.3):

* circle, ``n = (q - c)/|q - c|``: ``dq/dc . n = n``, ``dq/dz . n = tan(theta)``;
* rectangle edge ``k`` with frame normal ``n_k`` (global ``R(psi)^T n_k``):
  ``dq/dc . n = R^T n_k``, ``dq/dz . n = tan(theta)^T |n_k|`` and
  ``dq/dpsi . n = -(q - c)^T R(psi + pi/2)^T n_k``. The absolute value and
  the minus sign correct two typos in (6.18)-(6.21); see
  ``firmware/docs/camera-reference.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from shapely.geometry import Polygon

from hil.reference.camera_model import (
    BoolArray,
    Camera,
    CircularFov,
    FloatArray,
    RectangularFov,
)

__all__ = [
    "BoundarySamples",
    "InteriorCells",
    "boundary_samples",
    "fov_contains",
    "fov_polygon",
    "interior_cells",
    "rotation",
]

# Outward normals of the four rectangle edges in the camera frame (§6.3.1).
_EDGE_NORMALS = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])


def rotation(psi: float) -> FloatArray:
    """Eq. (6.17): ``R(psi)`` maps global vectors into the camera frame."""
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, s], [-s, c]])


def _as_states(states: npt.ArrayLike, camera: Camera) -> FloatArray:
    arr = np.asarray(states, dtype=np.float64)
    return arr.reshape(-1, camera.state_dim)


def fov_contains(
    states: npt.ArrayLike, camera: Camera, x: npt.ArrayLike, y: npt.ArrayLike
) -> BoolArray:
    """Membership ``q in B_j`` for every state ``j`` and point ``q``.

    Args:
        states: ``(M, d)`` robot states (``d = camera.state_dim``).
        x, y: point coordinates, 1-D arrays of length ``P``.

    Returns:
        ``(M, P)`` boolean array.
    """
    st = _as_states(states, camera)
    xx = np.asarray(x, dtype=np.float64).reshape(1, -1)
    yy = np.asarray(y, dtype=np.float64).reshape(1, -1)
    dx = xx - st[:, 0:1]
    dy = yy - st[:, 1:2]
    z = st[:, 2:3]
    if isinstance(camera.fov, CircularFov):
        r = z * math.tan(camera.fov.theta)
        return np.asarray(dx * dx + dy * dy <= r * r, dtype=np.bool_)
    psi = st[:, 3:4]
    cp, sp = np.cos(psi), np.sin(psi)
    u = cp * dx + sp * dy
    v = -sp * dx + cp * dy
    h1 = z * math.tan(camera.fov.theta1)
    h2 = z * math.tan(camera.fov.theta2)
    return np.asarray((np.abs(u) <= h1) & (np.abs(v) <= h2), dtype=np.bool_)


@dataclass(frozen=True)
class BoundarySamples:
    """Discretised boundary ``∂B_i`` of one field of view.

    Attributes:
        points: ``(P, 2)`` sample points (midpoints of arc/edge segments).
        length: ``(P,)`` arc length each point stands for (sums to the
            perimeter exactly).
        dn_dc: ``(P, 2)`` normal velocity w.r.t. the centre, ``dq/dc . n``.
        dn_dz: ``(P,)`` normal velocity w.r.t. the height, ``dq/dz . n``.
        dn_dpsi: ``(P,)`` normal velocity w.r.t. the yaw (zeros for a circle).
    """

    points: FloatArray
    length: FloatArray
    dn_dc: FloatArray
    dn_dz: FloatArray
    dn_dpsi: FloatArray

    def select(self, mask: BoolArray) -> BoundarySamples:
        """The samples where ``mask`` is true."""
        return BoundarySamples(
            self.points[mask],
            self.length[mask],
            self.dn_dc[mask],
            self.dn_dz[mask],
            self.dn_dpsi[mask],
        )


def boundary_samples(state: npt.ArrayLike, camera: Camera, dq: float) -> BoundarySamples:
    """Points on ``∂B_i`` spaced by at most ``dq`` metres (Algorithm 2's Δq).

    The circle is cut into ``M = max(16, ceil(2 pi r / dq))`` equal arcs and
    each rectangle edge into ``ceil(L / dq)`` equal segments; the sample is
    the midpoint of each piece.
    """
    p = np.asarray(state, dtype=np.float64).reshape(-1)
    c = p[:2]
    z = float(p[2])
    if isinstance(camera.fov, CircularFov):
        tan_t = math.tan(camera.fov.theta)
        r = z * tan_t
        m = max(16, math.ceil(2.0 * math.pi * r / dq))
        ang = (np.arange(m) + 0.5) * (2.0 * math.pi / m)
        n = np.stack([np.cos(ang), np.sin(ang)], axis=1)
        return BoundarySamples(
            points=c[None, :] + r * n,
            length=np.full(m, 2.0 * math.pi * r / m),
            dn_dc=n,
            dn_dz=np.full(m, tan_t),
            dn_dpsi=np.zeros(m),
        )
    fov: RectangularFov = camera.fov
    psi = float(p[3])
    rot_t = rotation(psi).T  # camera frame -> global
    drot_t = rotation(psi + math.pi / 2).T  # (dR/dpsi)^T, proof of Thm 6.3
    tans = np.array([math.tan(fov.theta1), math.tan(fov.theta2)])
    half = z * tans
    pts: list[FloatArray] = []
    lens: list[FloatArray] = []
    dcs: list[FloatArray] = []
    dzs: list[FloatArray] = []
    dps: list[FloatArray] = []
    for nk in _EDGE_NORMALS:
        along = np.array([-nk[1], nk[0]])  # edge direction in the camera frame
        half_len = float(np.abs(along) @ half)
        m = max(4, math.ceil(2.0 * half_len / dq))
        s = (np.arange(m) + 0.5) / m * 2.0 - 1.0  # in (-1, 1)
        local = (nk * half)[None, :] + s[:, None] * half_len * along[None, :]
        offset = local @ rot_t.T  # q - c in the global frame
        n_glob = rot_t @ nk
        pts.append(c[None, :] + offset)
        lens.append(np.full(m, 2.0 * half_len / m))
        dcs.append(np.repeat(n_glob[None, :], m, axis=0))
        dzs.append(np.full(m, float(np.abs(nk) @ tans)))
        dps.append(-(offset @ (drot_t @ nk)))
    return BoundarySamples(
        points=np.concatenate(pts),
        length=np.concatenate(lens),
        dn_dc=np.concatenate(dcs),
        dn_dz=np.concatenate(dzs),
        dn_dpsi=np.concatenate(dps),
    )


@dataclass(frozen=True)
class InteriorCells:
    """Grid squares covering ``B_i``: centres ``(P, 2)`` and one cell area."""

    points: FloatArray
    area: float


def interior_cells(state: npt.ArrayLike, camera: Camera, pitch: float) -> InteriorCells:
    """Grid squares of side about ``pitch`` in the camera's own frame.

    Circle: the square lattice ``c + (k + 1/2) pitch`` clipped to the disc
    (centre test); the cell area is rescaled so that the cells' total area is
    exactly ``pi r^2`` (removes the lattice's disc-area error and makes the
    sum continuous in ``z``). Rectangle: the field of view is tiled exactly by
    ``n1 x n2`` cells of size ``2 h_k / n_k`` with ``n_k = ceil(2 h_k / pitch)``,
    aligned with the camera axes.
    """
    p = np.asarray(state, dtype=np.float64).reshape(-1)
    c = p[:2]
    z = float(p[2])
    if isinstance(camera.fov, CircularFov):
        r = z * math.tan(camera.fov.theta)
        k = max(1, math.ceil(r / pitch))
        ax = (np.arange(-k, k) + 0.5) * pitch
        gx, gy = np.meshgrid(ax, ax, indexing="xy")
        inside = gx * gx + gy * gy <= r * r
        pts = np.stack([gx[inside], gy[inside]], axis=1)
        if pts.shape[0] == 0:
            return InteriorCells(points=c[None, :].copy(), area=math.pi * r * r)
        return InteriorCells(points=c[None, :] + pts, area=math.pi * r * r / pts.shape[0])
    fov: RectangularFov = camera.fov
    half = z * np.array([math.tan(fov.theta1), math.tan(fov.theta2)])
    n1 = max(1, math.ceil(2.0 * half[0] / pitch))
    n2 = max(1, math.ceil(2.0 * half[1] / pitch))
    u = ((np.arange(n1) + 0.5) / n1 * 2.0 - 1.0) * half[0]
    v = ((np.arange(n2) + 0.5) / n2 * 2.0 - 1.0) * half[1]
    gu, gv = np.meshgrid(u, v, indexing="xy")
    local = np.stack([gu.ravel(), gv.ravel()], axis=1)
    glob = local @ rotation(float(p[3]))  # row-vector form of R^T (local)
    area = (2.0 * half[0] / n1) * (2.0 * half[1] / n2)
    return InteriorCells(points=c[None, :] + glob, area=float(area))


def fov_polygon(state: npt.ArrayLike, camera: Camera, n_arc: int = 1024) -> Polygon:
    """``B_i`` as a polygon. The circle becomes a regular ``n_arc``-gon whose
    area equals the disc's (circumradius scaled by ``sqrt(2 pi / (n sin(2 pi/n)))``).
    """
    p = np.asarray(state, dtype=np.float64).reshape(-1)
    c = p[:2]
    z = float(p[2])
    if isinstance(camera.fov, CircularFov):
        r = z * math.tan(camera.fov.theta)
        rr = r * math.sqrt(2.0 * math.pi / (n_arc * math.sin(2.0 * math.pi / n_arc)))
        ang = np.arange(n_arc) * (2.0 * math.pi / n_arc)
        return Polygon(c[None, :] + rr * np.stack([np.cos(ang), np.sin(ang)], axis=1))
    fov: RectangularFov = camera.fov
    h = z * np.array([math.tan(fov.theta1), math.tan(fov.theta2)])
    corners = np.array([[h[0], h[1]], [-h[0], h[1]], [-h[0], -h[1]], [h[0], -h[1]]])
    return Polygon(c[None, :] + corners @ rotation(float(p[3])))
