"""Algorithm 3: batch least squares (7.16) for each agent, the residual
(7.17) as the estimate of w_i, and Q_i its empirical covariance.

theta* = (Phi^T Phi)^{-1} Phi^T Y as (7.16) writes it, solved with Phi's
columns scaled to unit length (D = diag of the column norms:
theta* = D^-1 (G)^-1 D^-1 Phi^T Y with G = D^-1 Phi^T Phi D^-1, by the
eigen-decomposition of G): the same minimiser, without the Gaussian columns
(~1e-5) and the velocity column (~0.3) making the matrix needlessly
ill-conditioned.  cond(Phi^T Phi) is reported both for Phi as (7.15) builds
it and for the scaled columns (cond(G)); the second is the one that says
whether the data determine the parameters.  A G with condition above
COND_SINGULAR (where the normal equations lose all but 4 digits) is refused.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from herd.model import AgentModel, Array
from herd.regressors import Regression

MIN_RATIO = 2.0          # equations per parameter, at least
COND_SINGULAR = 1e12     # cond(G) beyond which the parameters are not determined


class IdentifyError(ValueError):
    """Data that cannot determine the chosen model."""


@dataclass(frozen=True)
class Fit:
    reg: Regression
    theta: Array          # (p,)
    residual: Array       # (N, 2): w-hat per step, East and North
    noise_cov: Array      # (2, 2)
    scale: Array          # column norms of Phi
    gram: Array           # G = D^-1 Phi^T Phi D^-1 (unit diagonal)
    cond_scaled: float    # cond(G)
    cond_raw: float       # cond(Phi^T Phi)
    cov_theta: Array      # (p, p): s^2 (Phi^T Phi)^{-1}, s^2 = RSS / (2N - p)

    @property
    def rss(self) -> float:
        return float((self.residual ** 2).sum())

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
    raw = phi.T @ phi
    gram = raw / np.outer(scale, scale)
    lam, vec = np.linalg.eigh(gram)
    cond = float(lam[-1] / lam[0]) if lam[0] > 0 else float("inf")
    if not cond <= COND_SINGULAR:
        raise IdentifyError(f"agent {reg.agent}: Phi^T Phi is singular (scaled condition"
                            f" {cond:.3g} > {COND_SINGULAR:.0e}): the data do not determine"
                            f" the parameters; widen the basis spacing")
    inv = (vec / lam) @ vec.T
    theta = (inv @ ((phi.T @ y) / scale)) / scale
    res = y - phi @ theta
    n_eq, p = phi.shape
    s2 = float(res @ res) / (n_eq - p)
    cov_theta = s2 * inv / np.outer(scale, scale)
    ev = np.linalg.eigvalsh(raw)
    w = reg.rows_at(res)
    return Fit(reg=reg, theta=theta, residual=w, noise_cov=np.cov(w.T), scale=scale, gram=gram,
               cond_scaled=cond, cond_raw=float(ev[-1] / ev[0]) if ev[0] > 0 else float("inf"),
               cov_theta=cov_theta)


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
