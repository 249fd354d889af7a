"""Direct tests of the core's convex-polygon geometry (firmware/src/geometry.c)
against independent expectations: shapely for areas, clipping, centroids,
containment, closest points and row spans of the quantised polygons, exact
integer arithmetic for cross products, numpy for lengths.
"""

from __future__ import annotations

import ctypes as C  # noqa: N812
import math

import numpy as np
import pytest
from shapely import ops
from shapely.geometry import LineString, Point, Polygon

from tests.support.core_geometry import (
    FX_ONE,
    GEO_ERR_TOO_MANY,
    GEO_LABEL_ENV,
    GEO_MAX_VERTS,
    GEO_OK,
    LSB,
    Poly,
    Vec,
    core,
    fx,
    make_poly,
    poly_points,
)

SEEDS = range(40)


def convex_points(rng: np.random.Generator, n: int | None = None) -> list[tuple[int, int]]:
    """A strictly convex CCW polygon in Q16.16: points of a random ellipse at
    sorted angles at least 0.15 rad apart (far from collinear after rounding)."""
    n = int(rng.integers(3, 13)) if n is None else n
    while True:
        ang = np.sort(rng.uniform(0.0, 2.0 * math.pi, n))
        gaps = np.diff(np.concatenate([ang, [ang[0] + 2.0 * math.pi]]))
        if gaps.min() >= 0.15 and gaps.max() < math.pi - 0.15:
            break
    cx, cy = rng.uniform(-3.0, 3.0, 2)
    ax, ay = rng.uniform(0.2, 2.5, 2)
    return [(fx(cx + ax * math.cos(a)), fx(cy + ay * math.sin(a))) for a in ang]


def shape(points: list[tuple[int, int]]) -> Polygon:
    return Polygon([(x / FX_ONE, y / FX_ONE) for x, y in points])


def sat() -> C.c_uint32:
    return C.c_uint32(0)


# ---------------------------------------------------------------- convexity, cross


def vec_array(points: list[tuple[int, int]]) -> C.Array[Vec]:
    return (Vec * len(points))(*(Vec(x, y) for x, y in points))


@pytest.mark.parametrize("seed", SEEDS)
def test_convexity_of_convex_polygons(seed: int) -> None:
    pts = convex_points(np.random.default_rng(seed))
    lib = core()
    assert lib.geo_convexity(vec_array(pts), len(pts)) == 1
    assert lib.geo_convexity(vec_array(pts[::-1]), len(pts)) == -1


@pytest.mark.parametrize(
    ("points", "want"),
    [
        ([(0, 0), (2, 0), (2, 2), (0, 2)], 1),
        ([(0, 0), (1, 0), (2, 0), (2, 2), (0, 2)], 1),  # a vertex on an edge: collinear
        ([(0, 0), (2, 0), (1, 1), (2, 2), (0, 2)], 0),  # concave (a notch)
        ([(0, 0), (2, 2), (2, 0), (0, 2)], 0),  # self-intersecting (bow tie)
        ([(0, 0), (2, 0), (2, 0), (2, 2), (0, 2)], 0),  # a repeated vertex
        ([(0, 0), (1, 1), (2, 2)], 0),  # zero area
        # a pentagram: every turn the same way, but it winds twice
        ([(2, 0), (-2, 1), (1, -2), (1, 2), (-2, -1)], 0),
    ],
)
def test_convexity_cases(points: list[tuple[int, int]], want: int) -> None:
    pts = [(x * FX_ONE, y * FX_ONE) for x, y in points]
    assert core().geo_convexity(vec_array(pts), len(pts)) == want


