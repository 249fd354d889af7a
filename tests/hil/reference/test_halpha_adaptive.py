"""The adaptive H_alpha reference (hil.reference.halpha_adaptive) against the
thesis's results for §4.5 and independent expectations.

Set-up of the convergence tests (the issue's): 10 robots in the unit square,
the 3 x 3 Gaussian basis of sim20 (sigma = 0.18), a = [100, 0.1, ..., 0.1,
100], alpha = -1 (minimum variance), K = 3 I, gamma = 100, a_min = 0.1, dt =
0.01 s, 1000 steps, the grid at pitch 0.04.  Gamma = 1e4 I: kappa_i is small
here (|kappa_i| ~ 0.01, so lambda_max(Lambda) ~ 1e-4 after a few seconds),
and the adaptation needs a large Gamma to learn within the run.  zeta =
1e-3, so that dt Gamma zeta = 0.1 per neighbour: the step takes the
neighbours' a_j of the start of the step, and with dt Gamma zeta d >> 1 the
robot's own learning term is divided by that (the consensus then dominates
each step and the swarm learns slowly).  Measured (seed 1 start): with
consensus the mean parameter error falls from 141.3 to 8.6e-5 (1.6e6 x), the
mean gradient error |kappa_i^T (a_i - a)| from 0.432 to 3.6e-7 (1.2e6 x);
without (zeta = 0) the parameter error is still 85.2 after the same run
(the gradient error falls to 1.5e-3: Theorem 4.1's locally true
approximation, not a globally true one).  V falls at every step of both
runs (largest step change -2.5e-8, consensus; -1.1e-3, none).
"""

from __future__ import annotations

from dataclasses import replace
from functools import lru_cache

import numpy as np
import pytest

from hil.problem.coverage_params import grid_basis
from hil.reference import halpha
from hil.reference import halpha_adaptive as ha

UNIT = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]
PITCH = 0.04
Q = halpha.grid(UNIT, PITCH)
MU, SIGMA = grid_basis(1.0, 3, 0.18)
BASIS = np.exp(-((Q[:, None, :] - MU[None]) ** 2).sum(axis=2) / (2 * SIGMA**2)) \
    / (2 * np.pi * SIGMA**2)
A_TRUE = np.array([100.0] + [0.1] * 7 + [100.0])
STEPS = 1000
START = np.random.default_rng(1).uniform(0.05, 0.95, size=(10, 2))

SETUP = ha.AdaptiveSetup(q=Q, pitch=PITCH, alpha=-1.0, basis=BASIS, a_true=A_TRUE, k=3.0,
                         gain=1e4, gamma=100.0, zeta=1e-3, a_min=0.1, dt=0.01)


@lru_cache(maxsize=2)
def run(zeta: float) -> ha.AdaptiveRun:
    return ha.run(replace(SETUP, zeta=zeta), START, STEPS)


def fd(fun: object, x: np.ndarray, eps: float) -> np.ndarray:
    """Central differences of the scalar ``fun`` in every entry of ``x``."""
    assert callable(fun)
    out = np.zeros_like(x)
    for idx in np.ndindex(x.shape):
        xp, xm = x.copy(), x.copy()
        xp[idx] += eps
        xm[idx] -= eps
        out[idx] = (fun(xp) - fun(xm)) / (2 * eps)
    return out


@pytest.mark.parametrize("alpha", [-1.0, -5.0, 2.0])
def test_kappa_against_central_differences(alpha: float) -> None:
    """kappa_i[j] = d/dp_i of H_alpha with phi = K_j (a = e_j: H is linear in
    a, so that difference is exact), and kappa_i^T a = dH/dp_i with phi = K^T
    a, both against central differences of H_alpha in p."""
    setup = replace(SETUP, alpha=alpha)
    rng = np.random.default_rng(7)
    P = rng.uniform(0.1, 0.9, size=(5, 2))
    kap = ha.kappa(setup, P)
    for i in (0, 3):
        for j in (0, 4, 8):
            num = fd(lambda p, i=i, j=j: halpha.cost(
                np.vstack([P[:i], p[None], P[i + 1:]]), Q, BASIS[:, j], PITCH, alpha),
                P[i].copy(), 1e-6)
            assert np.allclose(kap[i, j], num, rtol=1e-5, atol=1e-9), (i, j, kap[i, j], num)
        a = rng.uniform(0.1, 100.0, size=9)
        num = fd(lambda p, i=i, a=a: halpha.cost(
            np.vstack([P[:i], p[None], P[i + 1:]]), Q, BASIS @ a, PITCH, alpha),
            P[i].copy(), 1e-6)
        assert np.allclose(kap[i].T @ a, num, rtol=1e-5, atol=1e-9)
    # the same gradient from H_alpha's own mass and centroid
    a = rng.uniform(0.1, 100.0, size=9)
    assert np.allclose(np.einsum("nmd,m->nd", kap, a),
                       halpha.gradient(P, Q, BASIS @ a, PITCH, alpha), rtol=1e-10)


def test_kappa_one_is_the_swarm_kappa_of_that_robot() -> None:
    P = np.random.default_rng(3).uniform(0.1, 0.9, size=(6, 2))
    assert np.allclose(ha.kappa_one(SETUP, P[2], np.delete(P, 2, axis=0)),
                       ha.kappa(SETUP, P)[2], rtol=1e-12)


