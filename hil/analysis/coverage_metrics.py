"""Thesis-style metrics of an Algorithm 1 run (Figs. 4-5 to 4-7, 5-2) and
the locational coverage cost H over time (cf. Figs. 6-6, 6-7)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import numpy.typing as npt
import shapely
from shapely.geometry import Point, Polygon
from shapely.ops import unary_union

from hil.analysis.coverage_loop import SwarmRun, SwarmSetup, in_range
from hil.problem.coverage_params import CoverageParams
from hil.reference import coverage as ref
from hil.sensors.sensor_light import TrueField

FArray = npt.NDArray[np.float64]
BArray = npt.NDArray[np.bool_]


@dataclass
class CoverageMetrics:
    """Per-step averages over the robots."""

    t: npt.NDArray[np.int64]
    est_centroid_dist: FArray  # mean |C_hat_i - p_i|
    true_centroid_dist: FArray  # mean |C_i - p_i| (true phi, true Voronoi cells)
    param_error: FArray  # mean |a_hat_i - a|; NaN where the truth has no a (lights)
    disagreement: FArray  # sum_i a_i^T sum_{j in N_i} (a_i - a_j)
    param_error_rel: FArray  # mean |a_hat_i - a| / |a|; NaN as param_error
    cost: FArray | None = None  # H = sum_i int_{V_i} 1/2 |q - p_i|^2 phi(q) dq, live robots


@dataclass(frozen=True)
class Truth:
    """The true world from control step ``start`` on (a run's sensory function
    or environment can be changed while it runs)."""

    start: int
    field: TrueField


def true_centroids(setup: SwarmSetup, pos: FArray) -> FArray:
    """Centroids of the cells of all robots at ``pos`` under the true phi."""
    params = setup.params
    out = np.zeros_like(pos)
    for i in range(pos.shape[0]):
        ids = in_range(pos, i, setup.sensing_range)
        cell = ref.voronoi_cell(params, pos[i], pos[ids])
        out[i] = ref.cell_sums(params, cell.polygon, pos[i], setup.a_true).centroid
    return out


def grid_points(params: CoverageParams) -> FArray:
    """Centres of the pitch x pitch grid squares of the environment (the
    thesis's discretised sums, Algorithm 1)."""
    h = params.pitch
    x0, y0 = params.env.min(axis=0)
    x1, y1 = params.env.max(axis=0)
    xs = x0 + (np.arange(int(np.floor((x1 - x0) / h))) + 0.5) * h
    ys = y0 + (np.arange(int(np.floor((y1 - y0) / h))) + 0.5) * h
    xx, yy = np.meshgrid(xs, ys)
    q = np.column_stack([xx.ravel(), yy.ravel()])
    inside = shapely.contains_xy(Polygon(params.env), q[:, 0], q[:, 1])
    return np.asarray(q[inside])


@dataclass
class FieldGrid:
    """The true phi sampled on the environment's grid."""

    q: FArray
    phi: FArray
    dq: float

    @staticmethod
    def of(f: TrueField) -> FieldGrid:
        q = grid_points(f.params)
        return FieldGrid(q, f.phi(q), f.params.pitch**2)

    def _nearest(self, pos: FArray) -> tuple[npt.NDArray[np.int64], FArray]:
        d2 = ((self.q[:, None, :] - pos[None, :, :]) ** 2).sum(axis=2)
        k = np.argmin(d2, axis=1)
        return k, d2[np.arange(self.q.shape[0]), k]

    def cost(self, pos: FArray) -> float:
        """H of robots at ``pos`` (their true Voronoi partition, f = |.|^2 / 2)."""
        if pos.shape[0] == 0:
            return float("nan")
        _, d2 = self._nearest(pos)
        return float(0.5 * (d2 * self.phi).sum() * self.dq)

    def centroids(self, pos: FArray) -> FArray:
        """True centroids of the robots' Voronoi cells, by grid sums."""
        k, _ = self._nearest(pos)
        out = pos.copy()
        for i in range(pos.shape[0]):
            w = self.phi[k == i]
            if w.sum() > 0:
                out[i] = (self.q[k == i] * w[:, None]).sum(axis=0) / w.sum()
        return out


def compute(setup: SwarmSetup, run: SwarmRun, stride: int = 1,
            truth: Sequence[Truth] | None = None, alive: BArray | None = None) -> CoverageMetrics:
    """Metrics at steps 0, stride, 2 stride, ... (true centroids are the costly
    part: one Voronoi tessellation per sampled step).  ``truth``: the true
    field by step (default: ``setup.a_true`` throughout); where it is a light
    field the true centroids are grid sums over the true Voronoi cells and the
    parameter error is NaN.  ``alive`` (steps x robots): who counts for the
    cost H (default: everyone)."""
    T = run.waypoints.shape[0]
    ts = np.arange(0, T, stride)
    est = np.zeros(ts.size)
    true = np.zeros(ts.size)
    perr = np.zeros(ts.size)
    perr_rel = np.zeros(ts.size)
    dis = np.zeros(ts.size)
    cost = np.zeros(ts.size)
    segs = list(truth) if truth else [Truth(0, TrueField(setup.params, a=setup.a_true))]
    grids: dict[int, FieldGrid] = {}
    for k, t in enumerate(ts):
        seg_i = max(i for i, s in enumerate(segs) if s.start <= t or i == 0)
        f = segs[seg_i].field
        if seg_i not in grids:
            grids[seg_i] = FieldGrid.of(f)
        g = grids[seg_i]
        p = run.positions[t]
        est[k] = np.hypot(*(run.centroids[t] - p).T).mean()
        if f.a is not None:
            st = replace(setup, params=f.params, a_true=f.a)
            true[k] = np.hypot(*(true_centroids(st, p) - p).T).mean()
        else:
            true[k] = np.hypot(*(g.centroids(p) - p).T).mean()
        a = run.a_hat[t]
        perr[k] = (np.linalg.norm(a - f.a[None, :], axis=1).mean() if f.a is not None
                   else float("nan"))
        perr_rel[k] = perr[k] / np.linalg.norm(f.a) if f.a is not None else float("nan")
        live = alive[t] if alive is not None else np.ones(p.shape[0], dtype=bool)
        cost[k] = g.cost(p[live])
        total = 0.0
        for i, nbrs in enumerate(run.neighbours[t]):
            for j in nbrs:
                total += float(a[i] @ (a[i] - a[j]))
        dis[k] = total
    return CoverageMetrics(ts, est, true, perr, dis, perr_rel, cost)


def summary_block(m: CoverageMetrics) -> dict[str, Any]:
    """The run record's metrics of a coverage run (summary.json ``metrics``):
    first and last values of each series, the parameter error both absolute
    (mean |a_hat_i - a|) and relative (divided by |a|), the disagreement's
    peak, and the cost H where it was computed."""
    k = int(np.argmax(m.disagreement))
    cost = {} if m.cost is None else {
        "cost_initial": float(m.cost[0]), "cost_final": float(m.cost[-1]),
        "cost_max": float(np.nanmax(m.cost))}
    return {
        **cost,
        "true_centroid_dist_initial_m": float(m.true_centroid_dist[0]),
        "true_centroid_dist_final_m": float(m.true_centroid_dist[-1]),
        "est_centroid_dist_initial_m": float(m.est_centroid_dist[0]),
        "est_centroid_dist_final_m": float(m.est_centroid_dist[-1]),
        "param_error_initial": float(m.param_error[0]),
        "param_error_final": float(m.param_error[-1]),
        "param_error_rel_initial": float(m.param_error_rel[0]),
        "param_error_rel_final": float(m.param_error_rel[-1]),
        "disagreement_initial": float(m.disagreement[0]),
        "disagreement_max": float(m.disagreement[k]),
        "disagreement_max_step": int(m.t[k]),
        "disagreement_final": float(m.disagreement[-1]),
    }


PEAK_RADIUS_M = 0.6  # Sec. 5.3.1's figures: the robots group within ~0.6 m of the peaks


def peaks_of(f: TrueField) -> FArray:
    """Where the true phi peaks: the centres of the Gaussians whose weight is
    over 10 a_min, or the lamps of a light field."""
    if f.a is not None:
        return np.asarray(f.params.mu[f.a > 10.0 * f.params.a_min], dtype=np.float64)
    return np.array([[lt.x, lt.y] for lt in f.lights], dtype=np.float64)


def peak_grouping(f: TrueField, pos: FArray, radius: float = PEAK_RADIUS_M) -> dict[str, float]:
    """The fraction of robots within ``radius`` of a peak of the true phi, and
    the fraction a uniform spread over the environment would put there (the
    area of those discs inside Q over the area of Q): the grouping of Fig. 5-1."""
    peaks = peaks_of(f)
    env = Polygon(f.params.env)
    if peaks.size == 0 or pos.shape[0] == 0:
        return {"peak_fraction": float("nan"), "peak_fraction_uniform": float("nan")}
    d = np.min(np.linalg.norm(pos[:, None, :] - peaks[None, :, :], axis=2), axis=1)
    discs = unary_union([Point(q).buffer(radius) for q in peaks]).intersection(env)
    return {"peak_fraction": float((d <= radius).mean()),
            "peak_fraction_uniform": float(discs.area / env.area)}
