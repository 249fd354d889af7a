"""Tests of the float64 Algorithm 2 reference (hil.reference.camera*).

Model, geometry and cost against closed forms; the analytic gradient of
Theorems 6.1/6.3 against central finite differences of H; the thesis typos;
SI versus prior units; the neighbour rule; the step rule.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.special import erf
from shapely.geometry import LineString, MultiPoint, Point, Polygon

from hil.reference.camera import (
    Camera,
    CircularFov,
    Discretisation,
    Environment,
    GainState,
    Importance,
    RectangularFov,
    StepRule,
    adapt_gain,
    cost_exact,
    cost_grid,
    fov_neighbours,
    fov_polygon,
    gradient,
    gradient_terms,
    pointwise_g,
    update,
)
from hil.reference.camera_fov import boundary_samples, fov_contains, interior_cells, rotation
from hil.reference.camera_model import FloatArray
from hil.reference.camera_scenarios import QUAD3_POLYGON, QUAD10_POLYGON, thesis_camera

SI_CIRC = thesis_camera()
SI_RECT = Camera(a=1e-6, b=1e-2, w=1e-6, fov=RectangularFov(math.radians(35), math.radians(25)))
CIRC = SI_CIRC.scaled()
RECT = SI_RECT.scaled()

ENVS: dict[str, Environment] = {
    "convex": Environment([list(map(list, QUAD3_POLYGON))]),
    "nonconvex": Environment([list(map(list, QUAD10_POLYGON))]),
    "disconnected": Environment(
        [
            [[-1.5, -1.0], [0.2, -1.0], [0.2, 0.0], [-0.5, 0.0], [-0.5, 1.0], [-1.5, 1.0]],
            [[0.5, -0.8], [1.6, -0.5], [1.3, 1.0], [0.6, 0.6]],
        ]
    ),
}
PHI_CONST = Importance(constant=1.0)
PHI_GAUSS = Importance(
    constant=0.3, centers=((0.3, 0.2), (-0.8, -0.4)), sigma=(0.5, 0.3), weights=(2.0, 0.5)
)
# Fine discretisation of the analytic gradient for the FD comparisons.
FINE = Discretisation(dq=0.002, pitch=0.004)


# --------------------------------------------------------------------------
# helpers


def _cosine(a: FloatArray, b: FloatArray) -> float:
    return float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))


def _rel_mag(a: FloatArray, b: FloatArray) -> float:
    return float(abs(np.linalg.norm(a) / np.linalg.norm(b) - 1.0))


def _segments(coords: FloatArray) -> list[tuple[FloatArray, FloatArray]]:
    return [(coords[k], coords[k + 1]) for k in range(len(coords) - 1)]


def _env_segments(env: Environment) -> list[tuple[FloatArray, FloatArray]]:
    out: list[tuple[FloatArray, FloatArray]] = []
    for v in env.polygons:
        out += _segments(np.vstack([v, v[:1]]))
    return out


def _is_generic(states: FloatArray, env: Environment, camera: Camera, margin: float) -> bool:
    """Reject configurations where H is not smooth within ``margin`` of the
    states: a field-of-view boundary tangent to an edge of Q or to another
    field of view, a rectangle edge running along (or crossing at a shallow
    angle) an edge of Q or of another rectangle; also a vertex of Q or a
    rectangle corner near another boundary, and robots that barely see Q."""
    polys = [fov_polygon(p, camera, 512) for p in states]
    qsegs = _env_segments(env)
    qverts = MultiPoint(np.vstack(env.polygons))
    qbound = env.geometry.boundary
    circ = isinstance(camera.fov, CircularFov)
    for i, p in enumerate(states):
        if env.geometry.intersection(polys[i]).area < 0.05:
            return False
        if polys[i].boundary.distance(qverts) < margin:
            return False
        if circ:
            r = p[2] * math.tan(camera.fov.theta)  # type: ignore[union-attr]
            for a, b in qsegs:
                if abs(LineString([a, b]).distance(Point(p[:2])) - r) < margin:
                    return False
            for j, pj in enumerate(states):
                if j == i:
                    continue
                rj = pj[2] * math.tan(camera.fov.theta)  # type: ignore[union-attr]
                d = float(np.linalg.norm(p[:2] - pj[:2]))
                if abs(d - (r + rj)) < margin or abs(d - abs(r - rj)) < margin:
                    return False
            continue
        corners = np.asarray(polys[i].exterior.coords)
        if qbound.distance(MultiPoint(corners[:-1])) < margin:
            return False
        others: list[tuple[FloatArray, FloatArray]] = []
        for j, poly in enumerate(polys):
            if j == i:
                continue
            others += _segments(np.asarray(poly.exterior.coords))
            if poly.boundary.distance(MultiPoint(corners[:-1])) < margin:
                return False
        for p0, p1 in _segments(corners):
            for q0, q1 in qsegs + others:
                if LineString([p0, p1]).distance(LineString([q0, q1])) > margin:
                    continue
                u, v = p1 - p0, q1 - q0
                sin = abs(u[0] * v[1] - u[1] * v[0]) / (np.linalg.norm(u) * np.linalg.norm(v))
                if sin < math.sin(math.radians(10.0)):
                    return False
    return True


def _random_config(
    rng: np.random.Generator, env: Environment, camera: Camera, n: int, margin: float
) -> FloatArray:
    x0, y0, x1, y1 = env.bounds
    for _ in range(1000):
        xy = rng.uniform([x0, y0], [x1, y1], size=(n, 2))
        z = rng.uniform(0.6, 1.5, size=(n, 1))
        cols = [xy, z]
        if camera.state_dim == 4:
            cols.append(rng.uniform(-math.pi, math.pi, size=(n, 1)))
        states = np.hstack(cols)
        if _is_generic(states, env, camera, margin):
            return states
    raise AssertionError("no generic configuration found")


def _fd(
    cost: Callable[[FloatArray, FloatArray, FloatArray], float],
    states: FloatArray,
    i: int,
    step: float,
) -> FloatArray:
    """Central differences of H in each component of robot i's state."""
    out = np.zeros(states.shape[1])
    for k in range(states.shape[1]):
        sp = states.copy()
        sm = states.copy()
        sp[i, k] += step
        sm[i, k] -= step
        out[k] = (cost(sp, sm, sp) - cost(sp, sm, sm)) / (2.0 * step)
    return out


