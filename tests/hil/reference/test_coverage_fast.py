"""The vectorised float64 reference (hil/reference/coverage.py) against the
first one (hil/reference/coverage_slow.py: shapely clips the cell and tests
every grid point), step by step on identical inputs: every quantity a step
returns and the learning state it leaves agree to 1e-9 relative, or 1e-9 of
the largest entry of the same array where an entry is near 0.

The cases: the scenarios' own set-ups (swarmbot-sim16, swarmbot-light16,
sim20-basic, sim20-consensus, ch4-basic, ch4-consensus), seeded random
convex environments and bases with both integration rules, both consensus
weightings, every learning law and data weighting (windows of 2, 4 and 4096
steps, so that forgetting and the window's end happen within the steps
taken), the speed weighting in both modes, the continuous mode on the cell
grid and on the lattice, and degenerate cells: robots on the boundary and at
a corner, outside the environment, with an empty cell, a thin cell, a cell
with no lattice centre in it, a neighbour at the robot's own position,
bisectors parallel to the axes, and a cell coarsened past GRID_MAX.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest

from hil.problem.coverage_params import (
    CoverageParams,
    DataWeight,
    Integration,
    Law,
    Mode,
    Weighting,
    grid_basis,
    square,
)
from hil.problem.qformat import quantise
from hil.reference import coverage as fast
from hil.reference import coverage_slow as slow
from hil.scenarios.scenario import load_coverage
from tests.support.coverage_cases import make_case

FArray = npt.NDArray[np.float64]
REL = 1e-9
MIN_CASES = 200


@dataclass
class Case:
    name: str
    params: CoverageParams
    positions: FArray  # all robots
    robots: list[int]  # the ones stepped
    steps: int
    seed: int
    sensing_range: float = np.inf


def _scenario_cases() -> list[Case]:
    out: list[Case] = []
    for name in ("swarmbot-sim16", "swarmbot-light16", "sim20-basic", "sim20-consensus",
                 "ch4-basic", "ch4-consensus"):
        sc = load_coverage(name)
        p = sc.params.quantised()
        n = sc.n_robots
        for seed in range(4):
            pos = quantise(sc.start_positions(sc.seed + seed))
            robots = list(range(n)) if seed == 0 else [seed % n, (5 * seed) % n]
            out.append(Case(f"{name}-{seed}", p, pos, robots, 3, seed, sc.sensing_range))
    # the HIL's view of sim16: neighbours within the 1.5 m IR range
    sc = load_coverage("swarmbot-sim16")
    out.append(Case("swarmbot-sim16-ir", sc.params.quantised(), quantise(sc.start_positions()),
                    list(range(16)), 4, 0, sc.hil.ir_range))
    return out


def _random_cases() -> list[Case]:
    out: list[Case] = []
    combos = [(law, dw, shift) for law in Law for dw in DataWeight for shift in (1, 2, 12)]
    seed = 0
    k = 0
    while k < 3 * len(combos):
        law, dw, shift = combos[k % len(combos)]
        integ = list(Integration)[k % 2]
        weighting = list(Weighting)[(k // 2) % 2]
        seed += 1
        c = make_case(1000 + seed, 1 + seed % 12, integ, weighting, law, dw, shift)
        if c is None:
            continue
        rng = np.random.default_rng(seed)
        n = c.positions.shape[0]
        robots = sorted({int(r) for r in rng.choice(n, min(n, 2), replace=False)})
        out.append(Case(f"random-{seed}-{law.name}-{dw.name}-{shift}-{integ.name}",
                        c.params, c.positions, robots, 3, seed))
        k += 1
    return out


def _continuous_cases() -> list[Case]:
    """The continuous mode on every grid rule, law-independent (it has one
    law) but with every data weighting."""
    out: list[Case] = []
    base = load_coverage("ch4-consensus").params
    rng = np.random.default_rng(7)
    for k in range(24):
        integ = list(Integration)[k % 2]
        grid = [0, 2, 7, 16][(k // 2) % 4]
        dw = list(DataWeight)[(k // 8) % 4]
        p = replace(base, integration=integ, cell_grid=grid, data_weight=dw,
                    pitch=0.02 if grid == 0 else base.pitch,
                    forget_shift=[1, 2, 12][k % 3]).quantised()
        pos = quantise(rng.uniform(0.02, 0.98, size=(int(rng.integers(2, 12)), 2)))
        out.append(Case(f"continuous-{k}-{integ.name}-grid{grid}-{dw.name}", p, pos,
                        [0, pos.shape[0] - 1], 4, k))
    return out


def _sim16(**kw: Any) -> CoverageParams:
    mu, sig = grid_basis(2.44, 3, 0.37)
    return replace(CoverageParams(env=square(2.44), mu=mu, sigma=sig, gamma=1.0, zeta=0.1,
                                  a_min=1.0, pitch=0.02), **kw).quantised()


def _degenerate_cases() -> list[Case]:
    out: list[Case] = []
    for integ in Integration:
        for mode in Mode:
            extra: dict[str, Any] = {"integration": integ}
            if mode == Mode.CONTINUOUS:
                extra |= {"mode": mode, "dt": 0.01, "k_gain": 3.0, "gamma": 100.0}
            p = _sim16(**extra)
            tag = f"{integ.name}-{mode.name}"
            sets = {
                "boundary": [[0.0, 1.0], [0.5, 1.0], [1.2, 2.44], [2.44, 0.7]],
                "corner": [[0.0, 0.0], [0.3, 0.2], [2.44, 2.44], [0.1, 2.0]],
                "outside": [[-0.2, 1.0], [0.4, 1.1], [2.6, 2.6], [1.3, 1.3]],
                "empty": [[-1.0, -1.0], [0.1, 0.1], [1.5, 0.5]],
                "thin": [[1.0, 1.0], [1.0006, 1.0], [0.9994, 1.0], [1.8, 1.8]],
                "no-point": [[1.001, 1.001], [1.006, 1.001], [0.996, 1.001], [1.001, 1.006],
                             [1.001, 0.996]],
                "coincident": [[1.0, 1.0], [1.0, 1.0], [1.5, 1.2], [0.4, 2.0]],
                "axis-bisectors": [[1.0, 1.0], [1.0, 1.6], [1.6, 1.0], [0.4, 1.0], [1.0, 0.4]],
                "lattice-aligned": [[0.41, 0.41], [0.81, 0.41], [0.41, 0.81], [0.81, 0.81]],
                "alone": [[1.22, 1.22]],
            }
            for name, pts in sets.items():
                pos = quantise(np.array(pts))
                out.append(Case(f"{name}-{tag}", p, pos, list(range(pos.shape[0])), 2, 0))
    fine = _sim16(pitch=0.005)  # 488 squares across: summed at 2h
    out.append(Case("coarsened", fine, quantise(np.array([[1.0, 1.2], [2.3, 2.3]])), [0, 1],
                    2, 0))
    return out


CASES = _scenario_cases() + _random_cases() + _continuous_cases() + _degenerate_cases()


def test_enough_cases_of_every_kind() -> None:
    assert len(CASES) >= MIN_CASES
    ps = [c.params for c in CASES]
    assert {p.integration for p in ps} == set(Integration)
    assert {p.law for p in ps} == set(Law)
    assert {p.data_weight for p in ps} == set(DataWeight)
    assert {p.weighting for p in ps} == set(Weighting)
    assert {p.mode for p in ps} == set(Mode)
    assert {p.cell_grid for p in ps} >= {0, 2, 7, 16}
    assert {p.forget_shift for p in ps} >= {1, 2, 12}


def _close(name: str, a: npt.ArrayLike, b: npt.ArrayLike) -> None:
    """a == b to REL relative, or to REL of the array's largest entry."""
    x = np.atleast_1d(np.asarray(a, dtype=np.float64))
    y = np.atleast_1d(np.asarray(b, dtype=np.float64))
    assert x.shape == y.shape, f"{name}: shapes {x.shape} vs {y.shape}"
    scale = max(float(np.abs(x).max(initial=0.0)), float(np.abs(y).max(initial=0.0)))
    tol = REL * np.maximum(np.maximum(np.abs(x), np.abs(y)), scale)
    assert np.all(np.abs(x - y) <= tol), f"{name}: {x} vs {y} (diff {np.abs(x - y).max():.3g})"


