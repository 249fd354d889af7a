"""The continuous mode of the Algorithm 1 core (thesis Sec. 4.8) against the
float64 reference, and its linear solve against numpy.

* The Sec. 4.8 set-up (hil/reference/coverage_exact.thesis_4_8), consensus and
  basic, in closed loop: the firmware's waypoints are the next positions,
  phi = K(p)^T a at each robot, and every firmware step is re-run by the
  reference on the same inputs from the firmware's prior state (as the HIL
  shadow check does).
* Random configurations (environments, bases, gains, dt, k_gain, cell grids
  and the pitch lattice, both weightings): a few steps per robot.
* An injected error in a test-only copy of the reference (no F term; dt in
  place of dt^2 on Lambda) fails the same comparisons.
* cov_spd_solve against numpy.linalg.solve on random systems of the form the
  step builds, at the magnitudes of Sec. 4.8 and at the configuration's
  limits.
"""

from __future__ import annotations

import ctypes as C  # noqa: N812
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hil.analysis.coverage_loop import mirrored_state
from hil.bindings.coverage_core import CoverageRobot, load_library
from hil.problem.coverage_params import CELL_GRID_MAX, CoverageParams, Integration, Mode, Weighting
from hil.problem.qformat import FX_ONE, quantise, to_fx
from hil.reference import coverage as ref
from hil.reference.coverage_exact import thesis_4_8
from tests.support.coverage_cases import Case, cases, make_case
from tests.support.reports import MaxRecorder
from tests.support.tally import Tally

REC = MaxRecorder("coverage_continuous")


@pytest.fixture(scope="module", autouse=True)
def _report() -> Iterator[None]:
    yield
    REC.write()


RefStep = Callable[..., ref.StepResult]


@dataclass
class LoopDeviation:
    steps: int = 0
    a_rel: float = 0.0  # max |a_fw - a_ref| / |a|
    centroid_m: float = 0.0
    waypoint_m: float = 0.0
    saturations: int = 0


def closed_loop(
    params: CoverageParams, a_true: np.ndarray, start: np.ndarray, steps: int,
    ref_step: RefStep = ref.step,
) -> tuple[LoopDeviation, float]:
    """The firmware swarm in closed loop, shadowed by ``ref_step``; returns the
    deviations and the final mean |a_i - a|."""
    n = start.shape[0]
    robots = [CoverageRobot(params) for _ in range(n)]
    pos = quantise(start)
    dev = LoopDeviation()
    a_norm = float(np.linalg.norm(a_true))
    for _ in range(steps):
        shared = [r.a_hat_fx for r in robots]
        nxt = pos.copy()
        for i, r in enumerate(robots):
            ids = [j for j in range(n) if j != i]
            phi = to_fx(float(ref.phi_hat(params, a_true, pos[i])[0])) / FX_ONE
            nb_fx = [shared[j] for j in ids]
            prior = mirrored_state(r)
            out = r.step(pos[i], phi, pos[ids], nb_fx)
            res = ref_step(params, prior, pos[i], phi, pos[ids],
                           [np.asarray(a, dtype=np.float64) / FX_ONE for a in nb_fx])
            dev.steps += 1
            dev.a_rel = max(dev.a_rel, float(np.abs(out.a_hat - res.a_hat).max()) / a_norm)
            dc = float(np.hypot(*(out.centroid - res.sums.centroid)))
            dev.centroid_m = max(dev.centroid_m, dc)
            dev.waypoint_m = max(dev.waypoint_m, float(np.hypot(*(out.waypoint - res.waypoint))))
            dev.saturations += out.sat_step
            nxt[i] = out.waypoint
        pos = quantise(nxt)
    err = float(np.mean([np.linalg.norm(r.a_hat - a_true) for r in robots]))
    return dev, err


LOOP_STEPS = 200  # 2 s of the thesis's 0.01 s steps

# Measured (20 robots, seed 1, 200 steps, 4000 steps compared): consensus
# a-hat 1.34e-7 of |a| (1.9e-5, about one LSB of Q16.16), centroid 1.061e-5 m,
# waypoint 1.077e-5 m; basic 1.20e-7, 1.068e-5 m, 1.072e-5 m.  The centroid
# and waypoint are Q16.16 (1.5e-5 m LSB): their deviation is the output's
# rounding.  Bounds: 10x.
LOOP_BOUNDS = {"consensus": (1.34e-6, 1.07e-4, 1.08e-4), "basic": (1.2e-6, 1.07e-4, 1.08e-4)}


