"""Algorithm 3: batch least squares (7.16) for each agent, the residual
(7.17) as the estimate of w_i, and Q_i its empirical covariance.

theta* = (Phi^T Phi)^{-1} Phi^T Y is computed by the SVD of Phi with its
columns scaled to unit length (the same minimiser when Phi^T Phi is
invertible, without squaring the condition number: the Gaussian columns are
~1e-5, the velocity column ~0.3).  cond(Phi^T Phi) is reported both for Phi
as (7.15) builds it and for the scaled columns; the second is the one that
says whether the data determine the parameters.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from herd.model import AgentModel, Array
from herd.regressors import Regression

MIN_RATIO = 2.0          # equations per parameter, at least
SINGULAR = 1e-12         # smallest / largest singular value of the scaled Phi


class IdentifyError(ValueError):
    """Data that cannot determine the chosen model."""


@dataclass(frozen=True)
class Fit:
    reg: Regression
    theta: Array          # (p,)
    residual: Array       # (N, 2): w-hat per step, East and North
    noise_cov: Array      # (2, 2)
    scale: Array          # column norms of Phi
    singular: Array       # singular values of the scaled Phi
    cov_theta: Array      # (p, p): s^2 (Phi^T Phi)^{-1}, s^2 = RSS / (2N - p)

    @property
    def rss(self) -> float:
        return float((self.residual ** 2).sum())

    @property
    def cond_scaled(self) -> float:
        return float((self.singular[0] / self.singular[-1]) ** 2)

    @property
    def cond_raw(self) -> float:
        s = np.linalg.svd(self.reg.phi, compute_uv=False)
        return float((s[0] / s[-1]) ** 2)

    def part(self, block: str) -> Array:
        """(N, 2) what one block of parameters adds along the track:
        'a' (a_i v_i), 'social', 'env'."""
        sl = self.reg.blocks()[block]
        return self.reg.rows_at(self.reg.phi[:, sl] @ self.theta[sl])

    def force(self) -> Array:
        """The deterministic force (social + environment) along the track."""
        return self.part("social") + self.part("env")


def check_size(reg: Regression, min_ratio: float = MIN_RATIO) -> None:
    n_eq, p = reg.phi.shape
    if n_eq < min_ratio * p:
        raise IdentifyError(
            f"agent {reg.agent}: {reg.n_steps} usable steps give {n_eq} equations for {p}"
            f" parameters (1 damping, {2 * len(reg.others)} social, {2 * reg.basis.size}"
            f" environment); need at least {min_ratio:g} equations per parameter: use more"
            f" data or a wider basis spacing")


def fit(reg: Regression, min_ratio: float = MIN_RATIO) -> Fit:
    check_size(reg, min_ratio)
    phi, y = reg.phi, reg.y
    scale = np.sqrt((phi ** 2).sum(axis=0))
    if np.any(scale == 0):
        dead = np.flatnonzero(scale == 0).tolist()
        raise IdentifyError(f"agent {reg.agent}: regressor columns {dead} are all zero")
    u, s, vt = np.linalg.svd(phi / scale, full_matrices=False)
    if s[-1] < SINGULAR * s[0]:
        raise IdentifyError(f"agent {reg.agent}: Phi^T Phi is singular (scaled condition"
                            f" {(s[0] / s[-1]) ** 2:.3g}): the data do not determine the"
                            f" parameters; widen the basis spacing")
    beta = vt.T @ ((u.T @ y) / s)
    theta = beta / scale
    res = y - phi @ theta
    n_eq, p = phi.shape
    s2 = float(res @ res) / (n_eq - p)
    cov_beta = (vt.T / s ** 2) @ vt
    cov_theta = s2 * cov_beta / np.outer(scale, scale)
    w = reg.rows_at(res)
    return Fit(reg=reg, theta=theta, residual=w, noise_cov=np.cov(w.T), scale=scale,
               singular=s, cov_theta=cov_theta)


def agent_model(f: Fit, whiteness: dict[str, dict[str, float]] | None = None) -> AgentModel:
    b = f.reg.blocks()
    th1 = f.theta[b["theta1"]]
    th2 = f.theta[b["theta2"]]
    return AgentModel(
        id=f.reg.agent, a=float(f.theta[0]),
        theta1={j: float(x) for j, x in zip(f.reg.others, th1, strict=True)},
        theta2={j: float(x) for j, x in zip(f.reg.others, th2, strict=True)},
        centers=f.reg.basis.centers, sigma=f.reg.basis.sigma,
        theta_u=f.theta[b["theta_u"]].copy(), theta_v=f.theta[b["theta_v"]].copy(),
        noise_cov=f.noise_cov, whiteness=whiteness)
