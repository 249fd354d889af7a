"""Float64 reference of Algorithm 1 (thesis Sec. 5.2), written from the thesis.

It implements the same discrete algorithm and options as the firmware
(covctl/coverage.h) but independently, in float64 with numpy: the Voronoi
cell is the environment clipped by the bisector half-planes
(coverage_cell.py), each rule's grid points and weights follow from the
chords the grid's rows cut from the convex cell, and the sums over all of
them of K(q), K(q) q and K(q) (q - p) are array products with the basis in its
thesis form K_j(q) = exp(-|q - mu_j|^2 / (2 sigma_j^2)) / (2 pi sigma_j^2)
factored by rows and columns (coverage_sums.py); Lambda, lambda are kept in
thesis units.  ``step_swarm`` takes the steps of many robots at once
(cells, learning and sums each in one set of arrays); ``step`` is its
one-robot case.  The first version, with shapely clipping the cell and
testing every point (hil/reference/coverage_slow.py), gives the same
results to rounding (tests/hil/reference/test_coverage_fast.py).

The step for robot i (identical maths to the firmware):

    Lambda <- beta Lambda + K(p) K(p)^T,   lambda <- beta lambda + K(p) phi
    alpha = gamma / (c0 + tr(Lambda)),  c0 = max_j c_j^2 / 2^10 (c_j the peak of K_j)
    zeta_i = min(zeta, 1 / (2 sum_j w_ij))
    a  <- max(a + alpha (lambda - Lambda a) + zeta_i sum_j w_ij (a_j - a), a_min)
    C  = sum_q f_q q phi_hat(q) / sum_q f_q phi_hat(q) over lattice squares q in
         V_i, with weights f_q from the integration rule (params.integration)

beta = 1 for the first 2^forget_shift steps, then 1 - 2^-forget_shift.
``params.cell_grid = n > 0`` sums each cell at the n x n midpoints of its
bounding box that lie in it, with the area element bbox area / n^2, instead
of on the pitch lattice (Sec. 4.8).

The continuous mode (``params.mode = Mode.CONTINUOUS``, ``step_continuous``)
is the controller of Sec. 4.8 advanced by dt: with the a-hat of the start of
the step, C = L / M and G = sum_q K(q) (q - p)^T dq on the cell, F = k G G^T
/ M (4.12); then the sample (Lambda += K K^T, lambda += K phi, count units,
under the same data weighting); then backward Euler in the robot's own
terms with the neighbours' a-hat from the start of the step:

    (I (1 + dt zeta d) + dt F + gamma dt^2 Lambda) a+ = a + gamma dt^2 lambda
                                                        + dt zeta sum_j w_ij a_j
    a+ = max(a+, a_min),   p+ = C + (p - C) exp(-k dt)

(d = sum_j w_ij over the neighbours with an a-hat).
That is the default law and data weighting (params.law, params.data_weight);
``learn`` has the others of Sec. 4.7 (firmware/docs/learning.md), with
r = phi - K(p)^T a and omega the weight of this step's sample:

    gradient (4.46):  alpha' = gamma / (c0 + tr Lambda + omega |K|^2),
                      a += alpha' (lambda - Lambda a + omega K r)
    instant (4.45):   a += gamma omega K r / (c0 + omega |K|^2)
    least squares (4.55): P = (Lambda + omega K K^T / 2 + eps C^2)^-1,
                      C = diag(1 / (2 pi sigma_j^2)),
                      a += gamma P (lambda - Lambda a + omega K r / 2)
and data weightings: a window (omega = 1 for 2^forget_shift steps, then 0),
forgetting from the first step, or the speed weighting of Sec. 4.7.3,
omega = min(1, |p - p_prev|^2 / s^2) (s the pitch, or dt x 1 m/s in the
continuous mode, where omega = min(1, |p-dot|^2)) from the second step to
the 2^forget_shift-th, then 0.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import numpy.typing as npt
import shapely
from shapely.geometry import Point, Polygon
from shapely.ops import nearest_points

from hil.problem.coverage_params import (
    EDGE_EPS_M,
    GRID_MAX,
    LS_EPS,
    SUPPORT_U,
    CoverageParams,
    DataWeight,
    Integration,
    Law,
    Mode,
    Weighting,
)
from hil.reference.coverage_cell import (
    ConvexCell,
    Ring,
    area_centroid,
    ccw,
    clip_cell,
    edge_lengths,
)
from hil.reference.coverage_sums import (
    TensorGrid,
    basis_sums,
    cell_grid,
    lattice_grid,
    lattice_range,
    square,
)

FArray = npt.NDArray[np.float64]


def basis(params: CoverageParams, q: npt.ArrayLike) -> FArray:
    """K(q) for points q (n x 2): returns n x m, with the basis support truncated
    where |q - mu|^2 / (2 sigma^2) >= 22, as in the firmware."""
    pts = np.atleast_2d(np.asarray(q, dtype=np.float64))
    d2 = ((pts[:, None, :] - params.mu[None, :, :]) ** 2).sum(axis=2)
    u = d2 / (2.0 * params.sigma[None, :] ** 2)
    k = np.exp(-u) / (2.0 * np.pi * params.sigma[None, :] ** 2)
    k[u >= SUPPORT_U] = 0.0
    return k


def phi_hat(params: CoverageParams, a_hat: FArray, q: npt.ArrayLike) -> FArray:
    """phi_hat(q) = K(q)^T a_hat."""
    return basis(params, q) @ a_hat


class Cell:
    """A Voronoi cell and what the step derives from it: the cell (a
    ``ConvexCell``, or a shapely polygon; the other is made when first asked
    for), the Voronoi neighbours, the boundary length shared with each
    neighbour, and whether a neighbour stood at the robot's own position."""

    def __init__(self, polygon: Polygon | None = None, voronoi: npt.NDArray[np.bool_] | None = None,
                 edge_len: FArray | None = None, coincident: bool = False,
                 shape: ConvexCell | None = None) -> None:
        self._polygon = polygon
        self._shape = shape
        self.edge_len = np.zeros(0) if edge_len is None else edge_len
        self.voronoi = self.edge_len > EDGE_EPS_M if voronoi is None else voronoi
        self.coincident = coincident

    @property
    def polygon(self) -> Polygon:
        if self._polygon is None:
            v = self.shape.v
            self._polygon = shapely.polygons(v) if v.shape[0] else Polygon()
        return self._polygon

    @property
    def shape(self) -> ConvexCell:
        if self._shape is None:
            self._shape = convex(self.polygon)
        return self._shape

    @property
    def vertices(self) -> FArray:
        return self.shape.v

    @property
    def area(self) -> float:
        return self.shape.area


