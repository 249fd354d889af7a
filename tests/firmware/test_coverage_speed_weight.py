"""The speed data weighting of Sec. 4.7.3 (COV_DATA_SPEED), omega =
min(1, |p - p_prev|^2 / s^2) from the second step to the N_w-th, then 0:

* closed form on one robot: omega = 0 at the first step (no p_prev), the
  exact fraction for a move shorter than the pitch, 0 for a robot that
  stands still, 1 for a move longer than the pitch, nothing after N_w;
* step by step against the float reference, every law, on a random walk
  whose moves straddle the pitch (so most weights are fractions), and in
  the continuous mode (s = dt x 1 m/s) on the Sec. 4.8 set-up in closed loop;
* what it is for: a robot that has stopped adds nothing, so its data stay
  those of its path (the uniform weighting piles N_w samples on one point).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from hil.analysis.coverage_loop import mirrored_state
from hil.bindings.coverage_core import CoverageRobot
from hil.problem.coverage_params import CoverageParams, DataWeight, Law, grid_basis, square
from hil.problem.qformat import FX_ONE, quantise, to_fx
from hil.reference import coverage as ref
from hil.reference.coverage_exact import thesis_4_8
from tests.support.coverage_tolerances import AHAT_ABS, AHAT_REL, CENTROID_TOL_M

SIDE = 2.44
PITCH = 0.05
FORGET_SHIFT = 5  # N_w = 32 steps


def _params(law: Law = Law.LMS, forget_shift: int = FORGET_SHIFT) -> CoverageParams:
    mu, sig = grid_basis(SIDE, 3, 0.37)
    return CoverageParams(env=square(SIDE), mu=mu, sigma=sig, gamma=1.0, zeta=0.1, a_min=1.0,
                          pitch=PITCH, forget_shift=forget_shift, law=law,
                          data_weight=DataWeight.SPEED).quantised()


def _lambda(core: CoverageRobot) -> np.ndarray:
    return core.learning_state()[1]


def test_closed_form_weights_on_one_robot() -> None:
    p = _params(forget_shift=3)  # N_w = 8
    core = CoverageRobot(p)
    h = p.pitch

    def k_outer(q: np.ndarray) -> np.ndarray:
        k = ref.basis(p, q)[0]
        return np.outer(k, k)

    def close(a: np.ndarray, b: np.ndarray) -> bool:
        return bool(np.allclose(a, b, rtol=1e-4, atol=1e-6 * float(np.abs(b).max() + 1.0)))

    p0 = quantise(np.array([1.0, 1.1]))
    core.step(p0, 5.0, np.zeros((0, 2)), [])
    assert np.all(_lambda(core) == 0.0), "the first step has no p_prev: omega = 0"
    # a move of (0.6 h, 0.8 h) * 0.5: |d| = h / 2, omega = 1/4 (exact in Q16.16)
    p1 = quantise(p0 + np.array([0.3, 0.4]) * h)
    d = p1 - p0
    omega = float(d @ d) / (h * h)
    assert 0.2 < omega < 0.3
    core.step(p1, 5.0, np.zeros((0, 2)), [])
    expect = omega * k_outer(p1)
    assert close(_lambda(core), expect), (_lambda(core), expect)
    # standing still: omega = 0, nothing added
    core.step(p1, 5.0, np.zeros((0, 2)), [])
    assert close(_lambda(core), expect)
    # a move longer than the pitch: omega = 1
    p2 = quantise(p1 + np.array([1.5 * h, 0.0]))
    core.step(p2, 5.0, np.zeros((0, 2)), [])
    expect = expect + k_outer(p2)
    assert close(_lambda(core), expect)
    # steps 4 .. 7 move by 2 h each; from step 8 (= N_w) on, nothing
    q = p2
    for _ in range(4):
        q = quantise(q + np.array([0.0, 2.0 * h]))
        core.step(q, 5.0, np.zeros((0, 2)), [])
        expect = expect + k_outer(q)
    assert close(_lambda(core), expect)
    for _ in range(3):
        q = quantise(q - np.array([2.0 * h, 0.0]))
        core.step(q, 5.0, np.zeros((0, 2)), [])
    assert close(_lambda(core), expect), "omega = 0 from step N_w on"
    assert core.saturations == 0


@pytest.mark.parametrize("law", list(Law))
def test_speed_weight_matches_the_reference(law: Law) -> None:
    """Each implementation on its own state, except least squares: its gain
    P = (Lambda + eps C^2)^-1 carries each step's rounding into the next
    (the long-run test bounds that drift), so it starts every step from
    the firmware's state, as the equivalence suite's cases do."""
    p = _params(law)
    mirrored = law == Law.LEAST_SQUARES
    a = np.ones(9)
    a[2] = a[6] = 200.0
    rng = np.random.default_rng(5)
    core = CoverageRobot(p)
    st = ref.RobotState.initial(p)
    pos = quantise(np.array([1.2, 1.1]))
    fractional = 0
    steps = 2 << FORGET_SHIFT
    for t in range(steps):
        others = quantise(rng.uniform(0.2, SIDE - 0.2, size=(5, 2)))
        nb_fx = [[to_fx(max(p.a_min, x * rng.uniform(0.8, 1.2))) for x in a] for _ in range(5)]
        nb_ref = [np.array(v, dtype=np.float64) / FX_ONE for v in nb_fx]
        phi = to_fx(float(ref.phi_hat(p, a, pos)[0]) * (1 + 0.05 * rng.standard_normal())) / FX_ONE
        omega = ref.data_omega(p, st, pos)
        fractional += 0.0 < omega < 1.0
        if mirrored:
            st = mirrored_state(core)
        out = core.step(pos, max(phi, 0.0), others, nb_fx)
        res = ref.step(p, st, pos, max(phi, 0.0), others, nb_ref)
        err = np.abs(out.a_hat - res.a_hat)
        rel = err / np.maximum(np.abs(res.a_hat), 1e-300)
        assert np.all((rel <= AHAT_REL) | (err <= AHAT_ABS)), (t, omega, out.a_hat, res.a_hat)
        assert float(np.hypot(*(out.waypoint - res.waypoint))) <= CENTROID_TOL_M, t
        assert out.sat_step == 0
        # a move of 0 .. 1.5 pitches in a random direction (some stand still)
        step = rng.uniform(0.0, 1.5 * PITCH) * (rng.uniform() > 0.1)
        ang = rng.uniform(0.0, 2.0 * np.pi)
        pos = quantise(np.clip(pos + step * np.array([np.cos(ang), np.sin(ang)]), 0.1, SIDE - 0.1))
    assert fractional >= (1 << FORGET_SHIFT) // 2, fractional


def test_continuous_mode_weights_by_velocity() -> None:
    """Sec. 4.8's consensus set-up with omega = min(1, |p-dot|^2): firmware
    against the reference from the firmware's state, 20 robots x 100 steps."""
    setup = thesis_4_8(True, seed=1)
    params = replace(setup.params, data_weight=DataWeight.SPEED).quantised()
    n = setup.start.shape[0]
    robots = [CoverageRobot(params) for _ in range(n)]
    pos = quantise(setup.start)
    a_norm = float(np.linalg.norm(setup.a_true))
    worst = 0.0
    omegas: list[float] = []
    for _ in range(100):
        shared = [r.a_hat_fx for r in robots]
        nxt = pos.copy()
        for i, r in enumerate(robots):
            ids = [j for j in range(n) if j != i]
            phi = to_fx(float(ref.phi_hat(params, setup.a_true, pos[i])[0])) / FX_ONE
            prior = mirrored_state(r)
            omegas.append(ref.data_omega(params, prior, pos[i]))
            out = r.step(pos[i], phi, pos[ids], [shared[j] for j in ids])
            res = ref.step(params, prior, pos[i], phi, pos[ids],
                           [np.asarray(shared[j], dtype=np.float64) / FX_ONE for j in ids])
            worst = max(worst, float(np.abs(out.a_hat - res.a_hat).max()) / a_norm)
            assert float(np.hypot(*(out.waypoint - res.waypoint))) <= 1.1e-4
            assert out.sat_step == 0
            nxt[i] = out.waypoint
        pos = quantise(nxt)
    # the continuous loop's own bound (test_coverage_continuous LOOP_BOUNDS)
    assert worst <= 1.34e-6, worst
    w = np.array(omegas)
    assert np.all(w[:n] == 0.0)  # the first step
    assert np.count_nonzero((w > 0.0) & (w < 1.0)) >= w.size // 2


