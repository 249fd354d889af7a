"""The console's rectangular field of view (thesis (6.18), Theorem 6.3):
the rectangle turned by the robot's yaw against the float reference's own
B_i (hil/reference/camera_fov.fov_polygon) and closed forms, its boundary
distance against shapely's, the map's ring and figure, and the model taking
the shape from the node's CAM_FOV / CAM_THETA1 / CAM_THETA2."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import Point, Polygon

from covwire import mavlink_dialect
from ground_station import figures, geometry, mapview
from ground_station.model import SwarmModel
from hil.reference.camera_fov import fov_polygon
from hil.reference.camera_model import Camera, RectangularFov
from tests.ground_station.test_units import _roundtrip

MOD = mavlink_dialect.load()
Q16 = 65536
T1, T2 = math.radians(35.0), math.radians(20.0)
RECT = geometry.FieldOfView(rect=True, theta1=T1, theta2=T2)


@pytest.mark.parametrize("psi", [0.0, 0.4, math.pi / 2, -2.5, math.pi])
def test_rectangle_is_the_references_and_its_closed_form(psi: float) -> None:
    x, y, z = 0.3, -0.2, 1.3
    poly = RECT.polygon(x, y, z, psi)
    h1, h2 = z * math.tan(T1), z * math.tan(T2)
    assert RECT.half_sizes(z) == pytest.approx((h1, h2))
    assert poly.is_valid and poly.area == pytest.approx(4.0 * h1 * h2)
    assert (poly.centroid.x, poly.centroid.y) == pytest.approx((x, y))
    ref = fov_polygon([x, y, z, psi], Camera(a=1e-6, b=1e-2, w=1e-6,
                                            fov=RectangularFov(T1, T2)))
    assert poly.symmetric_difference(ref).area < 1e-12
    # the first axis points psi counter-clockwise from East: its edge at h1
    ax, ay = math.cos(psi), math.sin(psi)
    for k, inside in ((0.99, True), (1.01, False)):
        assert poly.contains(Point(x + k * h1 * ax, y + k * h1 * ay)) is inside
        assert poly.contains(Point(x - k * h2 * ay, y + k * h2 * ax)) is inside


def test_boundary_distance_is_shapelys() -> None:
    rng = np.random.default_rng(63)
    for _ in range(5):
        x, y = rng.uniform(-1, 1, 2)
        z, psi = float(rng.uniform(0.4, 2.0)), float(rng.uniform(-math.pi, math.pi))
        q = rng.uniform(-3, 3, (400, 2))
        got = RECT.boundary_distance(q, float(x), float(y), z, psi)
        ring = RECT.polygon(float(x), float(y), z, psi).exterior
        want = np.array([ring.distance(Point(p)) for p in q])
        np.testing.assert_allclose(got, want, atol=1e-12)
        circle = geometry.FieldOfView(rect=False, theta1=T1)
        got_c = circle.boundary_distance(q, float(x), float(y), z, psi)
        np.testing.assert_allclose(got_c, np.abs(np.hypot(q[:, 0] - x, q[:, 1] - y)
                                                 - z * math.tan(T1)), atol=1e-12)


def _render(fov: geometry.FieldOfView | None, psi: float) -> tuple[list[str], mapview.Layout]:
    env = Polygon([(0, 0), (2, 0), (2, 2), (0, 2)])
    mi = mapview.MapInput(env=env, ids=[1], pos=np.array([[1.0, 1.0]]), stale=[False],
                          a_hat=[None], quad_z=[1.0], mu=None, sigma=None, half_angle=T1,
                          fov=[fov], heading=[psi])
    text, lay = mapview.render(mi, 80, 40)
    return text.plain.split("\n"), lay


def test_map_draws_the_rectangle_turned_by_the_yaw() -> None:
    """First axis North (psi = pi/2): the ring crosses the vertical through
    the robot at h1 = tan 35 deg and the horizontal at h2 = tan 20 deg,
    where the circle of the same theta1 would be at h1 both ways."""
    h1, h2 = math.tan(T1), math.tan(T2)
    rows, lay = _render(RECT, math.pi / 2)
    r0, c0 = lay.cell_of(1.0, 1.0)
    assert rows[r0][c0] == "1"
    c_h2 = lay.cell_of(1.0 + h2, 1.0)[1]
    c_h1 = lay.cell_of(1.0 + h1, 1.0)[1]
    assert mapview.FOV in rows[r0][c_h2 - 1:c_h2 + 2]
    assert mapview.FOV not in rows[r0][c_h2 + 2:]  # nothing out at h1 East
    r_h1 = lay.cell_of(1.0, 1.0 + h1)[0]
    assert any(rows[r][c0] == mapview.FOV for r in (r_h1 - 1, r_h1, r_h1 + 1))
    assert all(rows[r][c0] != mapview.FOV for r in range(r_h1 + 2, r0))
    # the same robot without a reported rectangle: the circle of before
    rows_c, _ = _render(None, math.pi / 2)
    assert mapview.FOV in rows_c[r0][c_h1 - 1:c_h1 + 2]
    assert mapview.FOV not in rows_c[r0][c0 + 2:c_h1 - 2]


def _quad_with_fov(m: SwarmModel, fov: float, t1: float, t2: float, psi: float) -> None:
    m.handle(_roundtrip(MOD.MAVLink_heartbeat_message(2, 8, 128, 0, 4, 3), 7), 0.0)
    for name, v in (("CAM_FOV", fov), ("CAM_THETA1", t1), ("CAM_THETA2", t2)):
        m.handle(_roundtrip(MOD.MAVLink_param_value_message(name.encode(), v, 9, 71, 0), 7),
                 0.0)
    cam = MOD.MAVLink_covctl_cam_step_message(
        time_usec=0, grad=[0] * 4, step=1, pose=[Q16, Q16, Q16, round(psi * Q16)],
        waypoint=[0] * 4, gain_used=0, step_len=0, cam_flags=0, sat_step=0, bad_radio=0,
        bad_can=0, nb_x=[0] * 8, nb_y=[0] * 8, nb_z=[0] * 8, nb_psi=[0] * 8, nb_id=[0] * 8,
        n_nb=0, rc=0, node_flags=0, fc_status=0)
    m.handle(_roundtrip(cam, 7), 1.0)


def test_model_takes_the_field_of_view_from_the_node(tmp_path: Path) -> None:
    m = SwarmModel()
    assert m.fov_of(m.robot(9)) == geometry.FieldOfView(False, math.radians(35.0))
    _quad_with_fov(m, 1.0, T1, T2, 0.5)
    r = m.robots[7]
    got = m.fov_of(r)  # PARAM_VALUE carries a REAL32
    assert got.rect and (got.theta1, got.theta2) == pytest.approx((T1, T2), rel=1e-6)
    assert r.heading == pytest.approx(0.5, abs=1e-4)
    m.env = Polygon([(-1, -1), (3, -1), (3, 3), (-1, 3)])
    png = figures.save(m, tmp_path)[0]
    assert png.stat().st_size > 0
    m2 = SwarmModel()
    _quad_with_fov(m2, 0.0, math.radians(30.0), T2, 0.5)
    got = m2.fov_of(m2.robots[7])
    assert not got.rect and got.theta1 == pytest.approx(math.radians(30.0), rel=1e-6)


def test_run_directory_camera_sets_the_default(tmp_path: Path) -> None:
    import json

    summary = {"environment": {"polygons": [[[0, 0], [1, 0], [1, 1]]]},
               "camera": {"a": 1e-6, "b": 1e-2, "w": 1e-6, "fov": "rect", "theta1": T1,
                          "theta2": T2}}
    (tmp_path / "summary.json").write_text(json.dumps(summary))
    m = SwarmModel()
    m.load_run_dir(tmp_path)
    assert m.cam_fov == RECT