def convex(cell: Polygon | FArray | ConvexCell) -> ConvexCell:
    """A cell given as a polygon, a vertex array (k x 2, either orientation,
    no repeated closing vertex) or a ``ConvexCell``, as a ``ConvexCell``."""
    if isinstance(cell, ConvexCell):
        return cell
    if isinstance(cell, Polygon):
        v = np.asarray(shapely.get_coordinates(cell.exterior))[:-1] if not cell.is_empty \
            else np.zeros((0, 2))
    else:
        v = np.asarray(cell, dtype=np.float64).reshape(-1, 2)
    return ConvexCell.of([(float(x), float(y)) for x, y in v])


@dataclass(frozen=True)
class _Env:
    ring: Ring
    polygon: Polygon
    corner: tuple[float, float]  # the lower-left bounding corner (the lattice's)


_ENVS: dict[bytes, _Env] = {}
_ENV_CACHE_MAX = 64


def _env(params: CoverageParams) -> _Env:
    """The environment as the clipper's counter-clockwise ring and as a
    prepared polygon (for the point tests), kept per distinct environment."""
    e = np.ascontiguousarray(params.env, dtype=np.float64)
    key = e.tobytes() + bytes(str(e.shape), "ascii")
    got = _ENVS.get(key)
    if got is None:
        if len(_ENVS) >= _ENV_CACHE_MAX:
            _ENVS.clear()
        poly = Polygon(e)
        shapely.prepare(poly)
        x0, y0 = e.min(axis=0)
        got = _ENVS[key] = _Env(ccw(e), poly, (float(x0), float(y0)))
    return got


