"""The H_alpha reference (hil.reference.halpha) against independent
expectations: central differences of H_alpha, the Voronoi law in the limit
alpha -> -inf, the closed form at alpha = 1, and the potential field's
controller against differences of its cost."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.stats import norm

from hil.reference import halpha

UNIT = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]
PITCH = 0.02
Q = halpha.grid(UNIT, PITCH)
PHI = halpha.gaussian_phi([[0.2, 0.2], [0.8, 0.8]], 0.2)(Q)  # §3.5's two Gaussians


def robots(seed: int, n: int = 6) -> np.ndarray:
    return np.random.default_rng(seed).uniform(0.05, 0.95, size=(n, 2))


def fd_gradient(P: np.ndarray, alpha: float, eps: float = 1e-6) -> np.ndarray:
    out = np.zeros_like(P)
    for i in range(P.shape[0]):
        for k in range(2):
            pp, pm = P.copy(), P.copy()
            pp[i, k] += eps
            pm[i, k] -= eps
            out[i, k] = (halpha.cost(pp, Q, PHI, PITCH, alpha)
                         - halpha.cost(pm, Q, PHI, PITCH, alpha)) / (2 * eps)
    return out


def test_grid_covers_the_square() -> None:
    assert Q.shape == (50 * 50, 2)
    # each unit Gaussian keeps (Phi(4) - Phi(-1))^2 of its mass in the square
    inside = (norm.cdf(4.0) - norm.cdf(-1.0)) ** 2
    assert PHI.sum() * PITCH**2 == pytest.approx(2 * inside, rel=1e-3)


@pytest.mark.parametrize("alpha", [-20.0, -5.0, -1.0, -0.5, 0.5, 1.0, 2.0, 5.0])
@pytest.mark.parametrize("seed", [1, 2])
def test_gradient_matches_central_differences(alpha: float, seed: int) -> None:
    P = robots(seed)
    g = halpha.gradient(P, Q, PHI, PITCH, alpha)
    fd = fd_gradient(P, alpha)
    for i in range(P.shape[0]):
        cos = float(g[i] @ fd[i] / (np.linalg.norm(g[i]) * np.linalg.norm(fd[i])))
        mag = abs(np.linalg.norm(g[i]) / np.linalg.norm(fd[i]) - 1.0)
        # (3.4) is the exact derivative of the grid sum: central differences
        # agree to their own truncation and rounding (~1e-8 measured)
        assert 1.0 - cos <= 1e-9, (alpha, i, cos)
        assert mag <= 1e-5, (alpha, i, mag)


def test_alpha_to_minus_infinity_is_the_voronoi_law() -> None:
    """g_alpha -> min_i f_i: the gradient approaches M_i (p_i - C_i) over the
    (grid) Voronoi cells, the closer the more negative alpha."""
    P = robots(3)
    v = halpha.voronoi_gradient(P, Q, PHI, PITCH)
    errs = []
    for alpha in (-5.0, -20.0, -100.0, -1000.0):
        g = halpha.gradient(P, Q, PHI, PITCH, alpha)
        errs.append(float(np.abs(g - v).max() / np.abs(v).max()))
    assert all(b < a for a, b in itertools.pairwise(errs)), errs
    assert errs[-1] < 1e-2, errs
    assert halpha.cost(P, Q, PHI, PITCH, -1000.0) == pytest.approx(
        halpha.voronoi_cost(P, Q, PHI, PITCH), rel=1e-2)


def test_large_alpha_is_numerically_safe() -> None:
    P = robots(4)
    for alpha in (-1e4, 1e4):
        assert np.all(np.isfinite(halpha.gradient(P, Q, PHI, PITCH, alpha)))
        assert np.isfinite(halpha.cost(P, Q, PHI, PITCH, alpha))
    # a robot exactly on a grid centre (f = 0) is finite too
    P[0] = Q[123]
    assert np.all(np.isfinite(halpha.gradient(P, Q, PHI, PITCH, -1.0)))


def test_alpha_one_is_every_robot_serving_all_of_q() -> None:
    """g_1 = sum_i f_i: every robot's gradient is M (p_i - C) with the mass
    and centroid of phi over the whole of Q."""
    P = robots(5)
    m = PHI.sum() * PITCH**2
    c = (Q * PHI[:, None]).sum(axis=0) * PITCH**2 / m
    np.testing.assert_allclose(halpha.gradient(P, Q, PHI, PITCH, 1.0), m * (P - c), rtol=1e-12)


def test_alpha_zero_is_refused() -> None:
    with pytest.raises(ValueError, match="alpha = 0"):
        halpha.cost(robots(1), Q, PHI, PITCH, 0.0)


def test_potential_law_is_the_descent_of_its_cost() -> None:
    """(3.16) = -(k/2) dH_pot/dp_i with H_pot of (3.14)-(3.15)."""
    P = robots(6, n=10)
    law = halpha.potential_law(P, k=1.0)
    eps = 1e-7
    fd = np.zeros_like(P)
    for i in range(P.shape[0]):
        for k in range(2):
            pp, pm = P.copy(), P.copy()
            pp[i, k] += eps
            pm[i, k] -= eps
            fd[i, k] = (halpha.potential_cost(pp) - halpha.potential_cost(pm)) / (2 * eps)
    np.testing.assert_allclose(law, -0.5 * fd, rtol=1e-5, atol=1e-6 * np.abs(fd).max())


def test_potential_pair_is_at_rest_at_one_third() -> None:
    """Two robots: (3.16) vanishes at |p_j - p_i| = 1/3, repels closer and
    attracts farther."""
    for d, sign in ((1 / 3, 0.0), (0.2, -1.0), (0.5, 1.0)):
        v = halpha.potential_law(np.array([[0.0, 0.0], [d, 0.0]]))
        if sign == 0.0:
            assert abs(v[0, 0]) < 1e-9
        else:
            assert np.sign(v[0, 0]) == sign  # robot 0 moves toward (+) or away (-)
