"""The camera scenarios' field of view: ``[camera] fov = "circle"`` (the
default, ``theta_deg``) or ``"rect"`` (``theta1_deg``, ``theta2_deg``,
Theorem 6.3), read strictly, and what the harness sets on a quad node for
it (CAM_FOV and the half-angles, before the environment)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from hil.reference.camera_model import CircularFov, RectangularFov
from hil.scenarios import quad_params
from hil.scenarios import scenario as scen
from hil.scenarios import scenario_camera as scam
from hil.scenarios.scenario import SCENARIO_DIR

RECT_CAMERA = """fov = "rect"
theta1_deg = 35.0      # along the camera's first axis (yaw psi counter-clockwise from East)
theta2_deg = 27.7065   # atan(0.75 tan 35 deg): a 4:3 sensor
"""


def test_quad3_rect_is_quad3_failures_with_a_rectangle() -> None:
    rect, circ = scam.load("quad3-rect"), scam.load("quad3-failures")
    assert rect.fov_kind == "rect" and circ.fov_kind == "circle"
    assert isinstance(rect.camera.fov, RectangularFov)
    assert rect.half_angles == pytest.approx((math.radians(35.0), math.radians(27.7065)))
    # a 4:3 sensor whose wide half-angle is the thesis's 35 deg
    assert math.tan(rect.half_angles[1]) / math.tan(rect.half_angles[0]) == \
        pytest.approx(0.75, abs=1e-5)
    assert rect.camera.state_dim == 4 and circ.camera.state_dim == 3
    # the rest of the Sec. 6.4 set-up unchanged
    assert [p.tolist() for p in rect.env.polygons] == [p.tolist() for p in circ.env.polygons]
    assert rect.rule == circ.rule and rect.disc == circ.disc
    assert (rect.start == circ.start).all() and rect.hil == circ.hil
    assert (rect.camera.a, rect.camera.b, rect.camera.w) == \
        (circ.camera.a, circ.camera.b, circ.camera.w)
    assert circ.half_angles == (circ.theta,) and isinstance(circ.camera.fov, CircularFov)
    with pytest.raises(ValueError, match="two half-angles"):
        _ = rect.theta


def _write(tmp: Path, camera_extra: str, drop: str = "") -> Path:
    base = (SCENARIO_DIR / "quad3-rect.toml").read_text()
    assert RECT_CAMERA in base
    text = base.replace(RECT_CAMERA, camera_extra, 1)
    if drop:
        assert drop in text, drop
        text = text.replace(drop, "", 1)
    p = tmp / "s.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize(("camera", "field"), [
    ('fov = "square"\ntheta_deg = 35.0\n', "camera.fov"),
    ("fov = 1\ntheta_deg = 35.0\n", "camera.fov"),
    ('fov = "rect"\ntheta1_deg = 35.0\n', "camera.theta2_deg"),
    ('fov = "rect"\ntheta2_deg = 30.0\n', "camera.theta1_deg"),
    ('fov = "rect"\ntheta1_deg = 85.0\ntheta2_deg = 30.0\n', "camera.theta1_deg"),
    ('fov = "rect"\ntheta1_deg = 35.0\ntheta2_deg = 0.0\n', "camera.theta2_deg"),
    ('fov = "rect"\ntheta1_deg = 35.0\ntheta2_deg = "30"\n', "camera.theta2_deg"),
    ('fov = "rect"\ntheta1_deg = 35.0\ntheta2_deg = 30.0\ntheta_deg = 35.0\n',
     "camera.theta_deg"),
    ('fov = "circle"\ntheta_deg = 35.0\ntheta2_deg = 30.0\n', "camera.theta2_deg"),
    ("theta1_deg = 35.0\n", "camera.theta1_deg"),  # fov absent: a circle
    ('fov = "circle"\n', "camera.theta_deg"),
])
def test_bad_field_of_view_names_file_and_field(tmp_path: Path, camera: str, field: str) -> None:
    p = _write(tmp_path, camera)
    with pytest.raises(scen.ScenarioError) as e:
        scam.load(p)
    assert e.value.field == field, str(e.value)
    assert str(p) in str(e.value) and "expected" in str(e.value)


def test_fov_absent_is_the_circle(tmp_path: Path) -> None:
    sc = scam.load(_write(tmp_path, "theta_deg = 30.0\n"))
    assert sc.fov_kind == "circle" and sc.theta == pytest.approx(math.radians(30.0))


def test_harness_sets_the_shape_after_its_half_angles() -> None:
    """The field of view goes to the node as CAM_THETA1 (and CAM_THETA2 for
    a rectangle), then CAM_FOV, and reads back from its PARAM_VALUEs."""
    for name, code, angles in (("quad3-rect", 1.0, 2), ("quad3-failures", 0.0, 1)):
        sc = scam.load(name)
        want = quad_params.wanted(sc, sc.period_ms)
        names = [n for n, _ in want]
        fov = names.index("CAM_FOV")
        assert names[fov - angles:fov] == ["CAM_THETA1", "CAM_THETA2"][:angles]
        assert want[fov] == ("CAM_FOV", code)
        assert fov < names.index("ENV_NP")
        echo = {n: quad_params.echoed(n, v) for n, v in want}
        echo.setdefault("CAM_THETA2", 0.61087)  # a circle leaves the node's own
        got = quad_params.fov_of(echo)
        assert type(got) is type(sc.camera.fov)
        held = (got.theta,) if isinstance(got, CircularFov) else (got.theta1, got.theta2)
        assert held == pytest.approx(sc.half_angles, abs=1e-5)  # Q16.16