def _local_region(
    camera: Camera, state: FloatArray, step: float
) -> tuple[float, float, float, float]:
    """Bounding box of every field of view of ``state`` perturbed by
    ``+-step`` in one component, with 5 cm to spare."""
    polys = [fov_polygon(state, camera, 64)]
    for k in range(state.size):
        for sgn in (-1.0, 1.0):
            q = state.copy()
            q[k] += sgn * step
            polys.append(fov_polygon(q, camera, 64))
    u = polys[0]
    for poly in polys[1:]:
        u = u.union(poly)
    b = u.buffer(0.05).bounds
    return (float(b[0]), float(b[1]), float(b[2]), float(b[3]))


def _check_fd(
    camera: Camera, env: Environment, phi: Importance, states: FloatArray, i: int, fd: FloatArray
) -> tuple[float, float]:
    grad = gradient(states[i], np.delete(states, i, axis=0), env, camera, phi, FINE)
    return 1.0 - _cosine(grad, fd), _rel_mag(grad, fd)


# --------------------------------------------------------------------------
# model and geometry


def test_area_per_pixel_and_mixing_follow_6_3_and_6_5() -> None:
    cam = Camera(a=2e-6, b=0.01, w=3e-6, fov=CircularFov(0.5))
    assert float(cam.area_per_pixel(1.01)) == pytest.approx(2e-6 * 1.0)
    # Two cameras at z = 1.01 over the same point, plus the prior.
    x = np.array([0.0])
    g = pointwise_g(np.array([[0.0, 0.0, 1.01], [0.1, 0.0, 1.01]]), cam, x, x)
    assert float(g[0]) == pytest.approx(1.0 / (2.0 / 2e-6 + 1.0 / 3e-6))


def test_rectangular_fov_membership_and_yaw_convention() -> None:
    cam = Camera(a=1e-6, b=0.0, w=1e-6, fov=RectangularFov(math.atan(0.5), math.atan(0.2)))
    # z = 2: half sizes 1.0 along the first axis, 0.4 along the second.
    # psi = pi/2 turns the first axis to North.
    p = np.array([[1.0, 2.0, 2.0, math.pi / 2]])
    pts = np.array([[1.0, 2.95], [1.0, 1.05], [1.35, 2.0], [1.45, 2.0], [1.95, 2.0]])
    inside = fov_contains(p, cam, pts[:, 0], pts[:, 1])[0]
    assert inside.tolist() == [True, True, True, False, False]
    assert rotation(0.3).T @ np.array([1.0, 0.0]) == pytest.approx([math.cos(0.3), math.sin(0.3)])


