"""The learning step's contraction (firmware/docs/learning.md), on the
reference and on the firmware.

With noise-free data (phi = K(p)^T a exactly) every robot's error
a_i - a obeys

    e_i <- ((1 - zeta_i d_i) I - alpha_i Lambda_i) e_i + zeta_i sum_j w_ij e_j

with alpha_i lambda_max(Lambda_i) < gamma <= 1 and zeta_i d_i <= 1/2, so the
largest error over the swarm, max_i |e_i|, never grows, whatever the gains
in range, the weighting and the graph; with consensus it goes to zero even
though each robot alone sees too little to learn a (Theorem 4.2).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from hil.bindings.coverage_core import CoverageRobot
from hil.problem.coverage_params import CoverageParams, Law, Weighting, grid_basis, square
from hil.problem.qformat import FX_ONE, quantise, to_fx
from hil.reference import coverage as ref

SIDE = 2.44
N = 6
STEPS = 150


def params(gamma: float, zeta: float, weighting: Weighting) -> CoverageParams:
    mu, sig = grid_basis(SIDE, 3, 0.37)
    return CoverageParams(env=square(SIDE), mu=mu, sigma=sig, gamma=gamma, zeta=zeta, a_min=1.0,
                          pitch=0.05, weighting=weighting).quantised()


def a_true() -> np.ndarray:
    a = np.ones(9)
    a[2] = a[6] = 200.0
    return a


def positions(rng: np.random.Generator) -> np.ndarray:
    """Each robot stays in its own vertical strip of the arena, so it samples
    only part of phi: alone it cannot learn all of a."""
    x = (np.arange(N) + rng.uniform(0.2, 0.8, N)) * SIDE / N
    y = rng.uniform(0.1, SIDE - 0.1, N)
    return quantise(np.column_stack([x, y]))


def run_reference(p: CoverageParams, seed: int) -> np.ndarray:
    """max_i |a_i - a| after each step (synchronous: neighbours' a-hat of the
    previous step)."""
    a = a_true()
    rng = np.random.default_rng(seed)
    sts = [ref.RobotState.initial(p) for _ in range(N)]
    worst = [max(float(np.linalg.norm(s.a_hat - a)) for s in sts)]
    for _ in range(STEPS):
        pos = positions(rng)
        shared = [s.a_hat.copy() for s in sts]
        for i, s in enumerate(sts):
            others = [j for j in range(N) if j != i]
            phi = float(ref.phi_hat(p, a, pos[i])[0])
            ref.step(p, s, pos[i], phi, pos[others], [shared[j] for j in others])
        worst.append(max(float(np.linalg.norm(s.a_hat - a)) for s in sts))
    return np.array(worst)


def run_firmware(p: CoverageParams, seed: int) -> np.ndarray:
    a = a_true()
    rng = np.random.default_rng(seed)
    robots = [CoverageRobot(p) for _ in range(N)]
    worst = [max(float(np.linalg.norm(r.a_hat - a)) for r in robots)]
    for _ in range(STEPS):
        pos = positions(rng)
        shared = [r.a_hat_fx for r in robots]
        for i, r in enumerate(robots):
            others = [j for j in range(N) if j != i]
            phi = to_fx(float(ref.phi_hat(p, a, pos[i])[0])) / FX_ONE
            out = r.step(pos[i], phi, pos[others], [shared[j] for j in others])
            assert out.sat_step == 0
        worst.append(max(float(np.linalg.norm(r.a_hat - a)) for r in robots))
    return np.array(worst)


# (gamma, zeta, weighting, the largest error after STEPS / at the start)
GAINS = [
    (1.0, 0.1, Weighting.BINARY, 1e-2),        # the scenarios' gains, consensus capped at 1/(2 d)
    (0.3, 0.02, Weighting.BINARY, 0.5),        # below the cap: slower, still falling
    (1.0, 10.0, Weighting.EDGE_LENGTH, 1e-2),  # edge-length weights, capped
]


@pytest.mark.parametrize(("gamma", "zeta", "weighting", "fall"), GAINS)
def test_reference_largest_error_never_grows_and_vanishes(gamma: float, zeta: float,
                                                          weighting: Weighting,
                                                          fall: float) -> None:
    worst = run_reference(params(gamma, zeta, weighting), seed=3)
    growth = np.diff(worst)
    # float64 rounding only: 1e-9 of the initial error
    assert growth.max() <= 1e-9 * worst[0], f"largest error grew by {growth.max():.3g}"
    assert worst[-1] < fall * worst[0], f"{worst[0]:.3g} -> {worst[-1]:.3g}"


@pytest.mark.parametrize(("gamma", "zeta", "weighting", "fall"), GAINS)
def test_firmware_largest_error_never_grows_and_vanishes(gamma: float, zeta: float,
                                                         weighting: Weighting,
                                                         fall: float) -> None:
    worst = run_firmware(params(gamma, zeta, weighting), seed=3)
    growth = np.diff(worst)
    # phi in Q16.16 moves the fixed point by ~1e-4 of |a|; a-hat's own LSB is 1.5e-5
    assert growth.max() <= 1e-3, f"largest error grew by {growth.max():.3g}"
    assert worst[-1] < fall * worst[0], f"{worst[0]:.3g} -> {worst[-1]:.3g}"


def test_without_consensus_each_robot_learns_only_what_it_sees() -> None:
    """The control case: zeta = 0 (the basic law) on the same data leaves the
    parameters a robot's strip does not reach unlearnt."""
    worst = run_reference(params(1.0, 0.0, Weighting.BINARY), seed=3)
    assert worst[-1] > 0.1 * worst[0], f"{worst[0]:.3g} -> {worst[-1]:.3g}"


