"""Thesis-style metrics of an Algorithm 1 run (Figs. 4-5 to 4-7, 5-2)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from hil.coverage_loop import SwarmRun, SwarmSetup, in_range
from hil.reference import coverage as ref

FArray = npt.NDArray[np.float64]


@dataclass
class CoverageMetrics:
    """Per-step averages over the robots."""

    t: npt.NDArray[np.int64]
    est_centroid_dist: FArray  # mean |C_hat_i - p_i|
    true_centroid_dist: FArray  # mean |C_i - p_i| (true phi, true Voronoi cells)
    param_error: FArray  # mean |a_hat_i - a|
    disagreement: FArray  # sum_i a_i^T sum_{j in N_i} (a_i - a_j)


def true_centroids(setup: SwarmSetup, pos: FArray) -> FArray:
    """Centroids of the cells of all robots at ``pos`` under the true phi."""
    params = setup.params
    out = np.zeros_like(pos)
    for i in range(pos.shape[0]):
        ids = in_range(pos, i, setup.sensing_range)
        cell = ref.voronoi_cell(params, pos[i], pos[ids])
        out[i] = ref.cell_sums(params, cell.polygon, pos[i], setup.a_true).centroid
    return out


def compute(setup: SwarmSetup, run: SwarmRun, stride: int = 1) -> CoverageMetrics:
    """Metrics at steps 0, stride, 2 stride, ... (true centroids are the costly
    part: one Voronoi tessellation per sampled step)."""
    T = run.waypoints.shape[0]
    ts = np.arange(0, T, stride)
    est = np.zeros(ts.size)
    true = np.zeros(ts.size)
    perr = np.zeros(ts.size)
    dis = np.zeros(ts.size)
    for k, t in enumerate(ts):
        p = run.positions[t]
        est[k] = np.hypot(*(run.waypoints[t] - p).T).mean()
        true[k] = np.hypot(*(true_centroids(setup, p) - p).T).mean()
        a = run.a_hat[t]
        perr[k] = np.linalg.norm(a - setup.a_true[None, :], axis=1).mean()
        total = 0.0
        for i, nbrs in enumerate(run.neighbours[t]):
            for j in nbrs:
                total += float(a[i] @ (a[i] - a[j]))
        dis[k] = total
    return CoverageMetrics(ts, est, true, perr, dis)
