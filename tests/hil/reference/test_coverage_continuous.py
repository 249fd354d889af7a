"""The float reference's continuous mode against closed forms and independent
numerics: the cell grid rule, the cell moments, the F term (4.12) and the
implicit step's matrix."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy import integrate
from shapely.geometry import Polygon, box

from hil.problem.coverage_params import CoverageParams, Integration
from hil.reference import coverage as ref
from hil.reference.coverage_exact import thesis_4_8


def _params(**kw: object) -> CoverageParams:
    return replace(thesis_4_8(True).params, **kw)  # type: ignore[arg-type]


@pytest.mark.parametrize("n", [2, 7, 16])
def test_cell_grid_on_a_rectangle_is_the_midpoint_rule(n: int) -> None:
    """Every midpoint of a rectangle's own box is in it: n^2 points, the area
    exactly, and for a constant phi the centroid is the rectangle's centre."""
    p = _params(mu=np.array([[0.5, 0.5]]), sigma=np.array([500.0]), cell_grid=n)
    cell = box(0.1, 0.2, 0.7, 0.45)
    s = ref.cell_sums(p, cell, np.array([0.3, 0.3]), np.array([1.0]))
    k = 1.0 / (2 * np.pi * 500.0**2)
    assert s.grid_squares == n * n
    assert s.mass == pytest.approx(k * 0.6 * 0.25, rel=1e-9)
    assert s.centroid == pytest.approx([0.4, 0.325], abs=1e-7)  # phi varies by 1e-6
    assert s.pitch_used == 0.0


@pytest.mark.parametrize("n", [2, 5, 7, 16])
def test_cell_grid_counts_the_midpoints_on_a_diagonal_edge(n: int) -> None:
    """A right triangle spanning its box has the box's diagonal as an edge,
    through n of the midpoints: with the boundary included, n (n + 1) / 2
    points."""
    p = _params(cell_grid=n, integration=Integration.CENTRES)
    tri = Polygon([(0.1, 0.1), (0.9, 0.1), (0.9, 0.7)])
    q, f, dq = ref.cell_grid_points(p, tri)
    assert q.shape[0] == n * (n + 1) // 2
    assert np.all(f == 1.0)
    assert dq == pytest.approx(0.8 * 0.6 / n**2)


@pytest.mark.parametrize("n", [2, 5, 7, 16])
@pytest.mark.parametrize("corners", [
    [(0.1, 0.1), (0.9, 0.1), (0.9, 0.7)],  # spans its box, a diagonal edge
    [(0.2, 0.1), (0.8, 0.3), (0.5, 0.9)],  # no edge on the box's diagonal
    [(0.1, 0.2), (0.6, 0.15), (0.85, 0.5), (0.55, 0.8), (0.15, 0.6)],
])
def test_cell_grid_strips_weigh_the_row_chords(n: int, corners: list[tuple[float, float]]) -> None:
    """The strips rule's weights in a row add up to the row's chord over the
    rectangle width, so sum f dq is the midpoint rule in y of the chord
    length: the exact area for a triangle whose chord is linear in y between
    vertices, within the midpoint rule's error otherwise; and the weights move
    continuously with the cell (a 1e-9 m shift moves them by ~1e-9/w)."""
    p = _params(cell_grid=n)
    cell = Polygon(corners)
    q, f, dq = ref.cell_grid_points(p, cell)
    assert np.all((f > 0.0) & (f <= 1.0 + 1e-12))
    xmin, ymin, xmax, ymax = cell.bounds
    w = (xmax - xmin) / n
    ys = ymin + (np.arange(n) + 0.5) * (ymax - ymin) / n
    for y in ys:
        seg = [cx for cx in _chord(corners, y)]
        row = np.isclose(q[:, 1], y, rtol=0, atol=1e-12)
        assert f[row].sum() == pytest.approx((seg[1] - seg[0]) / w, rel=1e-9)
    area = f.sum() * dq
    hy = (ymax - ymin) / n
    # midpoint rule in y of a piecewise-linear chord: error <= (max kink) h^2
    assert area == pytest.approx(cell.area, abs=2.0 * hy * hy)
    if len(corners) == 3 and corners[1][1] == corners[0][1]:
        assert area == pytest.approx(cell.area, rel=1e-12)
    # continuity: move one corner by 1e-9 m (the box with it)
    moved = [(x + 1e-9, y + 1e-9) if k == 1 else (x, y) for k, (x, y) in enumerate(corners)]
    assert np.abs(_dense(p, moved) - _dense(p, corners)).max() < 1e-6


def _dense(p: CoverageParams, corners: list[tuple[float, float]]) -> np.ndarray:
    """The strips weights as an n x n array (row, column of the box grid)."""
    cell = Polygon(corners)
    q, f, _ = ref.cell_grid_points(p, cell)
    xmin, ymin, xmax, ymax = cell.bounds
    n = p.cell_grid
    out = np.zeros((n, n))
    cols = np.rint((q[:, 0] - xmin) / ((xmax - xmin) / n) - 0.5).astype(int)
    rows = np.rint((q[:, 1] - ymin) / ((ymax - ymin) / n) - 0.5).astype(int)
    out[rows, cols] = f
    return out


