"""Algorithm 1's float64 reference as it was first written: shapely clips the
Voronoi cell half-plane by half-plane, tests every lattice point for
membership and intersects every strip's centre line with the cell.

Kept verbatim as the cross-check of the vectorised reference
(hil/reference/coverage.py, tests/hil/reference/test_coverage_fast.py) and
for tools/bench_reference.py; nothing else imports it.  What the two share
unchanged (the basis, the data weight omega, the consensus weights, the
continuous step's linear system and F term, the result types) it imports
from there.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import shapely
from shapely.geometry import LineString, Point, Polygon
from shapely.ops import nearest_points

from hil.problem.coverage_params import (
    EDGE_EPS_M,
    GRID_MAX,
    LS_EPS,
    CoverageParams,
    DataWeight,
    Integration,
    Law,
    Mode,
)
from hil.reference.coverage import (
    Cell,
    CellMoments,
    CellSums,
    FArray,
    RobotState,
    StepResult,
    basis,
    consensus_weights,
    data_omega,
    f_term,
    implicit_system,
    phi_hat,
)
from hil.reference.coverage_sums import CELL_GRID_EDGE_TOL_M


def _halfplane(p: FArray, other: FArray, reach: float) -> Polygon:
    """The half-plane of points at least as close to p as to other, as a large
    quadrilateral (reach is larger than any distance in the problem)."""
    mid = 0.5 * (p + other)
    d = other - p
    n = d / np.hypot(d[0], d[1])
    t = np.array([-n[1], n[0]])
    return Polygon(
        [mid + reach * t, mid - reach * t, mid - reach * t - reach * n, mid + reach * t - reach * n]
    )


def voronoi_cell(params: CoverageParams, pos: FArray, nb_pos: FArray) -> Cell:
    """V_i: the environment clipped by the bisector half-plane of every neighbour;
    a neighbour at the robot's own position is ignored."""
    env = Polygon(params.env)
    nb = np.asarray(nb_pos, dtype=np.float64).reshape(-1, 2)
    span = float(np.ptp(params.env, axis=0).max())
    far = float(np.abs(np.vstack([params.env, nb, pos[None, :]])).max())
    reach = 10.0 * (span + far + 1.0)
    cell = env
    coincident = False
    for j in range(nb.shape[0]):
        if np.array_equal(nb[j], pos):
            coincident = True
            continue
        cell = cell.intersection(_halfplane(pos, nb[j], reach))
    if not isinstance(cell, Polygon):
        cell = Polygon()
    edge = np.zeros(nb.shape[0])
    if not cell.is_empty:
        ring = np.asarray(cell.exterior.coords)
        a, b = ring[:-1], ring[1:]
        mids = 0.5 * (a + b)
        lens = np.hypot(*(b - a).T)
        for j in range(nb.shape[0]):
            if np.array_equal(nb[j], pos):
                continue
            d = nb[j] - pos
            dist = np.hypot(d[0], d[1])
            # distance of each edge midpoint from the bisector of p and nb[j]
            off = np.abs((mids - 0.5 * (pos + nb[j])) @ (d / dist))
            on = off < 1e-7 * max(1.0, dist)
            edge[j] = lens[on].sum()
    return Cell(polygon=cell, voronoi=edge > EDGE_EPS_M, edge_len=edge, coincident=coincident)


def _lattice_range(corner: float, h: float, lo: float, hi: float) -> tuple[int, int]:
    """Indices k with corner + (k + 1/2) h in [lo, hi]."""
    return int(np.ceil((lo - corner) / h - 0.5)), int(np.floor((hi - corner) / h - 0.5))


def _square(corner: float, h: float, x: float) -> int:
    """Index of the lattice square [corner + k h, corner + (k + 1) h) holding x."""
    return int(np.floor((x - corner) / h))