def test_a_stopped_robot_adds_nothing() -> None:
    """The point of the weighting (Sec. 4.7.3): once a robot stops, the
    samples at its stopping point do not pile up.  A robot that travels 20
    steps and then stands for 40: with the speed weighting Lambda is the
    path's; with the uniform weighting the stopping point's rank-one term
    is 40 samples deep and dominates the trace."""
    path = [quantise(np.array([0.3 + 0.08 * t, 0.4 + 0.07 * t])) for t in range(20)]
    stops = [path[-1]] * 40

    def final_lambda(weight: DataWeight) -> np.ndarray:
        p = replace(_params(forget_shift=7), data_weight=weight).quantised()
        core = CoverageRobot(p)
        for q in path + stops:
            core.step(q, 5.0, np.zeros((0, 2)), [])
        return _lambda(core)

    k_end = ref.basis(_params(), path[-1])[0]
    end_share = {}
    for w in (DataWeight.SPEED, DataWeight.UNIFORM_FORGET):
        lam = final_lambda(w)
        end_share[w] = float(k_end @ lam @ k_end) / (float(np.trace(lam)) * float(k_end @ k_end))
    # the stopping point's share of Lambda (Rayleigh quotient / trace)
    assert end_share[DataWeight.UNIFORM_FORGET] > 2.0 * end_share[DataWeight.SPEED], end_share
