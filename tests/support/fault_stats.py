"""Acceptance bounds for the statistics of injected faults, from the
sampling distributions (the draws are seeded, so each test is
deterministic; the bounds say how unlikely a correct implementation is to
fall outside them for an arbitrary seed).

* a noise's sample standard deviation s of n draws of N(0, sigma^2):
  (n - 1) s^2 / sigma^2 ~ chi^2(n - 1);
* its sample mean: N(0, sigma^2 / n);
* a loss rate: k lost of n ~ Binomial(n, p).

Each bound is two-sided with total tail probability ``ALPHA`` (1e-6).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from scipy import stats

ALPHA = 1e-6


def std_bounds(sigma: float, n: int, alpha: float = ALPHA) -> tuple[float, float]:
    """[lo, hi] for the sample standard deviation (ddof=1) of n normal draws
    of standard deviation sigma."""
    lo = math.sqrt(stats.chi2.ppf(alpha / 2, n - 1) / (n - 1))
    hi = math.sqrt(stats.chi2.ppf(1 - alpha / 2, n - 1) / (n - 1))
    return sigma * lo, sigma * hi


def mean_bound(sigma: float, n: int, alpha: float = ALPHA) -> float:
    """Half-width for the sample mean of n draws of standard deviation sigma."""
    return float(stats.norm.ppf(1 - alpha / 2)) * sigma / math.sqrt(n)


def count_bounds(n: int, p: float, alpha: float = ALPHA) -> tuple[int, int]:
    """[lo, hi] for the number of events of probability p in n trials."""
    return int(stats.binom.ppf(alpha / 2, n, p)), int(stats.binom.ppf(1 - alpha / 2, n, p))


def check_noise(samples: npt.ArrayLike, sigma: float, label: str = "") -> float:
    """Asserts zero mean and standard deviation ``sigma`` within the bounds;
    returns the sample standard deviation."""
    x = np.asarray(samples, dtype=np.float64).reshape(-1)
    n = x.size
    lo, hi = std_bounds(sigma, n)
    s = float(x.std(ddof=1))
    assert lo <= s <= hi, f"{label}: std {s:.6g} not in [{lo:.6g}, {hi:.6g}] (n={n})"
    m = float(x.mean())
    assert abs(m) <= mean_bound(sigma, n), f"{label}: mean {m:.3g} (n={n})"
    return s


def check_rate(k: int, n: int, p: float, label: str = "") -> float:
    """Asserts k events in n trials is within the binomial bounds of p;
    returns k / n."""
    lo, hi = count_bounds(n, p)
    assert lo <= k <= hi, f"{label}: {k} of {n} not in [{lo}, {hi}] (p={p})"
    return k / n