def _weighted_squares(
    params: CoverageParams, cell: Polygon, h: float, rlo: int, rhi: int
) -> tuple[FArray, FArray]:
    """Centres q (n x 2) of the lattice squares counted in the cell, and their
    weights (1 for whole squares, the covered fraction for strip ends)."""
    x0, y0 = params.env.min(axis=0)
    xmin, ymin, xmax, ymax = cell.bounds
    ys = y0 + (np.arange(rlo, rhi + 1) + 0.5) * h
    if params.integration == Integration.CENTRES:
        klo, khi = _lattice_range(x0, h, xmin, xmax)
        xs = x0 + (np.arange(klo, khi + 1) + 0.5) * h
        gx, gy = np.meshgrid(xs, ys)
        inside = shapely.intersects_xy(cell, gx.ravel(), gy.ravel())
        q = np.column_stack([gx.ravel()[inside], gy.ravel()[inside]])
        return q, np.ones(q.shape[0])
    # Strips: the cell's extent along each strip's centre line (clamped into
    # the cell's y-extent), weighted by the fraction of the strip's height
    # inside that extent.
    fy = np.clip(np.minimum(ys + 0.5 * h, ymax) - np.maximum(ys - 0.5 * h, ymin), 0.0, h) / h
    yline = np.clip(ys, ymin, ymax)
    lines = [LineString([(xmin - 1.0, y), (xmax + 1.0, y)]) for y in yline]
    spans = shapely.intersection(cell, lines)
    qs: list[FArray] = []
    ws: list[FArray] = []
    for y, frac_y, seg in zip(ys, fy, spans, strict=True):
        if frac_y <= 0.0 or seg.is_empty or seg.length <= 0.0:
            continue
        sx = np.asarray(seg.bounds)[[0, 2]]
        xl, xr = float(sx[0]), float(sx[1])
        ks = np.arange(_square(x0, h, xl), _square(x0, h, xr) + 1)
        left = x0 + ks * h
        f = np.clip(np.minimum(xr, left + h) - np.maximum(xl, left), 0.0, h) / h
        keep = f > 0.0
        qs.append(np.column_stack([left[keep] + 0.5 * h, np.full(int(keep.sum()), y)]))
        ws.append(f[keep] * frac_y)
    if not qs:
        return np.zeros((0, 2)), np.zeros(0)
    return np.vstack(qs), np.concatenate(ws)


def cell_grid_points(params: CoverageParams, cell: Polygon) -> tuple[FArray, FArray, float]:
    """The cell grid rule (``params.cell_grid = n``) on the n x n grid of the
    cell's bounding box, midpoints ``min + (k + 1/2) (max - min) / n``: the
    midpoints that count, their weights and the area element ``bbox area /
    n^2``.  By ``params.integration``: the centres rule takes the midpoints
    that lie in the cell (boundary included) with weight 1; the strips rule
    every rectangle that the row's centre line meets inside the cell, with
    the fraction of its width covered (shapely's intersection of the line
    with the cell)."""
    n = params.cell_grid
    xmin, ymin, xmax, ymax = cell.bounds
    w = (xmax - xmin) / n
    xs = xmin + (np.arange(n) + 0.5) * w
    ys = ymin + (np.arange(n) + 0.5) * (ymax - ymin) / n
    dq = (xmax - xmin) * (ymax - ymin) / (n * n)
    if params.integration == Integration.CENTRES:
        gx, gy = np.meshgrid(xs, ys)
        inside = shapely.dwithin(cell, shapely.points(gx.ravel(), gy.ravel()),
                                 CELL_GRID_EDGE_TOL_M)
        q = np.column_stack([gx.ravel()[inside], gy.ravel()[inside]])
        return q, np.ones(q.shape[0]), dq
    qs: list[tuple[float, float]] = []
    fs: list[float] = []
    if w <= 0.0:
        return np.zeros((0, 2)), np.zeros(0), dq
    for y in ys:
        seg = cell.intersection(LineString([(xmin - 1.0, y), (xmax + 1.0, y)]))
        if seg.is_empty:
            continue
        xl, _, xr, _ = seg.bounds
        f = (np.clip(xr, xs - w / 2, xs + w / 2) - np.clip(xl, xs - w / 2, xs + w / 2)) / w
        for k in np.flatnonzero(f > 0.0):
            qs.append((float(xs[k]), float(y)))
            fs.append(float(f[k]))
    return np.array(qs, dtype=np.float64).reshape(-1, 2), np.array(fs, dtype=np.float64), dq


def _moments(params: CoverageParams, q: FArray, f: FArray, dq: float, pos: FArray) -> CellMoments:
    k = basis(params, q) * f[:, None]
    return CellMoments(k.sum(axis=0) * dq, (k[:, :, None] * (q - pos)[:, None, :]).sum(axis=0) * dq)


