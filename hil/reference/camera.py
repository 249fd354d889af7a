"""Float64 reference of Algorithm 2 (thesis §6.3): camera coverage gradient.

The entry point of the camera reference. It holds the per-robot computation
that the quad-rotor firmware ports:

* :func:`gradient`: ``dH/dp_i`` of Theorem 6.1 (circular field of view,
  eqs. (6.9)-(6.10)) or Theorem 6.3 (rectangular with yaw, eqs. (6.19)-(6.21),
  with the two typo fixes described in ``firmware/docs/camera-reference.md``),
  discretised as in Algorithm 2: a sum over boundary points of ``Q ∩ ∂B_i``
  spaced by ``dq`` plus a sum over grid squares of ``Q ∩ B_i``;
* :func:`update`: one Algorithm 2 step for robot ``i``, the next waypoint;
* :func:`fov_neighbours`: the robots ``j`` with ``Q ∩ B_i ∩ B_j`` non-empty
  (Remark 6.3), the only ones the gradient depends on.

For convenience it re-exports the model (:mod:`camera_model`), the geometry
(:mod:`camera_fov`) and the costs (:mod:`camera_cost`).

Conventions: state ``[x, y, z]`` (circular) or ``[x, y, z, psi]``
(rectangular); metres in an East-North frame, yaw in radians counter-clockwise
from East. Every function works in whatever units the :class:`Camera` is in;
``camera.scaled()`` (areas per pixel in units of the prior ``w``) gives
gradients divided by ``w`` and is the recommended unit system (see
:class:`StepRule`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import shapely

from hil.reference.camera_cost import cost_exact, cost_grid, covered_fraction, pointwise_g
from hil.reference.camera_fov import (
    boundary_samples,
    fov_contains,
    fov_polygon,
    interior_cells,
)
from hil.reference.camera_model import (
    Camera,
    CircularFov,
    Environment,
    FloatArray,
    Importance,
    RectangularFov,
    mix,
)

__all__ = [
    "Camera",
    "CircularFov",
    "Discretisation",
    "Environment",
    "GainState",
    "GradientTerms",
    "Importance",
    "RectangularFov",
    "StepRule",
    "adapt_gain",
    "cost_exact",
    "cost_grid",
    "covered_fraction",
    "fov_neighbours",
    "fov_polygon",
    "gradient",
    "gradient_terms",
    "pointwise_g",
    "update",
]


@dataclass(frozen=True)
class Discretisation:
    """Algorithm 2's integral approximation.

    Attributes:
        dq: boundary spacing in metres (arc length per boundary point, the
            thesis's ``Δq`` for ``Q ∩ ∂B_i``).
        pitch: grid-square side in metres for ``Q ∩ B_i`` (the thesis's
            ``Δq`` as an area is ``pitch^2``).
    """

    dq: float = 0.01
    pitch: float = 0.02

    def __post_init__(self) -> None:
        if self.dq <= 0.0 or self.pitch <= 0.0:
            raise ValueError("dq and pitch must be positive")


@dataclass(frozen=True)
class GradientTerms:
    """The separate integrals of Theorems 6.1/6.3 for one robot.

    Attributes:
        boundary: ``(d,)`` the boundary integrals (over ``Q ∩ ∂B_i``) for
            ``c`` (2), ``z`` and, for the rectangle, ``psi``.
        area: the area integral of (6.10)/(6.20),
            ``int_{Q ∩ B_i} 2 g_q^2 / (a (b - z_i)^3) phi dq``, which enters
            ``dH/dz_i`` with a minus sign.
    """

    boundary: FloatArray
    area: float

    @property
    def total(self) -> FloatArray:
        """``dH/dp_i``."""
        out = self.boundary.copy()
        out[2] -= self.area
        return out


def _others(others: npt.ArrayLike, camera: Camera) -> FloatArray:
    return np.asarray(others, dtype=np.float64).reshape(-1, camera.state_dim)


def _inv_sum(others: FloatArray, camera: Camera, pts: FloatArray) -> FloatArray:
    """``sum_{j in N_q, j != i} 1 / f_j`` at the points ``pts``."""
    if others.shape[0] == 0:
        return np.zeros(pts.shape[0])
    inside = fov_contains(others, camera, pts[:, 0], pts[:, 1])
    inv_f = 1.0 / camera.area_per_pixel(others[:, 2])
    return np.asarray(inv_f @ inside, dtype=np.float64)


def gradient_terms(
    own: npt.ArrayLike,
    others: npt.ArrayLike,
    env: Environment,
    camera: Camera,
    phi: Importance,
    disc: Discretisation,
) -> GradientTerms:
    """The boundary and area integrals of ``dH/dp_i`` (see :func:`gradient`)."""
    p = np.asarray(own, dtype=np.float64).reshape(-1)
    if p.size != camera.state_dim:
        raise ValueError(f"state must have {camera.state_dim} components")
    if p[2] <= camera.b:
        raise ValueError("height must exceed the focal length b")
    oth = _others(others, camera)
    inv_fi = 1.0 / float(camera.area_per_pixel(p[2]))

    bnd = boundary_samples(p, camera, disc.dq)
    bnd = bnd.select(env.contains(bnd.points[:, 0], bnd.points[:, 1]))
    s_other = _inv_sum(oth, camera, bnd.points)
    g_q = mix(s_other + inv_fi, camera.w)  # q on ∂B_i belongs to B_i
    g_qi = mix(s_other, camera.w)  # eq. (6.8)
    weight = (g_q - g_qi) * phi(bnd.points[:, 0], bnd.points[:, 1]) * bnd.length
    boundary = np.zeros(camera.state_dim)
    boundary[0:2] = weight @ bnd.dn_dc
    boundary[2] = weight @ bnd.dn_dz
    if camera.state_dim == 4:
        boundary[3] = weight @ bnd.dn_dpsi

    cells = interior_cells(p, camera, disc.pitch)
    pts = cells.points[env.contains(cells.points[:, 0], cells.points[:, 1])]
    g_in = mix(_inv_sum(oth, camera, pts) + inv_fi, camera.w)
    dz3 = (camera.b - float(p[2])) ** 3
    area = float(np.sum(2.0 * g_in**2 / (camera.a * dz3) * phi(pts[:, 0], pts[:, 1])))
    return GradientTerms(boundary=boundary, area=area * cells.area)


def gradient(
    own: npt.ArrayLike,
    others: npt.ArrayLike,
    env: Environment,
    camera: Camera,
    phi: Importance,
    disc: Discretisation,
) -> FloatArray:
    """``dH/dp_i`` for robot ``i`` (Theorem 6.1 or 6.3), discretised.

    ``dH/dc_i = sum_{q in Q∩∂B_i} (g_q - g_q,i) (dq/dc . n) phi(q) Δq``,
    ``dH/dz_i = sum_{Q∩∂B_i} (g_q - g_q,i) (dq/dz . n) phi Δq
    - sum_{Q∩B_i} 2 g_q^2 / (a (b - z_i)^3) phi Δq^2`` and, for the
    rectangle, ``dH/dpsi_i = sum_{Q∩∂B_i} (g_q - g_q,i) (dq/dpsi . n) phi Δq``
    with the normal velocities of :mod:`camera_fov`.

    Args:
        own: robot ``i``'s state ``[x, y, z]`` or ``[x, y, z, psi]``.
        others: ``(M, d)`` states of other robots: all of them or only the
            :func:`fov_neighbours` (the result is identical; robots whose
            field of view misses ``Q ∩ B_i`` contribute nothing).
        env, camera, phi: the problem; ``camera`` fixes the units.
        disc: boundary spacing and grid pitch.

    Returns:
        ``(d,)`` gradient in the camera's units (H per metre, per radian).
        Zero when ``Q ∩ B_i`` is empty (Proof 6.2).
    """
    return gradient_terms(own, others, env, camera, phi, disc).total


def _grown_fov(state: npt.ArrayLike, camera: Camera) -> shapely.Geometry:
    """``B`` as a 256-gon grown so that it contains the true field of view."""
    poly = fov_polygon(state, camera, 256)
    if isinstance(camera.fov, CircularFov):
        # The equal-area 256-gon's apothem is r (1 - pi^2 / (6 n^2)) < r.
        r = float(np.asarray(state, dtype=np.float64).reshape(-1)[2]) * math.tan(camera.fov.theta)
        return poly.buffer(r * (1.0 - math.cos(math.pi / 256)) + 1e-9, quad_segs=1)
    return poly.buffer(1e-9, quad_segs=1)


def fov_neighbours(
    own: npt.ArrayLike, others: npt.ArrayLike, env: Environment, camera: Camera
) -> list[int]:
    """Indices ``j`` into ``others`` with ``Q ∩ B_i ∩ B_j`` non-empty (Remark 6.3).

    Conservative: a pair whose fields of view touch within a nanometre (or
    the polygon approximation) counts; extra neighbours change nothing.
    """
    oth = _others(others, camera)
    mine = shapely.intersection(env.geometry, _grown_fov(own, camera))
    if mine.is_empty:
        return []
    return [j for j, pj in enumerate(oth) if mine.intersects(_grown_fov(pj, camera))]


@dataclass(frozen=True)
class StepRule:
    """Algorithm 2's update ``p_i <- p_i - k dH/dp_i``, made usable.

    The gradient is taken in prior units, ``dH~/dp = (dH/dp) / w`` (whatever
    units the camera is in), so ``gain`` means the same in SI and scaled
    runs: metres of step per metre of scaled gradient (``H~`` is an area).
    The step is saturated: the translational part ``(dc, dz)`` is shortened
    to at most ``max_step`` metres, keeping its direction, and the yaw step
    to ``max_yaw_step`` radians; then ``z`` is clamped to ``[z_min, z_max]``.
    Equivalently, the translational step is ``min(max_step, k |grad~|)``
    along ``-grad~``.

    Gain adaptation (optional, per robot, see :func:`adapt_gain`): after
    each update the robot multiplies its gain by ``adapt_up`` if its new
    gradient points the same way as the previous one (positive dot
    product) and by ``adapt_down`` if it reversed, within
    ``[gain_min, gain_max]``. ``adapt_up = adapt_down = 1`` is the thesis's
    fixed gain. The step is always along ``-grad``, so the equilibria are the
    thesis's.

    The thesis's ``k = 1e-5`` is in SI units, i.e. ``gain = k w = 1e-11``
    here: steps of picometres. The defaults are the recommended §6.4
    setting (1 Hz waypoints): ``gain = 0.2`` adapted by x1.1 / x0.5 within
    ``[0.02, 1]``, ``max_step = 0.1`` m, ``max_yaw_step = 0.1`` rad.

    The defaults trade strict monotonicity of H for speed: two robots whose
    gains grew together can overshoot once (H rises, then the gain halves).
    Capping the gain at its start, ``StepRule(gain=0.1, gain_max=0.1)``, kept
    H non-increasing up to the discretisation bound on the Sec. 6.4 set-up,
    at about 3.5x the updates in the first stage (measured, not proven:
    firmware/docs/camera-reference.md, "Which step rule guarantees descent").
    """

    gain: float = 0.2
    max_step: float = 0.1
    max_yaw_step: float = 0.1
    z_min: float = 0.3
    z_max: float = 4.0
    adapt_up: float = 1.1
    adapt_down: float = 0.5
    gain_min: float = 0.02
    gain_max: float = 1.0

    def __post_init__(self) -> None:
        if self.gain < 0.0 or self.max_step <= 0.0 or self.max_yaw_step <= 0.0:
            raise ValueError("gain >= 0 and positive step limits required")
        if not 0.0 < self.z_min < self.z_max:
            raise ValueError("need 0 < z_min < z_max")
        if not (0.0 < self.adapt_down <= 1.0 <= self.adapt_up):
            raise ValueError("need 0 < adapt_down <= 1 <= adapt_up")
        if not 0.0 < self.gain_min <= self.gain_max:
            raise ValueError("need 0 < gain_min <= gain_max")

    @property
    def adaptive(self) -> bool:
        """False for the thesis's fixed gain."""
        return self.adapt_up != 1.0 or self.adapt_down != 1.0

    def step(
        self, state: npt.ArrayLike, grad_scaled: npt.ArrayLike, gain: float | None = None
    ) -> FloatArray:
        """Next state from the current one and the gradient in prior units.

        ``gain`` overrides ``self.gain`` (an adapted gain).
        """
        k = self.gain if gain is None else gain
        p = np.asarray(state, dtype=np.float64).reshape(-1).copy()
        d = -k * np.asarray(grad_scaled, dtype=np.float64).reshape(-1)
        norm = float(np.linalg.norm(d[:3]))
        if norm > self.max_step:
            d[:3] *= self.max_step / norm
        if d.size == 4:
            d[3] = float(np.clip(d[3], -self.max_yaw_step, self.max_yaw_step))
        nxt = p + d
        nxt[2] = float(np.clip(nxt[2], self.z_min, self.z_max))
        if nxt.size == 4:
            nxt[3] = math.remainder(float(nxt[3]), 2.0 * math.pi)
        return nxt


@dataclass(frozen=True)
class GainState:
    """One robot's step memory: its current gain and last scaled gradient."""

    gain: float
    last_grad: FloatArray | None = None

    @staticmethod
    def initial(rule: StepRule) -> GainState:
        """The state before the first update."""
        return GainState(gain=rule.gain)


def adapt_gain(rule: StepRule, memory: GainState, grad_scaled: npt.ArrayLike) -> GainState:
    """The gain to use with ``grad_scaled`` (see :class:`StepRule`)."""
    g = np.asarray(grad_scaled, dtype=np.float64).reshape(-1).copy()
    if not rule.adaptive:
        return GainState(gain=rule.gain, last_grad=g)
    k = memory.gain
    if memory.last_grad is not None:
        k *= rule.adapt_up if float(g @ memory.last_grad) >= 0.0 else rule.adapt_down
    return GainState(gain=float(np.clip(k, rule.gain_min, rule.gain_max)), last_grad=g)


def update(
    own: npt.ArrayLike,
    others: npt.ArrayLike,
    env: Environment,
    camera: Camera,
    phi: Importance,
    disc: Discretisation,
    rule: StepRule,
    memory: GainState | None = None,
) -> tuple[FloatArray, GainState]:
    """One Algorithm 2 iteration for robot ``i``: the next waypoint.

    Computes :func:`gradient` with the neighbours' states ``others``, adapts
    the gain (if ``rule`` says so) and applies ``rule`` to ``dH/dp_i / w``.
    The same waypoint results whether ``camera`` is in SI or prior units.

    Args:
        memory: the robot's :class:`GainState` from its previous update
            (``None`` before the first).

    Returns:
        The waypoint and the robot's new :class:`GainState`.
    """
    grad = gradient(own, others, env, camera, phi, disc) / camera.w
    mem = adapt_gain(rule, GainState.initial(rule) if memory is None else memory, grad)
    return rule.step(own, grad, mem.gain), mem
