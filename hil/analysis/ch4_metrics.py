"""The quantities of the thesis's Sec. 4.8 figures for a run of the
continuous-time controller, at every step (Figs. 4-5 to 4-7):

- estimated and true position error, mean |C_hat_i - p_i| and |C_i - p_i|
  (Fig. 4-5; C_i on the same cell quadrature as C_hat_i, with the true a);
- the integrated sensory function error (4.21), mean_i int_0^t omega
  (K(p_i(tau))^T a~_i(t))^2 dtau = a~_i^T Lambda_i a~_i (Fig. 4-6(a));
- the disagreement sum_i a_i^T sum_j (a_i - a_j) over all pairs (Fig. 4-6(b));
- the Lyapunov function V = H + sum_i 1/2 a~_i^T Gamma^-1 a~_i (4.16), Gamma = I,
  H summed on the environment's pitch lattice (Fig. 4-7(a));
- the mean parameter error |a~_i| (Fig. 4-7(b)).

State k (k = 0..T) is the positions before step k and a-hat after step k - 1
(a_min at k = 0); the time axis is k dt.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from hil.analysis.coverage_loop import SwarmRun, SwarmSetup
from hil.analysis.coverage_metrics import FieldGrid, true_centroids
from hil.sensors.sensor_light import TrueField

FArray = npt.NDArray[np.float64]


@dataclass
class Ch4Series:
    """Per-state series of one run (length T + 1, except where noted)."""

    t_s: FArray
    param_error: FArray          # mean |a~_i|
    phi_error: FArray            # mean a~_i^T Lambda_i a~_i (Lambda time-weighted)
    disagreement: FArray         # sum_i a_i^T sum_j (a_i - a_j)
    lyapunov: FArray             # V (4.16)
    cost: FArray                 # H
    est_error: FArray            # mean |C_hat_i - p_i|, states 0..T-1
    true_t_s: FArray             # times of true_error (every ``stride`` states)
    true_error: FArray           # mean |C_i - p_i|


def compute(setup: SwarmSetup, run: SwarmRun, stride: int = 10) -> Ch4Series:
    """The series of ``run``; the true centroids (one tessellation per state)
    every ``stride`` states and at the last."""
    T, n, m = run.a_hat.shape
    a = setup.a_true
    a_hat = np.concatenate([np.full((1, n, m), setup.params.a_min), run.a_hat])
    err = a_hat - a[None, None, :]
    perr = np.linalg.norm(err, axis=2).mean(axis=1)
    phi = np.concatenate([np.zeros(1), setup.dt * run.phi_error.mean(axis=1)])
    tot = a_hat.sum(axis=1)
    dis = (n * (a_hat**2).sum(axis=(1, 2)) - np.einsum("tij,tj->t", a_hat, tot))
    grid = FieldGrid.of(TrueField(setup.params, a=a))
    cost = np.array([grid.cost(run.positions[k]) for k in range(T + 1)])
    lyap = cost + 0.5 * (err**2).sum(axis=(1, 2))
    est = np.hypot(*(run.centroids - run.positions[:T]).transpose(2, 0, 1)).mean(axis=1)
    ks = sorted({*range(0, T + 1, max(1, stride)), T})
    true = np.array([np.hypot(*(true_centroids(setup, run.positions[k]) - run.positions[k]).T)
                     .mean() for k in ks])
    return Ch4Series(t_s=np.arange(T + 1) * setup.dt, param_error=perr, phi_error=phi,
                     disagreement=dis, lyapunov=lyap, cost=cost, est_error=est,
                     true_t_s=np.asarray(ks, dtype=np.float64) * setup.dt, true_error=true)


def _tail_mean(x: FArray, t: FArray, seconds: float) -> float:
    """The mean of x over its last ``seconds`` (at least the last value)."""
    sel = t >= t[-1] - seconds
    return float(x[sel].mean()) if sel.any() else float(x[-1])


def summary(s: Ch4Series, tail_s: float = 1.0) -> dict[str, Any]:
    """The run record's ``ch4`` block: first and last values, the falls over
    the run (first / last, and first / mean of the last ``tail_s`` seconds,
    which smooths the cell quadrature's jitter), and how V behaved: its
    largest one-step increase (absolute and relative to V(0)), how many steps
    increased it, and the first such step with the parameter error then."""
    dv = np.diff(s.lyapunov)
    up = np.flatnonzero(dv > 0.0)
    first_up = int(up[0]) if up.size else None
    out: dict[str, Any] = {
        "duration_s": float(s.t_s[-1]),
        "param_error_initial": float(s.param_error[0]),
        "param_error_final": float(s.param_error[-1]),
        "param_error_fall": float(s.param_error[0] / max(s.param_error[-1], 1e-300)),
        "true_error_initial_m": float(s.true_error[0]),
        "true_error_final_m": float(s.true_error[-1]),
        "true_error_tail_mean_m": _tail_mean(s.true_error, s.true_t_s, tail_s),
        "true_error_fall": float(s.true_error[0] / max(s.true_error[-1], 1e-300)),
        "true_error_tail_fall": float(
            s.true_error[0] / max(_tail_mean(s.true_error, s.true_t_s, tail_s), 1e-300)),
        "est_error_initial_m": float(s.est_error[0]),
        "est_error_final_m": float(s.est_error[-1]),
        "phi_error_final": float(s.phi_error[-1]),
        "phi_error_max": float(s.phi_error.max()),
        "disagreement_final": float(s.disagreement[-1]),
        "disagreement_max": float(s.disagreement.max()),
        "lyapunov_initial": float(s.lyapunov[0]),
        "lyapunov_final": float(s.lyapunov[-1]),
        "lyapunov_increases": int(up.size),
        "lyapunov_max_increase": float(dv.max()) if dv.size else 0.0,
        "lyapunov_max_increase_rel": float(max(dv.max(), 0.0) / s.lyapunov[0]) if dv.size
        else 0.0,
        "lyapunov_first_increase_s": None if first_up is None else float(s.t_s[first_up + 1]),
        "param_error_at_first_increase": None if first_up is None
        else float(s.param_error[first_up + 1]),
        "tail_s": tail_s,
    }
    return out


def series_columns(s: Ch4Series) -> dict[str, FArray]:
    """The per-state series as CSV columns (true error NaN between samples)."""
    true = np.full(s.t_s.shape, np.nan)
    idx = np.rint(s.true_t_s / (s.t_s[1] - s.t_s[0]) if s.t_s.size > 1 else s.true_t_s)
    true[idx.astype(np.int64)] = s.true_error
    est = np.append(s.est_error, np.nan)
    return {"t_s": s.t_s, "param_error": s.param_error, "true_error_m": true,
            "est_error_m": est, "phi_error": s.phi_error, "disagreement": s.disagreement,
            "lyapunov": s.lyapunov, "cost": s.cost}
