"""The checks of test_identify_truth over seeds 1-6 (slow: 15 s of CPU).

The herds are identified from their simulated East-North positions (the
CSV / WGS84 path is covered by the seed-1 herds and adds 5e-5 m)."""

from __future__ import annotations

import numpy as np
import pytest

from herd import sim
from herd.basis import grid_basis
from herd.geodesy import Frame
from herd.identify_batch import fit
from herd.regressors import build
from herd.resample import Synced
from herd.whiteness import score

SEEDS = range(1, 7)


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt((x ** 2).sum(axis=-1).mean()))


@pytest.mark.slow
@pytest.mark.parametrize(("agents", "force_tol"), [(3, 0.15), (10, 0.30)])
def test_damping_force_and_whiteness_over_seeds(agents: int, force_tol: float) -> None:
    a_err, f_err, white = [], [], []
    for seed in SEEDS:
        model, run = sim.herd_run(agents, 4000, seed)
        T = run.pos.shape[0]
        sync = Synced(model.ids, np.arange(T, dtype=float), run.pos,
                      np.ones((T, agents), dtype=bool), Frame(model.lat0, model.lon0), 1.0)
        for i, ag in enumerate(model.agents):
            f = fit(build(sync, ag.id, grid_basis(run.pos[:, i])))
            st = f.reg.steps
            truth = run.social[st, i] + run.env[st, i]
            a_err.append(f.theta[0] - ag.a)
            f_err.append(_rms(f.force() - truth) / _rms(truth))
            white.append(min(score(f.residual).values()))
    print(f"{agents} animals, seeds 1-6: |a error| max {np.abs(a_err).max():.4f}"
          f" mean {np.mean(a_err):+.4f}; force error max {max(f_err):.3f};"
          f" residual whiteness min {min(white):.0f} %")
    assert np.abs(a_err).max() < 0.02
    assert max(f_err) < force_tol
    # measured: |a error| max 0.0125 (3) and 0.0194 (10, mean -0.0053); force
    # error max 10.2 % and 14.6 %; residual whiteness min 80 % and 82 %
    assert min(white) >= 80.0
