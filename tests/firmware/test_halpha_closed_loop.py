"""Chapter 3's claims with the firmware's H_alpha core in closed loop: the
ten robots of the halpha10-* scenarios (§3.5) each stepping with
``halpha_step`` (covctl/halpha.h, through its binding) from the others'
positions, synchronously, as gradient descent ``p <- p + k u``.

* Every step of every robot matches the float reference's step from the
  same positions (``p - k dH/dp``, hil/reference/halpha.py) to 0.1 mm
  (measured 1.4e-5 m: the waypoint's Q16.16 rounding and the core's
  fixed-point sums); H_alpha, computed by the reference on the firmware's
  positions, never rises (the descent Theorem 3.1 promises).
* Minimum variance (alpha = -1) ends more tightly grouped than the
  near-Voronoi alpha = -50 (§3.5): mean nearest-neighbour distance 0.19
  against 0.22 (the float flows of tests/hil/reference/test_halpha_flow.py
  give 0.19 and 0.22 too).
* alpha = 2 ends in consensus at phi's mean (Theorem 3.3).
* The potential field (3.16) ends in the close-packed lattice (spacing
  0.25, coefficient of variation < 0.04), each robot driven toward its
  waypoint by at most the scenario's max_step (the core's step is not
  limited; a robot's drive is).

The gain k of each run is 0.5 / the largest robot mass m_i at the start
(dH/dp_i = m_i (p_i - c_i)), so that no step overshoots its centroid.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np
import numpy.typing as npt
import pytest

from hil.bindings.halpha_core import HAlphaLaw, HAlphaRobot
from hil.problem.coverage_params import CoverageParams
from hil.problem.qformat import FX_ONE
from hil.reference import coverage as cov_ref
from hil.reference import halpha, halpha_flow
from hil.scenarios.scenario_halpha import load_halpha

FArray = npt.NDArray[np.float64]
SEEDS = (1, 2)
STEPS = 400
POTENTIAL_STEPS = 6000
POTENTIAL_GAIN = 2e-4
A = np.array([1.0, 1.0])  # phi = K^T a: the scenario's two Gaussians exactly
STEP_TOL_M = 1e-4  # ~7x the worst measured (1.35e-5 m over these runs)


@dataclass(frozen=True)
class Loop:
    P: FArray  # (steps + 1) x n x 2, the firmware's positions
    cost: FArray  # H_alpha (reference) at each
    worst_step_m: float  # firmware waypoint against the reference's step, worst
    steps_compared: int
    gain: float  # k as the firmware holds it


def scenario_params() -> CoverageParams:
    """halpha10-minvar's Q, lattice and phi's two Gaussians as the core's
    configuration (the learning gains are not used by halpha_step)."""
    sc = load_halpha("halpha10-minvar")
    assert sc.centres is not None and sc.sigma is not None
    return CoverageParams(env=sc.env, mu=sc.centres, sigma=np.full(2, sc.sigma), gamma=0.5,
                          zeta=0.0, a_min=0.01, pitch=sc.pitch).quantised()


@cache
def mixing_loop(alpha: float, seed: int) -> Loop:
    params = scenario_params()
    q = halpha.grid(params.env, params.pitch)
    phi = cov_ref.phi_hat(params, A, q)
    P = load_halpha("halpha10-minvar").start_positions(seed)
    m, _ = halpha.mass_centroid(P, q, phi, params.pitch, alpha)
    robots = [HAlphaRobot(params, alpha=alpha, gain=0.5 / float(m.max()))
              for _ in range(P.shape[0])]
    k = robots[0].cfg.gain / FX_ONE  # as the firmware holds it
    traj, worst, compared = [P], 0.0, 0
    for _ in range(STEPS):
        new = np.array([r.step(P[i], np.delete(P, i, axis=0), A).waypoint
                        for i, r in enumerate(robots)])
        ref = P - k * halpha.gradient(P, q, phi, params.pitch, alpha)
        worst = max(worst, float(np.abs(new - ref).max()))
        compared += P.shape[0]
        P = new
        traj.append(P)
    tr = np.array(traj)
    cost = np.array([halpha.cost(x, q, phi, params.pitch, alpha) for x in tr])
    return Loop(tr, cost, worst, compared, k)


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("alpha", [-1.0, -50.0, 2.0])
def test_firmware_swarm_follows_the_reference_and_descends(alpha: float, seed: int) -> None:
    lp = mixing_loop(alpha, seed)
    assert lp.steps_compared == 10 * STEPS
    assert lp.worst_step_m <= STEP_TOL_M, lp.worst_step_m
    assert np.diff(lp.cost).max() <= 1e-12 * lp.cost[0]
    assert lp.cost[-1] < 0.8 * lp.cost[0]
    assert np.abs(lp.P[-1] - lp.P[-2]).max() < 1e-3  # at rest


def test_a_scaled_step_is_caught() -> None:
    """The per-step comparison can fail: the reference's step with k 1 %
    larger differs from the firmware's by more than the tolerance."""
    lp = mixing_loop(-1.0, 1)
    params = scenario_params()
    q = halpha.grid(params.env, params.pitch)
    phi = cov_ref.phi_hat(params, A, q)
    P = lp.P[0]
    g = halpha.gradient(P, q, phi, params.pitch, -1.0)
    assert float(np.abs((P - lp.gain * g) - lp.P[1]).max()) <= STEP_TOL_M
    assert float(np.abs((P - 1.01 * lp.gain * g) - lp.P[1]).max()) > STEP_TOL_M


@pytest.mark.parametrize("seed", SEEDS)
def test_minimum_variance_tighter_than_voronoi_on_the_firmware(seed: int) -> None:
    mv = halpha_flow.nearest_neighbour_distances(mixing_loop(-1.0, seed).P[-1]).mean()
    vor = halpha_flow.nearest_neighbour_distances(mixing_loop(-50.0, seed).P[-1]).mean()
    assert mv == pytest.approx(0.19, abs=0.01)
    assert vor == pytest.approx(0.22, abs=0.015)
    assert mv < 0.9 * vor


@pytest.mark.parametrize("seed", SEEDS)
def test_alpha_above_one_ends_in_consensus_on_the_firmware(seed: int) -> None:
    final = mixing_loop(2.0, seed).P[-1]
    assert halpha_flow.spread(final) < 0.01
    assert final.mean(axis=0) == pytest.approx([0.5, 0.5], abs=1e-3)


@pytest.mark.parametrize("seed", SEEDS)
def test_potential_field_lattice_on_the_firmware(seed: int) -> None:
    sc = load_halpha("halpha10-potential")
    P = sc.start_positions(seed)
    robots = [HAlphaRobot(None, law=HAlphaLaw.POTENTIAL, gain=POTENTIAL_GAIN)
              for _ in range(P.shape[0])]
    for _ in range(POTENTIAL_STEPS):
        wp = np.array([r.step(P[i], np.delete(P, i, axis=0)).waypoint
                       for i, r in enumerate(robots)])
        d = wp - P
        n = np.sqrt((d**2).sum(axis=1, keepdims=True))
        P = P + d * np.minimum(1.0, sc.max_step / np.maximum(n, 1e-300))
    nn = halpha_flow.nearest_neighbour_distances(P)
    assert nn.mean() == pytest.approx(0.25, abs=0.01)
    assert nn.std() / nn.mean() < 0.04
    assert nn.max() < 1 / 3