def _grid_cell_sums(
    params: CoverageParams, cell: Polygon, pos: FArray, a_hat: FArray, with_moments: bool
) -> CellSums:
    """cell_sums by the cell grid rule (the cell not empty)."""
    q, f, dq = cell_grid_points(params, cell)
    n = int(q.shape[0])
    w = phi_hat(params, a_hat, q) * f if n else np.zeros(0)
    total = float(w.sum())
    zero = CellMoments.zeros(params.m) if with_moments else None
    if n == 0 or total <= 0.0 or dq <= 0.0:
        c = np.asarray(cell.centroid.coords[0])
        return CellSums(0.0, c, c, n, 0.0, {"zero_mass"}, zero)
    c = (q * w[:, None]).sum(axis=0) / total
    mom = _moments(params, q, f, dq, pos) if with_moments else None
    return CellSums(total * dq, c, c, n, 0.0, set(), mom)


def cell_sums(
    params: CoverageParams, cell: Polygon, pos: FArray, a_hat: FArray, with_moments: bool = False
) -> CellSums:
    """Mass and centroid of the cell summed over lattice squares.

    The lattice is anchored at the environment's lower-left bounding corner
    with pitch h; which squares count, and with what weight, is
    ``params.integration``.  A cell spanning more than GRID_MAX columns or rows
    is summed at 2h, 4h, ... (as the firmware does).  With
    ``params.cell_grid > 0`` the cell grid rule instead (``cell_grid_points``).
    ``with_moments`` adds the basis moments (``CellMoments``)."""
    env = Polygon(params.env)
    flags: set[str] = set()
    h = params.pitch
    if cell.is_empty:
        wp = np.asarray(nearest_points(env, Point(pos))[0].coords[0])
        return CellSums(0.0, wp, wp, 0, 0.0 if params.cell_grid else h, {"empty_cell"},
                        CellMoments.zeros(params.m) if with_moments else None)
    if params.cell_grid:
        return _grid_cell_sums(params, cell, pos, a_hat, with_moments)
    x0, y0 = params.env.min(axis=0)
    xmin, ymin, xmax, ymax = cell.bounds
    while True:
        ncols = _square(x0, h, xmax) - _square(x0, h, xmin) + 1
        if params.integration == Integration.STRIPS:
            rlo, rhi = _square(y0, h, ymin), _square(y0, h, ymax)
        else:
            rlo, rhi = _lattice_range(y0, h, ymin, ymax)
        if ncols <= GRID_MAX and rhi - rlo + 1 <= GRID_MAX:
            break
        h *= 2.0
        flags.add("grid_coarsened")
    q, f = _weighted_squares(params, cell, h, rlo, rhi)
    n = int(q.shape[0])
    w = phi_hat(params, a_hat, q) * f if n else np.zeros(0)
    total = float(w.sum())
    if n == 0 or total <= 0.0:
        c = np.asarray(cell.centroid.coords[0])
        flags.add("zero_mass")
        return CellSums(0.0, c, c, n, h, flags,
                        CellMoments.zeros(params.m) if with_moments else None)
    c = (q * w[:, None]).sum(axis=0) / total
    return CellSums(total * h * h, c, c, n, h, flags,
                    _moments(params, q, f, h * h, pos) if with_moments else None)


def learn_data(params: CoverageParams, st: RobotState, k: FArray, phi: float,
               pos: FArray) -> float:
    """The data part of a step (in place): forgetting, then this sample (basis
    k at the robot's position pos, measurement phi) into Lambda, lambda by the
    data weighting; returns omega, the sample's weight.  Does not count the
    step."""
    in_window = st.steps < (1 << params.forget_shift)
    omega = data_omega(params, st, pos)
    st.prev_pos = np.asarray(pos, dtype=np.float64).copy()
    if params.data_weight == DataWeight.EXPONENTIAL or (
        params.data_weight == DataWeight.UNIFORM_FORGET and not in_window
    ):
        beta = 1.0 - 2.0 ** (-params.forget_shift)
        st.Lambda *= beta
        st.lam *= beta
    st.Lambda += omega * np.outer(k, k)
    st.lam += omega * k * phi
    return omega


