"""The data weighting past N_w = 2^forget_shift steps, compared step by step
with the reference: the forgetting (and window) branch over 5 N_w steps,
for every data weighting and two laws, on a robot among moving neighbours
(the equivalence suite's cases are mostly shorter than N_w)."""

from __future__ import annotations

import numpy as np
import pytest

from hil.bindings.coverage_core import CoverageRobot
from hil.problem.coverage_params import CoverageParams, DataWeight, Law, grid_basis, square
from hil.problem.qformat import FX_ONE, quantise, to_fx
from hil.reference import coverage as ref
from tests.support.coverage_tolerances import AHAT_ABS, AHAT_REL, CENTROID_TOL_M

SIDE = 2.44
FORGET_SHIFT = 3  # N_w = 8 steps
STEPS = 5 << FORGET_SHIFT


@pytest.mark.parametrize("law", [Law.LMS, Law.GRADIENT])
@pytest.mark.parametrize("weight", list(DataWeight))
def test_forgetting_branch_matches_the_reference(weight: DataWeight, law: Law) -> None:
    mu, sig = grid_basis(SIDE, 3, 0.37)
    p = CoverageParams(env=square(SIDE), mu=mu, sigma=sig, gamma=1.0, zeta=0.1, a_min=1.0,
                       pitch=0.05, forget_shift=FORGET_SHIFT, law=law,
                       data_weight=weight).quantised()
    a = np.ones(9)
    a[2] = a[6] = 200.0
    rng = np.random.default_rng(11)
    core = CoverageRobot(p)
    st = ref.RobotState.initial(p)
    pos = quantise(np.array([1.2, 1.1]))
    compared = past_nw = 0
    worst_rel = 0.0
    for t in range(STEPS):
        others = quantise(rng.uniform(0.2, SIDE - 0.2, size=(5, 2)))
        nb_fx = [[to_fx(max(p.a_min, x * rng.uniform(0.8, 1.2))) for x in a] for _ in range(5)]
        nb_ref = [np.array(v, dtype=np.float64) / FX_ONE for v in nb_fx]
        phi = to_fx(float(ref.phi_hat(p, a, pos)[0]) * (1 + 0.05 * rng.standard_normal())) / FX_ONE
        out = core.step(pos, max(phi, 0.0), others, nb_fx)
        res = ref.step(p, st, pos, max(phi, 0.0), others, nb_ref)
        err = np.abs(out.a_hat - res.a_hat)
        rel = err / np.maximum(np.abs(res.a_hat), 1e-300)
        assert np.all((rel <= AHAT_REL) | (err <= AHAT_ABS)), (t, out.a_hat, res.a_hat)
        assert float(np.hypot(*(out.waypoint - res.waypoint))) <= CENTROID_TOL_M, t
        assert out.sat_step == 0
        worst_rel = max(worst_rel, float(rel.max()))
        compared += 1
        past_nw += t >= (1 << FORGET_SHIFT)
        # wander: half way to the waypoint plus a push, so the data keep changing
        pos = quantise(np.clip(0.5 * (pos + out.waypoint) + rng.normal(0, 0.2, 2), 0.1, SIDE - 0.1))
    assert compared == STEPS and past_nw == STEPS - (1 << FORGET_SHIFT)
    assert worst_rel <= AHAT_REL
