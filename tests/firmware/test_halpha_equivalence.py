"""The firmware's H_alpha core (covctl/halpha.h) against the float64
reference (hil/reference/halpha.py) on seeded random cases.

Each case: a convex environment (a rectangle or the hull of random points,
quantised as the firmware holds it), one to four Gaussian bases with random
parameters a, a robot and 2..11 others, a communication range and a gain.
The reference is evaluated on the firmware's grid (the lattice centres
strictly inside Q, checked to be the same set) and over the firmware's
neighbour set (the robots within range, checked to be the same), so the
comparison is exact in meaning; every input is first quantised to Q16.16.
Compared: the gradient dH/dp_i (direction and magnitude) and the waypoint
p_i + k u_i.  Separately, the difference the communication range makes
against the full sum over every robot is measured and recorded.  Measured
maxima go to build/reports/halpha_equivalence.json.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt
import pytest
import shapely
from scipy.spatial import ConvexHull
from shapely.geometry import Polygon

from hil.bindings.halpha_core import HAlphaLaw, HAlphaRobot
from hil.problem.coverage_params import CoverageParams
from hil.problem.qformat import quantise
from hil.reference import coverage as cov_ref
from hil.reference import halpha
from tests.firmware.build_helpers import build_host
from tests.support.reports import MaxRecorder

FArray = npt.NDArray[np.float64]

ALPHAS = (-20.0, -5.0, -1.0, -0.5, 0.5, 1.0, 2.0, 5.0)
CASES_PER_ALPHA = 25
POTENTIAL_CASES = 40
N_CASES = len(ALPHAS) * CASES_PER_ALPHA + POTENTIAL_CASES

# The requirements.
COS_MIN = 0.999
MAG_REL = 0.01
WAYPOINT_M = 1e-3
# The tolerances asserted: about 10x the worst deviation measured over the
# N_CASES cases below (test_halpha_equivalence's printout and
# build/reports/halpha_equivalence.json):
#   1 - cos: 3.4e-13 (alpha = -5; 2.4e-15 at -20, <= 4.5e-14 elsewhere)
#   |g_fw| / |g_ref| - 1: 4.1e-7 (alpha = -20; phi held to 31 bits of its bound)
#   waypoint: 1.02e-5 m, the Q16.16 rounding of the output (half an LSB
#   per axis is 1.08e-5 m)
COS_DEFICIT_TOL = 3.5e-12
MAG_REL_TOL = 4e-6
WAYPOINT_TOL_M = 1e-4

RECORD = MaxRecorder("halpha_equivalence")


@dataclass
class Case:
    params: CoverageParams
    a: FArray
    robots: FArray  # robot 0 steps; the others are its candidate neighbours
    range_m: float
    gain: float
    alpha: float | None  # None: the potential field


def make_case(seed: int, alpha: float | None) -> Case:
    rng = np.random.default_rng(seed)
    w, h = rng.uniform(0.6, 2.0, size=2)
    x0, y0 = rng.uniform(-1.0, 1.0, size=2)
    if rng.random() < 0.5:
        env = np.array([[x0, y0], [x0 + w, y0], [x0 + w, y0 + h], [x0, y0 + h]])
    else:
        pts = rng.uniform([x0, y0], [x0 + w, y0 + h], size=(12, 2))
        env = pts[ConvexHull(pts).vertices]
    env = quantise(env)
    lo, hi = env.min(axis=0), env.max(axis=0)
    m = int(rng.integers(1, 5))
    mu = rng.uniform(lo, hi, size=(m, 2))
    sigma = rng.uniform(0.1, 0.5, size=m)
    pitch = float(rng.choice([1 / 32, 0.025, 0.04]))
    params = CoverageParams(env=env, mu=mu, sigma=sigma, gamma=0.5, zeta=0.0, a_min=0.01,
                            pitch=pitch).quantised()
    a = quantise(rng.uniform(0.1, 3.0, size=m))
    n = int(rng.integers(3, 13))
    inside = Polygon(env)
    cand = rng.uniform(lo, hi, size=(20 * n, 2))
    cand = cand[shapely.contains_xy(inside, cand[:, 0], cand[:, 1])]
    robots = quantise(cand[:n])
    range_m = float(rng.uniform(0.4, 1.6))
    nearest = float(np.linalg.norm(robots[1:] - robots[0], axis=1).min())
    range_m = float(quantise(max(range_m, 1.5 * nearest)))  # at least one neighbour heard
    gain = float(quantise(rng.uniform(0.01, 0.3)))
    return Case(params, a, robots, range_m, gain, alpha)


def in_range(case: Case) -> npt.NDArray[np.bool_]:
    d = np.linalg.norm(case.robots[1:] - case.robots[0], axis=1)
    return np.asarray(d <= case.range_m)


@dataclass
class Compared:
    cos_deficit: float
    mag_rel: float
    waypoint_m: float


def compare(g_fw: FArray, wp_fw: FArray, g_ref: FArray, wp_ref: FArray) -> Compared:
    wp = float(np.linalg.norm(wp_fw - wp_ref))
    n_fw, n_ref = float(np.linalg.norm(g_fw)), float(np.linalg.norm(g_ref))
    if n_fw == 0.0 or n_ref == 0.0:  # only an injected error gets here
        return Compared(0.0 if n_fw == n_ref else 1.0, 0.0 if n_fw == n_ref else 1.0, wp)
    cos = float(g_fw @ g_ref) / (n_fw * n_ref)
    return Compared(1.0 - cos, abs(n_fw / n_ref - 1.0), wp)


def reference(case: Case, robots: FArray) -> tuple[FArray, FArray]:
    """(dH/dp_0, waypoint) of the reference for robot 0 with ``robots``."""
    p = robots[0]
    if case.alpha is None:
        u = halpha.potential_law(robots, 1.0)[0]
        return -2.0 * u, p + case.gain * u
    q = halpha.grid(case.params.env, case.params.pitch)
    phi = cov_ref.phi_hat(case.params, case.a, q)
    g = halpha.gradient(robots, q, phi, case.params.pitch, case.alpha)[0]
    return g, p - case.gain * g


def firmware(case: Case) -> tuple[FArray, FArray, npt.NDArray[np.bool_], int]:
    if case.alpha is None:
        robot = HAlphaRobot(None, law=HAlphaLaw.POTENTIAL, gain=case.gain, range_m=case.range_m)
        s = robot.step(case.robots[0], case.robots[1:])
        n_grid = 0
    else:
        robot = HAlphaRobot(case.params, alpha=case.alpha, gain=case.gain,
                            range_m=case.range_m)
        s = robot.step(case.robots[0], case.robots[1:], a=case.a)
        n_grid = robot.n_grid
    return s.grad, s.waypoint, s.used, n_grid


def scale(case: Case) -> float:
    """An upper bound of |dH/dp_i| for w <= 1: the mass of phi times Q's
    diameter."""
    if case.alpha is None:
        return 0.0
    q = halpha.grid(case.params.env, case.params.pitch)
    mass = float(cov_ref.phi_hat(case.params, case.a, q).sum() * case.params.pitch**2)
    lo, hi = case.params.env.min(axis=0), case.params.env.max(axis=0)
    return mass * float(np.linalg.norm(hi - lo))


#: A case whose reference gradient is below this share of scale(case) is
#: drawn again (next seed): there robot i's soft cell holds almost no phi
#: and the gradient, ~1e-14 in the case that showed it, is rounding noise
#: of either side.  test_few_cases_are_redrawn bounds how many.
DEGENERATE = 1e-4


def draw(seed: int, alpha: float | None) -> tuple[Case, int]:
    """The first non-degenerate case from seed on, and how many were skipped."""
    for skipped in range(100):
        case = make_case(seed + 100_000 * skipped, alpha)
        if alpha is None:
            return case, skipped
        sub = np.vstack([case.robots[:1], case.robots[1:][in_range(case)]])
        if np.linalg.norm(reference(case, sub)[0]) >= DEGENERATE * scale(case):
            return case, skipped
    raise AssertionError(f"no usable case from seed {seed}")


def all_cases() -> tuple[list[Case], int]:
    drawn = [draw(1000 * k + i, alpha) for k, alpha in enumerate(ALPHAS)
             for i in range(CASES_PER_ALPHA)]
    drawn += [draw(9000 + i, None) for i in range(POTENTIAL_CASES)]
    return [c for c, _ in drawn], sum(s for _, s in drawn)


@pytest.fixture(scope="module")
def results() -> list[tuple[Case, Compared, Compared]]:
    build_host()
    out = []
    cases, skipped = all_cases()
    RECORD.record("redrawn_cases", skipped)
    for case in cases:
        g_fw, wp_fw, used, n_grid = firmware(case)
        mask = in_range(case)
        assert np.array_equal(used, mask), "the firmware's neighbour set differs"
        if case.alpha is not None:
            q = halpha.grid(case.params.env, case.params.pitch)
            assert n_grid == q.shape[0], "the firmware's grid differs"
        sub = np.vstack([case.robots[:1], case.robots[1:][mask]])
        g_sub, wp_sub = reference(case, sub)
        g_all, wp_all = reference(case, case.robots)
        out.append((case, compare(g_fw, wp_fw, g_sub, wp_sub),
                    compare(g_fw, wp_fw, g_all, wp_all)))
    return out


def caught(c: Compared) -> bool:
    """A deviation beyond one of the asserted tolerances."""
    return c.cos_deficit > COS_DEFICIT_TOL or c.mag_rel > MAG_REL_TOL or \
        c.waypoint_m > WAYPOINT_TOL_M


def label(case: Case) -> str:
    return "potential" if case.alpha is None else f"alpha={case.alpha:g}"


def test_halpha_equivalence(results: list[tuple[Case, Compared, Compared]]) -> None:
    assert len(results) == N_CASES == 240
    worst: dict[str, Compared] = {}
    for case, c, _ in results:
        key = label(case)
        w = worst.setdefault(key, Compared(0.0, 0.0, 0.0))
        w.cos_deficit = max(w.cos_deficit, c.cos_deficit)
        w.mag_rel = max(w.mag_rel, c.mag_rel)
        w.waypoint_m = max(w.waypoint_m, c.waypoint_m)
        RECORD.record(f"{key}.cos_deficit", c.cos_deficit)
        RECORD.record(f"{key}.mag_rel", c.mag_rel)
        RECORD.record(f"{key}.waypoint_m", c.waypoint_m)
    for key, w in worst.items():
        print(f"{key:>12}: cos deficit {w.cos_deficit:.3g}, magnitude {w.mag_rel:.3g}, "
              f"waypoint {w.waypoint_m:.3g} m")
    RECORD.write()
    for case, c, _ in results:
        assert 1.0 - c.cos_deficit >= COS_MIN and c.mag_rel <= MAG_REL
        assert c.waypoint_m <= WAYPOINT_M
        assert c.cos_deficit <= COS_DEFICIT_TOL, (label(case), c)
        assert c.mag_rel <= MAG_REL_TOL, (label(case), c)
        assert c.waypoint_m <= WAYPOINT_TOL_M, (label(case), c)


def test_few_cases_are_redrawn() -> None:
    _, skipped = all_cases()
    assert skipped <= 10, skipped  # 4 measured


def test_injected_alpha_error_is_caught() -> None:
    """The firmware against the reference at alpha (1 + 1e-3) (alpha = -1
    off by 66 Q16.16 LSB): the tolerances see it in 174 of the 175 cases
    where alpha matters (alpha != 1), measured."""
    build_host()
    cases, _ = all_cases()
    n = hits = 0
    for case in cases:
        if case.alpha is None or case.alpha == 1.0:
            continue
        g_fw, wp_fw, used, _ = firmware(case)
        sub = np.vstack([case.robots[:1], case.robots[1:][used]])
        g, wp = reference(replace(case, alpha=case.alpha * (1.0 + 1e-3)), sub)
        n += 1
        hits += caught(compare(g_fw, wp_fw, g, wp))
    assert n == 175
    assert hits >= 170, hits


def test_dropped_neighbour_is_caught() -> None:
    """The reference without the nearest neighbour the firmware used: caught
    in every case where a neighbour matters (215 of 215 measured)."""
    build_host()
    cases, _ = all_cases()
    n = hits = 0
    for case in cases:
        if case.alpha == 1.0:
            continue
        g_fw, wp_fw, used, _ = firmware(case)
        nb = case.robots[1:][used]
        if nb.shape[0] == 0:
            continue
        j = int(np.argmin(np.linalg.norm(nb - case.robots[0], axis=1)))
        g, wp = reference(case, np.vstack([case.robots[:1], np.delete(nb, j, axis=0)]))
        n += 1
        hits += caught(compare(g_fw, wp_fw, g, wp))
    assert n >= 200
    assert hits == n, (hits, n)


def test_communication_range_against_the_full_sum(
        results: list[tuple[Case, Compared, Compared]]) -> None:
    """What Remark 3.2's approximation costs on these cases: the firmware
    (robots within range only) against the reference over every robot.
    Recorded per law (worst and median over the cases that dropped a robot);
    alpha = 1 needs no neighbour, so there the range changes nothing."""
    by: dict[str, list[Compared]] = {}
    dropped = 0
    for case, _, full in results:
        if in_range(case).all():
            continue
        dropped += 1
        by.setdefault(label(case), []).append(full)
        if case.alpha == 1.0:
            assert not caught(full), full
    assert dropped >= 60, dropped  # the range matters in enough cases to measure
    for key, cs in sorted(by.items()):
        cos = np.array([c.cos_deficit for c in cs])
        mag = np.array([c.mag_rel for c in cs])
        RECORD.record(f"range.{key}.cos_deficit_max", float(cos.max()))
        RECORD.record(f"range.{key}.cos_deficit_median", float(np.median(cos)))
        RECORD.record(f"range.{key}.mag_rel_max", float(mag.max()))
        RECORD.record(f"range.{key}.mag_rel_median", float(np.median(mag)))
        print(f"range {key:>12} ({len(cs)} cases): 1 - cos median {np.median(cos):.3g} "
              f"max {cos.max():.3g}; magnitude median {np.median(mag):.3g} max {mag.max():.3g}")
    RECORD.write()
