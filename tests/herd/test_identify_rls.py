"""Algorithm 4 (7.18)-(7.20) against Algorithm 3."""

from __future__ import annotations

import numpy as np
import pytest

from herd.identify_batch import fit
from herd.identify_rls import rls
from tests.herd.conftest import Case


def test_rls_forgetting_one_equals_batch_at_the_end(herd3: Case) -> None:
    # Started from Algorithm 3 on its first n0 steps (the first 2p, 4p, ...
    # that determine every parameter), lambda = 1: measured largest
    # difference of the column-scaled parameters 1.4e-8 of the largest
    # (agent 1; 4e-10 and 4e-9 for the others) and of the one-step
    # predictions 7e-9: round-off of the normal equations at cond ~5e4 and
    # of 3800 rank-2 updates.
    for a, e in herd3.res.summary["agents"].items():
        r = e["rls"]
        assert r["lambda"] == 1.0
        assert r["max_param_diff_vs_batch"] < 1e-6, (a, r)
        assert r["max_prediction_diff_vs_batch"] < 1e-7, (a, r)


def test_rls_from_a_prior_is_batch_with_a_ridge(herd3: Case) -> None:
    # theta = 0, P = delta I (scaled units): the end is the minimiser of
    # |Y - Phi theta|^2 + |D theta|^2 / delta; measured prediction difference
    # from Algorithm 3 5e-6 at delta = 1e6.
    reg = herd3.res.agents[0].fit.reg
    b = herd3.res.agents[0].fit
    r = rls(reg, 1.0, "prior", delta=1e6)
    pb = reg.phi @ b.theta
    assert np.abs(reg.phi @ r.theta - pb).max() / np.abs(pb).max() < 1e-4
    assert abs(r.theta[0] - b.theta[0]) < 1e-5


def test_forgetting_follows_a_change(herd3: Case) -> None:
    # Two halves with different damping: lambda < 1 ends near the second
    # half's fit, lambda = 1 near the whole track's.
    reg = herd3.res.agents[1].fit.reg
    n = reg.n_steps
    y = reg.y.copy()
    half = np.r_[np.zeros(n // 2), np.ones(n - n // 2)].astype(bool)
    vel = reg.phi[:, 0]
    y[np.r_[half, half]] += 0.1 * vel[np.r_[half, half]]     # a + 0.1 from the middle on
    from dataclasses import replace
    changed = replace(reg, y=y)
    whole = fit(changed).theta[0]
    forget = rls(changed, 0.995, "batch").theta[0]
    keep = rls(changed, 1.0, "batch").theta[0]
    a0 = herd3.res.agents[1].fit.theta[0]
    assert abs(keep - whole) < 1e-8
    assert abs(forget - (a0 + 0.1)) < 0.03 < abs(whole - (a0 + 0.1))


def test_bad_forgetting_factor() -> None:
    with pytest.raises(ValueError):
        rls(None, 1.5)  # type: ignore[arg-type]
