"""Long runs stay sound: 100,000 steps without overflow, saturation or drift.

The literal discrete law a + gamma (lambda - Lambda a), with Lambda summing
K K^T for ever, diverges once gamma * lambda_max(Lambda) passes 2 and its sums
overflow any fixed format.  The firmware bounds the data weight (uniform for
N_w = 2^forget_shift steps, then forgetting) and bounds the learning gain by
the data, gamma / (c0 + tr Lambda), and the consensus gain by the graph; this
test shows both that a remedy is needed and that this one works.
"""

from __future__ import annotations

import numpy as np
import pytest

from hil.bindings.coverage_core import LAMBDA_LEN, CoverageRobot
from hil.problem.coverage_params import CoverageParams, DataWeight, Law, grid_basis, square
from hil.problem.qformat import FX_ONE, quantise, to_fx
from hil.reference import coverage as ref
from tests.support.reports import MaxRecorder

STEPS = 100_000
SIDE = 2.44


# the literal law's gain in the divergence test (the old swarmbot-sim16 value)
GAMMA_LITERAL = 0.05


def sim16_params(forget_shift: int = 12, law: Law = Law.LMS,
                 data_weight: DataWeight = DataWeight.UNIFORM_FORGET) -> CoverageParams:
    mu, sig = grid_basis(SIDE, 3, 0.37)
    return CoverageParams(env=square(SIDE), mu=mu, sigma=sig, gamma=1.0, zeta=0.1, a_min=1.0,
                          pitch=0.02, forget_shift=forget_shift, law=law,
                          data_weight=data_weight).quantised()


def a_true() -> np.ndarray:
    a = np.ones(9)
    a[2] = a[6] = 200.0
    return a


def test_literal_update_diverges_without_the_remedy() -> None:
    """The thesis's discrete law with Lambda summing for ever, on a robot that
    wanders over the arena: without the projection it diverges as soon as
    gamma * lambda_max(Lambda) passes 2; with the projection it cannot go
    negative but drifts far beyond the true parameters."""
    p = sim16_params()
    a = a_true()
    rng = np.random.default_rng(0)
    pts = rng.uniform(0.2, 2.2, size=(3000, 2))
    ks = ref.basis(p, pts)
    # no projection
    Lam = np.zeros((9, 9))
    lam = np.zeros(9)
    ah = np.full(9, p.a_min)
    diverged_at = None
    for t in range(ks.shape[0]):
        k = ks[t]
        Lam += np.outer(k, k)
        lam += k * float(k @ a)
        ah = ah + GAMMA_LITERAL * (lam - Lam @ ah)
        if np.abs(ah).max() > 1e6:
            diverged_at = t
            break
    assert diverged_at is not None, "the literal law was expected to diverge"
    assert GAMMA_LITERAL * np.linalg.eigvalsh(Lam).max() > 2.0
    # with the projection of (5.7)
    Lam[:] = 0.0
    lam[:] = 0.0
    ah = np.full(9, p.a_min)
    for t in range(ks.shape[0]):
        k = ks[t]
        Lam += np.outer(k, k)
        lam += k * float(k @ a)
        ah = np.maximum(ah + GAMMA_LITERAL * (lam - Lam @ ah), p.a_min)
    assert ah.max() > 5.0 * a.max()


def long_run(p: CoverageParams, steps: int, seed: int = 7) -> tuple[list[CoverageRobot], float]:
    """Three robots for ``steps`` steps with 5 % noise on phi, pushed to new
    places every 5000 steps; asserts no step saturates.  Returns the robots
    and the largest a-hat seen."""
    a = a_true()
    rng = np.random.default_rng(seed)
    n = 3
    robots = [CoverageRobot(p) for _ in range(n)]
    pos = quantise(rng.uniform(0.2, 2.2, size=(n, 2)))
    a_max_seen = 0.0
    for t in range(steps):
        if t % 5000 == 4999:
            # a disturbance (robots pushed) keeps the data changing
            pos = quantise(rng.uniform(0.2, 2.2, size=(n, 2)))
        shared = [r.a_hat_fx for r in robots]
        nxt = pos.copy()
        for i, r in enumerate(robots):
            others = [j for j in range(n) if j != i]
            phi = float(ref.phi_hat(p, a, pos[i])[0]) * (1.0 + 0.05 * rng.standard_normal())
            out = r.step(pos[i], to_fx(max(phi, 0.0)) / FX_ONE, pos[others],
                         [shared[j] for j in others])
            assert out.sat_step == 0, f"step {t} robot {i} saturated: {out.flags}"
            d = out.waypoint - pos[i]
            nxt[i] = pos[i] + 0.5 * d
            a_max_seen = max(a_max_seen, float(out.a_hat.max()))
        pos = quantise(nxt)
    return robots, a_max_seen