def voronoi_cells(params: CoverageParams, pos: npt.ArrayLike,
                  nb_pos: Sequence[npt.ArrayLike]) -> list[Cell]:
    """``voronoi_cell`` of robot b at pos[b] with neighbours nb_pos[b], for
    all b (the edge lengths of all cells at once)."""
    p = np.asarray(pos, dtype=np.float64).reshape(-1, 2)
    nbs = [np.asarray(q, dtype=np.float64).reshape(-1, 2) for q in nb_pos]
    env = _env(params).ring
    clipped = [clip_cell(env, p[b], nbs[b]) for b in range(p.shape[0])]
    shapes = [ConvexCell.of(ring) for ring, _ in clipped]
    edges = edge_lengths([c.v for c in shapes], p, nbs)
    return [Cell(edge_len=e, coincident=co, shape=sh)
            for e, (_, co), sh in zip(edges, clipped, shapes, strict=True)]


def voronoi_cell(params: CoverageParams, pos: FArray, nb_pos: FArray) -> Cell:
    """V_i: the environment clipped by the bisector half-plane of every neighbour;
    a neighbour at the robot's own position is ignored (coverage_cell)."""
    return voronoi_cells(params, pos, [nb_pos])[0]


@dataclass
class CellMoments:
    """The cell's basis moments over the points its sums use (thesis units):
    ``k_mass[j] = sum_q f_q K_j(q) dq`` and ``G[j] = sum_q f_q K_j(q) (q - p) dq``
    (m x 2), whose outer product gives the F term (4.12).  Zero when the cell
    has no mass."""

    k_mass: FArray
    G: FArray

    @classmethod
    def zeros(cls, m: int) -> CellMoments:
        return cls(np.zeros(m), np.zeros((m, 2)))


@dataclass
class CellSums:
    """Estimated mass and centroid of a cell on the grid."""

    mass: float
    centroid: FArray
    waypoint: FArray
    grid_squares: int
    pitch_used: float
    flags: set[str] = field(default_factory=set)
    moments: CellMoments | None = None


def cell_grid_points(
    params: CoverageParams, cell: Polygon | FArray | ConvexCell
) -> tuple[FArray, FArray, float]:
    """The cell grid rule (``params.cell_grid = n``) on the n x n grid of the
    cell's bounding box, midpoints ``min + (k + 1/2) (max - min) / n``: the
    midpoints that count, their weights and the area element ``bbox area /
    n^2``.  By ``params.integration``: the centres rule takes the midpoints
    that lie in the cell (boundary included) with weight 1; the strips rule
    every rectangle that the row's centre line meets inside the cell, with
    the fraction of its width covered (coverage_sums.cell_grid)."""
    g = cell_grid(params, convex(cell))
    q, f = g.points()
    return q, f, g.dq


def _zero_mass(params: CoverageParams, cell: ConvexCell, n: int, pitch_used: float,
               flags: set[str], with_moments: bool) -> CellSums:
    c = area_centroid(cell.v)[1]
    return CellSums(0.0, c, c, n, pitch_used, flags | {"zero_mass"},
                    CellMoments.zeros(params.m) if with_moments else None)


def _grid_of(params: CoverageParams, cell: ConvexCell) -> tuple[TensorGrid, float, set[str]]:
    """The grid a cell is summed on (``cell_sums``), the pitch used (0 for
    the cell grid) and the flags it raised."""
    if params.cell_grid:
        return cell_grid(params, cell), 0.0, set()
    flags: set[str] = set()
    h = params.pitch
    corner = _env(params).corner
    x0, y0 = corner
    xmin, ymin, xmax, ymax = cell.bounds
    while True:
        ncols = square(x0, h, xmax) - square(x0, h, xmin) + 1
        if params.integration == Integration.STRIPS:
            rlo, rhi = square(y0, h, ymin), square(y0, h, ymax)
        else:
            rlo, rhi = lattice_range(y0, h, ymin, ymax)
        if ncols <= GRID_MAX and rhi - rlo + 1 <= GRID_MAX:
            break
        h *= 2.0
        flags.add("grid_coarsened")
    return lattice_grid(params, cell, corner, h, rlo, rhi), h, flags


