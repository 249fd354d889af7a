"""Chapter 3's claims on the float64 runs of §3.5 (hil/reference/halpha_flow.py,
the halpha10-* scenarios), each against an expectation from outside the
code: the thesis's statements, the closed form of the consensus point, and
an independent check of the minimum-variance and potential-field outcomes
(mean nearest-neighbour distance 0.19 against Voronoi's 0.225 with sigma =
0.2, 0.289 against 0.290 with sigma^2 = 0.2; the potential field's lattice
spacing 0.25 with a coefficient of variation under 0.04)."""

from __future__ import annotations

from dataclasses import replace
from functools import cache

import numpy as np
import pytest

from hil.halpha_run import CHAPTER
from hil.reference import halpha_flow
from hil.reference.halpha_flow import Flow
from hil.scenarios.scenario_halpha import load_halpha

SEEDS = (1, 2)


@cache
def flow(name: str, seed: int, alpha: float | None = None, gain: float | None = None) -> Flow:
    sc = load_halpha(name)
    if alpha is not None:
        sc = replace(sc, alpha=alpha)
    if gain is not None:
        sc = replace(sc, gain=gain)
    return halpha_flow.run(sc.flow_setup(), sc.start_positions(seed), sc.steps)


def nn(f: Flow) -> float:
    return float(halpha_flow.nearest_neighbour_distances(f.P[-1]).mean())


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("name", CHAPTER)
def test_each_law_descends_its_cost(name: str, seed: int) -> None:
    """Theorem 3.1: the cost never rises along the flow. Each step of the
    integration (a fraction gain of the way to the centroid, or the capped
    potential-field step) is a descent step for the scenario's gain, so a
    step may rise by rounding only: measured <= 2e-16 of H(0) over these
    runs; bound 1e-12 of H(0). The run also ends at rest (largest last move
    < 0.5 mm), so the final configuration is the flow's end, not a snapshot."""
    f = flow(name, seed)
    rise = np.diff(f.cost)
    assert rise.max() <= 1e-12 * abs(f.cost[0]), (name, seed, rise.max())
    assert f.cost[-1] < f.cost[0] - 0.1 * abs(f.cost[0])
    assert np.sqrt(((f.P[-1] - f.P[-2]) ** 2).sum(axis=1)).max() < 5e-4


def test_a_gain_too_large_for_alpha_above_one_is_no_descent() -> None:
    """The consensus scenario's gain is chosen, not free: with alpha = 5 a
    step half-way to the centroid overshoots (the cost rises), which the
    test above would catch."""
    f = flow("halpha10-consensus", 1, alpha=5.0, gain=0.5)
    assert np.diff(f.cost).max() > 1e-3 * f.cost[0]


@pytest.mark.parametrize("seed", SEEDS)
def test_minimum_variance_groups_tighter_than_voronoi(seed: int) -> None:
    """§3.5: 'the Voronoi based controller causes the robots to spread out
    more' than minimum variance (alpha = -1), clearly with sigma = 0.2, and
    hardly with sigma^2 = 0.2 (phi nearly flat): the reason the scenarios
    take sigma = 0.2."""
    vor, mv = nn(flow("halpha10-voronoi", seed)), nn(flow("halpha10-minvar", seed))
    assert mv == pytest.approx(0.19, abs=0.01) and vor == pytest.approx(0.225, abs=0.015)
    assert mv < 0.9 * vor
    sc = load_halpha("halpha10-minvar-var02")
    flat_vor = halpha_flow.run(replace(sc.flow_setup(), law="voronoi", alpha=None),
                               sc.start_positions(seed), sc.steps)
    flat_mv = flow("halpha10-minvar-var02", seed)
    assert nn(flat_mv) == pytest.approx(0.289, abs=0.01)
    assert nn(flat_vor) == pytest.approx(0.290, abs=0.01)
    assert abs(nn(flat_mv) - nn(flat_vor)) < 0.01


@pytest.mark.parametrize("seed", SEEDS)
def test_alpha_to_minus_infinity_approaches_the_voronoi_run(seed: int) -> None:
    """As alpha decreases the final configuration approaches the Voronoi
    controller's from the same start (mean distance between the same
    robots' final positions): alpha = -200 ends within 1 cm of it and at
    least 4 times closer than minimum variance."""
    vor = flow("halpha10-voronoi", seed).P[-1]
    dist = {a: float(np.sqrt(((flow("halpha10-minvar", seed, alpha=a).P[-1] - vor) ** 2)
                             .sum(axis=1)).mean()) for a in (-1.0, -10.0, -200.0)}
    assert dist[-200.0] < 0.01 and dist[-200.0] < 0.25 * dist[-1.0], dist
    assert dist[-10.0] < dist[-1.0], dist


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("alpha", [1.5, 2.0, 3.0])
def test_alpha_above_one_ends_in_consensus(alpha: float, seed: int) -> None:
    """Theorem 3.3: for alpha > 1 the robots all move to one point (within
    1 cm), and it is the point the closed form gives: with every f_i equal,
    H_alpha = n^(1/alpha) int 1/2 |q - p|^2 phi dq, least at phi's mean
    ((0.5, 0.5) for the two symmetric Gaussians, on the grid's phi)."""
    f = flow("halpha10-consensus", seed, alpha=alpha)
    assert halpha_flow.spread(f.P[-1]) < 0.01
    setup = load_halpha("halpha10-consensus").flow_setup()
    mean = (setup.q * setup.phi[:, None]).sum(axis=0) / setup.phi.sum()
    assert mean == pytest.approx([0.5, 0.5], abs=1e-9)
    assert f.P[-1].mean(axis=0) == pytest.approx(mean, abs=1e-3)


@pytest.mark.parametrize("seed", SEEDS)
def test_potential_field_ends_in_a_close_packed_lattice(seed: int) -> None:
    """§3.5: the potential field (3.16) 'causes the robots to arrange
    themselves in the close-packed lattice pattern': nearest-neighbour
    distances nearly equal (spacing 0.25, coefficient of variation < 0.04),
    below the pair minimum 1/3 of (3.15) because every pair attracts."""
    d = halpha_flow.nearest_neighbour_distances(flow("halpha10-potential", seed).P[-1])
    assert d.mean() == pytest.approx(0.25, abs=0.01)
    assert d.std() / d.mean() < 0.04
    assert d.max() < 1 / 3