@pytest.mark.parametrize("seed", SEEDS)
def test_cross_is_exact(seed: int) -> None:
    rng = np.random.default_rng(seed)
    lim = 8192 * FX_ONE  # the documented exact range
    o, a, b = (tuple(int(v) for v in rng.integers(-lim, lim, 2)) for _ in range(3))
    want = (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    assert core().geo_cross(Vec(*o), Vec(*a), Vec(*b)) == want


# ---------------------------------------------------------------- area, centroid, edges


@pytest.mark.parametrize("seed", SEEDS)
def test_area_matches_shapely(seed: int) -> None:
    pts = convex_points(np.random.default_rng(seed))
    lib = core()
    area2 = lib.geo_area2(make_poly(pts))
    # exact in Q32.32; shapely's float shoelace on the same vertices
    assert area2 / 2 / FX_ONE**2 == pytest.approx(shape(pts).area, rel=1e-12)
    assert lib.geo_area2(make_poly(pts[::-1])) == -area2


def test_area_of_rectangle_is_exact() -> None:
    pts = [(fx(-1.25), fx(0.5)), (fx(2.0), fx(0.5)), (fx(2.0), fx(1.75)), (fx(-1.25), fx(1.75))]
    assert core().geo_area2(make_poly(pts)) == 2 * (fx(3.25) * fx(1.25))


@pytest.mark.parametrize("seed", SEEDS)
def test_centroid_matches_shapely(seed: int) -> None:
    pts = convex_points(np.random.default_rng(seed))
    s = sat()
    c = core().geo_centroid(make_poly(pts), C.byref(s))
    want = shape(pts).centroid
    assert s.value == 0
    assert c.x * LSB == pytest.approx(want.x, abs=2 * LSB)
    assert c.y * LSB == pytest.approx(want.y, abs=2 * LSB)


def test_centroid_of_degenerate_polygons() -> None:
    lib = core()
    # zero area: the mean of the vertices; empty: (0, 0)
    pts = [(fx(0.0), fx(0.0)), (fx(1.0), fx(1.0)), (fx(2.0), fx(2.0))]
    c = lib.geo_centroid(make_poly(pts), None)
    assert (c.x, c.y) == (fx(1.0), fx(1.0))
    c = lib.geo_centroid(make_poly([]), None)
    assert (c.x, c.y) == (0, 0)


@pytest.mark.parametrize("seed", SEEDS)
def test_edge_lengths(seed: int) -> None:
    pts = convex_points(np.random.default_rng(seed))
    p = make_poly(pts)
    arr = np.array(pts, dtype=np.float64)
    want = np.hypot(*(np.roll(arr, -1, axis=0) - arr).T)  # Q16.16 units
    got = np.array([core().geo_edge_length(p, k) for k in range(len(pts))], dtype=np.float64)
    assert np.abs(got - want).max() <= 1.0


# ---------------------------------------------------------------- clipping


def half_plane(d: tuple[int, int], off: int) -> Polygon:
    """{q: d . q <= off} (d Q16.16, off Q32.32) as a large shapely polygon."""
    norm = math.hypot(*d)
    n = (d[0] / norm, d[1] / norm)
    t = (-n[1], n[0])
    c = off / FX_ONE / norm  # distance of the line from the origin, metres
    big = 1000.0
    base = (c * n[0], c * n[1])
    return Polygon([
        (base[0] + big * t[0], base[1] + big * t[1]),
        (base[0] - big * t[0], base[1] - big * t[1]),
        (base[0] - big * t[0] - big * n[0], base[1] - big * t[1] - big * n[1]),
        (base[0] + big * t[0] - big * n[0], base[1] + big * t[1] - big * n[1]),
    ])


def clip(pts: list[tuple[int, int]], d: tuple[int, int], off: int,
         label: int = 100) -> tuple[int, Poly]:
    src = make_poly(pts, labels=list(range(len(pts))))
    out = Poly()
    rc = core().geo_clip(C.byref(src), C.byref(out), Vec(*d), off, label, None)
    return rc, out


@pytest.mark.parametrize("seed", SEEDS)
def test_clip_matches_shapely(seed: int) -> None:
    rng = np.random.default_rng(1000 + seed)
    pts = convex_points(rng)
    poly = shape(pts)
    theta = rng.uniform(0.0, 2.0 * math.pi)
    d = (fx(math.cos(theta)), fx(math.sin(theta)))
    # a line through a random point of the polygon's bounding box
    x0, y0, x1, y1 = poly.bounds
    q = (fx(rng.uniform(x0, x1)), fx(rng.uniform(y0, y1)))
    off = d[0] * q[0] + d[1] * q[1]
    rc, out = clip(pts, d, off)
    assert rc == GEO_OK
    want = poly.intersection(half_plane(d, off))
    got_pts = poly_points(out)
    if want.area < 1e-6:
        assert out.n == 0 or shape(got_pts).area < 1e-5
        return
    got = shape(got_pts)
    assert core().geo_convexity(vec_array(got_pts), out.n) == 1
    # new vertices are rounded to the nearest LSB: area within LSB x perimeter
    assert got.area == pytest.approx(want.area, abs=2 * LSB * poly.length)
    assert got.symmetric_difference(want).area <= 2 * LSB * poly.length
    # every vertex on the kept side (within the rounding of the new ones)
    for x, y in got_pts:
        assert d[0] * x + d[1] * y <= off + 2 * math.hypot(*d)
    # labels: the kept edges keep theirs, the edge along the line gets 100
    labels = [out.label[k] for k in range(out.n)]
    assert set(labels) <= set(range(len(pts))) | {100}
    if want.area < poly.area - 1e-6:
        assert labels.count(100) == 1
        k = labels.index(100)
        for x, y in (got_pts[k], got_pts[(k + 1) % out.n]):
            assert abs(d[0] * x + d[1] * y - off) <= 2 * math.hypot(*d)


def test_clip_keeping_everything_or_nothing() -> None:
    pts = convex_points(np.random.default_rng(7))
    d = (fx(0.6), fx(0.8))
    dots = [d[0] * x + d[1] * y for x, y in pts]
    rc, out = clip(pts, d, max(dots) + 1)
    assert rc == GEO_OK
    assert sorted(poly_points(out)) == sorted(pts)
    assert shape(poly_points(out)).area == pytest.approx(shape(pts).area, rel=1e-12)
    rc, out = clip(pts, d, min(dots) - 1)
    assert rc == GEO_OK
    assert out.n == 0


def test_clip_beyond_the_vertex_limit_reports_it() -> None:
    # a regular GEO_MAX_VERTS-gon with one vertex cut off needs one vertex more
    n = GEO_MAX_VERTS
    pts = [(fx(2.0 * math.cos(2 * math.pi * k / n)), fx(2.0 * math.sin(2 * math.pi * k / n)))
           for k in range(n)]
    d = (FX_ONE, 0)  # keep x <= 1.999
    rc, out = clip(pts, d, FX_ONE * fx(1.999))
    assert rc == GEO_ERR_TOO_MANY
    assert out.n == 0


# ---------------------------------------------------------------- containment, closest point


@pytest.mark.parametrize("seed", SEEDS)
def test_contains_matches_shapely(seed: int) -> None:
    rng = np.random.default_rng(2000 + seed)
    pts = convex_points(rng)
    poly = shape(pts)
    p = make_poly(pts)
    x0, y0, x1, y1 = poly.bounds
    checked = 0
    for _ in range(200):
        q = (fx(rng.uniform(x0 - 0.5, x1 + 0.5)), fx(rng.uniform(y0 - 0.5, y1 + 0.5)))
        sq = Point(q[0] / FX_ONE, q[1] / FX_ONE)
        if poly.exterior.distance(sq) < 4 * LSB:
            continue  # too close to the boundary for a float verdict
        assert core().geo_contains(p, Vec(*q)) == int(poly.contains(sq)), q
        checked += 1
    assert checked > 150
    for v in pts:  # the boundary is included
        assert core().geo_contains(p, Vec(*v)) == 1


@pytest.mark.parametrize("seed", SEEDS)
def test_closest_point_matches_shapely(seed: int) -> None:
    rng = np.random.default_rng(3000 + seed)
    pts = convex_points(rng)
    poly = shape(pts)
    p = make_poly(pts)
    x0, y0, x1, y1 = poly.bounds
    for _ in range(50):
        q = (fx(rng.uniform(x0 - 2.0, x1 + 2.0)), fx(rng.uniform(y0 - 2.0, y1 + 2.0)))
        sq = Point(q[0] / FX_ONE, q[1] / FX_ONE)
        got = core().geo_closest_point(p, Vec(*q), None)
        if poly.contains(sq):
            assert (got.x, got.y) == q  # q itself when inside
            continue
        # a point of the boundary (to rounding) as near to q as the nearest
        # one (to rounding: near a vertex the rounded foot of the
        # perpendicular can be farther than the vertex, which then wins)
        want = ops.nearest_points(poly, sq)[0]
        g = Point(got.x * LSB, got.y * LSB)
        assert poly.exterior.distance(g) <= LSB
        assert sq.distance(g) <= sq.distance(want) + LSB
        assert g.distance(want) <= math.sqrt(2.0 * LSB * sq.distance(want)) + 2 * LSB


# ---------------------------------------------------------------- row spans


@pytest.mark.parametrize("seed", SEEDS)
def test_row_span_matches_shapely(seed: int) -> None:
    rng = np.random.default_rng(4000 + seed)
    pts = convex_points(rng)
    poly = shape(pts)
    p = make_poly(pts)
    x0, y0, x1, y1 = poly.bounds
    xl = C.c_int32()
    xr = C.c_int32()
    for _ in range(50):
        y = fx(rng.uniform(y0 - 0.3, y1 + 0.3))
        hit = core().geo_row_span(p, y, C.byref(xl), C.byref(xr), None)
        yf = y / FX_ONE
        if yf < y0 or yf > y1:
            assert hit == 0
            continue
        seg = poly.intersection(LineString([(x0 - 1.0, yf), (x1 + 1.0, yf)]))
        assert hit == 1
        lo, _, hi, _ = seg.bounds
        assert xl.value * LSB == pytest.approx(lo, abs=1.5 * LSB)
        assert xr.value * LSB == pytest.approx(hi, abs=1.5 * LSB)
    # through a vertex: the span is that vertex at least
    top = max(pts, key=lambda v: v[1])
    assert core().geo_row_span(p, top[1], C.byref(xl), C.byref(xr), None) == 1
    assert xl.value <= top[0] <= xr.value


def test_labels_are_env_by_default() -> None:
    p = make_poly([(0, 0), (FX_ONE, 0), (0, FX_ONE)])
    assert [p.label[k] for k in range(p.n)] == [GEO_LABEL_ENV] * 3