@pytest.mark.parametrize("controller", ["consensus", "basic"])
def test_closed_loop_matches_reference(controller: str) -> None:
    setup = thesis_4_8(controller == "consensus", seed=1)
    params = setup.params.quantised()
    dev, err = closed_loop(params, setup.a_true, setup.start, LOOP_STEPS)
    REC.record(f"{controller}_a_rel", dev.a_rel)
    REC.record(f"{controller}_centroid_m", dev.centroid_m)
    REC.record(f"{controller}_waypoint_m", dev.waypoint_m)
    assert dev.steps == LOOP_STEPS * setup.start.shape[0]
    assert dev.saturations == 0
    a_bound, c_bound, w_bound = LOOP_BOUNDS[controller]
    assert dev.a_rel <= a_bound, f"a-hat off by {dev.a_rel:.3g} of |a|"
    assert dev.centroid_m <= c_bound, f"centroid off by {dev.centroid_m:.3g} m"
    assert dev.waypoint_m <= w_bound, f"waypoint off by {dev.waypoint_m:.3g} m"
    # and it learns: mean |a_i - a| from 141.3 to 24.4 (consensus) or 111.6
    # (basic) in 2 s, measured (the reference alone: 24.65 and 111.62)
    assert err < (30.0 if controller == "consensus" else 120.0)


# ------------------------------------------------------------ random configurations

# Measured over the 60 examples (58 built, 548 steps): a-hat 6.8 LSB of
# Q16.16 (1.0e-4; an earlier draw of examples: 1.76 LSB), centroid 1.06e-5 m,
# waypoint 1.23e-5 m (the Q16.16 rounding of the outputs).  Bounds: 10x the
# first draw's; the a-hat bound is 2.6x this draw's worst.
RANDOM_A_LSB = 17.6
RANDOM_CENTROID_M = 1.1e-4
RANDOM_WAYPOINT_M = 1.3e-4



def continuous_case(case: Case | None, rng: np.random.Generator) -> Case | None:
    """A discrete-mode case made continuous, with gains of the thesis's kind."""
    if case is None:
        return None
    cell_grid = int(rng.choice([0, 2, 5, 7, CELL_GRID_MAX]))
    params = replace(
        case.params, mode=Mode.CONTINUOUS, dt=float(rng.choice([0.005, 0.01, 0.05, 0.2])),
        k_gain=float(rng.uniform(0.5, 8.0)), gamma=float(rng.uniform(0.0, 300.0)),
        zeta=float(rng.uniform(0.0, 60.0)), cell_grid=cell_grid,
    ).quantised()
    return replace(case, params=params)


def step_robot(case: Case, i: int, rng: np.random.Generator, steps: int, ref_step: RefStep,
               rec: MaxRecorder | None, tag: str = "random", tally: Tally | None = None) -> float:
    """Steps robot i ``steps`` times in both implementations from the same state
    (the firmware's, mirrored) and returns the largest a-hat deviation in LSB
    of Q16.16 (up to the step where a ~1 mm edge legitimately decided
    differently, if one did); each step counted in ``tally``."""
    tally = Tally() if tally is None else tally
    p = case.params
    pos = case.positions[i].copy()
    others = np.delete(case.positions, i, axis=0)
    nb_fx = [[to_fx(max(p.a_min, a * rng.uniform(0.5, 1.5))) for a in case.a_true]
             for _ in range(others.shape[0])]
    nb_ref: list[np.ndarray | None] = [np.array(v, dtype=np.float64) / FX_ONE for v in nb_fx]
    core = CoverageRobot(p)
    worst = 0.0
    for _ in range(steps):
        phi = to_fx(float(ref.phi_hat(p, case.a_true, pos)[0])) / FX_ONE
        prior = mirrored_state(core)
        out = core.step(pos, phi, others, nb_fx)
        res = ref_step(p, prior, pos, phi, others, nb_ref)
        n = others.shape[0]
        ambiguous = np.abs(res.cell.edge_len - 66 / FX_ONE) < 1e-4
        if np.any(ambiguous & (out.voronoi[:n] != res.cell.voronoi)):
            tally.skip("ambiguous Voronoi edge")
            return worst
        assert np.array_equal(out.voronoi[:n], res.cell.voronoi)
        tally.compare()
        worst = max(worst, float(np.abs(out.a_hat - res.a_hat).max()) * FX_ONE)
        dc = float(np.hypot(*(out.centroid - res.sums.centroid)))
        dw = float(np.hypot(*(out.waypoint - res.waypoint)))
        if rec is not None:
            rec.record(f"{tag}_a_lsb", worst)
            rec.record(f"{tag}_centroid_m", dc)
            rec.record(f"{tag}_waypoint_m", dw)
            assert dc <= RANDOM_CENTROID_M, f"seed {case.seed}: centroid off by {dc:.3g} m"
            assert dw <= RANDOM_WAYPOINT_M, f"seed {case.seed}: waypoint off by {dw:.3g} m"
            assert out.grid_squares == res.sums.grid_squares
            assert out.sat_step == 0
        pos = quantise(out.waypoint)
    return worst