def cell_sums_swarm(
    params: CoverageParams, cells: Sequence[Polygon | FArray | ConvexCell], pos: npt.ArrayLike,
    a_hat: npt.ArrayLike, with_moments: bool = False,
) -> list[CellSums]:
    """``cell_sums`` of many cells (robot b's cell, position pos[b], a-hat
    a_hat[b]), their basis sums taken together."""
    shapes = [convex(c) for c in cells]
    p = np.asarray(pos, dtype=np.float64).reshape(-1, 2)
    ah = np.asarray(a_hat, dtype=np.float64).reshape(len(shapes), -1)
    out: list[CellSums | None] = [None] * len(shapes)
    todo: list[tuple[int, TensorGrid, float, set[str]]] = []
    for b, shape in enumerate(shapes):
        if shape.empty:
            wp = np.asarray(nearest_points(_env(params).polygon, Point(p[b]))[0].coords[0])
            out[b] = CellSums(0.0, wp, wp, 0, 0.0 if params.cell_grid else params.pitch,
                              {"empty_cell"}, CellMoments.zeros(params.m) if with_moments else None)
            continue
        g, h, flags = _grid_of(params, shape)
        if g.count:
            todo.append((b, g, h, flags))
        else:
            out[b] = _zero_mass(params, shape, 0, h, flags, with_moments)
    if todo:
        at = [b for b, _, _, _ in todo]
        bs = basis_sums(params, [g for _, g, _, _ in todo], p[at])
        totals = (ah[at] * bs.k).sum(axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            cents = np.einsum("bj,bjk->bk", ah[at], bs.kq) / totals[:, None]
        for k, (b, g, h, flags) in enumerate(todo):
            total = float(totals[k])
            if total <= 0.0 or g.dq <= 0.0:
                out[b] = _zero_mass(params, shapes[b], g.count, h, flags, with_moments)
                continue
            mom = CellMoments(bs.k[k] * g.dq, bs.kqp[k] * g.dq) if with_moments else None
            out[b] = CellSums(total * g.dq, cents[k], cents[k], g.count, h, flags, mom)
    return [o for o in out if o is not None]


def cell_sums(
    params: CoverageParams, cell: Polygon | FArray | ConvexCell, pos: FArray, a_hat: FArray,
    with_moments: bool = False,
) -> CellSums:
    """Mass and centroid of the cell (as ``convex`` takes it) summed over
    lattice squares.

    The lattice is anchored at the environment's lower-left bounding corner
    with pitch h; which squares count, and with what weight, is
    ``params.integration``.  A cell spanning more than GRID_MAX columns or rows
    is summed at 2h, 4h, ... (as the firmware does).  With
    ``params.cell_grid > 0`` the cell grid rule instead (``cell_grid_points``).
    ``with_moments`` adds the basis moments (``CellMoments``)."""
    return cell_sums_swarm(params, [cell], [pos], [a_hat], with_moments)[0]


@dataclass
class RobotState:
    """One robot's learning state (thesis units)."""

    a_hat: FArray
    Lambda: FArray
    lam: FArray
    steps: int = 0
    prev_pos: FArray = field(default_factory=lambda: np.zeros(2))  # the last step's position

    @classmethod
    def initial(cls, params: CoverageParams) -> RobotState:
        m = params.m
        return cls(np.full(m, params.a_min), np.zeros((m, m)), np.zeros(m))

    def copy(self) -> RobotState:
        return RobotState(self.a_hat.copy(), self.Lambda.copy(), self.lam.copy(), self.steps,
                          self.prev_pos.copy())


@dataclass
class StepResult:
    """Everything one reference step produces."""

    cell: Cell
    sums: CellSums
    area: float
    nu: float
    weight: FArray
    a_hat: FArray
    flags: set[str]

    @property
    def waypoint(self) -> FArray:
        return self.sums.waypoint


def data_omega(params: CoverageParams, st: RobotState, pos: FArray) -> float:
    """This step's data weight omega under params.data_weight (st before the
    step, pos the robot's position now)."""
    in_window = st.steps < (1 << params.forget_shift)
    if params.data_weight == DataWeight.WINDOW:
        return 1.0 if in_window else 0.0
    if params.data_weight == DataWeight.SPEED:
        if not in_window or st.steps == 0:
            return 0.0
        s = params.dt if params.mode == Mode.CONTINUOUS else params.pitch
        d = np.asarray(pos, dtype=np.float64) - st.prev_pos
        return min(1.0, float(d @ d) / (s * s))
    return 1.0


def learn_data_swarm(params: CoverageParams, states: Sequence[RobotState], k: FArray,
                     phi: Sequence[float], pos: FArray) -> FArray:
    """The data part of a step of each robot b (in place): forgetting, then
    this sample (basis k[b] at its position pos[b], measurement phi[b]) into
    Lambda, lambda by the data weighting; returns each omega, the sample's
    weight.  Does not count the step."""
    omega = np.array([data_omega(params, st, q) for st, q in zip(states, pos, strict=True)])
    window = 1 << params.forget_shift
    forget = [params.data_weight == DataWeight.EXPONENTIAL or (
        params.data_weight == DataWeight.UNIFORM_FORGET and st.steps >= window) for st in states]
    beta = np.where(forget, 1.0 - 2.0 ** (-params.forget_shift), 1.0)
    lam_m = np.stack([st.Lambda for st in states]) * beta[:, None, None] \
        + omega[:, None, None] * (k[:, :, None] * k[:, None, :])
    lam_v = np.stack([st.lam for st in states]) * beta[:, None] \
        + omega[:, None] * k * np.asarray(phi, dtype=np.float64)[:, None]
    for b, st in enumerate(states):
        st.prev_pos = np.array(pos[b], dtype=np.float64)
        st.Lambda, st.lam = lam_m[b], lam_v[b]
    return omega


def learn_data(params: CoverageParams, st: RobotState, k: FArray, phi: float,
               pos: FArray) -> float:
    """``learn_data_swarm`` of one robot."""
    p = np.asarray(pos, dtype=np.float64)
    return float(learn_data_swarm(params, [st], k[None, :], [phi], p[None, :])[0])


def _consensus(weight: FArray, nb_ahat: list[FArray | None],
               a_hat: FArray) -> tuple[FArray, float]:
    """sum_j w_ij (a_j - a) and sum_j w_ij over the neighbours with an a-hat
    and a weight (the weights summed in neighbour order)."""
    w = weight.tolist()
    use = [j for j, ah in enumerate(nb_ahat) if ah is not None and w[j] > 0.0]
    if not use:
        return np.zeros(a_hat.shape[0]), 0.0
    wsum = 0.0
    for j in use:
        wsum += w[j]
    return weight[use] @ (np.array([nb_ahat[j] for j in use]) - a_hat), wsum


def learn_swarm(
    params: CoverageParams,
    states: Sequence[RobotState],
    pos: FArray,
    phi: Sequence[float],
    weights: Sequence[FArray],
    nb_ahat: Sequence[list[FArray | None]],
) -> list[tuple[float, bool]]:
    """The a-hat update of each robot b (in place; at pos[b], measuring
    phi[b], its neighbours' weights[b] and a-hats nb_ahat[b]); returns each
    (nu, capped): nu = alpha tr(Lambda) / gamma = tr / (c0 + tr), and whether
    the consensus gain was capped."""
    k = basis(params, pos)
    omega = learn_data_swarm(params, states, k, phi, pos)
    a = np.stack([st.a_hat for st in states])
    both = [_consensus(w, ah, st.a_hat)
            for w, ah, st in zip(weights, nb_ahat, states, strict=True)]
    cons = np.stack([cs for cs, _ in both])
    wsum = np.array([ws for _, ws in both])
    lam_m = np.stack([st.Lambda for st in states])
    lam_v = np.stack([st.lam for st in states])
    c = 1.0 / (2.0 * np.pi * params.sigma**2)
    c0 = float(np.max(c) ** 2) / 1024.0
    r = np.asarray(phi, dtype=np.float64) - (k * a).sum(axis=1)  # the samples' prediction errors
    tr = np.trace(lam_m, axis1=1, axis2=2)
    resid = lam_v - (lam_m @ a[:, :, None])[:, :, 0]
    if params.law == Law.LEAST_SQUARES:
        lam_t = lam_m + (0.5 * omega)[:, None, None] * (k[:, :, None] * k[:, None, :])
        p_inv = lam_t + LS_EPS * np.diag(c**2)
        rhs = resid + (0.5 * omega)[:, None] * k * r[:, None]
        learn_term = params.gamma * np.linalg.solve(p_inv, rhs[:, :, None])[:, :, 0]
    else:
        if params.law == Law.INSTANT:
            tr, resid = np.zeros_like(tr), np.zeros_like(resid)
        if params.law in (Law.GRADIENT, Law.INSTANT):
            tr = tr + omega * (k * k).sum(axis=1)
            resid = resid + omega[:, None] * k * r[:, None]
        learn_term = (params.gamma / (c0 + tr))[:, None] * resid
    capped = params.zeta * wsum > 0.5
    zeta_i = np.where(capped, 0.5 / np.where(capped, wsum, 1.0), params.zeta)
    a_new = np.maximum(a + learn_term + zeta_i[:, None] * cons, params.a_min)
    for b, st in enumerate(states):
        st.a_hat = a_new[b]
        st.steps += 1
    nu = tr / (c0 + tr)
    return [(float(nu[b]), bool(capped[b])) for b in range(len(states))]


def learn(
    params: CoverageParams,
    st: RobotState,
    pos: FArray,
    phi: float,
    weight: FArray,
    nb_ahat: list[FArray | None],
) -> tuple[float, bool]:
    """``learn_swarm`` of one robot."""
    p = np.asarray(pos, dtype=np.float64)
    return learn_swarm(params, [st], p[None, :], [phi], [weight], [nb_ahat])[0]


def consensus_weights(params: CoverageParams, cell: Cell) -> FArray:
    """w_ij for every given neighbour: its shared edge length (EDGE_LENGTH) or 1
    (BINARY) for a Voronoi neighbour, 0 otherwise."""
    if params.weighting == Weighting.EDGE_LENGTH:
        return np.where(cell.voronoi, cell.edge_len, 0.0)
    return cell.voronoi.astype(np.float64)


def _step_flags(params: CoverageParams, sums: Sequence[CellSums], cells: Sequence[Cell],
                p: FArray, nbs: Sequence[FArray]) -> list[set[str]]:
    """Each robot's step flags (its sums' and its inputs'); the positions of
    all robots and neighbours tested against the environment at once."""
    pts = np.vstack([p, *nbs])
    covered = shapely.intersects_xy(_env(params).polygon, pts[:, 0], pts[:, 1])
    out: list[set[str]] = []
    at = p.shape[0]
    for b, (sm, cell, nb) in enumerate(zip(sums, cells, nbs, strict=True)):
        flags = set(sm.flags)
        if nb.shape[0] == 0:
            flags.add("no_neighbours")
        if cell.coincident:
            flags.add("neighbour_coincident")
        if not covered[b]:
            flags.add("outside_env")
        if not covered[at:at + nb.shape[0]].all():
            flags.add("neighbour_outside")
        at += nb.shape[0]
        out.append(flags)
    return out


def f_term(params: CoverageParams, sums: CellSums) -> FArray:
    """F = k G G^T / M (4.12) from the cell's sums with moments (0 when the
    cell has no mass)."""
    m = params.m
    mom = sums.moments
    if mom is None or sums.mass <= 0.0:
        return np.zeros((m, m))
    return params.k_gain * (mom.G @ mom.G.T) / sums.mass


def implicit_system(
    params: CoverageParams,
    st: RobotState,
    F: FArray,
    weight: FArray,
    nb_ahat: list[FArray | None],
) -> tuple[FArray, FArray]:
    """The continuous step's linear system (A, b), A a+ = b: backward Euler of
    the robot's own terms of (4.22) with F, the neighbours' a-hat explicit."""
    m = params.m
    dt = params.dt
    d = 0.0
    cons = np.zeros(m)
    for j, ah in enumerate(nb_ahat):
        if ah is not None and weight[j] > 0.0:
            d += weight[j]
            cons += weight[j] * ah
    A = (np.eye(m) * (1.0 + dt * params.zeta * d) + dt * F
         + params.gamma * dt * dt * st.Lambda)
    b = st.a_hat + params.gamma * dt * dt * st.lam + dt * params.zeta * cons
    return A, b


def step_swarm(
    params: CoverageParams,
    states: Sequence[RobotState],
    pos: npt.ArrayLike,
    phi: Sequence[float],
    nb_pos: Sequence[npt.ArrayLike],
    nb_ahat: Sequence[list[FArray | None] | None] | None = None,
) -> list[StepResult]:
    """``step`` for many robots at once (robot b: states[b], pos[b], phi[b],
    nb_pos[b], nb_ahat[b]; updates the states in place): cells, learning and
    sums each taken together."""
    p = np.asarray(pos, dtype=np.float64).reshape(-1, 2)
    nbs = [np.asarray(q, dtype=np.float64).reshape(-1, 2) for q in nb_pos]
    given = [None] * len(nbs) if nb_ahat is None else list(nb_ahat)
    ahs: list[list[FArray | None]] = [[None] * nb.shape[0] if g is None else list(g)
                                      for g, nb in zip(given, nbs, strict=True)]
    cells = voronoi_cells(params, p, nbs)
    weights = [consensus_weights(params, c) for c in cells]
    shapes = [c.shape for c in cells]
    if params.mode == Mode.CONTINUOUS:
        sums = cell_sums_swarm(params, shapes, p, [st.a_hat for st in states], with_moments=True)
        learn_data_swarm(params, states, basis(params, p), phi, p)
        systems = [implicit_system(params, st, f_term(params, sm), w, ah)
                   for st, sm, w, ah in zip(states, sums, weights, ahs, strict=True)]
        a_new = np.linalg.solve(np.stack([A for A, _ in systems]),
                                np.stack([b for _, b in systems])[:, :, None])[:, :, 0]
        decay = np.exp(-params.k_gain * params.dt)
        for b, (st, sm) in enumerate(zip(states, sums, strict=True)):
            st.a_hat = np.maximum(a_new[b], params.a_min)
            st.steps += 1
            sm.waypoint = sm.centroid + (p[b] - sm.centroid) * decay
        learned = [(0.0, False)] * len(states)
    else:
        learned = learn_swarm(params, states, p, phi, weights, ahs)
        sums = cell_sums_swarm(params, shapes, p, [st.a_hat for st in states])
    flags = _step_flags(params, sums, cells, p, nbs)
    return [StepResult(cell, sm, cell.area, nu, w, st.a_hat.copy(),
                       fl | ({"normalised"} if capped else set()))
            for cell, sm, w, st, fl, (nu, capped)
            in zip(cells, sums, weights, states, flags, learned, strict=True)]


def step_continuous(
    params: CoverageParams,
    st: RobotState,
    pos: npt.ArrayLike,
    phi: float,
    nb_pos: npt.ArrayLike,
    nb_ahat: list[FArray | None] | None = None,
) -> StepResult:
    """One step of the continuous mode (module docstring) for one robot
    (updates ``st`` in place).  ``StepResult.sums.centroid`` is C, the
    waypoint p+."""
    cont = params if params.mode == Mode.CONTINUOUS else replace(params, mode=Mode.CONTINUOUS)
    return step_swarm(cont, [st], np.asarray(pos, dtype=np.float64), [phi], [nb_pos],
                      [nb_ahat])[0]


def step(
    params: CoverageParams,
    st: RobotState,
    pos: npt.ArrayLike,
    phi: float,
    nb_pos: npt.ArrayLike,
    nb_ahat: list[FArray | None] | None = None,
) -> StepResult:
    """One Algorithm 1 step for one robot (updates ``st`` in place); the
    continuous mode's step (``step_continuous``) when ``params.mode`` says so."""
    return step_swarm(params, [st], np.asarray(pos, dtype=np.float64), [phi], [nb_pos],
                      [nb_ahat])[0]
