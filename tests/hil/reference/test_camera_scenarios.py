"""The thesis's Algorithm 2 set-ups run on the float reference.

§6.4 (quad3-failures): three robots, two failures; §6.5 (quad10-nonconvex):
ten robots over a nonconvex environment with velocity noise and random link
failures. Runs use the recommended step rule and the run-time
discretisation (dq = 1 cm, 2 cm squares); §6.4 also runs with the
conservative rule (CONSERVATIVE, see firmware/docs/camera-reference.md,
"Which step rule guarantees descent"), which makes H non-increasing up to
the discretisation bound alone.
"""

from __future__ import annotations

import numpy as np
import pytest

from hil.reference.camera import (
    Discretisation,
    StepRule,
    cost_exact,
    covered_fraction,
    gradient,
)
from hil.reference.camera_model import FloatArray
from hil.reference.camera_scenarios import quad3_failures, quad10_nonconvex
from hil.reference.camera_sim import SimulationResult, simulate
from tests.support.quad3 import CONSERVATIVE, STAGE, largest_gain, reference_run


@pytest.fixture(scope="module")
def quad3() -> SimulationResult:
    return reference_run(StepRule())


@pytest.fixture(scope="module")
def quad3_conservative() -> SimulationResult:
    return reference_run(CONSERVATIVE)


def _fd_gradient(states: FloatArray, i: int) -> FloatArray:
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


def _stage_end_gradient_error(run: SimulationResult, end: int) -> float:
    """e_max: the largest distance, over the live robots at index ``end``,
    of the discretised gradient from finite differences of the exact H."""
    sc = quad3_failures(STAGE)
    live = run.states[end][run.alive[end]]
    return max(
        float(
            np.linalg.norm(
                gradient(
                    live[i],
                    np.delete(live, i, 0),
                    sc.env,
                    sc.camera.scaled(),
                    sc.phi,
                    Discretisation(),
                )
                - _fd_gradient(live, i)
            )
        )
        for i in range(len(live))
    )


def test_quad3_cost_never_increases_between_failures(quad3: SimulationResult) -> None:
    """Noise-free gradient descent with the ADAPTIVE default: H within each
    stage rises by no more than gain_max * (1e-2)^2.

    The step follows the *discretised* gradient g + e, so near an equilibrium
    (true gradient ~ -e) a step can raise the true H by up to about
    k |e|^2 <= gain_max * e_max^2. e_max is measured below at the stage ends
    (<= 1e-2 in prior units), so increases above 1e-4 (prior units, i.e.
    4e-5 of H) would be real ascent, not discretisation.

    The adaptive default does not guarantee descent: it trades strict
    monotonicity for speed. Its gain grows by 1.1 per update while a
    robot's gradient keeps its direction, so robots stepping together can
    overshoot the joint minimum; the rule then sees the gradient reverse
    and halves the gain. Such overshoots are bounded, and each is followed
    by a gain decrease. On these unrounded SI inputs none happens to occur
    (largest rise 1.2e-6); on the firmware's quantised inputs the same rule
    overshoots once in stage 2 (+2.6e-4 at update 230, above this test's
    1e-4; see tests/firmware/test_camera_behaviour.py), and caps of 0.15
    to 0.5 instead of 1 still leave such overshoots in some runs (other
    stage lengths, starts or inputs). So this test passing is a
    property of this run, not a guarantee of the rule. The strict property,
    with no allowance beyond the measured discretisation bound, is asserted
    with the conservative rule in
    test_quad3_conservative_rule_cost_non_increasing_up_to_discretisation.
    """
    sc = quad3_failures(STAGE)
    rule = StepRule()
    h = quad3.cost / sc.camera.w
    for a in (0, STAGE, 2 * STAGE):
        end = a + STAGE - 1
        e_max = _stage_end_gradient_error(quad3, end)
        assert e_max <= 1e-2
        rises = np.diff(h[a : end + 1])
        assert rises.max() <= rule.gain_max * 1e-2**2, (a, int(np.argmax(rises)) + a)
        assert h[end] < 0.99 * h[a]


def test_quad3_conservative_rule_cost_non_increasing_up_to_discretisation(
    quad3_conservative: SimulationResult,
) -> None:
    """Thesis §6.3-6.4: H is non-increasing between failures (noise free).

    With CONSERVATIVE every rise of H within a stage stays below
    gain_max * e_max^2, where e_max is each stage's own measured gradient
    error (at the stage end, as in the test above) and gain_max = 0.1 the
    largest gain the rule can apply. That is the discretisation bound alone:
    a step -k (g + e) with true gradient g changes H by about
    -k (|g|^2 + g.e) <= k |e|^2 / 4 per robot, at most 3 k e_max^2 / 4 for
    three robots stepping together. No overshoot allowance. Measured: the
    largest rises are -2.0e-5 (H falls at every update), 8.8e-7 and
    1.1e-6 against bounds of 4.7e-6, 2.0e-6 and 6.8e-6.
    """
    sc = quad3_failures(STAGE)
    rule = CONSERVATIVE
    h = quad3_conservative.cost / sc.camera.w
    for a in (0, STAGE, 2 * STAGE):
        end = a + STAGE - 1
        e_max = _stage_end_gradient_error(quad3_conservative, end)
        assert e_max <= 1e-2, (a, e_max)
        rises = np.diff(h[a : end + 1])
        bound = largest_gain(rule) * e_max**2
        assert rises.max() <= bound, (a, int(np.argmax(rises)) + a + 1, rises.max(), bound)
        assert h[end] < 0.99 * h[a]


# The §6.4 outcomes (H's jumps and recovery, the survivors reconfiguring,
# the last robot re-centring) are one test for the reference and the
# fixed-point core: tests/firmware/test_camera_behaviour.py.


def test_quad10_fields_of_view_spread_and_rise() -> None:
    """§6.5 with the thesis's velocity noise and link failures (seeded)."""
    sc = quad10_nonconvex(noise=True)
    run = simulate(
        sc.initial,
        sc.env,
        sc.camera,
        sc.phi,
        Discretisation(),
        StepRule(),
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
    # Spread: the robots' centres occupy a much larger part of Q.
    assert np.ptp(final[:, 0]) > 1.5 and np.ptp(first[:, 0]) < 0.7


def test_quad10_noise_free_descends_and_covers() -> None:
    sc = quad10_nonconvex(noise=False)
    run = simulate(sc.initial, sc.env, sc.camera, sc.phi, Discretisation(), StepRule(), 120)
    h = run.cost / sc.camera.w
    # Same bound as for quad3 (see test_quad3_cost_never_increases...).
    assert np.diff(h).max() <= StepRule().gain_max * 1e-2**2
    assert covered_fraction(run.states[-1], sc.env, sc.camera) > 0.95
    assert h[-1] < 0.4 * h[0]
