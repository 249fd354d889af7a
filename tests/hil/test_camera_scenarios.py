"""The thesis's Algorithm 2 set-ups run on the float reference.

§6.4 (quad3-failures): three robots, two failures; §6.5 (quad10-nonconvex):
ten robots over a nonconvex environment with velocity noise and random link
failures. Runs use the recommended step rule and the run-time
discretisation (dq = 1 cm, 2 cm squares).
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
from hil.reference.camera_optimise import minimise_single_camera
from hil.reference.camera_scenarios import quad3_failures, quad10_nonconvex
from hil.reference.camera_sim import SimulationResult, simulate

STAGE = 200


@pytest.fixture(scope="module")
def quad3() -> SimulationResult:
    sc = quad3_failures(STAGE)
    return simulate(
        sc.initial,
        sc.env,
        sc.camera,
        sc.phi,
        Discretisation(),
        StepRule(),
        3 * STAGE,
        removals=sc.removals,
    )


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


def test_quad3_cost_never_increases_between_failures(quad3: SimulationResult) -> None:
    """Noise-free gradient descent: H falls monotonically within each stage.

    The step follows the *discretised* gradient g + e, so near an equilibrium
    (true gradient ~ -e) a step can raise the true H by up to about
    k |e|^2 <= gain_max * e_max^2. e_max is measured below at the stage ends
    (<= 1e-2 in prior units), so increases above 1e-4 (prior units, i.e.
    4e-5 of H) would be real ascent, not discretisation.
    """
    sc = quad3_failures(STAGE)
    rule = StepRule()
    h = quad3.cost / sc.camera.w
    for a in (0, STAGE, 2 * STAGE):
        end = a + STAGE - 1
        live = quad3.states[end][quad3.alive[end]]
        e_max = max(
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
        assert e_max <= 1e-2
        rises = np.diff(h[a : end + 1])
        assert rises.max() <= rule.gain_max * 1e-2**2, (a, int(np.argmax(rises)) + a)
        assert h[end] < 0.99 * h[a]


def test_quad3_failures_make_h_jump_then_fall(quad3: SimulationResult) -> None:
    sc = quad3_failures(STAGE)
    h = quad3.cost / sc.camera.w
    assert h[STAGE - 1] < 0.7 * h[0]  # the three robots cover Q
    for t in (STAGE, 2 * STAGE):
        jump = h[t] - h[t - 1]
        assert jump > 0.1 * h[t - 1]  # losing a camera uncovers Q
        fall = h[t] - h[t + STAGE - 1]
        assert fall > 0.1 * jump  # the others reconfigure to recover some
        # Converged in H (within 0.1 % of the stage's final value) in <= 100
        # updates at 1 Hz.
        slow = np.flatnonzero(h[t : t + STAGE] > h[t + STAGE - 1] * (1 + 1e-3))
        assert slow.size == 0 or slow.max() < 100
    slow0 = np.flatnonzero(h[:STAGE] > h[STAGE - 1] * (1 + 1e-3))
    assert slow0.max() < 100
    assert covered_fraction(quad3.states[STAGE - 1], sc.env, sc.camera) > 0.9


def test_quad3_last_robot_recentres(quad3: SimulationResult) -> None:
    sc = quad3_failures(STAGE)
    rule = StepRule()
    last = quad3.states[-1][quad3.alive[-1]]
    assert last.shape == (1, 3)
    best = minimise_single_camera(sc.env, sc.camera, sc.phi, (rule.z_min, rule.z_max))
    centre = np.array(sc.env.geometry.centroid.coords[0])
    before = quad3.states[2 * STAGE - 1][quad3.alive[-1]][0]
    assert float(np.linalg.norm(before[:2] - centre)) > 0.3  # it was off-centre
    assert float(np.linalg.norm(last[0] - best.state)) < 0.02
    assert float(np.linalg.norm(last[0, :2] - centre)) < 0.02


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
