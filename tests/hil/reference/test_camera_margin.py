"""hil.reference.camera_margin: the discretised gradient's knife-edge tests.

Row 0 of gradient_alternatives is the reference's gradient (circle and
rectangle, with neighbours and a Gaussian phi); with eps = 0 there is
nothing to decide; and a flipped row is what the reference itself computes
for an input moved across the test's boundary by less than the sample
spacing (the seed 9 case of the fig6-7 campaign: a boundary point 35 nm
outside Q, the camera moved 70 nm north)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hil.bindings.camera_core import quantise_problem
from hil.reference.camera import (
    Camera,
    CircularFov,
    Discretisation,
    Environment,
    Importance,
    RectangularFov,
    StepRule,
    gradient,
)
from hil.reference.camera_margin import fov_margin, gradient_alternatives
from hil.reference.camera_scenarios import QUAD3_POLYGON, thesis_camera
from tests.support.quad3 import SEED9_NEIGHBOUR, SEED9_POSE, SEED9_SAMPLE

ENV = Environment([[[-1.5, -1.0], [1.4, -1.2], [1.6, 1.1], [0.1, 0.4], [-1.2, 1.3]]])
PHI = Importance(constant=0.5, centers=((0.3, -0.2),), sigma=(0.4,), weights=(2.0,))
DISC = Discretisation(dq=0.01, pitch=0.02)


@pytest.mark.parametrize("fov", [CircularFov(math.radians(35.0)),
                                 RectangularFov(math.radians(30.0), math.radians(22.0))])
def test_nominal_row_is_the_reference_gradient(fov: CircularFov | RectangularFov) -> None:
    cam = Camera(a=1.3, b=0.01, w=1.0, fov=fov)
    rng = np.random.default_rng(11)
    d = cam.state_dim
    for _ in range(4):
        states = np.column_stack([rng.uniform(-1.2, 1.2, (4, 2)), rng.uniform(0.4, 1.6, 4),
                                  rng.uniform(-math.pi, math.pi, 4)])[:, :d]
        g = gradient(states[0], states[1:], ENV, cam, PHI, DISC)
        for eps in (0.0, 1e-3):
            alt = gradient_alternatives(states[0], states[1:], ENV, cam, PHI, DISC.dq,
                                        DISC.pitch, eps)
            assert np.allclose(alt.gradients[0], g, rtol=1e-12, atol=1e-14)
            assert alt.gradients.shape == (1 << len(alt.decisions), d)
            if eps == 0.0:
                assert alt.decisions == () and alt.ambiguous == 0


def test_fov_margin() -> None:
    pts = np.array([[1.0, 0.0], [0.0, 0.5], [2.0, 2.0]])
    circ = Camera(a=1.0, b=0.0, w=1.0, fov=CircularFov(math.pi / 4))
    assert np.allclose(fov_margin([[0.0, 0.0, 1.0]], circ, pts), [[0.0, 0.5, math.sqrt(8) - 1]])
    rect = Camera(a=1.0, b=0.0, w=1.0, fov=RectangularFov(math.pi / 4, math.atan(0.5)))
    # turned 90 degrees: half sizes 1 along North, 0.5 along East
    got = fov_margin([[0.0, 0.0, 1.0, math.pi / 2]], rect, pts)
    assert np.allclose(got, [[0.5, 0.5, math.hypot(1.5, 1.0)]])


def test_flipped_row_is_the_reference_across_the_edge() -> None:
    # the problem as the firmware holds it (Q16.16 vertices and half-angle)
    p = quantise_problem(Environment([list(map(list, QUAD3_POLYGON))]), thesis_camera(),
                         Importance(constant=1.0), Discretisation(), StepRule())
    env, cam, phi = p.env, p.camera, p.phi
    own = np.array(SEED9_POSE[:3], dtype=np.float64) / 65536
    others = np.array([SEED9_NEIGHBOUR[1][:3]], dtype=np.float64) / 65536
    alt = gradient_alternatives(own, others, env, cam, phi, p.disc.dq, p.disc.pitch, 1e-6)
    (dec,) = (x for x in alt.decisions if (x.sample, x.index) == ("boundary", SEED9_SAMPLE))
    assert dec.test == "Q" and not dec.nominal and dec.margin < 4e-8
    # Q's north edge, (1.478, 1.113) -> (-0.814, 0.709): its inward normal
    e = env.polygons[0][3] - env.polygons[0][2]
    n_in = np.array([-e[1], e[0]]) / np.linalg.norm(e)
    assert n_in[1] < 0
    moved = own.copy()
    moved[:2] += 2.0 * dec.margin * n_in  # the point 35 nm inside, all else the same
    g_moved = gradient(moved, others, env, cam, phi, p.disc)
    row = 1 << alt.decisions.index(dec)
    jump = alt.gradients[row] - alt.gradients[0]
    assert np.linalg.norm(jump) > 4e-3
    # equal up to the smooth change over 70 nm
    assert np.max(np.abs(g_moved - alt.gradients[row])) < 1e-6 * np.linalg.norm(jump)