def _compare(tag: str, rs: slow.StepResult, rf: fast.StepResult, ss: fast.RobotState,
             sf: fast.RobotState) -> None:
    assert rs.flags == rf.flags, f"{tag} flags"
    assert rs.sums.flags == rf.sums.flags, f"{tag} sum flags"
    assert rs.sums.grid_squares == rf.sums.grid_squares, f"{tag} grid squares"
    assert rs.sums.pitch_used == rf.sums.pitch_used, f"{tag} pitch"
    assert np.array_equal(rs.cell.voronoi, rf.cell.voronoi), f"{tag} Voronoi neighbours"
    assert rs.cell.coincident == rf.cell.coincident, f"{tag} coincident"
    pairs: list[tuple[str, npt.ArrayLike, npt.ArrayLike]] = [
        ("area", rs.area, rf.area),
        ("edge_len", rs.cell.edge_len, rf.cell.edge_len),
        ("mass", rs.sums.mass, rf.sums.mass),
        ("centroid", rs.sums.centroid, rf.sums.centroid),
        ("waypoint", rs.waypoint, rf.waypoint),
        ("nu", rs.nu, rf.nu),
        ("weight", rs.weight, rf.weight),
        ("a_hat", rs.a_hat, rf.a_hat),
        ("Lambda", ss.Lambda, sf.Lambda),
        ("lambda", ss.lam, sf.lam),
        ("prev_pos", ss.prev_pos, sf.prev_pos),
    ]
    for name, x, y in pairs:
        _close(f"{tag} {name}", x, y)
    assert ss.steps == sf.steps
    if rs.sums.moments is not None or rf.sums.moments is not None:
        assert rs.sums.moments is not None and rf.sums.moments is not None
        _close(f"{tag} k_mass", rs.sums.moments.k_mass, rf.sums.moments.k_mass)
        _close(f"{tag} G", rs.sums.moments.G, rf.sums.moments.G)


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_fast_reference_matches_the_first(case: Case) -> None:
    p = case.params
    rng = np.random.default_rng(case.seed)
    a_true = p.a_min + rng.exponential(50.0, size=p.m)
    n = case.positions.shape[0]
    for i in case.robots:
        pos = case.positions[i].copy()
        d = np.hypot(*(case.positions - pos).T)
        ids = [j for j in range(n) if j != i and d[j] <= case.sensing_range]
        others = case.positions[ids]
        nb_ahat: list[FArray | None] = [
            None if rng.uniform() < 0.2 else np.maximum(p.a_min, a_true * rng.uniform(0.5, 1.5))
            for _ in ids]
        ss = fast.RobotState.initial(p)
        sf = ss.copy()
        for k in range(case.steps):
            phi = float(fast.phi_hat(p, a_true, pos)[0])
            rs = slow.step(p, ss, pos, phi, others, nb_ahat)
            rf = fast.step(p, sf, pos, phi, others, nb_ahat)
            _compare(f"{case.name} robot {i} step {k}", rs, rf, ss, sf)
            if p.mode == Mode.CONTINUOUS:
                _close(f"{case.name} F", slow.f_term(p, rs.sums), fast.f_term(p, rf.sums))
            pos = quantise(rs.waypoint)