@pytest.mark.parametrize("camera", [CIRC, RECT], ids=["circle", "rectangle"])
def test_boundary_and_cells_measure_the_field_of_view(camera: Camera) -> None:
    p = np.array([0.2, -0.1, 1.3, 0.4])[: camera.state_dim]
    h = camera.half_widths(1.3)
    perimeter = 2 * math.pi * h[0] if h.size == 1 else 4 * (h[0] + h[1])
    area = math.pi * h[0] ** 2 if h.size == 1 else 4 * h[0] * h[1]
    bnd = boundary_samples(p, camera, 0.01)
    assert float(bnd.length.sum()) == pytest.approx(perimeter, rel=1e-12)
    assert float(bnd.length.max()) <= 0.01 + 1e-12
    # Boundary points lie on the boundary: inside a slightly grown field of
    # view, outside a slightly shrunk one.
    grown, shrunk = p.copy(), p.copy()
    grown[2] *= 1 + 1e-9
    shrunk[2] *= 1 - 1e-9
    assert fov_contains(grown, camera, bnd.points[:, 0], bnd.points[:, 1]).all()
    assert not fov_contains(shrunk, camera, bnd.points[:, 0], bnd.points[:, 1]).any()
    cells = interior_cells(p, camera, 0.02)
    assert cells.area * len(cells.points) == pytest.approx(area, rel=1e-12)
    assert fov_contains(p, camera, cells.points[:, 0], cells.points[:, 1]).all()


def test_gaussian_importance_integrates_exactly_over_polygons() -> None:
    phi = Importance(constant=0.0, centers=((0.3, -0.2),), sigma=(0.4,), weights=(2.0,))

    def box(x0: float, x1: float, y0: float, y1: float) -> float:
        s = 0.4 * math.sqrt(2.0)
        fx = 0.5 * (erf((x1 - 0.3) / s) - erf((x0 - 0.3) / s))
        fy = 0.5 * (erf((y1 + 0.2) / s) - erf((y0 + 0.2) / s))
        return 2.0 * fx * fy

    sq = Polygon([(-0.5, -1.0), (1.2, -1.0), (1.2, 0.4), (-0.5, 0.4)])
    assert phi.integrate(sq) == pytest.approx(box(-0.5, 1.2, -1.0, 0.4), rel=1e-12)
    # Clockwise ring, and a square hole.
    hole = Polygon(sq.exterior.coords[::-1], [[(0, -0.5), (0.5, -0.5), (0.5, 0), (0, 0)]])
    want = box(-0.5, 1.2, -1.0, 0.4) - box(0.0, 0.5, -0.5, 0.0)
    assert phi.integrate(hole) == pytest.approx(want, rel=1e-12)
    # A half plane through the centre of a wide disc holds half the mass.
    half = Polygon([(0.3, -5.0), (6.0, -5.0), (6.0, 5.0), (0.3, 5.0)])
    assert phi.integrate(half) == pytest.approx(1.0, rel=1e-12)


# --------------------------------------------------------------------------
# closed forms (test b)


def _single_inside(z: float, cam: Camera, c0: float) -> tuple[float, float]:
    """H and dH/dz for one circular camera fully inside Q with phi = c0."""
    tan_t = math.tan(cam.fov.theta)  # type: ignore[union-attr]
    r = z * tan_t
    f = cam.a * (cam.b - z) ** 2
    g = f * cam.w / (f + cam.w)
    dg = -2.0 * g * g / (cam.a * (cam.b - z) ** 3)
    big = 36.0
    h = c0 * (math.pi * r * r * g + (big - math.pi * r * r) * cam.w)
    dh = c0 * (2.0 * math.pi * r * tan_t * (g - cam.w) + math.pi * r * r * dg)
    return h, dh


BIG = Environment([[[-3.0, -3.0], [3.0, -3.0], [3.0, 3.0], [-3.0, 3.0]]])


