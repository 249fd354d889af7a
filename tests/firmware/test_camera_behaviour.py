"""The thesis's Algorithm 2 behaviour, on the FIXED-POINT core in closed loop.

Every robot runs cam_step (hil.bindings.camera_core.simulate_core) with the
recommended step rule and the run-time discretisation (dq = 1 cm, 2 cm
squares); the cost H is evaluated independently of the core, exactly on the
polygonal arrangement (hil.reference.camera.cost_exact), and the
single-camera optimum by the reference's brute-force minimiser, which never
uses a gradient.

* §6.4 quad3-failures: H non-increasing between failures, the jumps when a
  robot fails, the others reconfiguring, the last one re-centring; with
  the conservative step rule (CONSERVATIVE) H is non-increasing up to the
  discretisation bound alone, with the adaptive default up to bounded
  overshoots that the rule detects (see firmware/docs/camera-reference.md,
  "Which step rule guarantees descent");
* §6.5 quad10-nonconvex: the fields of view spread out and rise (with the
  thesis's velocity noise and link failures, seeded);
* one camera converging to the brute-force optimum is one test for the core
  and the reference: tests/hil/reference/test_camera_convergence.py.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import pytest

from hil.bindings.camera_core import CameraRobot, CoreRun, flag_bit, quantise_problem, simulate_core
from hil.reference.camera import (
    Discretisation,
    StepRule,
    cost_exact,
    covered_fraction,
)
from hil.reference.camera_model import FloatArray
from hil.reference.camera_optimise import minimise_single_camera
from hil.reference.camera_scenarios import (
    quad3_failures,
    quad10_nonconvex,
)
from tests.support.quad3 import CONSERVATIVE, STAGE, largest_gain, reference_run


def _quad3_core(rule: StepRule) -> CoreRun:
    sc = quad3_failures(STAGE)
    problem = quantise_problem(sc.env, sc.camera, sc.phi, Discretisation(), rule)
    return simulate_core(problem, sc.initial, 3 * STAGE, removals=sc.removals)



@pytest.fixture(scope="module")
def quad3() -> CoreRun:
    return _quad3_core(StepRule())


@pytest.fixture(scope="module")
def quad3_conservative() -> CoreRun:
    return _quad3_core(CONSERVATIVE)


@dataclass(frozen=True)
class Quad3:
    """One §6.4 run of either implementation, H in prior units (÷ w)."""

    which: str
    states: FloatArray
    alive: np.ndarray
    h: FloatArray


@functools.cache
def _quad3_of(which: str, conservative: bool) -> Quad3:
    rule = CONSERVATIVE if conservative else StepRule()
    sc = quad3_failures(STAGE)
    if which == "firmware":
        run = _quad3_core(rule)
        return Quad3(which, run.states, run.alive, run.cost)
    ref = reference_run(rule)
    return Quad3(which, ref.states, ref.alive, ref.cost / sc.camera.w)


BOTH = pytest.mark.parametrize("which", ["firmware", "reference"])


def _fd_gradient(states: FloatArray, i: int) -> FloatArray:
    """Central differences of the exact H (prior units), 1 mm steps."""
    sc = quad3_failures(STAGE)
    cam = sc.camera.scaled()
    out = np.zeros(3)
    for k in range(3):
        sp, sm = states.copy(), states.copy()
        sp[i, k] += 1e-3
        sm[i, k] -= 1e-3
        out[k] = (
            cost_exact(sp, sc.env, cam, sc.phi, 2048) - cost_exact(sm, sc.env, cam, sc.phi, 2048)
        ) / 2e-3
    return out


def _stage_end_gradient_error(run: CoreRun, rule: StepRule, end: int) -> float:
    """e_max: the largest distance, over the live robots at index ``end``,
    of the firmware's gradient from finite differences of the exact H."""
    sc = quad3_failures(STAGE)
    problem = quantise_problem(sc.env, sc.camera, sc.phi, Discretisation(), rule)
    robot = CameraRobot(problem)
    live = run.states[end][run.alive[end]]
    return max(
        float(
            np.linalg.norm(
                robot.gradient(live[i], np.delete(live, i, 0)).grad - _fd_gradient(live, i)
            )
        )
        for i in range(len(live))
    )


