"""The float64 reference of Algorithm 1 against closed forms and independent
numerics (scipy quadrature, the partition property of Voronoi cells)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import integrate
from shapely.geometry import Point, Polygon

from hil.problem.coverage_params import CoverageParams, Integration, Weighting, grid_basis, square
from hil.reference import coverage as ref

SIDE = 2.44


def sim16(**kw: object) -> CoverageParams:
    mu, sig = grid_basis(SIDE, 3, 0.37)
    base = CoverageParams(env=square(SIDE), mu=mu, sigma=sig, gamma=0.05, zeta=0.1, a_min=1.0,
                          pitch=0.02)
    return CoverageParams(**{**base.__dict__, **kw})  # type: ignore[arg-type]


def test_strip_rule_for_constant_phi_on_a_rectangle() -> None:
    """Area exact; centroid within h^2 / (4 W): partial end squares carry their
    covered fraction but sit at their centres."""
    h = 0.0173
    p = sim16(mu=np.array([[1.22, 1.22]]), sigma=np.array([500.0]), pitch=h)
    c = ref.cell_sums(p, Polygon(p.env), np.array([1.0, 1.0]), np.array([1.0]))
    assert c.centroid == pytest.approx([SIDE / 2, SIDE / 2], abs=h * h / (4 * SIDE))
    k = 1.0 / (2 * np.pi * 500.0**2)
    assert c.mass == pytest.approx(k * SIDE * SIDE, rel=1e-5)


@pytest.mark.parametrize("rule", list(Integration))
def test_grid_sums_converge_to_the_integral_over_a_triangle(rule: Integration) -> None:
    p = sim16(integration=rule)
    a = np.array([1, 1, 200, 1, 1, 1, 200, 1, 1], dtype=float)
    tri = Polygon([(0.3, 0.2), (2.2, 0.6), (0.9, 2.1)])
    (x0, y0), (x1, y1), (x2, y2) = list(tri.exterior.coords)[:3]

    def phi(y: float, x: float) -> float:
        return float(ref.phi_hat(p, a, np.array([[x, y]]))[0])

    # exact integrals by quadrature over the triangle, split at x = x2
    def region(f: object) -> float:
        def lo(x: float) -> float:
            return y0 + (y1 - y0) * (x - x0) / (x1 - x0)

        def hi(x: float) -> float:
            return y0 + (y2 - y0) * (x - x0) / (x2 - x0) if x <= x2 else \
                y2 + (y1 - y2) * (x - x2) / (x1 - x2)

        val, _ = integrate.dblquad(f, x0, x1, lo, hi, epsabs=1e-10, epsrel=1e-10)  # type: ignore[arg-type]
        return float(val)

    m = region(phi)
    cx = region(lambda y, x: x * phi(y, x)) / m
    cy = region(lambda y, x: y * phi(y, x)) / m
    errs = []
    for h in (0.04, 0.02, 0.01):
        q = CoverageParams(**{**p.__dict__, "pitch": h})
        s = ref.cell_sums(q, tri, np.array([1.0, 1.0]), a)
        errs.append(float(np.hypot(s.centroid[0] - cx, s.centroid[1] - cy)))
        assert s.mass == pytest.approx(m, rel=0.05)
    assert errs[-1] < 1e-3  # 1 mm at the finest pitch
    assert errs[-1] < errs[0]


def test_cells_partition_the_environment() -> None:
    rng = np.random.default_rng(3)
    p = sim16()
    pts = rng.uniform(0.05, 2.39, size=(25, 2))
    total = 0.0
    for i in range(25):
        cell = ref.voronoi_cell(p, pts[i], np.delete(pts, i, axis=0)).polygon
        assert cell.covers(Point(pts[i]))
        total += cell.area
        # every vertex is no nearer to another robot than to robot i (within rounding)
        for v in np.asarray(cell.exterior.coords):
            d = np.hypot(*(pts - v).T)
            assert d[i] <= d.min() + 1e-9
    assert total == pytest.approx(SIDE * SIDE, rel=1e-9)


def test_shared_edge_is_the_edge_length_weight() -> None:
    p = sim16(weighting=Weighting.EDGE_LENGTH, gamma=0.0, zeta=0.1)
    st = ref.RobotState.initial(p)
    res = ref.step(p, st, [0.61, 1.22], 1.0, [[1.83, 1.22]], [np.full(9, 3.0)])
    assert res.weight[0] == pytest.approx(SIDE)
    # consensus only (gamma = 0): a moves toward the neighbour by nu zeta w (a_j - a)
    nu = 1.0 / max(1.0, 0.1 * SIDE)
    assert res.a_hat == pytest.approx(1.0 + nu * 0.1 * SIDE * (3.0 - 1.0))


def test_learning_fits_the_measurement_where_the_robot_stands() -> None:
    p = sim16(zeta=0.0)
    st = ref.RobotState.initial(p)
    q = np.array([0.5, 1.9])
    a = np.array([1, 1, 200, 1, 1, 1, 200, 1, 1], dtype=float)
    phi = float(ref.phi_hat(p, a, q)[0])
    for _ in range(200):
        ref.step(p, st, q, phi, np.zeros((0, 2)))
    assert float(ref.phi_hat(p, st.a_hat, q)[0]) == pytest.approx(phi, rel=1e-3)


def test_binary_consensus_halves_disagreement_geometrically() -> None:
    """Two robots, gamma = 0, 0-1 weights: d' = (1 - 2 zeta) d per step."""
    p = sim16(gamma=0.0, zeta=0.2)
    a1, a2 = np.full(9, 5.0), np.full(9, 1.0)
    s1, s2 = ref.RobotState.initial(p), ref.RobotState.initial(p)
    s1.a_hat, s2.a_hat = a1.copy(), a2.copy()
    for _ in range(5):
        x1, x2 = s1.a_hat.copy(), s2.a_hat.copy()
        ref.step(p, s1, [0.61, 1.22], 1.0, [[1.83, 1.22]], [x2])
        ref.step(p, s2, [1.83, 1.22], 1.0, [[0.61, 1.22]], [x1])
    assert s1.a_hat - s2.a_hat == pytest.approx((1 - 2 * 0.2) ** 5 * 4.0)
