"""The whole-swarm integrators of hil/reference/coverage_exact.py: the exact
step against scipy's matrix exponential, and, over the Sec. 4.8 consensus
set-up, the per-robot implicit (Jacobi) step the firmware takes against the
exact flow of the linear part, and the thesis-literal explicit Euler step.

The closed-loop runs go through ``python -m hil.reference.coverage_exact`` in
a subprocess with one BLAS thread: the exact step's 180 x 180
eigendecomposition per step is 30x slower with OpenBLAS's threads on a
loaded two-core machine, and the results do not depend on it."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from functools import cache

import numpy as np
import pytest
from scipy.linalg import expm

from hil.reference.coverage_exact import (
    SwarmLinear,
    euler_step,
    exact_step,
    phi1,
    stacked_system,
    thesis_4_8,
)
from tests.firmware.build_helpers import REPO


def _random_linear(rng: np.random.Generator, n: int, m: int) -> SwarmLinear:
    F = np.zeros((n, m, m))
    Lam = np.zeros((n, m, m))
    lam = np.zeros((n, m))
    a = rng.uniform(1.0, 50.0, size=m)
    for i in range(n):
        g = rng.normal(size=(m, 2)) * 0.1
        F[i] = g @ g.T
        k = rng.uniform(0.0, 5.0, size=(4, m))
        Lam[i] = k.T @ k
        lam[i] = Lam[i] @ a
    W = np.triu(rng.uniform(0.0, 0.4, size=(n, n)) * (rng.uniform(size=(n, n)) < 0.5), 1)
    return SwarmLinear(F, Lam, lam, W + W.T)


def test_exact_step_is_the_matrix_exponential() -> None:
    """a+ = [I 0] expm(dt [[-M, b], [0, 0]]) [a; 1] (the augmented form of
    a' = -M a + b), before the projection."""
    rng = np.random.default_rng(5)
    p = thesis_4_8(True).params
    n, m = 4, 9
    lin = _random_linear(rng, n, m)
    a0 = rng.uniform(50.0, 150.0, size=(n, m))  # well above a_min: no clipping
    M, b = stacked_system(p, lin)
    aug = np.zeros((n * m + 1, n * m + 1))
    aug[:-1, :-1] = -M
    aug[:-1, -1] = b
    want = (expm(p.dt * aug) @ np.append(a0.ravel(), 1.0))[:-1]
    got = exact_step(p, a0, lin)
    assert got.ravel() == pytest.approx(want, rel=1e-10)


def test_phi1_limit() -> None:
    mu = np.array([0.0, 1e-14, 1e-3, 1.0, 100.0])
    got = phi1(mu, 0.01)
    assert got[0] == 0.01 and got[1] == pytest.approx(0.01)
    assert got[2:] == pytest.approx(-np.expm1(-mu[2:] * 0.01) / mu[2:], rel=1e-15)


def test_euler_step_is_the_explicit_one() -> None:
    rng = np.random.default_rng(6)
    p = thesis_4_8(True).params
    lin = _random_linear(rng, 3, 9)
    a0 = rng.uniform(50.0, 150.0, size=(3, 9))
    M, b = stacked_system(p, lin)
    want = np.maximum(a0.ravel() + p.dt * (b - M @ a0.ravel()), p.a_min)
    assert euler_step(p, a0, lin).ravel() == pytest.approx(want, rel=1e-14)


@cache
def _runs() -> dict[str, list[float]]:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    proc = subprocess.run(
        [sys.executable, "-m", "hil.reference.coverage_exact", "--controller", "consensus",
         "--seed", "1", "--run", "jacobi:300", "--run", "exact:300", "--run", "euler:100"],
        cwd=REPO, env=env, capture_output=True, text=True, timeout=1800, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out: dict[str, list[float]] = json.loads(proc.stdout)
    return out


def test_jacobi_and_exact_learn_alike() -> None:
    """Over 3 s (300 steps of 0.01 s) of the Sec. 4.8 consensus controller both
    integrators take the mean |a_i - a| down by more than 10x.  Measured:
    141.3 -> 69.4 (1 s), 24.6 (2 s), 7.01 (3 s) for Jacobi; 141.3 -> 55.0,
    13.3, 2.44 for the exact flow."""
    runs = _runs()
    jac, ex = np.array(runs["jacobi"]), np.array(runs["exact"])
    assert len(jac) == len(ex) == 301
    assert jac[0] == pytest.approx(ex[0]) and jac[0] == pytest.approx(141.28, rel=1e-3)
    for trace in (jac, ex):
        assert trace[300] < trace[0] / 10
        assert np.all(np.diff(trace) <= 1e-9 * trace[0])  # never increases
    # the same trend: Jacobi lags the exact flow, within a factor 4 at 3 s
    # (measured 2.9) and 2 at 1 s (measured 1.26)
    assert ex[100] < jac[100] < 2 * ex[100]
    assert ex[300] < jac[300] < 4 * ex[300]


def test_explicit_euler_diverges_at_these_gains() -> None:
    """The thesis's fixed-step explicit solver at dt = 0.01 s: the data term's
    stiffness gamma dt lambda_max(Lambda^dt) = gamma dt^2 lambda_max(Lambda)
    passes explicit Euler's limit of 2 within 0.1 s (measured on the Jacobi
    run's paths: 2.5 at step 10, 26 at 1 s), and the mean |a_i - a| grows
    within 1 s (measured 141.3 -> 393.5) where the implicit step takes it to
    69.4."""
    runs = _runs()
    eul = np.array(runs["euler"])
    assert len(eul) == 101
    assert eul[100] > 2 * eul[0]
    assert runs["jacobi"][100] < eul[0] / 1.5