def _chord(corners: list[tuple[float, float]], y: float) -> tuple[float, float]:
    """Where the line at height y enters and leaves the convex polygon, from
    its edges (the closed form the test checks shapely's result against)."""
    xs = []
    for (x0, y0), (x1, y1) in zip(corners, corners[1:] + corners[:1], strict=True):
        if y0 != y1 and min(y0, y1) <= y <= max(y0, y1):
            xs.append(x0 + (y - y0) * (x1 - x0) / (y1 - y0))
    return min(xs), max(xs)


def test_moments_converge_to_the_integrals() -> None:
    """k_mass_j and G_j on the 16 x 16 grid of a rectangle against scipy's
    quadrature of K_j and K_j (q - p) (midpoint rule: error O(h^2))."""
    p = _params(cell_grid=16)
    cell = box(0.05, 0.1, 0.55, 0.7)
    pos = np.array([0.3, 0.35])
    s = ref.cell_sums(p, cell, pos, np.full(9, 1.0), with_moments=True)
    assert s.moments is not None
    for j in (0, 1, 4):
        def k(y: float, x: float, j: int = j) -> float:
            return float(ref.basis(p, np.array([[x, y]]))[0, j])

        mass = integrate.dblquad(k, 0.05, 0.55, 0.1, 0.7, epsabs=1e-10)[0]
        gx = integrate.dblquad(lambda y, x: k(y, x) * (x - pos[0]), 0.05, 0.55, 0.1, 0.7,
                               epsabs=1e-10)[0]
        gy = integrate.dblquad(lambda y, x: k(y, x) * (y - pos[1]), 0.05, 0.55, 0.1, 0.7,
                               epsabs=1e-10)[0]
        # h = 0.031, 0.038 m against sigma = 0.18 m: measured 9.8e-4 relative
        # on the mass, 1.0e-4 of the mass on G; bounds 10x
        assert s.moments.k_mass[j] == pytest.approx(mass, rel=1e-2)
        assert s.moments.G[j] == pytest.approx([gx, gy], abs=1e-3 * mass)


def test_f_term_is_symmetric_psd_and_pulls_along_the_centroid_error() -> None:
    """F = k G G^T / M: symmetric, positive semi-definite of rank <= 2, and,
    since G^T a = sum phi_hat (q - p) dq = M (C - p), F a = k G (C - p)."""
    setup = thesis_4_8(True)
    p = setup.params
    rng = np.random.default_rng(3)
    for i in range(6):
        pos = setup.start[i]
        others = np.delete(setup.start, i, axis=0)
        cell = ref.voronoi_cell(p, pos, others)
        a_hat = rng.uniform(0.1, 100.0, size=9)
        s = ref.cell_sums(p, cell.polygon, pos, a_hat, with_moments=True)
        assert s.moments is not None
        F = ref.f_term(p, s)
        assert np.allclose(F, F.T)
        ev = np.linalg.eigvalsh(F)
        assert ev.min() >= -1e-12 * max(ev.max(), 1.0)
        assert int(np.sum(ev > 1e-12 * ev.max())) <= 2
        assert F @ a_hat == pytest.approx(p.k_gain * s.moments.G @ (s.centroid - pos), rel=1e-9)


def test_implicit_matrix_is_bounded_below() -> None:
    """A = I (1 + dt zeta d) + dt F + gamma dt^2 Lambda >= (1 + dt zeta d) I."""
    setup = thesis_4_8(True)
    p = setup.params
    rng = np.random.default_rng(4)
    st = ref.RobotState.initial(p)
    for _ in range(30):
        q = rng.uniform(0, 1, size=2)
        k = ref.basis(p, q)[0]
        ref.learn_data(p, st, k, float(k @ setup.a_true), q)
    g = rng.normal(size=(9, 2))
    F = g @ g.T
    weight = rng.uniform(0.0, 0.3, size=5)
    A, b = ref.implicit_system(p, st, F, weight, [rng.uniform(0, 100, 9) for _ in range(5)])
    floor = 1.0 + p.dt * p.zeta * weight.sum()
    assert np.linalg.eigvalsh(A).min() >= floor * (1 - 1e-12)
    assert b.shape == (9,)


def test_step_waypoint_is_the_exact_flow_towards_the_centroid() -> None:
    """p+ = C + (p - C) exp(-k dt): the solution of p' = k (C - p) at t = dt."""
    setup = thesis_4_8(True)
    p = setup.params
    st = ref.RobotState.initial(p)
    pos = setup.start[0]
    res = ref.step(p, st, pos, 1.0, np.delete(setup.start, 0, axis=0))
    c = res.sums.centroid
    sol = integrate.solve_ivp(lambda t, y: p.k_gain * (c - y), (0.0, p.dt), pos, rtol=1e-12,
                              atol=1e-14)
    assert res.waypoint == pytest.approx(sol.y[:, -1], abs=1e-12)
    assert st.steps == 1
