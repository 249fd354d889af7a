"""Algorithm 2 for one camera converges to the brute-force minimiser of H.

The minimiser (hil.reference.camera_optimise) never uses the gradient
formulas: grid search plus Nelder-Mead on the exact polygonal H. Algorithm 2
uses only the discretised gradient (dq = 1 cm, 2 cm squares) and the
recommended step rule. Agreement within 2 cm checks the gradient's sign
conventions, the update and the z clamp together.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hil.reference.camera import Camera, Discretisation, Environment, Importance, StepRule
from hil.reference.camera_model import RectangularFov
from hil.reference.camera_optimise import minimise_single_camera
from hil.reference.camera_scenarios import QUAD3_POLYGON, thesis_camera
from hil.reference.camera_sim import simulate

PENTAGON = Environment([[[-1.2, -0.8], [1.1, -1.0], [1.5, 0.4], [0.2, 1.2], [-1.3, 0.6]]])
PARALLELOGRAM = Environment([list(map(list, QUAD3_POLYGON))])
RECT = Camera(a=1e-6, b=1e-2, w=1e-6, fov=RectangularFov(math.radians(35), math.radians(25)))

CASES = {
    "parallelogram-phi1": (PARALLELOGRAM, thesis_camera(), Importance(), [-0.8, -0.6, 0.5]),
    "pentagon-gaussian": (
        PENTAGON,
        thesis_camera(),
        Importance(constant=0.2, centers=((0.5, 0.2),), sigma=(0.6,), weights=(3.0,)),
        [-0.8, -0.6, 0.5],
    ),
    "pentagon-rectangle-yaw": (PENTAGON, RECT, Importance(), [-0.8, -0.6, 0.5, 0.3]),
}


@pytest.mark.parametrize("name", list(CASES))
def test_single_camera_converges_to_brute_force_minimum(name: str) -> None:
    env, camera, phi, start = CASES[name]
    rule = StepRule()
    best = minimise_single_camera(env, camera, phi, (rule.z_min, rule.z_max))
    run = simulate([start], env, camera, phi, Discretisation(), rule, 300)
    final = run.states[-1, 0]
    dist = float(np.linalg.norm(final[:3] - best.state[:3]))
    assert dist < 0.02, (final.tolist(), best.state.tolist())
    assert float(np.linalg.norm(np.asarray(start[:3]) - best.state[:3])) > 0.5  # it travelled
    # At the minimiser H is stationary, so the discretised equilibrium costs
    # only second order more: within 1e-3 relative.
    assert run.cost[-1] == pytest.approx(best.cost, rel=1e-3)
    assert run.cost[-1] >= best.cost * (1 - 1e-6)  # the minimiser is a minimum
    if camera.state_dim == 4:
        yaw_err = math.remainder(final[3] - best.state[3], math.pi)  # pi-symmetric
        assert abs(yaw_err) < math.radians(2.0)


def test_parallelogram_optimum_is_its_centre() -> None:
    """The §6.4 environment is centrally symmetric: one camera's optimum sits
    over its centre (the brute force finds it without being told)."""
    best = minimise_single_camera(PARALLELOGRAM, thesis_camera(), Importance(), (0.3, 4.0))
    centroid = np.array(PARALLELOGRAM.geometry.centroid.coords[0])
    assert float(np.linalg.norm(best.state[:2] - centroid)) < 1e-3