@pytest.mark.parametrize("camera", [SI_CIRC, CIRC], ids=["SI", "prior-units"])
@pytest.mark.parametrize("z", [0.5, 1.0, 2.0])
def test_single_camera_inside_q_matches_closed_form(camera: Camera, z: float) -> None:
    phi = Importance(constant=1.7)
    state = np.array([0.15, -0.1, z])
    h, dh = _single_inside(z, camera, 1.7)
    assert cost_exact(state, BIG, camera, phi, 4096) == pytest.approx(h, rel=1e-9)
    # Midpoint rule on 5 mm squares: relative error ~ (perimeter * pitch)/area.
    assert cost_grid(state, BIG, camera, phi, 0.005) == pytest.approx(h, rel=1e-4)
    grad = gradient(state, np.zeros((0, 3)), BIG, camera, phi, Discretisation(0.01, 0.02))
    assert grad[2] == pytest.approx(dh, rel=1e-9)
    # Fully inside Q with constant phi: no lateral force (exact cancellation
    # of the symmetric boundary samples, up to rounding).
    assert np.abs(grad[:2]).max() < 1e-9 * abs(dh)


def test_concentric_cameras_match_closed_form() -> None:
    """Camera 1 low (small disc) inside camera 2's big disc: three regions."""
    cam = CIRC
    tan_t = math.tan(cam.fov.theta)  # type: ignore[union-attr]
    p1 = np.array([0.1, 0.0, 0.8])
    p2 = np.array([0.0, 0.05, 2.0])
    r1, r2 = 0.8 * tan_t, 2.0 * tan_t
    f1, f2 = cam.a * (cam.b - 0.8) ** 2, cam.a * (cam.b - 2.0) ** 2
    g12 = 1.0 / (1 / f1 + 1 / f2 + 1 / cam.w)
    g2 = 1.0 / (1 / f2 + 1 / cam.w)
    a1, a2 = math.pi * r1**2, math.pi * r2**2
    h = a1 * g12 + (a2 - a1) * g2 + (36.0 - a2) * cam.w
    assert cost_exact(np.vstack([p1, p2]), BIG, cam, PHI_CONST, 4096) == pytest.approx(h)
    dh1 = 2 * math.pi * r1 * tan_t * (g12 - g2) - a1 * 2 * g12**2 / (cam.a * (cam.b - 0.8) ** 3)
    grad = gradient(p1, p2[None, :], BIG, cam, PHI_CONST, Discretisation(0.01, 0.02))
    assert grad[2] == pytest.approx(dh1, rel=1e-9)


def test_gaussian_importance_dhdz_matches_closed_form() -> None:
    """Disc centred on a Gaussian of phi: boundary phi and disc mass are known."""
    cam = CIRC
    s, wt, c0, z = 0.4, 2.0, 0.3, 1.1
    phi = Importance(constant=c0, centers=((0.2, 0.1),), sigma=(s,), weights=(wt,))
    tan_t = math.tan(cam.fov.theta)  # type: ignore[union-attr]
    r = z * tan_t
    f = cam.a * (cam.b - z) ** 2
    g = 1.0 / (1 / f + 1 / cam.w)
    phi_edge = c0 + wt * math.exp(-(r**2) / (2 * s * s)) / (2 * math.pi * s * s)
    mass = c0 * math.pi * r * r + wt * (1.0 - math.exp(-(r**2) / (2 * s * s)))
    boundary_cf = 2 * math.pi * r * tan_t * (g - cam.w) * phi_edge
    area_cf = 2 * g * g / (cam.a * (cam.b - z) ** 3) * mass
    fine = Discretisation(0.002, 0.004)
    terms = gradient_terms([0.2, 0.1, z], np.zeros((0, 3)), BIG, cam, phi, fine)
    # phi is constant along the circle and the arc lengths sum to 2 pi r.
    assert terms.boundary[2] == pytest.approx(boundary_cf, rel=1e-12)
    # The cells' total area is exact; what remains is which rim cells the
    # lattice keeps, where phi differs from its disc mean by ~40 %: the
    # lattice-point count error of a disc is O((r/h)^(2/3)) cells, i.e.
    # ~(h/r)^(4/3) ~ 9e-4 of the area at r/h = 190, times 0.4: 4e-4.
    assert terms.area == pytest.approx(area_cf, rel=5e-4)
    # dH/dz = boundary - area nearly cancels here (-0.89 + 0.82), so its
    # error is the area term's, not relative to dH/dz.
    assert terms.total[2] == pytest.approx(boundary_cf - area_cf, abs=5e-4 * abs(area_cf))
    assert abs(terms.total[2]) > 0.05  # and it is not zero
    assert np.abs(terms.total[:2]).max() < 1e-9