@pytest.mark.parametrize("case", CASES[:: max(1, len(CASES) // 40)],
                         ids=[c.name for c in CASES[:: max(1, len(CASES) // 40)]])
def test_fast_integration_of_the_first_cells(case: Case) -> None:
    """The integration alone: the fast rules summed over the cell polygon the
    first reference clipped agree with its sums, moments included."""
    p = case.params
    a = p.a_min + np.random.default_rng(case.seed).exponential(50.0, size=p.m)
    for i in case.robots:
        cell = slow.voronoi_cell(p, case.positions[i], np.delete(case.positions, i, axis=0))
        s = slow.cell_sums(p, cell.polygon, case.positions[i], a, with_moments=True)
        f = fast.cell_sums(p, cell.polygon, case.positions[i], a, with_moments=True)
        tag = f"{case.name} robot {i}"
        assert s.flags == f.flags and s.grid_squares == f.grid_squares, tag
        _close(f"{tag} mass", s.mass, f.mass)
        _close(f"{tag} centroid", s.centroid, f.centroid)
        assert s.moments is not None and f.moments is not None
        _close(f"{tag} k_mass", s.moments.k_mass, f.moments.k_mass)
        _close(f"{tag} G", s.moments.G, f.moments.G)


SWARM_CASES = [c for c in CASES if len(c.robots) > 1]


@pytest.mark.parametrize("case", SWARM_CASES[:: max(1, len(SWARM_CASES) // 40)],
                         ids=[c.name for c in SWARM_CASES[:: max(1, len(SWARM_CASES) // 40)]])
def test_swarm_step_matches_the_first_robot_by_robot(case: Case) -> None:
    """step_swarm (all the robots' sums in one set of arrays) against the
    first reference's step of each robot."""
    p = case.params
    rng = np.random.default_rng(case.seed)
    a_true = p.a_min + rng.exponential(50.0, size=p.m)
    pos = case.positions[case.robots].copy()
    n = case.positions.shape[0]
    others = [np.delete(case.positions, i, axis=0) for i in case.robots]
    ahs: list[list[FArray | None]] = [
        [None if rng.uniform() < 0.2 else np.maximum(p.a_min, a_true * rng.uniform(0.5, 1.5))
         for _ in range(n - 1)] for _ in case.robots]
    ss = [fast.RobotState.initial(p) for _ in case.robots]
    sf = [s.copy() for s in ss]
    for k in range(case.steps):
        phi = [float(fast.phi_hat(p, a_true, q)[0]) for q in pos]
        rf = fast.step_swarm(p, sf, pos, phi, others, ahs)
        for b, i in enumerate(case.robots):
            rs = slow.step(p, ss[b], pos[b], phi[b], others[b], ahs[b])
            _compare(f"{case.name} robot {i} step {k}", rs, rf[b], ss[b], sf[b])
        pos = quantise(np.array([r.waypoint for r in rf]))
