"""covctl/halpha.h's input validation (every error code through the
binding), the large-|alpha| end (finite, equal to the reference, near the
Voronoi law (2.19)) and the saturation flag on an extreme potential-field
pair."""

from __future__ import annotations

import numpy as np
import pytest

from hil.bindings.halpha_core import HAlphaError, HAlphaLaw, HAlphaRobot
from hil.problem.coverage_params import CoverageParams, square
from hil.problem.qformat import quantise
from hil.reference import coverage as cov_ref
from hil.reference import halpha
from tests.firmware.build_helpers import build_host

PARAMS = CoverageParams(env=square(1.0), mu=np.array([[0.2, 0.2], [0.8, 0.8]]),
                        sigma=np.array([0.2, 0.2]), gamma=0.5, zeta=0.0, a_min=0.01,
                        pitch=1 / 50).quantised()
A = np.array([1.0, 1.0])
ROBOTS = quantise(np.random.default_rng(5).uniform(0.05, 0.95, size=(8, 2)))


@pytest.fixture(scope="module", autouse=True)
def _lib() -> None:
    build_host()


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"alpha": 0.0}, "alpha"),
    ({"alpha": 0.25}, "alpha"),
    ({"alpha": -5000.0}, "alpha"),
    ({"alpha": 5000.0}, "alpha"),
    ({"gain": -0.1}, "gain"),
    ({"range_m": 0.0}, "range"),
    ({"range_m": 300.0}, "range"),
])
def test_config_errors(kwargs: dict[str, float], message: str) -> None:
    with pytest.raises(HAlphaError, match=message):
        HAlphaRobot(PARAMS, **kwargs)  # type: ignore[arg-type]


def test_environment_and_grid_limits() -> None:
    with pytest.raises(HAlphaError, match="wider or higher"):
        HAlphaRobot(CoverageParams(env=square(300.0), mu=np.array([[1.0, 1.0]]),
                                   sigma=np.array([1.0]), gamma=0.5, zeta=0.0, a_min=0.01,
                                   pitch=2.0))
    with pytest.raises(HAlphaError, match="lattice columns"):
        HAlphaRobot(CoverageParams(env=square(1.0), mu=np.array([[0.5, 0.5]]),
                                   sigma=np.array([0.2]), gamma=0.5, zeta=0.0, a_min=0.01,
                                   pitch=1 / 300))
    with pytest.raises(HAlphaError, match="NULL"):
        HAlphaRobot(None, law=HAlphaLaw.MIXING)


def test_step_errors() -> None:
    r = HAlphaRobot(PARAMS, alpha=-1.0)
    with pytest.raises(HAlphaError, match="NULL"):
        r.step(ROBOTS[0], ROBOTS[1:])  # no a
    with pytest.raises(HAlphaError, match="from the lattice"):
        r.step([300.0, 0.5], ROBOTS[1:], a=A)
    with pytest.raises(HAlphaError, match="more than 32"):
        r.step(ROBOTS[0], np.zeros((33, 2)), a=A)
    # the potential law needs neither Q nor a, and any int32 neighbour is
    # accepted (dropped when beyond range)
    p = HAlphaRobot(None, law=HAlphaLaw.POTENTIAL, range_m=1.0)
    s = p.step([0.0, 0.0], [[30000.0, -30000.0], [0.5, 0.0], [0.0, 0.0]])
    assert list(s.used) == [False, True, False]
    assert {"neighbour_coincident"} <= s.flags


def test_large_alpha_is_the_voronoi_law() -> None:
    q = halpha.grid(PARAMS.env, PARAMS.pitch)
    phi = cov_ref.phi_hat(PARAMS, A, q)
    v = halpha.voronoi_gradient(ROBOTS, q, phi, PARAMS.pitch)[0]
    for alpha in (-1000.0, -4096.0):
        s = HAlphaRobot(PARAMS, alpha=alpha).step(ROBOTS[0], ROBOTS[1:], a=A)
        ref = halpha.gradient(ROBOTS, q, phi, PARAMS.pitch, alpha)[0]
        assert np.all(np.isfinite(s.grad)) and s.sat_step == 0
        assert np.linalg.norm(s.grad - ref) <= 1e-6 * np.linalg.norm(ref), (s.grad, ref)
        assert np.linalg.norm(s.grad - v) <= 2e-2 * np.linalg.norm(v), (alpha, s.grad, v)


def test_extreme_pair_saturates_and_counts() -> None:
    """Two robots 2^-16 m apart: (3.16)'s d^-3 / 3 is 9.4e13, beyond Q31.32."""
    p = HAlphaRobot(None, law=HAlphaLaw.POTENTIAL, gain=1.0, range_m=1.0)
    s = p.step([0.5, 0.5], [[0.5 + 2.0**-16, 0.5]])
    assert "saturated" in s.flags and s.sat_step > 0
    assert s.grad[0] > 0  # repelled: u points away (-x), dH/dp = -2 u > 0


@pytest.mark.parametrize("alpha", [0.5, 0.75])
def test_robot_next_to_a_grid_centre(alpha: float) -> None:
    """1/2 <= alpha < 1: w_i grows without bound as a grid centre nears
    p_i (w_i |p_i - q| stays bounded); one LSB off a centre the weight
    there is ~2^40 and the sum still agrees with the reference."""
    q = halpha.grid(PARAMS.env, PARAMS.pitch)
    P = ROBOTS.copy()
    P[0] = q[1234] + np.array([2.0**-16, 0.0])
    s = HAlphaRobot(PARAMS, alpha=alpha).step(P[0], P[1:], a=A)
    ref = halpha.gradient(P, q, cov_ref.phi_hat(PARAMS, A, q), PARAMS.pitch, alpha)[0]
    assert s.sat_step == 0
    assert np.linalg.norm(s.grad - ref) <= 1e-6 * np.linalg.norm(ref), (s.grad, ref)