# The other laws of Sec. 4.7 (firmware/docs/learning.md): the same
# contraction, with every basis of the same width so that the least-squares
# law's norm |C (a_i - a)| is a multiple of |a_i - a|.  (law, the largest
# error after STEPS / at the start with consensus, and without)
LAWS = [
    (Law.GRADIENT, 1e-2, 0.5),       # measured 3.4e-3 and 0.87
    (Law.LEAST_SQUARES, 1e-4, 0.5),  # measured 3e-7 (firmware 7e-5) and 0.71
    (Law.INSTANT, 1e-2, 0.5),        # measured 2.9e-3 and 0.84
]
# The firmware's least-squares step solves for the Q16.16-rounded data
# exactly, so its fixed point moves with that rounding by more than the
# gradient laws' (1e-5 of |a| rather than 1e-3 absolute; measured 2.0e-3).
LS_FW_GROWTH = 1e-5 * float(np.linalg.norm(a_true()))


@pytest.mark.parametrize(("law", "fall", "alone"), LAWS)
def test_law_reference_largest_error_never_grows_and_vanishes(law: Law, fall: float,
                                                              alone: float) -> None:
    p = replace(params(1.0, 0.1, Weighting.BINARY), law=law)
    worst = run_reference(p, seed=3)
    assert np.diff(worst).max() <= 1e-9 * worst[0]
    assert worst[-1] < fall * worst[0], f"{worst[0]:.3g} -> {worst[-1]:.3g}"
    basic = run_reference(replace(p, zeta=0.0), seed=3)
    assert np.diff(basic).max() <= 1e-9 * basic[0]
    assert basic[-1] < basic[0], "the basic law learns something"
    assert basic[-1] > 0.1 * basic[0] and basic[-1] < 1.0 * basic[0]
    assert worst[-1] < alone * basic[-1], "consensus learns what one robot cannot"


@pytest.mark.parametrize(("law", "fall", "alone"), LAWS)
def test_law_firmware_largest_error_never_grows_and_vanishes(law: Law, fall: float,
                                                             alone: float) -> None:
    del alone
    p = replace(params(1.0, 0.1, Weighting.BINARY), law=law)
    worst = run_firmware(p, seed=3)
    growth = np.diff(worst).max()
    assert growth <= (LS_FW_GROWTH if law == Law.LEAST_SQUARES else 1e-3), f"grew by {growth:.3g}"
    assert worst[-1] < fall * worst[0], f"{worst[0]:.3g} -> {worst[-1]:.3g}"


def test_gamma_above_one_is_refused() -> None:
    with pytest.raises(ValueError, match=r"gamma must be in \[0, 1\]"):
        CoverageRobot(params(1.5, 0.1, Weighting.BINARY))