def check_bounded(p: CoverageParams, robots: list[CoverageRobot], steps: int) -> float:
    """Lambda and lambda within their format bounds, a-hat >= a_min; returns
    Lambda's largest entry as a fraction of its bound."""
    a = a_true()
    n_w = 1 << p.forget_shift
    lam_bound = n_w * (1 << 30)  # Lambda entries: N_w steps of g g^T <= 1, in Q30
    phi_max = float(ref.phi_hat(p, a, p.mu).max()) * 1.1
    for r in robots:
        assert r.saturations == 0
        st = r.state
        assert all(0 <= st.Lambda[k] <= lam_bound for k in range(LAMBDA_LEN))
        assert all(0 <= st.lambda_[k] <= n_w * phi_max * 2**24 for k in range(9))  # Q24
        assert st.steps == steps
        assert np.all(r.a_hat >= p.a_min)
    return max(max(r.state.Lambda[k] for k in range(LAMBDA_LEN)) for r in robots) / lam_bound


def test_hundred_thousand_steps_no_overflow_no_saturation_bounded() -> None:
    p = sim16_params()
    a = a_true()
    robots, a_max_seen = long_run(p, STEPS)
    frac = check_bounded(p, robots, STEPS)
    # bounded: with 5 % noise on phi no estimate passes the largest true
    # parameter by more than 1 % (measured: 200.39 of 200)
    assert a_max_seen < 1.01 * a.max()
    rec = MaxRecorder("coverage_longrun")
    rec.record("steps", STEPS)
    rec.record("a_hat_max", a_max_seen)
    rec.record("saturations", sum(r.saturations for r in robots))
    rec.record("Lambda_max_fraction_of_bound", frac)
    rec.write()


LAW_STEPS = 20_000  # about five windows of N_w = 4096 steps


@pytest.mark.parametrize(("law", "data_weight", "a_over", "rel_err"), [
    # The least-squares law (the fragile one in the thesis): its
    # P = (Lambda + K K^T / 2 + eps C^2)^-1 is rebuilt from the bounded
    # Lambda every step, so it is bounded by 1/eps in peak units.  It fits
    # the 5 % noise at the few places a settled robot samples, where the
    # gradient laws barely move: a-hat overshoots more (measured 210.9 ..
    # 213.2 of 200) and the final error is larger (measured <= 0.050).
    (Law.LEAST_SQUARES, DataWeight.UNIFORM_FORGET, 1.1, 0.1),
    (Law.LEAST_SQUARES, DataWeight.EXPONENTIAL, 1.1, 0.1),
    (Law.LEAST_SQUARES, DataWeight.WINDOW, 1.1, 0.1),
    (Law.GRADIENT, DataWeight.UNIFORM_FORGET, 1.05, 0.01),  # measured 200.4, 4e-4
    # (4.45) keeps no data: with gamma = 1 each step fits the last noisy
    # sample (measured 240.5 of 200, final error <= 0.047)
    (Law.INSTANT, DataWeight.UNIFORM_FORGET, 1.3, 0.1),
])
def test_laws_long_run_no_saturation_bounded(law: Law, data_weight: DataWeight,
                                             a_over: float, rel_err: float) -> None:
    p = sim16_params(law=law, data_weight=data_weight)
    robots, a_max_seen = long_run(p, LAW_STEPS)
    frac = check_bounded(p, robots, LAW_STEPS)
    assert a_max_seen < a_over * a_true().max(), f"a-hat reached {a_max_seen:.4g}"
    # and it has learnt: the final estimates are near a
    for r in robots:
        rel = float(np.linalg.norm(r.a_hat - a_true()) / np.linalg.norm(a_true()))
        assert rel < rel_err, f"relative parameter error {rel:.3g}"
    rec = MaxRecorder(f"coverage_longrun_{law.name.lower()}_{data_weight.name.lower()}")
    rec.record("steps", LAW_STEPS)
    rec.record("a_hat_max", a_max_seen)
    rec.record("Lambda_max_fraction_of_bound", frac)
    rec.write()