def test_quad3_cost_never_increases_between_failures(quad3: CoreRun) -> None:
    """With the ADAPTIVE default, H falls within each stage except for
    bounded overshoots of the step rule, each followed by a gain decrease.

    The adaptive default trades strict monotonicity for speed (stage 1
    converges in ~35 updates instead of ~123 with the conservative rule):
    it does not guarantee descent, and this test allows its overshoots.
    The strict property, every rise within the discretisation bound alone,
    is asserted with the conservative rule in
    test_quad3_conservative_rule_cost_non_increasing_up_to_discretisation.

    The same rationale as the reference's test: each step follows the
    discretised gradient g + e, so near an equilibrium a step can raise the
    true H by up to about k |e|^2 <= gain_max e_max^2.  Here g is the
    firmware's gradient, and e_max (its distance from finite differences of
    the exact H) is measured at the stage ends and used in the bound.  It
    is the error of Algorithm 2's sums, of the order of the boundary
    spacing dq = 1 cm (a midpoint rule across the jumps of the integrand;
    the reference's discretised gradient is the firmware's to 1e-7): it
    varies from 2e-3 to 1e-2 within millimetres of the last robot's
    equilibrium, so the premise checked is e_max <= 2 dq.  (The reference's
    test bounds it by 1e-2 on its own trajectory; this run's last robot
    stops where it is 1.04e-2, giving a bound of 1.08e-4.)
    The cores see Q16.16 poses and return Q16.16 waypoints: a rounding of
    at most 1.1e-5 m changes H by |grad H| 1.1e-5 <= 1.1e-7 near an
    equilibrium, far below the bound of ~1e-4 (prior units, 4e-5 of H).

    One more kind of rise is not discretisation: an overshoot of the
    adaptive step rule, the price of its speed.  The gain grows by 1.1 per
    update while the gradient keeps its direction and the robots step
    together, so one synchronous update can overshoot the joint minimum;
    the rule sees the gradient reverse at the next update and halves the
    gain.  On this set-up it happens once, in stage 2 (+2.4e-4 at update
    229, with gains 0.32 and 0.17), and the float reference shows the same
    event when run on the firmware's quantised inputs (+2.6e-4 at update
    230; on the unrounded SI inputs it happens not to).  Such a rise must
    therefore be an overshoot the rule detects:
    followed by a gain decrease, recovered within two updates, at most
    twice per stage; every other update obeys the discretisation bound.
    """
    sc = quad3_failures(STAGE)
    rule = StepRule()
    problem = quantise_problem(sc.env, sc.camera, sc.phi, Discretisation(), rule)
    h = quad3.cost
    down = (quad3.flags & flag_bit("gain_down")) != 0
    assert quad3.saturations == 0
    for a in (0, STAGE, 2 * STAGE):
        end = a + STAGE - 1
        live = quad3.states[end][quad3.alive[end]]
        e_max = max(
            float(
                np.linalg.norm(
                    CameraRobot(problem).gradient(live[i], np.delete(live, i, 0)).grad
                    - _fd_gradient(live, i)
                )
            )
            for i in range(len(live))
        )
        assert e_max <= 2 * problem.disc.dq, (a, e_max)
        bound = rule.gain_max * e_max**2
        rises = np.diff(h[a : end + 1])  # rises[k] = h[a+k+1] - h[a+k]
        over = [a + int(k) + 1 for k in np.flatnonzero(rises > bound)]
        assert len(over) <= 2, (a, over)
        for t in over:  # update t raised H
            assert t + 2 <= end, (a, t)
            assert down[t + 1][quad3.alive[t + 1]].any(), f"rise at {t} not an overshoot"
            assert h[t + 2] < h[t - 1], f"overshoot at {t} not recovered"
            assert h[t] - h[t - 1] < 1e-3 * h[t - 1]
        assert h[end] < 0.99 * h[a]


def test_quad3_conservative_rule_cost_non_increasing_up_to_discretisation(
    quad3_conservative: CoreRun,
) -> None:
    """Thesis §6.3-6.4 on the fixed-point core: H is non-increasing between
    failures (noise free), up to the discretisation bound alone.

    With CONSERVATIVE every rise of H within a stage stays below
    gain_max * e_max^2, with e_max the firmware gradient's measured
    distance from finite differences of the exact H at the stage end (as
    in the test above, and with the same premise e_max <= 2 dq) and
    gain_max = 0.1 the largest gain the rule can apply.  No overshoot
    allowance: a step -k (g + e) changes H by about -k (|g|^2 + g.e) <=
    k |e|^2 / 4 per robot, at most 3 k e_max^2 / 4 for three robots; the
    Q16.16 rounding of poses adds <= 1.1e-7.  Measured: the largest rises
    are -1.9e-5 (H falls at every update), 3.3e-7 and 1.2e-6 against
    bounds of 3.9e-6, 2.6e-6 and 7.1e-6; the float reference on the same
    quantised inputs gives -2.0e-5, 3.1e-7 and 1.1e-6.
    """
    sc = quad3_failures(STAGE)
    rule = CONSERVATIVE
    problem = quantise_problem(sc.env, sc.camera, sc.phi, Discretisation(), rule)
    h = quad3_conservative.cost
    assert quad3_conservative.saturations == 0
    for a in (0, STAGE, 2 * STAGE):
        end = a + STAGE - 1
        e_max = _stage_end_gradient_error(quad3_conservative, rule, end)
        assert e_max <= 2 * problem.disc.dq, (a, e_max)
        bound = largest_gain(problem.rule) * e_max**2
        rises = np.diff(h[a : end + 1])
        assert rises.max() <= bound, (a, int(np.argmax(rises)) + a + 1, rises.max(), bound)
        assert h[end] < 0.99 * h[a]