def test_the_step_solves_the_backward_euler_equation() -> None:
    """Away from the projection, a+ satisfies (a+ - a) / dt = -Gamma (k kappa
    kappa^T a+ + gamma (Lambda+ a+ - lambda+) + zeta sum_j (a+ - a_j))."""
    rng = np.random.default_rng(5)
    kap = rng.normal(0.0, 0.05, size=(9, 2))
    a = rng.uniform(5.0, 50.0, size=9)
    Lam0 = np.eye(9) * 1e-4
    lam0 = rng.uniform(0.0, 1e-3, size=9)
    nb = rng.uniform(5.0, 50.0, size=(3, 9))
    grad = rng.normal(0.0, 0.5, size=2)
    setup = replace(SETUP, zeta=0.01, gain=100.0)
    a1, Lam1, lam1 = ha.robot_update(setup, kap, a, Lam0, lam0, grad, 1.0, nb)
    assert np.all(a1 > setup.a_min)
    assert np.allclose(Lam1, Lam0 + setup.dt * kap @ kap.T)
    assert np.allclose(lam1, lam0 + setup.dt * kap @ grad)
    rhs = -setup.gain * (setup.k * kap @ kap.T @ a1 + setup.gamma * (Lam1 @ a1 - lam1)
                         + setup.zeta * (a1[None, :] - nb).sum(axis=0))
    assert np.allclose((a1 - a) / setup.dt, rhs, rtol=1e-9, atol=1e-9)


def test_consensus_learns_the_true_parameters() -> None:
    """Theorem 4.2 with Corollary 4.2 (§4.5: 'analogous results'): the
    parameter error and the gradient error each fall by >= 100 x, and all
    robots agree."""
    r = run(SETUP.zeta)
    print(f"consensus: parameter error {r.param_error[0]:.4g} -> {r.param_error[-1]:.3g}, "
          f"gradient error {r.grad_error[0]:.4g} -> {r.grad_error[-1]:.3g}")
    assert r.param_error[-1] <= r.param_error[0] / 100.0
    assert r.grad_error[-1] <= r.grad_error[0] / 100.0
    assert np.ptp(r.a_hat[-1], axis=0).max() < 1e-2 * A_TRUE.max()
    # measured 8.6e-5 and 3.6e-7: 100 x the 100 x requirement still holds
    assert r.param_error[-1] < 1e-2 and r.grad_error[-1] < 1e-5


def test_without_consensus_the_parameters_do_not_converge() -> None:
    """zeta = 0: each robot learns only along its own kappa_i (rank 2 per
    instant), so a_i does not reach a (measured 85.2 after the run, against
    8.6e-5 with consensus)."""
    r = run(0.0)
    print(f"no consensus: parameter error {r.param_error[0]:.4g} -> {r.param_error[-1]:.3g}")
    assert r.param_error[-1] > 10.0
    assert r.param_error[-1] > 1e4 * run(SETUP.zeta).param_error[-1]


@pytest.mark.parametrize("zeta", [SETUP.zeta, 0.0])
def test_lyapunov_function_does_not_rise(zeta: float) -> None:
    """V = H_alpha + sum 1/2 |a_i - a|^2 / Gamma: dV/dt <= 0 (the proof of
    Theorem 4.2) at sampled states, and the discrete V non-increasing at
    every step up to float rounding (1e-12 V_0; measured: V falls at every
    step).  Not a theorem of the discrete step: the step is backward Euler
    in the parameters and forward Euler in p; measured."""
    r = run(zeta)
    rise = float(np.diff(r.V).max())
    print(f"zeta {zeta}: largest step change of V {rise:.3g} (V_0 {r.V[0]:.4g})")
    assert rise <= 1e-12 * r.V[0]
    assert r.V[-1] < r.V[0]
    setup = replace(SETUP, zeta=zeta)
    for t in (0, 10, 100, 500):
        st = ha.AdaptiveState.initial(setup, r.P[t])
        st.a_hat = r.a_hat[t].copy()
        assert ha.v_dot(setup, st) <= 0.0


def test_v_dot_matches_the_flow() -> None:
    """v_dot (the proof's formula) against the time derivative of V along a
    short stretch integrated with a small step (no projection active: a_hat
    well above a_min)."""
    setup = replace(SETUP, dt=1e-5, zeta=1e-3, gain=1.0)
    st = ha.AdaptiveState.initial(setup, START)
    st.a_hat = np.tile(A_TRUE, (10, 1)) + np.random.default_rng(2).uniform(1, 20, (10, 9))
    st.Lam = np.tile(np.eye(9) * 1e-4, (10, 1, 1))
    st.lam = np.einsum("nmk,k->nm", st.Lam, A_TRUE)
    v0, vd = ha.lyapunov(setup, st), ha.v_dot(setup, st)
    st1 = ha.step(setup, st)
    assert vd < 0.0
    assert (ha.lyapunov(setup, st1) - v0) / setup.dt == pytest.approx(vd, rel=2e-2)


def test_setup_is_validated() -> None:
    with pytest.raises(ValueError):
        replace(SETUP, alpha=0.0)
    with pytest.raises(ValueError):
        replace(SETUP, a_min=0.0)
    with pytest.raises(ValueError):
        replace(SETUP, basis=BASIS[:, :3])