# --------------------------------------------------------------------------
# gradient versus finite differences (test a)

CASES = [(cam, env_name, seed) for cam in (CIRC, RECT) for env_name in ENVS for seed in (1, 2)]


def _case_id(case: tuple[Camera, str, int]) -> str:
    cam, env_name, seed = case
    return f"{'circle' if cam.state_dim == 3 else 'rect'}-{env_name}-{seed}"


@pytest.mark.parametrize("case", CASES, ids=[_case_id(c) for c in CASES])
def test_gradient_matches_fd_of_grid_cost(case: tuple[Camera, str, int]) -> None:
    """Theorem 6.1 / 6.3 against central differences of the grid H.

    Grid 2 mm, FD step 2 cm. The grid H is a lattice sum, so a difference of
    two of them miscounts the cells that the moving boundary sweeps by
    about sqrt(L / h) cells of area h^2 (L ~ 1 m of boundary inside Q): a
    relative error ~ h^1.5 / (2 step sqrt(L)) ~ 2e-3. The truncation error of
    the central difference is ~ (step / r)^2 ~ 4e-4 for field-of-view radii
    r ~ 1 m. Both are well below the 2 % / 0.999 tolerances, and the
    configurations are generic within 4 steps (no tangencies).
    """
    cam, env_name, seed = case
    env = ENVS[env_name]
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 5))
    step = 0.02
    states = _random_config(rng, env, cam, n, margin=4 * step)
    phi = PHI_CONST if seed == 1 else PHI_GAUSS
    pitch = 0.002
    for i in range(n):
        # One lattice (the cost_grid cells inside a box holding every
        # perturbed field of view of robot i); cells outside it do not change.
        region = _local_region(cam, states[i], step)
        x, y = env.lattice(pitch, region)
        w = phi(x, y) * pitch * pitch

        def cost(sp: FloatArray, sm: FloatArray, s: FloatArray) -> float:
            return float(pointwise_g(s, cam, x, y) @ w)  # noqa: B023

        assert cost(states, states, states) == pytest.approx(
            cost_grid(states, env, cam, phi, pitch, region), rel=1e-12
        )
        fd = _fd(cost, states, i, step)
        cos_dev, mag = _check_fd(cam, env, phi, states, i, fd)
        assert cos_dev <= 1e-3, (states.tolist(), i)
        assert mag <= 0.02, (states.tolist(), i)


SWEEP = [
    (cam, env_name, phi, seed)
    for cam in (CIRC, RECT)
    for env_name in ENVS
    for phi in (PHI_CONST, PHI_GAUSS)
    for seed in (11, 12, 13)
]


@pytest.mark.parametrize(
    "case",
    SWEEP,
    ids=[f"{_case_id((c, e, s))}-{'const' if p.is_constant else 'gauss'}" for c, e, p, s in SWEEP],
)
def test_gradient_matches_fd_of_exact_cost(case: tuple[Camera, str, Importance, int]) -> None:
    """Wider sweep against central differences (step 1 mm) of the exact
    polygonal H (2048-gons): its error is ~ (2 pi / 2048)^2 ~ 1e-5 and the
    truncation error ~ (1e-3 / r)^2 ~ 1e-6, so the comparison measures the
    discretisation of the analytic gradient itself."""
    cam, env_name, phi, seed = case
    env = ENVS[env_name]
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 5))
    states = _random_config(rng, env, cam, n, margin=0.01)
    for i in range(n):

        def cost(sp: FloatArray, sm: FloatArray, s: FloatArray) -> float:
            return cost_exact(s, env, cam, phi, 2048)

        fd = _fd(cost, states, i, 1e-3)
        cos_dev, mag = _check_fd(cam, env, phi, states, i, fd)
        assert cos_dev <= 1e-3, (states.tolist(), i)
        assert mag <= 0.02, (states.tolist(), i)


