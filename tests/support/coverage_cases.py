"""Random Algorithm 1 configurations for property tests (hypothesis strategies)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from hypothesis import strategies as st
from scipy.spatial import ConvexHull
from shapely.geometry import Point, Polygon

from hil.problem.coverage_params import CoverageParams, DataWeight, Integration, Law, Weighting
from hil.problem.qformat import quantise

FArray = npt.NDArray[np.float64]
ARENA = 2.44  # m, the SwarmBot arena of Sec. 5.3


@dataclass
class Case:
    params: CoverageParams
    positions: FArray  # robots, quantised
    a_true: FArray
    seed: int


def _convex_env(rng: np.random.Generator) -> FArray:
    """A random convex polygon (4..16 vertices) of width 0.6..2.44 m."""
    while True:
        n = int(rng.integers(6, 40))
        width = rng.uniform(0.6, ARENA)
        pts = rng.uniform(0.0, width, size=(n, 2)) * np.array([1.0, rng.uniform(0.5, 1.0)])
        hull = ConvexHull(pts)
        v = pts[hull.vertices]
        if 4 <= v.shape[0] <= 16 and Polygon(v).area > 0.15 * width * width:
            return quantise(v)


def _robots(rng: np.random.Generator, env: FArray, n: int, min_sep: float) -> FArray | None:
    poly = Polygon(env).buffer(-0.01)
    if poly.is_empty:
        return None
    x0, y0, x1, y1 = poly.bounds
    pts: list[FArray] = []
    tries = 0
    while len(pts) < n and tries < 20000:
        tries += 1
        q = rng.uniform([x0, y0], [x1, y1])
        if poly.contains(Point(q)) and all(np.hypot(*(q - p)) >= min_sep for p in pts):
            pts.append(q)
    if len(pts) < n:
        return None
    return quantise(np.array(pts))


def make_case(
    seed: int, n_robots: int, integration: Integration, weighting: Weighting,
    law: Law = Law.LMS, data_weight: DataWeight = DataWeight.UNIFORM_FORGET,
    forget_shift: int = 12,
) -> Case | None:
    rng = np.random.default_rng(seed)
    env = _convex_env(rng)
    lo, hi = env.min(axis=0), env.max(axis=0)
    # A basis that covers Q, as Assumption 4.1 asks (K > 0 on Q): a jittered
    # n x n grid over the bounding box, sigma comparable to the spacing.
    n = int(rng.integers(1, 5))
    spacing = (hi - lo) / n
    cx = lo[0] + (np.arange(n) + 0.5) * spacing[0]
    cy = lo[1] + (np.arange(n) + 0.5) * spacing[1]
    xx, yy = np.meshgrid(cx, cy)
    mu = np.column_stack([xx.ravel(), yy.ravel()])
    m = mu.shape[0]
    mu = mu + rng.uniform(-0.25, 0.25, size=(m, 2)) * spacing
    sigma = rng.uniform(0.5, 1.2, size=m) * float(spacing.max())
    a_min = float(rng.choice([0.1, 1.0]))
    a_true = a_min + rng.exponential(60.0, size=m)
    pos = _robots(rng, env, n_robots, 0.08)
    if pos is None:
        return None
    params = CoverageParams(
        env=env,
        mu=mu,
        sigma=sigma,
        gamma=float(rng.uniform(0.0, 1.0)),
        zeta=float(rng.uniform(0.0, 0.5)),
        a_min=a_min,
        pitch=float(rng.choice([0.01, 0.02, 0.05])),
        weighting=weighting,
        integration=integration,
        law=law,
        data_weight=data_weight,
        forget_shift=forget_shift,
    ).quantised()
    return Case(params=params, positions=pos, a_true=a_true, seed=seed)


cases = st.builds(
    make_case,
    seed=st.integers(0, 2**32 - 1),
    n_robots=st.integers(1, 30),
    integration=st.sampled_from(list(Integration)),
    weighting=st.sampled_from(list(Weighting)),
)


def cases_for_law(law: Law) -> st.SearchStrategy[Case | None]:
    """As ``cases`` with the learning law fixed, every data weighting, and
    windows of 2, 4 or 4096 steps (so that a few steps already forget or
    close the window)."""
    return st.builds(
        make_case,
        seed=st.integers(0, 2**32 - 1),
        n_robots=st.integers(1, 30),
        integration=st.sampled_from(list(Integration)),
        weighting=st.sampled_from(list(Weighting)),
        law=st.just(law),
        data_weight=st.sampled_from(list(DataWeight)),
        forget_shift=st.sampled_from([1, 2, 12]),
    )
