"""Algorithm 2 for one camera converges to the brute-force minimiser of H,
on the float reference and on the fixed-point core (one test, both
implementations).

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

from hil.bindings.camera_core import quantise_problem, simulate_core
from hil.reference.camera import (
    Camera,
    Discretisation,
    Environment,
    Importance,
    StepRule,
    cost_exact,
)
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


def final_state(which: str, env: Environment, camera: Camera, phi: Importance,
                start: list[float], rule: StepRule) -> np.ndarray:
    """The camera's state after 300 steps of Algorithm 2 from ``start``."""
    if which == "reference":
        return np.asarray(simulate([start], env, camera, phi, Discretisation(), rule,
                                   300).states[-1, 0])
    problem = quantise_problem(env, camera, phi, Discretisation(), rule)
    return np.asarray(simulate_core(problem, [start], 300).states[-1, 0])


@pytest.mark.parametrize("which", ["reference", "firmware"])
@pytest.mark.parametrize("name", list(CASES))
def test_single_camera_converges_to_brute_force_minimum(name: str, which: str) -> None:
    env, camera, phi, start = CASES[name]
    rule = StepRule()
    best = minimise_single_camera(env, camera, phi, (rule.z_min, rule.z_max))
    final = final_state(which, env, camera, phi, start, rule)
    dist = float(np.linalg.norm(final[:3] - best.state[:3]))
    assert dist < 0.02, (final.tolist(), best.state.tolist())
    assert float(np.linalg.norm(np.asarray(start[:3]) - best.state[:3])) > 0.5  # it travelled
    # At the minimiser H is stationary, so the discretised equilibrium costs
    # only second order more: within 1e-3 relative (H in units of w, exact
    # polygonal cost as the minimiser computes it).
    h_best = best.cost / camera.w
    h_final = cost_exact(final[None, :], env, camera.scaled(), phi, 1024)
    assert h_final == pytest.approx(h_best, rel=1e-3)
    assert h_final >= h_best * (1 - 1e-6)  # the minimiser is a minimum
    if camera.state_dim == 4:
        yaw_err = math.remainder(final[3] - best.state[3], math.pi)  # pi-symmetric
        assert abs(yaw_err) < math.radians(2.0)


def test_parallelogram_optimum_is_its_centre() -> None:
    """The §6.4 environment is centrally symmetric: one camera's optimum sits
    over its centre (the brute force finds it without being told)."""
    best = minimise_single_camera(PARALLELOGRAM, thesis_camera(), Importance(), (0.3, 4.0))
    centroid = np.array(PARALLELOGRAM.geometry.centroid.coords[0])
    assert float(np.linalg.norm(best.state[:2] - centroid)) < 1e-3
