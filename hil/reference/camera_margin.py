"""Membership tests of Algorithm 2's discretised gradient near their boundaries.

The discretised ``dH/dp_i`` (:func:`hil.reference.camera.gradient`) is a sum
over sample points, the boundary points of ``∂B_i`` and the grid squares of
``B_i``, each of which counts or not according to membership tests: the
point in ``Q``, in each neighbour's field of view ``B_j`` and, for the
circle's squares, the square's centre in ``B_i`` itself.  The sum is
therefore discontinuous in the inputs: a sample that crosses one of those
boundaries changes the gradient by its whole contribution, however little
it moved.  A boundary point of a camera at 1.25 m (dq = 1 cm, prior units)
that leaves ``Q`` takes ``|g_q - g_q,i| dq ~ 4e-3`` along ``(n, tan theta)``
with it, 7 % of a gradient of 0.06 near an equilibrium.

An implementation that places its samples to within ``eps`` of the exact
points (the firmware: a few LSB of its camera frame, 2^-24 m on the §6.4
set-up) may decide any test whose margin, the sample's distance to that
test's boundary, is below ``eps`` either way: both answers are the
discretisation's, neither is wrong.  :func:`gradient_alternatives` finds
those tests and returns the gradient for every way of deciding them; row 0
is :func:`~hil.reference.camera.gradient`'s own.

Not covered (rarer still, and the shadow check then reports a failure to be
looked at): the sample counts themselves, ``ceil(2 pi r / dq)`` and
``ceil(r / pitch)``, when their argument is within ``eps`` of an integer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import shapely

from hil.reference.camera_fov import boundary_samples, fov_contains, rotation
from hil.reference.camera_model import (
    Camera,
    CircularFov,
    Environment,
    FloatArray,
    Importance,
    mix,
)

__all__ = ["Alternatives", "Decision", "fov_margin", "gradient_alternatives"]

#: at most 2^MAX_DECISIONS alternatives (the decisions of smallest margin)
MAX_DECISIONS = 8


@dataclass(frozen=True)
class Decision:
    """One membership test within ``eps`` of its boundary.

    Attributes:
        sample: ``"boundary"`` (a point of ``∂B_i``) or ``"cell"`` (a square).
        index: the sample's index (boundary: into
            :func:`~hil.reference.camera_fov.boundary_samples`; cell: into the
            square lattice ``c + (k + 1/2) pitch``, ``k = -K..K-1``, row-major,
            or the rectangle's tiling).
        test: ``"Q"``, ``"own"`` (a circle square's centre in ``B_i``) or
            ``"nb<j>"`` (in neighbour ``j``'s field of view).
        margin: the sample's distance to that test's boundary, m.
        nominal: the test's outcome as :func:`~hil.reference.camera.gradient`
            decides it.
    """

    sample: str
    index: int
    test: str
    margin: float
    nominal: bool


@dataclass(frozen=True)
class Alternatives:
    """The gradients of every way of deciding the ambiguous tests.

    Attributes:
        gradients: ``(2^k, d)``; row 0 decides every test as
            :func:`~hil.reference.camera.gradient` does, row ``b`` flips the
            decisions whose bit is set in ``b``.
        flips: ``(2^k,)`` the number of decisions each row flips.
        decisions: the ``k`` tests (at most :data:`MAX_DECISIONS`, those of
            smallest margin).
        ambiguous: how many tests were within ``eps`` (``>= k``).
    """

    gradients: FloatArray
    flips: npt.NDArray[np.int64]
    decisions: tuple[Decision, ...]
    ambiguous: int


def fov_margin(states: npt.ArrayLike, camera: Camera, pts: FloatArray) -> FloatArray:
    """``(M, P)`` distance of each point to the boundary of each field of view."""
    st = np.asarray(states, dtype=np.float64).reshape(-1, camera.state_dim)
    if st.shape[0] == 0:
        return np.zeros((0, pts.shape[0]))
    dx = pts[None, :, 0] - st[:, 0:1]
    dy = pts[None, :, 1] - st[:, 1:2]
    z = st[:, 2:3]
    if isinstance(camera.fov, CircularFov):
        return np.asarray(np.abs(np.hypot(dx, dy) - z * math.tan(camera.fov.theta)))
    cp, sp = np.cos(st[:, 3:4]), np.sin(st[:, 3:4])
    du = np.abs(cp * dx + sp * dy) - z * math.tan(camera.fov.theta1)
    dv = np.abs(-sp * dx + cp * dy) - z * math.tan(camera.fov.theta2)
    outside = np.hypot(np.maximum(du, 0.0), np.maximum(dv, 0.0))
    inside = np.minimum(-du, -dv)
    return np.asarray(np.where((du <= 0.0) & (dv <= 0.0), inside, outside))


def _q_margin(env: Environment, pts: FloatArray) -> FloatArray:
    return np.asarray(shapely.distance(env.geometry.boundary, shapely.points(pts)),
                      dtype=np.float64)


@dataclass
class _Samples:
    """One kind of sample: points, nominal tests and their margins."""

    kind: str
    pts: FloatArray
    in_q: npt.NDArray[np.bool_]
    in_nb: npt.NDArray[np.bool_]  # (M, P)
    own: npt.NDArray[np.bool_]  # always true for boundary points and rectangle squares
    m_q: FloatArray
    m_nb: FloatArray
    m_own: FloatArray


def _samples(kind: str, pts: FloatArray, own: npt.NDArray[np.bool_], m_own: FloatArray,
             oth: FloatArray, env: Environment, camera: Camera) -> _Samples:
    return _Samples(kind, pts, env.contains(pts[:, 0], pts[:, 1]),
                    fov_contains(oth, camera, pts[:, 0], pts[:, 1]), own, _q_margin(env, pts),
                    fov_margin(oth, camera, pts), m_own)


def _decisions(s: _Samples, eps: float) -> list[Decision]:
    out: list[Decision] = []
    for p in np.flatnonzero(s.m_own < eps):
        out.append(Decision(s.kind, int(p), "own", float(s.m_own[p]), bool(s.own[p])))
    # the other tests matter only for samples that can count
    can = s.own | (s.m_own < eps)
    for p in np.flatnonzero(can & (s.m_q < eps)):
        out.append(Decision(s.kind, int(p), "Q", float(s.m_q[p]), bool(s.in_q[p])))
    can &= s.in_q | (s.m_q < eps)
    for j, p in zip(*np.nonzero((s.m_nb < eps) & can[None, :]), strict=True):
        out.append(Decision(s.kind, int(p), f"nb{j}", float(s.m_nb[j, p]),
                            bool(s.in_nb[j, p])))
    return out


def gradient_alternatives(
    own: npt.ArrayLike,
    others: npt.ArrayLike,
    env: Environment,
    camera: Camera,
    phi: Importance,
    dq: float,
    pitch: float,
    eps: float,
) -> Alternatives:
    """``dH/dp_i`` (as :func:`~hil.reference.camera.gradient`) for every way of
    deciding the membership tests whose margin is below ``eps`` metres.

    ``dq`` and ``pitch`` are the :class:`~hil.reference.camera.Discretisation`'s.
    A row that would leave no circle square's centre in the disc is NaN (the
    reference's one-square fallback is not an alternative).

    Raises:
        ValueError: the camera at or below ``b``, or no square centre in the
            disc to begin with (a disc smaller than the pitch).
    """
    p = np.asarray(own, dtype=np.float64).reshape(-1)
    if p[2] <= camera.b:
        raise ValueError("height must exceed the focal length b")
    d = camera.state_dim
    oth = np.asarray(others, dtype=np.float64).reshape(-1, d)
    inv_fi = 1.0 / float(camera.area_per_pixel(p[2]))
    inv_fj = 1.0 / camera.area_per_pixel(oth[:, 2]) if oth.shape[0] else np.zeros(0)

    bnd = boundary_samples(p, camera, dq)
    b_own = np.ones(bnd.points.shape[0], dtype=np.bool_)  # on ∂B_i, in B_i (closed)
    bs = _samples("boundary", bnd.points, b_own, np.full(b_own.size, np.inf), oth, env,
                  camera)
    factor = np.column_stack([bnd.dn_dc, bnd.dn_dz, bnd.dn_dpsi])[:, :d]
    factor = factor * (bnd.length * phi(bnd.points[:, 0], bnd.points[:, 1]))[:, None]

    def b_value(k: int, in_q: bool, nb: npt.NDArray[np.bool_]) -> FloatArray:
        if not in_q:
            return np.zeros(d)
        s = float(inv_fj @ nb)
        return np.asarray((float(mix(s + inv_fi, camera.w)) - float(mix(s, camera.w))) * factor[k])

    # squares: the circle's full lattice (its own test decided here), or the
    # rectangle's tiling (all in B_i)
    z = float(p[2])
    circle = isinstance(camera.fov, CircularFov)
    if circle:
        r = float(camera.half_widths(z)[0])
        kk = max(1, math.ceil(r / pitch))
        ax = (np.arange(-kk, kk) + 0.5) * pitch
        gx, gy = np.meshgrid(ax, ax, indexing="xy")
        off = np.column_stack([gx.ravel(), gy.ravel()])
        rho = np.hypot(off[:, 0], off[:, 1])
        c_own = off[:, 0] ** 2 + off[:, 1] ** 2 <= r * r
        c_m_own = np.abs(rho - r)
        whole = math.pi * r * r
    else:
        half = camera.half_widths(z)
        n1 = max(1, math.ceil(2.0 * half[0] / pitch))
        n2 = max(1, math.ceil(2.0 * half[1] / pitch))
        u = ((np.arange(n1) + 0.5) / n1 * 2.0 - 1.0) * half[0]
        v = ((np.arange(n2) + 0.5) / n2 * 2.0 - 1.0) * half[1]
        gu, gv = np.meshgrid(u, v, indexing="xy")
        off = np.stack([gu.ravel(), gv.ravel()], axis=1) @ rotation(float(p[3]))
        c_own = np.ones(off.shape[0], dtype=np.bool_)
        c_m_own = np.full(off.shape[0], np.inf)
        whole = float((2.0 * half[0] / n1) * (2.0 * half[1] / n2)) * off.shape[0]
    cs = _samples("cell", p[None, :2] + off, c_own, c_m_own, oth, env, camera)
    n_own = int(np.count_nonzero(c_own))
    if n_own == 0:
        raise ValueError("no square centre in the field of view (a sub-pitch disc)")
    c_phi = phi(cs.pts[:, 0], cs.pts[:, 1])
    c_scale = 2.0 / (camera.a * (camera.b - z) ** 3)

    def c_value(k: int, is_own: bool, in_q: bool, nb: npt.NDArray[np.bool_]) -> float:
        if not (is_own and in_q):
            return 0.0
        g = float(mix(float(inv_fj @ nb) + inv_fi, camera.w))
        return float(c_scale * g * g * c_phi[k])

    s_b = inv_fj @ bs.in_nb
    b_nom = ((mix(s_b + inv_fi, camera.w) - mix(s_b, camera.w)) * bs.in_q) @ factor
    g_c = mix(inv_fj @ cs.in_nb + inv_fi, camera.w)
    t_nom = float(np.sum(c_scale * g_c * g_c * c_phi * (cs.own & cs.in_q)))

    found = _decisions(bs, eps) + _decisions(cs, eps)
    found.sort(key=lambda x: x.margin)
    dec = tuple(found[:MAX_DECISIONS])
    n_alt = 1 << len(dec)
    grads = np.zeros((n_alt, d))
    flips = np.zeros(n_alt, dtype=np.int64)
    touched = sorted({(x.sample, x.index) for x in dec})
    for b in range(n_alt):
        chosen = [dec[i] for i in range(len(dec)) if b >> i & 1]
        flips[b] = len(chosen)
        bsum = b_nom.copy()
        tsum = float(t_nom)
        n = n_own
        for kind, k in touched:
            mine = [x for x in chosen if x.sample == kind and x.index == k]
            if not mine:
                continue
            sm = bs if kind == "boundary" else cs
            is_own, in_q, nb = bool(sm.own[k]), bool(sm.in_q[k]), sm.in_nb[:, k].copy()
            for x in mine:
                if x.test == "own":
                    is_own = not is_own
                    n += 1 if is_own else -1
                elif x.test == "Q":
                    in_q = not in_q
                else:
                    j = int(x.test[2:])
                    nb[j] = not nb[j]
            if kind == "boundary":
                bsum += b_value(k, in_q, nb) - b_value(k, bool(sm.in_q[k]), sm.in_nb[:, k])
            else:
                tsum += (c_value(k, is_own, in_q, nb)
                         - c_value(k, bool(sm.own[k]), bool(sm.in_q[k]), sm.in_nb[:, k]))
        if n <= 0:  # every centre out of the disc: not an alternative
            grads[b] = np.nan
            continue
        g = bsum.copy()
        g[2] -= tsum * whole / (n if circle else off.shape[0])
        grads[b] = g
    return Alternatives(grads, flips, dec, len(found))