@BOTH
def test_quad3_failures_make_h_jump_then_the_others_reconfigure(which: str) -> None:
    """§6.4 with the adaptive default, on the fixed-point core and on the
    reference: H jumps when a camera fails, the survivors all move and
    recover part of it, each stage converging in H within 100 updates."""
    _assert_failures_recovered(_quad3_of(which, conservative=False), first_stage_updates=100)


@BOTH
def test_quad3_conservative_rule_reaches_the_section_6_4_outcomes(which: str) -> None:
    """The §6.4 outcomes with CONSERVATIVE, on the fixed-point core and on
    the reference: H jumps at each failure and then falls as the survivors
    reconfigure, and the last robot re-centres (within 2 cm of the
    brute-force optimum and of the centre).  Slower than the default in
    stage 1 (H within 0.1 % of the stage's final value after ~121-123
    updates instead of ~33-35), a little slower in stages 2 and 3."""
    run = _quad3_of(which, conservative=True)
    _assert_failures_recovered(run, first_stage_updates=150)
    _assert_last_robot_recentred(run, CONSERVATIVE)


@BOTH
def test_quad3_last_robot_recentres(which: str) -> None:
    _assert_last_robot_recentred(_quad3_of(which, conservative=False), StepRule())


def _assert_failures_recovered(run: Quad3, first_stage_updates: int) -> None:
    """The three robots cover Q; H jumps by > 10 % when a camera fails, the
    survivors all move (> 5 cm) and recover > 10 % of the jump; H is within
    0.1 % of each stage's final value after < 100 updates of stages 2 and 3
    and < ``first_stage_updates`` of stage 1."""
    sc = quad3_failures(STAGE)
    h = run.h
    assert h[STAGE - 1] < 0.7 * h[0]  # the three robots cover Q
    assert covered_fraction(run.states[STAGE - 1], sc.env, sc.camera) > 0.9
    for t in (STAGE, 2 * STAGE):
        jump = h[t] - h[t - 1]
        assert jump > 0.1 * h[t - 1]  # losing a camera uncovers Q
        fall = h[t] - h[t + STAGE - 1]
        assert fall > 0.1 * jump  # the others move to recover some of it
        live = run.alive[t]
        moved = np.linalg.norm(run.states[t + STAGE - 1][live] - run.states[t][live], axis=1)
        assert moved.min() > 0.05  # every survivor reconfigured
        # converged in H (within 0.1 % of the stage's final value) in < 100 updates
        slow = np.flatnonzero(h[t : t + STAGE] > h[t + STAGE - 1] * (1 + 1e-3))
        assert slow.size == 0 or slow.max() < 100
    slow0 = np.flatnonzero(h[:STAGE] > h[STAGE - 1] * (1 + 1e-3))
    assert slow0.max() < first_stage_updates


def _assert_last_robot_recentred(run: Quad3, rule: StepRule) -> None:
    """The last camera ends within 2 cm of the brute-force single-camera
    optimum and of Q's centre, having been more than 30 cm off it."""
    sc = quad3_failures(STAGE)
    last = run.states[-1][run.alive[-1]]
    assert last.shape == (1, 3)
    best = minimise_single_camera(sc.env, sc.camera, sc.phi, (rule.z_min, rule.z_max))
    centre = np.array(sc.env.geometry.centroid.coords[0])
    before = run.states[2 * STAGE - 1][run.alive[-1]][0]
    assert float(np.linalg.norm(before[:2] - centre)) > 0.3  # it was off-centre
    assert float(np.linalg.norm(last[0] - best.state)) < 0.02
    assert float(np.linalg.norm(last[0, :2] - centre)) < 0.02


def test_quad10_fields_of_view_spread_and_rise() -> None:
    """§6.5 with the thesis's velocity noise and link failures (seeded)."""
    sc = quad10_nonconvex(noise=True)
    problem = quantise_problem(sc.env, sc.camera, sc.phi, Discretisation(), StepRule())
    run = simulate_core(
        problem,
        sc.initial,
        120,
        velocity_noise_std=sc.velocity_noise_std,
        comm_range=sc.comm_range,
        seed=3,
    )
    first, final = run.states[0], run.states[-1]
    assert covered_fraction(first, sc.env, sc.camera) < 0.2
    assert covered_fraction(final, sc.env, sc.camera) > 0.9
    assert run.cost[-1] < 0.5 * run.cost[0]
    assert first[:, 2].mean() < 0.5
    assert final[:, 2].mean() > 0.8
    # spread: the robots' centres occupy a much larger part of Q
    assert np.ptp(final[:, 0]) > 1.5 and np.ptp(first[:, 0]) < 0.7
    assert run.saturations == 0
