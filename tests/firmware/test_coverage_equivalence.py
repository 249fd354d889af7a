"""The fixed-point Algorithm 1 core agrees with the float64 reference, step by step.

Random convex environments, 1-30 robots, random Gaussian bases, gains, grid
pitches, both integration rules and both consensus weightings.  Each robot
takes three steps with identical inputs in both implementations (quantised as
the firmware sees them).  The default law with the default data weighting,
then every learning law of Sec. 4.7 with every data weighting (short
windows, so the weighting acts within the steps taken).  Tolerances
(tests/support/coverage_tolerances.py) about 10x the worst deviation these
cases show: estimated centroid within 0.1 mm (in a 2.44 m arena), a-hat
within 0.1 % relative (3e-4 absolute for components below 0.3), cell areas
within 7e-7 relative; each shown to catch an error of its size.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterator
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from hil.bindings.coverage_core import CoreStep, CoverageRobot
from hil.problem.coverage_params import Integration, Law, Weighting
from hil.problem.qformat import FX_ONE, quantise, to_fx
from hil.reference import coverage as ref
from tests.support.coverage_cases import Case, cases, cases_for_law, make_case
from tests.support.coverage_tolerances import AHAT_ABS, AHAT_REL, AREA_REL, CENTROID_TOL_M
from tests.support.reports import MaxRecorder
from tests.support.tally import Tally

REC = MaxRecorder("coverage_equivalence")


@pytest.fixture(scope="module", autouse=True)
def _report() -> Iterator[None]:
    yield
    REC.write()


Inject = Callable[[CoreStep], CoreStep]


def _ignore(key: str, value: float) -> None:
    del key, value


def _check_robot(case: Case, i: int, rng: np.random.Generator, tally: Tally,
                 steps: int = 3, inject: Inject | None = None) -> None:
    """Robot i's next ``steps`` steps on the core and the reference; ``inject``
    changes what the core returned before the comparison (the injected-error
    tests)."""
    p = case.params
    pos = case.positions[i].copy()
    others = np.delete(case.positions, i, axis=0)
    # neighbours' broadcast a-hat: Q16.16 integers near the truth, >= a_min
    nb_fx = [
        [to_fx(max(p.a_min, a * rng.uniform(0.5, 1.5))) for a in case.a_true]
        for _ in range(others.shape[0])
    ]
    nb_ref: list[np.ndarray | None] = [np.array(v, dtype=np.float64) / FX_ONE for v in nb_fx]
    core = CoverageRobot(p)
    st = ref.RobotState.initial(p)
    tag = "" if p.law == Law.LMS else f"{p.law.name.lower()}_"
    record = REC.record if inject is None else _ignore  # injected errors are not measured
    for _ in range(steps):
        phi = to_fx(float(ref.phi_hat(p, case.a_true, pos)[0])) / FX_ONE
        out = core.step(pos, phi, others, nb_fx)
        if inject is not None:
            out = inject(out)
        res = ref.step(p, st, pos, phi, others, nb_ref)
        # Voronoi neighbours agree, except edges within rounding of the 1 mm threshold
        ambiguous = np.abs(res.cell.edge_len - 66 / FX_ONE) < 1e-4
        n = others.shape[0]
        assert np.array_equal(out.voronoi[:n] | ambiguous, res.cell.voronoi | ambiguous), (
            f"seed {case.seed} robot {i}: Voronoi neighbours differ"
        )
        if np.any(ambiguous & (out.voronoi[:n] != res.cell.voronoi)):
            # a 1 mm edge decided differently: this step and the robot's later
            # ones legitimately differ
            tally.skip("ambiguous Voronoi edge")
            return
        dc = float(np.hypot(*(out.waypoint - res.waypoint)))
        record(tag + "centroid_m", dc)
        assert dc <= CENTROID_TOL_M, f"seed {case.seed} robot {i}: centroid off by {dc:.2e} m"
        err = np.abs(out.a_hat - res.a_hat)
        rel = err / np.maximum(np.abs(res.a_hat), 1e-300)
        record(tag + "a_hat_abs", float(err.max()))
        record(tag + "a_hat_rel", float(rel.max()))
        small = np.abs(res.a_hat) < AHAT_ABS / AHAT_REL
        if small.any():
            record(tag + "a_hat_abs_small", float(err[small].max()))
        assert np.all((rel <= AHAT_REL) | (err <= AHAT_ABS)), (
            f"seed {case.seed} robot {i}: a_hat {out.a_hat} vs {res.a_hat}"
        )
        if res.area > 0:
            da = abs(out.cell_area - res.area) / res.area
            record(tag + "area_rel", da)
            assert da <= AREA_REL, f"seed {case.seed} robot {i}: area {out.cell_area} vs {res.area}"
        if res.sums.mass > 0:
            record(tag + "mass_rel", abs(out.mass - res.sums.mass) / res.sums.mass)
        assert out.sat_step == 0, f"seed {case.seed} robot {i}: saturated {out.flags}"
        tally.compare()
        pos = quantise(out.waypoint)


SETTINGS = settings(
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
    derandomize=True,
)
# Measured on these examples: of the 100 default-law cases 98 built (2 had
# robots that did not fit at 8 cm spacing), 1,206 robot steps compared, none
# ambiguous; per law 60 of 60 built, 645 steps compared.  The minimums are
# about 90 % (cases) and 62-83 % (steps) of that, so a generator or a check
# that stops comparing fails.
MIN_CASES, MIN_LAW_CASES = 90, 54
MIN_STEPS, MIN_LAW_STEPS = 1000, 400
MAX_UNBUILT = 0.1  # of the cases drawn
MAX_AMBIGUOUS = 0.05  # of the robot steps


def _check_case(case: Case | None, built: Tally, compared: Tally, sample: int,
                steps: int) -> None:
    """Every robot of a small swarm, a seeded sample of ``sample`` of a large
    one, ``steps`` steps each; an unbuildable case is counted in ``built``."""
    if case is None:
        built.skip("robots do not fit")
        return
    built.compare()
    rng = np.random.default_rng(case.seed)
    n = case.positions.shape[0]
    chosen = range(n) if n <= sample else rng.choice(n, sample, replace=False)
    for i in chosen:
        _check_robot(case, int(i), rng, compared, steps=steps)


def test_step_matches_reference() -> None:
    compared, built = Tally(), Tally()

    @settings(SETTINGS, max_examples=100)
    @given(case=cases)
    def check(case: Case | None) -> None:
        _check_case(case, built, compared, sample=6, steps=3)

    check()
    built.check(MIN_CASES, MAX_UNBUILT)
    compared.check(MIN_STEPS, MAX_AMBIGUOUS)


@pytest.mark.parametrize("law", [Law.GRADIENT, Law.LEAST_SQUARES, Law.INSTANT])
def test_law_step_matches_reference(law: Law) -> None:
    compared, built = Tally(), Tally()

    @settings(SETTINGS, max_examples=60)
    @given(case=cases_for_law(law))
    def check(case: Case | None) -> None:
        _check_case(case, built, compared, sample=3, steps=5)

    check()
    built.check(MIN_LAW_CASES, MAX_UNBUILT)
    compared.check(MIN_LAW_STEPS, MAX_AMBIGUOUS)


# ---------------------------------------------------------------- injected errors
# Each tolerance catches an error of its own size in what the core returns:
# 1.5x the tolerance fails every case, 0.5x passes every case (so it is that
# tolerance, and not another check, that decides).


def _shift_smallest(size: float) -> Inject:
    def inject(o: CoreStep) -> CoreStep:
        a = o.a_hat.copy()
        a[int(np.argmin(np.abs(a)))] += size
        return replace(o, a_hat=a)

    return inject


# name: (the injection of k times the tolerance, whether the case's phi is
# small (a-hat components below AHAT_ABS / AHAT_REL), what the failure says)
INJECTED: dict[str, tuple[Callable[[float], Inject], bool, str]] = {
    # waypoint moved sideways (an offset or rounding error in the centroid)
    "centroid": (lambda k: lambda o: replace(o, waypoint=o.waypoint
                                             + np.array([k * CENTROID_TOL_M, 0.0])),
                 False, "centroid off"),
    # every a-hat component scaled (a scaling error in the learning step)
    "a_hat_rel": (lambda k: lambda o: replace(o, a_hat=o.a_hat * (1.0 + k * AHAT_REL)),
                  False, "a_hat"),
    # the smallest component moved, where a relative bound alone would be
    # tighter than the Q16.16 LSB
    "a_hat_abs": (lambda k: _shift_smallest(k * AHAT_ABS), True, "a_hat"),
    # the cell area scaled (a quantisation or scaling error in the cell sums)
    "area": (lambda k: lambda o: replace(o, cell_area=o.cell_area * (1.0 + k * AREA_REL)),
             False, "area"),
}


@functools.cache
def _injection_cases(small_phi: bool) -> tuple[Case, ...]:
    """Eight 4-robot cases, both integrations and weightings; with ``small_phi``
    a_min = 0.1 and phi's true parameters 0.1-0.3, so that a-hat stays small."""
    out: list[Case] = []
    seed = 0
    while len(out) < 8:
        c = make_case(seed, 4, list(Integration)[seed % 2], list(Weighting)[seed // 2 % 2])
        seed += 1
        if c is not None and (not small_phi or c.params.a_min < 0.5):
            m = c.a_true.shape[0]
            small = np.random.default_rng(seed).uniform(0.1, 0.3, m)
            out.append(replace(c, a_true=small) if small_phi else c)
    return tuple(out)


@pytest.mark.parametrize("name", list(INJECTED))
def test_each_tolerance_catches_an_error_of_its_size(name: str) -> None:
    make, small_phi, message = INJECTED[name]
    for case in _injection_cases(small_phi):
        half = Tally()
        _check_robot(case, 0, np.random.default_rng(case.seed), half, steps=1,
                     inject=make(0.5))
        assert half.compared == 1, half
        with pytest.raises(AssertionError, match=message):
            _check_robot(case, 0, np.random.default_rng(case.seed), Tally(), steps=1,
                         inject=make(1.5))