def learn(
    params: CoverageParams,
    st: RobotState,
    pos: FArray,
    phi: float,
    weight: FArray,
    nb_ahat: list[FArray | None],
) -> tuple[float, bool]:
    """The a-hat update (in place); returns (nu, capped): nu = alpha tr(Lambda)
    / gamma = tr / (c0 + tr), and whether the consensus gain was capped."""
    k = basis(params, pos)[0]
    omega = learn_data(params, st, k, phi, pos)
    cons = np.zeros(params.m)
    wsum = 0.0
    for j, ah in enumerate(nb_ahat):
        if ah is not None and weight[j] > 0.0:
            cons += weight[j] * (ah - st.a_hat)
            wsum += weight[j]
    c = 1.0 / (2.0 * np.pi * params.sigma**2)
    c0 = float(np.max(c) ** 2) / 1024.0
    r = phi - float(k @ st.a_hat)  # this sample's prediction error
    tr = float(np.trace(st.Lambda))
    resid = st.lam - st.Lambda @ st.a_hat
    if params.law == Law.LEAST_SQUARES:
        lam_t = st.Lambda + 0.5 * omega * np.outer(k, k)
        p_inv = lam_t + LS_EPS * np.diag(c**2)
        learn_term = params.gamma * np.linalg.solve(p_inv, resid + 0.5 * omega * k * r)
    else:
        if params.law == Law.INSTANT:
            tr, resid = 0.0, np.zeros(params.m)
        if params.law in (Law.GRADIENT, Law.INSTANT):
            tr += omega * float(k @ k)
            resid = resid + omega * k * r
        learn_term = params.gamma / (c0 + tr) * resid
    capped = params.zeta * wsum > 0.5
    zeta_i = 0.5 / wsum if capped else params.zeta
    pre = st.a_hat + learn_term + zeta_i * cons
    st.a_hat = np.maximum(pre, params.a_min)
    st.steps += 1
    return tr / (c0 + tr), capped


def _step_flags(
    params: CoverageParams, sums: CellSums, cell: Cell, p: FArray, nb: FArray
) -> set[str]:
    flags = set(sums.flags)
    env = Polygon(params.env)
    if nb.shape[0] == 0:
        flags.add("no_neighbours")
    if cell.coincident:
        flags.add("neighbour_coincident")
    if not env.covers(Point(p)):
        flags.add("outside_env")
    if any(not env.covers(Point(q)) for q in nb):
        flags.add("neighbour_outside")
    return flags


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
    p = np.asarray(pos, dtype=np.float64)
    nb = np.asarray(nb_pos, dtype=np.float64).reshape(-1, 2)
    ahs: list[FArray | None] = [None] * nb.shape[0] if nb_ahat is None else list(nb_ahat)
    cell = voronoi_cell(params, p, nb)
    weight = consensus_weights(params, cell)
    sums = cell_sums(params, cell.polygon, p, st.a_hat, with_moments=True)
    F = f_term(params, sums)
    learn_data(params, st, basis(params, p)[0], phi, p)
    A, b = implicit_system(params, st, F, weight, ahs)
    st.a_hat = np.maximum(np.linalg.solve(A, b), params.a_min)
    st.steps += 1
    sums.waypoint = sums.centroid + (p - sums.centroid) * np.exp(-params.k_gain * params.dt)
    return StepResult(
        cell=cell,
        sums=sums,
        area=float(cell.polygon.area),
        nu=0.0,
        weight=weight,
        a_hat=st.a_hat.copy(),
        flags=_step_flags(params, sums, cell, p, nb),
    )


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
    if params.mode == Mode.CONTINUOUS:
        return step_continuous(params, st, pos, phi, nb_pos, nb_ahat)
    p = np.asarray(pos, dtype=np.float64)
    nb = np.asarray(nb_pos, dtype=np.float64).reshape(-1, 2)
    ahs: list[FArray | None] = [None] * nb.shape[0] if nb_ahat is None else list(nb_ahat)
    cell = voronoi_cell(params, p, nb)
    weight = consensus_weights(params, cell)
    nu, capped = learn(params, st, p, phi, weight, ahs)
    sums = cell_sums(params, cell.polygon, p, st.a_hat)
    flags = _step_flags(params, sums, cell, p, nb)
    if capped:
        flags.add("normalised")
    return StepResult(
        cell=cell,
        sums=sums,
        area=float(cell.polygon.area),
        nu=nu,
        weight=weight,
        a_hat=st.a_hat.copy(),
        flags=flags,
    )