SETTINGS = settings(deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
# Counted: cases built of those drawn and robot steps compared, measured
# 58 of 60 and 548 (continuous), 30 of 30 and 216 (cell grid), none
# ambiguous.  Minimums about 90 % of that, at most 10 % unbuilt and 5 %
# ambiguous, so that a check that stops comparing fails.
MAX_UNBUILT, MAX_AMBIGUOUS = 0.1, 0.05
RANDOM_MIN_CASES, RANDOM_MIN_STEPS = 52, 490
GRID_MIN_CASES, GRID_MIN_STEPS = 27, 195


def _chosen(c: Case, rng: np.random.Generator) -> list[int]:
    n = c.positions.shape[0]
    return list(range(n)) if n <= 3 else [int(i) for i in rng.choice(n, 3, replace=False)]


def test_random_steps_match_reference() -> None:
    built, compared = Tally(), Tally()

    @settings(SETTINGS, max_examples=60)
    @given(case=cases)
    def check(case: Case | None) -> None:
        rng = np.random.default_rng(0 if case is None else case.seed)
        c = continuous_case(case, rng)
        if c is None:
            built.skip("robots do not fit")
            return
        built.compare()
        for i in _chosen(c, rng):
            worst = step_robot(c, i, rng, 4, ref.step, REC, tally=compared)
            assert worst <= RANDOM_A_LSB, f"seed {c.seed} robot {i}: a-hat off by {worst:.3g} LSB"

    check()
    built.check(RANDOM_MIN_CASES, MAX_UNBUILT)
    compared.check(RANDOM_MIN_STEPS, MAX_AMBIGUOUS)


def test_discrete_mode_with_a_cell_grid_matches_reference() -> None:
    """The cell grid is a rule of the cell sums, so the discrete step takes it
    too: centroid and waypoint within the bounds above (the discrete learning
    step does not use the sums; its a-hat is test_coverage_equivalence's)."""
    built, compared = Tally(), Tally()

    @settings(SETTINGS, max_examples=30)
    @given(case=cases, n=st.sampled_from([2, 3, 7, CELL_GRID_MAX]))
    def check(case: Case | None, n: int) -> None:
        if case is None:
            built.skip("robots do not fit")
            return
        built.compare()
        rng = np.random.default_rng(case.seed)
        c = replace(case, params=replace(case.params, cell_grid=n))
        for i in _chosen(c, rng):
            step_robot(c, i, rng, 3, ref.step, REC, tag="discrete", tally=compared)

    check()
    built.check(GRID_MIN_CASES, MAX_UNBUILT)
    compared.check(GRID_MIN_STEPS, MAX_AMBIGUOUS)


# ------------------------------------------------------------ injected errors


def _no_f_term(params: CoverageParams, sums: ref.CellSums) -> np.ndarray:
    return np.zeros((params.m, params.m))


def _dt_on_lambda(
    params: CoverageParams, st_: ref.RobotState, F: np.ndarray, weight: np.ndarray,
    nb_ahat: list[np.ndarray | None],
) -> tuple[np.ndarray, np.ndarray]:
    A, b = ref.implicit_system(params, st_, F, weight, nb_ahat)
    scale = params.gamma * (params.dt - params.dt * params.dt)
    return A + scale * st_.Lambda, b + scale * st_.lam


def _mutated_step(mutation: str) -> RefStep:
    """A test-only copy of the reference's continuous step with one error."""

    def step(params: CoverageParams, st_: ref.RobotState, pos: np.ndarray, phi: float,
             nb_pos: np.ndarray, nb_ahat: list[np.ndarray | None]) -> ref.StepResult:
        cell = ref.voronoi_cell(params, pos, nb_pos)
        weight = ref.consensus_weights(params, cell)
        sums = ref.cell_sums(params, cell.polygon, pos, st_.a_hat, with_moments=True)
        F = (_no_f_term if mutation == "no_f" else ref.f_term)(params, sums)
        ref.learn_data(params, st_, ref.basis(params, pos)[0], phi, pos)
        system = _dt_on_lambda if mutation == "dt_on_lambda" else ref.implicit_system
        A, b = system(params, st_, F, weight, nb_ahat)
        st_.a_hat = np.maximum(np.linalg.solve(A, b), params.a_min)
        st_.steps += 1
        sums.waypoint = sums.centroid + (pos - sums.centroid) * np.exp(-params.k_gain * params.dt)
        return ref.StepResult(cell, sums, float(cell.polygon.area), 0.0, weight,
                              st_.a_hat.copy(), set())

    return step


def test_injected_errors_fail_the_comparison() -> None:
    # dt for dt^2 on Lambda: the Sec. 4.8 loop (20 steps) is off by far more
    # than its bound (measured 0.42 of |a|)
    setup = thesis_4_8(True, seed=1)
    params = setup.params.quantised()
    dev, _ = closed_loop(params, setup.a_true, setup.start, 20, _mutated_step("dt_on_lambda"))
    REC.record("injected_dt_on_lambda_a_rel", dev.a_rel)
    assert dev.a_rel > 100 * LOOP_BOUNDS["consensus"][0], f"dt on Lambda: only {dev.a_rel:.3g}"
    # no F term: F is small in Sec. 4.8 (dt tr F ~ 1e-6 at the start), so
    # random cases (k_gain up to 8, dt up to 0.2, a-hat from a_min) show it:
    # measured 1.0e5 LSB (1.6 in a-hat)
    rng = np.random.default_rng(7)
    worst = 0.0
    for seed in range(12):
        c = continuous_case(make_case(seed, 6, Integration.STRIPS, Weighting.EDGE_LENGTH), rng)
        if c is None:
            continue
        for i in range(c.positions.shape[0]):
            worst = max(worst, step_robot(c, i, rng, 2, _mutated_step("no_f"), None))
    REC.record("injected_no_f_lsb", worst)
    assert worst > 10 * RANDOM_A_LSB, f"no F term: only {worst:.3g} LSB off"


# ------------------------------------------------------------ the linear solve


def _solver() -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    lib = load_library()
    fn = lib.cov_spd_solve
    fn.restype = C.c_int
    fn.argtypes = [C.c_uint, C.POINTER(C.c_int64), C.POINTER(C.c_int64), C.POINTER(C.c_uint32)]

    def solve(a_q32: np.ndarray, b_q16: np.ndarray) -> np.ndarray:
        m = a_q32.shape[0]
        packed = (C.c_int64 * (m * (m + 1) // 2))(
            *[int(a_q32[j, k]) for j in range(m) for k in range(j, m)])
        x = (C.c_int64 * m)(*[int(v) for v in b_q16])
        sat = C.c_uint32(0)
        assert fn(m, packed, x, C.byref(sat)) == 0
        assert sat.value == 0
        return np.array(x[:], dtype=np.float64)

    return solve


def _system(rng: np.random.Generator, m: int, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """A matrix of the step's form, (1 + c) I + dt F + gamma dt^2 Lambda with F
    of rank 2 and Lambda a sum of basis outer products, and a right-hand side
    A a for a in [a_min, 100]."""
    k = rng.uniform(0.0, 1.0, size=(int(rng.integers(1, 40)), m)) ** 4
    lam = k.T @ k
    lam *= scale * rng.uniform(0.0, 1.0) / max(float(np.trace(lam)), 1e-300)
    g = rng.normal(size=(m, 2))
    f = g @ g.T * rng.uniform(0.0, 1.0) * min(scale, 50.0) / float(np.trace(g @ g.T))
    a = np.eye(m) * (1.0 + rng.uniform(0.0, min(scale, 100.0))) + f + lam
    x = rng.uniform(0.1, 100.0, size=m)
    return a, a @ x


@pytest.mark.parametrize(("scale", "bound_lsb"), [
    # Sec. 4.8: gamma dt^2 tr Lambda up to ~1e3 over 3 s (measured 0.5 LSB)
    (1e3, 1.0),
    # the configuration's limit, each term of A up to 2^24 (condition numbers
    # to ~1e7; |b| ~ 2^47 leaves one spare bit for the substitutions):
    # measured 7.2 LSB, bound 10x
    (2.0**24, 72.0),
])
def test_spd_solve_matches_numpy(scale: float, bound_lsb: float) -> None:
    solve = _solver()
    rng = np.random.default_rng(int(scale))
    count = 0
    worst = 0.0
    for _ in range(400):
        m = int(rng.integers(1, 17))
        a, b = _system(rng, m, scale)
        a_q = np.round(a * 2.0**32)
        a_q = np.triu(a_q) + np.triu(a_q, 1).T  # the packed upper triangle, mirrored
        b_q = np.round(b * 2.0**16)
        want = np.linalg.solve(a_q / 2.0**32, b_q / 2.0**16)
        got = solve(a_q, b_q) / 2.0**16
        # 1 LSB of Q16 plus what the system's own conditioning gives float64
        err = float(np.abs(got - want).max()) / 2.0**-16
        worst = max(worst, err)
        count += 1
    REC.record(f"solve_lsb_{int(np.log2(scale))}", worst)
    assert count == 400
    assert worst <= bound_lsb, f"solve off by {worst:.3g} LSB"
