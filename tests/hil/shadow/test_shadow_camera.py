"""The quad-rotor shadow check (hil/shadow/shadow_camera.py) on steps made
from the float reference: a step recomputed from the inputs it reports
passes; a step whose gradient or waypoint is off fails; a failed step
(rc != 0) is counted apart, not compared; the same for a rectangle's step
with yaw (Theorem 6.3)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import pytest
from shapely.geometry import Point

from hil.bindings.camera_core import CameraProblem, quantise_problem
from hil.problem.qformat import FX_ONE
from hil.reference.camera import Discretisation, StepRule, gradient
from hil.reference.camera_model import Camera, Environment, Importance, RectangularFov
from hil.reference.camera_scenarios import QUAD3_POLYGON, thesis_camera
from hil.shadow.shadow_camera import WAYPOINT_TOL_M, WAYPOINT_YAW_TOL_RAD, CameraShadow
from tests.support.quad3 import (
    SEED9_GAIN,
    SEED9_GRAD,
    SEED9_NEIGHBOUR,
    SEED9_POSE,
    SEED9_WAYPOINT,
)

Q32 = float(1 << 32)
OWN = (-0.4, -0.65, 0.9, 0.3)
NBS = {1: (-0.9, -0.75, 0.8), 3: (0.1, -0.55, 1.1)}


@dataclass
class CamStep:
    """The fields of COVCTL_CAM_STEP the shadow check reads."""

    step: int
    pose: list[int]
    waypoint: list[int]
    grad: list[int]
    n_nb: int
    nb_id: list[int]
    nb_x: list[int]
    nb_y: list[int]
    nb_z: list[int]
    gain_used: int
    rc: int = 0


@pytest.fixture(scope="module")
def problem() -> CameraProblem:
    env = Environment([list(map(list, QUAD3_POLYGON))])
    return quantise_problem(env, thesis_camera(), Importance(constant=1.0), Discretisation(),
                            StepRule())


def _fx(v: float) -> int:
    return round(v * FX_ONE)


def reference_step(p: CameraProblem, gain: float = 0.2) -> CamStep:
    """A step as a node that agrees with the reference reports it: inputs in
    Q16.16, the gradient in Q32, the waypoint of the step rule."""
    own_q = [_fx(v) for v in OWN]
    nb_q = {k: [_fx(v) for v in xyz] for k, xyz in NBS.items()}
    own = np.array(own_q[:3], dtype=np.float64) / FX_ONE
    others = np.array(list(nb_q.values()), dtype=np.float64) / FX_ONE
    gain_q = _fx(gain)
    g = gradient(own, others, p.env, p.camera, p.phi, p.disc)
    wp = p.rule.step(own, g, gain=gain_q / FX_ONE)
    return CamStep(step=1, pose=own_q, waypoint=[_fx(v) for v in [*wp[:3], OWN[3]]],
                   grad=[round(v * Q32) for v in g[:3]], n_nb=len(NBS), nb_id=list(NBS),
                   nb_x=[v[0] for v in nb_q.values()], nb_y=[v[1] for v in nb_q.values()],
                   nb_z=[v[2] for v in nb_q.values()], gain_used=gain_q)


def _shadow(p: CameraProblem, st: Any) -> CameraShadow:
    sh = CameraShadow(problem=p)
    sh.feed(2, st, 1.0)
    return sh


def test_recomputed_step_passes(problem: CameraProblem) -> None:
    st = reference_step(problem)
    assert np.linalg.norm(st.grad) > 0  # a step that moves
    sh = _shadow(problem, st)
    (d,) = sh.deviations
    assert d.passed and sh.passed and sh.failures == 0
    assert d.cosine_deficit < 1e-9 and d.magnitude_rel < 1e-6 and d.waypoint_m < 1e-4
    assert sh.records[0].nb_ids == (1, 3) and sh.summary()["steps_compared"] == 1


def test_perturbed_waypoint_fails(problem: CameraProblem) -> None:
    st = reference_step(problem)
    off = _fx(2 * WAYPOINT_TOL_M)
    sh = _shadow(problem, replace(st, waypoint=[st.waypoint[0] + off, *st.waypoint[1:]]))
    (d,) = sh.deviations
    assert not d.passed and not sh.passed and sh.failures == 1
    assert d.waypoint_m == pytest.approx(2 * WAYPOINT_TOL_M, rel=0.05)


def test_perturbed_gradient_fails(problem: CameraProblem) -> None:
    st = reference_step(problem)
    gx, gy, gz = st.grad
    rotated = _shadow(problem, replace(st, grad=[-gy, gx, gz]))  # 90 degrees about z
    assert not rotated.deviations[0].passed and rotated.deviations[0].cosine_deficit > 0.01
    longer = _shadow(problem, replace(st, grad=[round(1.05 * v) for v in st.grad]))
    assert longer.deviations[0].magnitude_rel == pytest.approx(0.05, rel=1e-3)
    assert not longer.deviations[0].passed


def test_perturbed_input_fails(problem: CameraProblem) -> None:
    """The node's reported gradient and waypoint, but a neighbour it says it
    used elsewhere: the reference on those inputs disagrees."""
    st = reference_step(problem)
    sh = _shadow(problem, replace(st, nb_x=[st.nb_x[0] + _fx(0.3), st.nb_x[1]]))
    assert not sh.deviations[0].passed


def test_failed_step_is_not_compared(problem: CameraProblem) -> None:
    sh = _shadow(problem, replace(reference_step(problem), rc=3))
    assert sh.skipped_rc == 1 and not sh.deviations and not sh.passed
    assert sh.summary()["failed_steps_rc"] == 1


def _seed9_step(grad: list[int] | None = None) -> CamStep:
    """Robot 2's update 197 of the fig6-7 campaign's seed 9, as reported."""
    nb_id, nb = SEED9_NEIGHBOUR
    return CamStep(step=197, pose=list(SEED9_POSE), waypoint=list(SEED9_WAYPOINT),
                   grad=list(SEED9_GRAD) if grad is None else grad, n_nb=1, nb_id=[nb_id],
                   nb_x=[nb[0]], nb_y=[nb[1]], nb_z=[nb[2]], gain_used=SEED9_GAIN)


def test_seed9_knife_edge_boundary_point_passes(problem: CameraProblem) -> None:
    """The step differs from the reference's by one boundary point 35 nm
    outside Q (cosine deficit 2.6e-3, magnitude 4 %, as the campaign
    measured): it matches, to 1e-8, the reference with that point counted
    in, so it passes as one knife-edge step."""
    sh = _shadow(problem, _seed9_step())
    (d,) = sh.deviations
    assert d.passed and sh.passed and sh.failures == 0
    assert d.flipped == 1 and sh.ambiguous == 1 and sh.summary()["ambiguous_steps"] == 1
    assert d.cosine_deficit < 1e-12 and d.magnitude_rel < 1e-7 and d.waypoint_m < 2e-5


def test_seed9_knife_edge_excuses_only_that_point(problem: CameraProblem) -> None:
    """The same step with a gradient that is wrong otherwise still fails: the
    reference's own gradient with a different boundary point (one 9 cm
    inside Q, south-west of the centre) left out, and the knife-edge match
    turned by 3 degrees or lengthened by 2 %."""
    st = _seed9_step()
    own = np.array(st.pose[:3], dtype=np.float64) / FX_ONE
    others = np.array([[st.nb_x[0], st.nb_y[0], st.nb_z[0]]], dtype=np.float64) / FX_ONE
    g_ref = gradient(own, others, problem.env, problem.camera, problem.phi, problem.disc)
    # boundary point 367 of 551 (240 degrees), in Q and outside the neighbour's
    # disc: its contribution is (g_q - g_q,i) len (n, tan theta) with g_q,i = 1
    m, k = 551, 367
    f = problem.camera.a * (problem.camera.b - own[2]) ** 2
    r = float(problem.camera.half_widths(own[2])[0])
    ang = (k + 0.5) * 2.0 * math.pi / m
    q = own[:2] + r * np.array([math.cos(ang), math.sin(ang)])
    assert problem.env.geometry.boundary.distance(Point(q)) > 0.09
    assert problem.env.contains(q[0], q[1]) and math.dist(q, others[0, :2]) > 1.5
    w = (1.0 / (1.0 + 1.0 / f) - 1.0) * 2.0 * math.pi * r / m
    dropped = g_ref - w * np.array([math.cos(ang), math.sin(ang),
                                    r / own[2]])
    wrong = {"dropped point": dropped}
    g9 = np.array(SEED9_GRAD, dtype=np.float64)
    c, s = math.cos(math.radians(3.0)), math.sin(math.radians(3.0))
    wrong["turned"] = np.array([c * g9[0] - s * g9[1], s * g9[0] + c * g9[1], g9[2]]) / Q32
    wrong["longer"] = 1.02 * g9 / Q32
    for name, g in wrong.items():
        sh = _shadow(problem, _seed9_step([round(v * Q32) for v in g]))
        assert not sh.passed and sh.failures == 1 and sh.ambiguous == 0, name


# ---------------------------------------------------------------- rectangle with yaw


@dataclass
class RectCamStep(CamStep):
    """COVCTL_CAM_STEP with the neighbours' yaws (a rectangle's state)."""

    nb_psi: list[int] = field(default_factory=list)


NB_YAW = {1: -0.4, 3: 1.2}
RECT_OWN = (*OWN[:3], 0.0)  # a yaw where dH/dpsi is 13 % of the gradient


def rect_step(gain: float = 0.2) -> tuple[CameraProblem, RectCamStep]:
    """A rectangle's step (Theorem 6.3) as a node that agrees with the
    reference reports it: x, y, z, psi in and out, the yaw gradient too."""
    cam = Camera(a=1e-6, b=1e-2, w=1e-6, fov=RectangularFov(math.radians(35.0), 0.48))
    p = quantise_problem(Environment([list(map(list, QUAD3_POLYGON))]), cam,
                         Importance(constant=1.0), Discretisation(), StepRule())
    own_q = [_fx(v) for v in RECT_OWN]
    nb_q = {k: [_fx(v) for v in (*xyz, NB_YAW[k])] for k, xyz in NBS.items()}
    own = np.array(own_q, dtype=np.float64) / FX_ONE
    others = np.array(list(nb_q.values()), dtype=np.float64) / FX_ONE
    gain_q = _fx(gain)
    g = gradient(own, others, p.env, p.camera, p.phi, p.disc)
    wp = p.rule.step(own, g, gain=gain_q / FX_ONE)
    return p, RectCamStep(
        step=1, pose=own_q, waypoint=[_fx(v) for v in wp], grad=[round(v * Q32) for v in g],
        n_nb=len(NBS), nb_id=list(NBS), nb_x=[v[0] for v in nb_q.values()],
        nb_y=[v[1] for v in nb_q.values()], nb_z=[v[2] for v in nb_q.values()],
        gain_used=gain_q, nb_psi=[v[3] for v in nb_q.values()])


def test_rectangle_step_with_yaw_passes_and_a_wrong_yaw_fails() -> None:
    p, st = rect_step()
    assert abs(st.grad[3]) > 0.05 * Q32 and abs(st.waypoint[3] - st.pose[3]) > _fx(0.01)
    sh = _shadow(p, st)
    (d,) = sh.deviations
    assert d.passed and d.cosine_deficit < 1e-9 and d.waypoint_yaw_rad < 1e-4
    off = _fx(2 * WAYPOINT_YAW_TOL_RAD)
    bad = _shadow(p, replace(st, waypoint=[*st.waypoint[:3], st.waypoint[3] + off]))
    assert not bad.passed
    assert bad.deviations[0].waypoint_yaw_rad == pytest.approx(2 * WAYPOINT_YAW_TOL_RAD,
                                                              rel=0.05)
    # a neighbour's yaw the node says it used, but not the one it stepped with
    turned = _shadow(p, replace(st, nb_psi=[st.nb_psi[0] + _fx(0.5), st.nb_psi[1]]))
    assert not turned.deviations[0].passed
    # the yaw component of the gradient is compared too
    g = list(st.grad)
    assert not _shadow(p, replace(st, grad=[*g[:3], -g[3]])).deviations[0].passed