def test_thesis_rectangular_formulas_as_printed_disagree_with_fd() -> None:
    """Documents the two typos in Theorem 6.3: read literally, (6.20) uses
    tan(theta)^T n_k (negative on edges 3 and 4) and (6.21) has the opposite
    sign to its own proof. Both literal readings are far from the FD
    derivative; the implemented ones match it (see the sweep above)."""
    env = ENVS["convex"]
    states = np.array([[0.0, 0.0, 1.5, 0.9]])  # one camera, turned, centred
    assert _is_generic(states, env, RECT, 0.01)
    fd = _fd(lambda sp, sm, s: cost_exact(s, env, RECT, PHI_CONST, 2048), states, 0, 1e-3)
    terms = gradient_terms(states[0], states[1:], env, RECT, PHI_CONST, FINE)
    ours = terms.total
    assert ours[2] == pytest.approx(fd[2], rel=0.02)
    assert ours[3] == pytest.approx(fd[3], rel=0.02)
    assert abs(fd[3]) > 0.05  # a real torque, so the sign is meaningful
    # Literal (6.21): minus ours.
    assert -ours[3] != pytest.approx(fd[3], rel=0.5)
    # Literal (6.20): flip the boundary z-term on the edges with n_k < 0.
    bnd = boundary_samples(states[0], RECT, FINE.dq)
    bnd = bnd.select(env.contains(bnd.points[:, 0], bnd.points[:, 1]))
    local_n = bnd.dn_dc @ rotation(float(states[0, 3])).T  # rows: n_k
    sign = local_n.sum(axis=1)  # +1 on edges 1, 2; -1 on edges 3, 4
    assert set(np.round(sign, 12).tolist()) == {-1.0, 1.0}
    g = 1.0 / (1.0 / float(RECT.area_per_pixel(1.5)) + 1.0)  # alone: g_q,i = w = 1
    weight = (g - 1.0) * bnd.length
    assert float(weight @ bnd.dn_dz) == pytest.approx(terms.boundary[2], rel=1e-12)
    literal_z = float(weight @ (sign * bnd.dn_dz)) - terms.area
    assert literal_z != pytest.approx(fd[2], rel=0.5)


def test_default_discretisation_is_within_tolerance() -> None:
    """The run-time setting (dq = 1 cm, 2 cm squares) on one case per FOV."""
    env = ENVS["nonconvex"]
    for cam, seed in ((CIRC, 5), (RECT, 6)):
        rng = np.random.default_rng(seed)
        states = _random_config(rng, env, cam, 3, margin=0.01)

        def cost(sp: FloatArray, sm: FloatArray, s: FloatArray, cam: Camera = cam) -> float:
            return cost_exact(s, env, cam, PHI_CONST, 2048)

        for i in range(3):
            fd = _fd(cost, states, i, 1e-3)
            grad = gradient(
                states[i], np.delete(states, i, 0), env, cam, PHI_CONST, Discretisation()
            )
            assert 1.0 - _cosine(grad, fd) <= 1e-3
            assert _rel_mag(grad, fd) <= 0.02


# --------------------------------------------------------------------------
# neighbours, units, step rule


def test_gradient_depends_only_on_fov_neighbours() -> None:
    env = ENVS["nonconvex"]
    own = np.array([-0.9, -0.6, 1.0])
    others = np.array([[-0.2, -0.5, 0.9], [-1.0, 0.5, 1.1], [1.0, 0.6, 0.9], [1.1, -0.7, 0.8]])
    nb = fov_neighbours(own, others, env, CIRC)
    assert nb == [0, 1]
    g_all = gradient(own, others, env, CIRC, PHI_GAUSS, Discretisation())
    g_nb = gradient(own, others[nb], env, CIRC, PHI_GAUSS, Discretisation())
    np.testing.assert_allclose(g_all, g_nb, rtol=1e-12, atol=0.0)
    # ... and a true neighbour does matter.
    g_one = gradient(own, others[[0]], env, CIRC, PHI_GAUSS, Discretisation())
    assert np.linalg.norm(g_one - g_all) > 1e-3 * np.linalg.norm(g_all)


