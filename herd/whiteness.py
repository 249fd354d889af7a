"""The whiteness test of Sec. 7.5.3.

For a 2-D signal x(t), t = 0 .. T-1 (velocity [u, v] or residual w-hat),
the empirical auto-covariance (7.21)

    K(tau) = 1 / (T - tau) sum_{t = tau}^{T-1} x(t - tau) x(t)^T

(no mean removed, as (7.21) is written) has four components EE, EN, NE, NN
(EN: East at t - tau with North at t).  For white noise each point is
asymptotically normal with zero mean and variance K(0)^2 / (T - tau), so the
90 % interval is +-sqrt(2 / (T - tau)) K(0) erfinv(0.9) (C_5 and C_95 of
Sec. 7.5.3); for a cross component EN or NE the scale is
sqrt(K_EE(0) K_NN(0)).  The score of a component is the percentage of lags
tau = 1 .. max_lag inside the interval (Tables 7.1 and 7.2); tau = 0 is left
out, where an auto-covariance is K(0) itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import erfinv

from herd.model import Array

MAX_LAG = 100
LEVEL = 0.90
PASS_PERCENT = 80.0
COMPONENTS = ("EE", "EN", "NE", "NN")


@dataclass(frozen=True)
class AutoCov:
    lags: Array           # (L,) 1 .. max_lag
    k: Array              # (L, 2, 2): k[l, a, b] = K_ab(lags[l])
    k0: Array             # (2, 2)
    band: Array           # (L, 2, 2): half-width of the interval per component

    def inside(self) -> dict[str, float]:
        """Percentage of lags inside the interval, per component."""
        ok = np.abs(self.k) <= self.band
        return {c: float(100.0 * ok[:, a, b].mean())
                for c, (a, b) in zip(COMPONENTS, ((0, 0), (0, 1), (1, 0), (1, 1)), strict=True)}


def autocov(x: Array, max_lag: int = MAX_LAG, level: float = LEVEL) -> AutoCov:
    x = np.asarray(x, dtype=float)
    T = x.shape[0]
    if x.ndim != 2 or x.shape[1] != 2:
        raise ValueError("whiteness: the signal must be (T, 2)")
    if max_lag + 1 >= T:
        raise ValueError(f"whiteness: {T} samples are too few for {max_lag} lags")
    lags = np.arange(1, max_lag + 1)
    k = np.stack([x[:T - tau].T @ x[tau:] / (T - tau) for tau in lags])
    k0 = x.T @ x / T
    z = math.sqrt(2.0) * float(erfinv(level))      # 1.645 for 90 %
    scale = np.sqrt(np.outer(np.diag(k0), np.diag(k0)))
    band = z * scale[None, :, :] / np.sqrt(T - lags)[:, None, None]
    return AutoCov(lags=lags.astype(float), k=k, k0=k0, band=band)


def score(x: Array, max_lag: int = MAX_LAG) -> dict[str, float]:
    return autocov(x, max_lag).inside()


def passes(scores: dict[str, float], percent: float = PASS_PERCENT) -> bool:
    return all(v >= percent for v in scores.values())
