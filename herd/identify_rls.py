"""Algorithm 4: recursive least squares with forgetting, (7.18)-(7.20).

One step tau brings agent i's 2 x p regressor phi^tau (its u and v rows of
(7.15)) and y^tau = [u^{tau+1}, v^{tau+1}]:

    S = lambda I_2 + phi P phi^T
    K = P phi^T S^{-1}                          (7.19)
    theta <- theta + K (y - phi theta)          (7.18)
    P <- (P - K S K^T) / lambda                 (7.20; K S K^T = P phi^T S^-1 phi P)

The parameters are carried in scaled units (each Gaussian column times
2 pi sigma^2, so its peak is 1; the others as they are), fixed before the
data are seen, so that an isotropic prior P0 = delta I means the same for
every column.  Initialisation (Algorithm 4 allows any):

* ``init="prior"``: theta = 0, P = delta I;
* ``init="batch"``: theta and P = (Phi0^T Phi0)^{-1} from Algorithm 3 on
  the first n0 steps ((7.20) propagates (Phi^T Phi)^-1, no noise variance),
  n0 by default the first of 2p, 4p, 8p, ... steps that determine every
  parameter (an animal that has not yet been near a Gaussian says nothing
  of its weight).
  With lambda = 1 the recursion then reproduces Algorithm 3 on all the data
  up to round-off at every later step (the test measures it at the end).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from herd.model import Array
from herd.regressors import Regression


@dataclass(frozen=True)
class RlsResult:
    theta: Array          # (p,) after the last step, in Algorithm 3's units
    P: Array              # (p, p) in scaled units
    history: Array        # (N, p) theta after each step, in Algorithm 3's units
    innovations: Array    # (N, 2) a-priori errors y - phi theta_{tau-1}
    start: int            # steps used by the initialisation


def column_units(reg: Regression) -> Array:
    """Fixed scale of each column: 2 pi sigma^2 for the Gaussians, 1 else."""
    b = reg.blocks()
    units = np.ones(reg.n_params)
    g = 2.0 * math.pi * reg.basis.sigma ** 2
    units[b["theta_u"]] = g
    units[b["theta_v"]] = g
    return units


def _first_full_rank(phi_u: Array, phi_v: Array, cond_max: float = 1e6) -> int:
    """The first step count (2p, 4p, 8p, ... or all) whose rows determine
    every parameter: cond(Phi0^T Phi0) with unit-length columns <= cond_max."""
    n, p = phi_u.shape
    k = 2 * p
    gram = np.zeros((p, p))
    done = 0
    while k < n:
        gram += phi_u[done:k].T @ phi_u[done:k] + phi_v[done:k].T @ phi_v[done:k]
        done = k
        d = np.sqrt(np.diag(gram))
        if np.all(d > 0):
            ev = np.linalg.eigvalsh(gram / np.outer(d, d))
            if ev[0] > 0 and ev[-1] / ev[0] <= cond_max:
                return k
        k *= 2
    return n


def rls(reg: Regression, lam: float = 1.0, init: str = "batch", n0: int | None = None,
        delta: float = 1e6) -> RlsResult:
    if not 0.0 < lam <= 1.0:
        raise ValueError("forgetting factor must be in (0, 1]")
    n = reg.n_steps
    p = reg.n_params
    units = column_units(reg)
    phi_u = reg.phi[:n] * units
    phi_v = reg.phi[n:] * units
    y_u, y_v = reg.y[:n], reg.y[n:]
    if init == "batch":
        k0 = n0 if n0 is not None else _first_full_rank(phi_u, phi_v)
        if k0 > n:
            raise ValueError(f"init='batch' needs {k0} steps, have {n}")
        A = np.vstack([phi_u[:k0], phi_v[:k0]])
        P = np.linalg.inv(A.T @ A)
        beta = P @ (A.T @ np.concatenate([y_u[:k0], y_v[:k0]]))
        start = k0
    elif init == "prior":
        P = np.eye(p) * delta
        beta = np.zeros(p)
        start = 0
    else:
        raise ValueError(f"unknown init {init!r}")
    hist = np.zeros((n, p))
    innov = np.zeros((n, 2))
    hist[:start] = beta * units
    rows = np.stack([phi_u, phi_v], axis=1)          # (N, 2, p): phi^tau
    ys = np.stack([y_u, y_v], axis=1)
    for k in range(start, n):
        ph = rows[k]
        M = P @ ph.T                                  # P phi^T, (p, 2)
        s11, s12, s22 = lam + ph[0] @ M[:, 0], ph[0] @ M[:, 1], lam + ph[1] @ M[:, 1]
        det = s11 * s22 - s12 * s12
        s_inv = np.array([[s22, -s12], [-s12, s11]]) / det
        e = ys[k] - ph @ beta
        beta = beta + M @ (s_inv @ e)                 # K = M S^-1
        P = (P - M @ s_inv @ M.T) / lam
        hist[k] = beta * units
        innov[k] = e
    return RlsResult(theta=beta * units, P=np.asarray(P, dtype=float), history=hist,
                     innovations=innov, start=start)