def test_overlap_outside_q_is_not_a_neighbour() -> None:
    """Remark 6.3 counts Q ∩ B_i ∩ B_j: fields of view that overlap only over
    the notch of the U (outside Q) do not make robots neighbours."""
    env = ENVS["nonconvex"]
    own = np.array([-0.6, 0.9, 0.35])  # r = 0.245, partly over the left arm
    over_notch = np.array([[-0.2, 0.9, 0.35]])  # lens x in [-0.445, -0.355]
    over_arm = np.array([[-0.45, 0.9, 0.35]])  # lens reaches x < -0.5
    assert fov_neighbours(own, over_notch, env, CIRC) == []
    assert fov_neighbours(own, over_arm, env, CIRC) == [0]
    alone = gradient(own, np.zeros((0, 3)), env, CIRC, PHI_CONST, Discretisation())
    assert np.array_equal(gradient(own, over_notch, env, CIRC, PHI_CONST, Discretisation()), alone)
    assert not np.allclose(gradient(own, over_arm, env, CIRC, PHI_CONST, Discretisation()), alone)


@pytest.mark.parametrize("si,scaled", [(SI_CIRC, CIRC), (SI_RECT, RECT)], ids=["circle", "rect"])
def test_si_and_prior_units_agree(si: Camera, scaled: Camera) -> None:
    env = ENVS["convex"]
    states = np.array([[-0.3, -0.2, 1.0, 0.2], [0.5, 0.3, 1.3, -0.6]])[:, : si.state_dim]
    g_si = gradient(states[0], states[1:], env, si, PHI_GAUSS, Discretisation())
    g_sc = gradient(states[0], states[1:], env, scaled, PHI_GAUSS, Discretisation())
    # SI terms are tiny (g^2 / (a (b - z)^3) ~ 1e-7 per m^2, H ~ 1e-6) ...
    assert np.abs(g_si).max() < 1e-5
    # ... and exactly w times the prior-unit ones: same direction.
    np.testing.assert_allclose(g_si / si.w, g_sc, rtol=1e-10)
    assert _cosine(g_si, g_sc) == pytest.approx(1.0, abs=1e-14)
    rule = StepRule()
    wp_si, _ = update(states[0], states[1:], env, si, PHI_GAUSS, Discretisation(), rule)
    wp_sc, _ = update(states[0], states[1:], env, scaled, PHI_GAUSS, Discretisation(), rule)
    np.testing.assert_allclose(wp_si, wp_sc, rtol=0.0, atol=1e-12)
    assert np.linalg.norm(wp_sc - states[0]) > 1e-3  # it does move
    assert cost_exact(states, env, si, PHI_GAUSS) / si.w == pytest.approx(
        cost_exact(states, env, scaled, PHI_GAUSS), rel=1e-12
    )


def test_robot_that_sees_nothing_of_q_stays_put() -> None:
    """Proof 6.2: Q ∩ B_i empty gives a zero gradient."""
    env = ENVS["convex"]
    grad = gradient([5.0, 5.0, 1.0], np.zeros((0, 3)), env, CIRC, PHI_CONST, Discretisation())
    assert np.array_equal(grad, np.zeros(3))


@settings(max_examples=200, deadline=None)
@given(
    grad=st.lists(st.floats(-1e3, 1e3), min_size=4, max_size=4),
    z=st.floats(0.3, 4.0),
    gain=st.floats(0.0, 5.0),
)
def test_step_rule_saturates_and_clamps(grad: list[float], z: float, gain: float) -> None:
    rule = StepRule(gain=gain)
    p = np.array([0.1, -0.2, z, 3.0])
    g = np.array(grad)
    nxt = rule.step(p, g)
    d = nxt - p
    assert np.linalg.norm(d[:2]) <= rule.max_step + 1e-12
    assert rule.z_min <= nxt[2] <= rule.z_max
    assert -math.pi <= nxt[3] <= math.pi
    assert abs(math.remainder(d[3], 2 * math.pi)) <= rule.max_yaw_step + 1e-12
    lateral = g[:2] @ d[:2]
    assert lateral <= 1e-12  # never uphill in c


def test_gain_adaptation_grows_and_halves() -> None:
    rule = StepRule(gain=0.2)
    m = adapt_gain(rule, GainState.initial(rule), [1.0, 0.0, 0.0])
    assert m.gain == pytest.approx(0.2)
    m = adapt_gain(rule, m, [0.5, 0.1, 0.0])
    assert m.gain == pytest.approx(0.22)
    m = adapt_gain(rule, m, [-0.5, 0.1, 0.0])
    assert m.gain == pytest.approx(0.11)
    fixed = StepRule(gain=0.2, adapt_up=1.0, adapt_down=1.0)
    assert adapt_gain(fixed, m, [0.5, 0.0, 0.0]).gain == 0.2
