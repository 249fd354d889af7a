"""The whiteness test (7.21) and its 90 % interval."""

from __future__ import annotations

import math

import numpy as np

from herd.whiteness import autocov, passes, score


def test_interval_is_1_645_sigma() -> None:
    x = np.random.default_rng(0).standard_normal((1000, 2))
    ac = autocov(x, 10)
    tau = ac.lags[0]
    assert math.isclose(ac.band[0, 0, 0], 1.6448536 * ac.k0[0, 0] / math.sqrt(1000 - tau),
                        rel_tol=1e-6)
    # cross components use sqrt(K_EE(0) K_NN(0))
    assert math.isclose(ac.band[0, 0, 1], 1.6448536 * math.sqrt(ac.k0[0, 0] * ac.k0[1, 1])
                        / math.sqrt(1000 - tau), rel_tol=1e-6)


def test_autocovariance_is_7_21() -> None:
    x = np.random.default_rng(1).standard_normal((50, 2))
    ac = autocov(x, 5)
    tau = 3
    want = sum(np.outer(x[t - tau], x[t]) for t in range(tau, 50)) / (50 - tau)
    np.testing.assert_allclose(ac.k[tau - 1], want, rtol=1e-12)


def test_white_noise_passes_and_a_walk_fails() -> None:
    rng = np.random.default_rng(2)
    w = rng.standard_normal((4000, 2))
    s = score(w)
    # about 90 % inside; measured EE 86, EN 96, NE 92, NN 87 for this seed
    assert passes(s) and min(s.values()) >= 80
    v = np.zeros_like(w)
    for t in range(1, len(w)):
        v[t] = 0.9 * v[t - 1] + w[t]
    s = score(v)
    # an AR(1) of 0.9: 0.9^tau leaves the interval only after ~30 lags;
    # measured EE 28, EN 37, NE 9, NN 8
    assert max(s.values()) < 50 and not passes(s)
