"""Phi and Y of (7.13)-(7.15): with the true parameters and the true basis
the residual (7.17) is exactly the noise the simulation drew."""

from __future__ import annotations

import numpy as np

from herd import synthetic
from herd.basis import Basis
from herd.geodesy import Frame
from herd.regressors import build
from herd.resample import Synced
from herd.simulate import simulate


def test_true_parameters_leave_exactly_the_noise() -> None:
    m = synthetic.true_model(3, 7)
    run = simulate(m, synthetic.start_positions(3, 7), np.zeros((3, 2)), 300,
                   np.random.default_rng(7))
    T = run.pos.shape[0]
    sync = Synced(m.ids, np.arange(T, dtype=float), run.pos, np.ones((T, 3), bool),
                  Frame(0.0, 0.0), 1.0)
    for i, ag in enumerate(m.agents):
        reg = build(sync, ag.id, Basis(ag.centers, ag.sigma, 0.0, (0, 0), 0))
        theta = np.r_[ag.a, [ag.theta1[j] for j in reg.others], [ag.theta2[j] for j in reg.others],
                      ag.theta_u, ag.theta_v]
        w = reg.rows_at(reg.y - reg.phi @ theta)
        # measured 2e-14
        np.testing.assert_allclose(w, run.noise[reg.steps, i], atol=1e-12)
        np.testing.assert_allclose(reg.rows_at(reg.phi[:, reg.blocks()["social"]]
                                               @ theta[reg.blocks()["social"]]),
                                   run.social[reg.steps, i], atol=1e-14)
        assert reg.phi.shape == (2 * (T - 2), 1 + 4 + 2 * len(ag.sigma))
