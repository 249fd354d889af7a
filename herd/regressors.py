"""The regression of (7.13)-(7.15) for one agent.

For each step tau whose samples tau, tau+1, tau+2 are valid for every animal,
u^tau = (e^{tau+1} - e^tau) / dt and Y's row is u^{tau+1}; the row of Phi is

    phi_u = [u^tau | phi_fu(p^tau) | phi_gu(p^tau)]

(and the same for v, n).  Phi stacks all u rows, then all v rows (7.15);
its columns are

    0                a_i
    1 .. k           theta1_ij for the k = m - 1 neighbours, in ``others`` order
    k+1 .. 2k        theta2_ij
    2k+1 .. 2k+n     theta_u (one per basis centre)
    2k+n+1 .. 2k+2n  theta_v

with phi_fu's theta1 column (e_j - e_i) / |p_j - p_i| / (m - 1) and its
theta2 column -(e_j - e_i) / |p_j - p_i|^2 / (m - 1), as in (7.3).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from herd.basis import Basis
from herd.model import Array, gaussians
from herd.resample import Synced


@dataclass(frozen=True)
class Regression:
    agent: str
    others: tuple[str, ...]
    basis: Basis
    steps: NDArray[np.int64]   # tau of each step (index into the synced clock)
    phi: Array                 # (2N, p)
    y: Array                   # (2N,)
    social: bool
    dist: Array                # (N, k): |p_j - p_i| per step and neighbour

    @property
    def n_steps(self) -> int:
        return int(self.steps.shape[0])

    @property
    def n_params(self) -> int:
        return int(self.phi.shape[1])

    def blocks(self) -> dict[str, slice]:
        """Column ranges of the parameter groups."""
        k = len(self.others) if self.social else 0
        n = self.basis.size
        return {"a": slice(0, 1), "theta1": slice(1, 1 + k), "theta2": slice(1 + k, 1 + 2 * k),
                "social": slice(1, 1 + 2 * k), "env": slice(1 + 2 * k, 1 + 2 * k + 2 * n),
                "theta_u": slice(1 + 2 * k, 1 + 2 * k + n),
                "theta_v": slice(1 + 2 * k + n, 1 + 2 * k + 2 * n)}

    def rows_at(self, x: Array) -> Array:
        """Stacked (2N,) -> (N, 2) [East, North] per step."""
        n = self.n_steps
        out: Array = np.stack([x[:n], x[n:]], axis=1)
        return out


def usable_steps(sync: Synced) -> NDArray[np.int64]:
    ok = sync.all_valid
    out: NDArray[np.int64] = np.flatnonzero(ok[:-2] & ok[1:-1] & ok[2:]).astype(np.int64)
    return out


def social_columns(sync: Synced, i: int, others: tuple[str, ...],
                   steps: NDArray[np.int64]) -> Array:
    """(2N, 2k) theta1 then theta2 columns of (7.3)."""
    P = sync.pos[steps]
    k = len(others)
    col = {a: n for n, a in enumerate(sync.ids)}
    n = len(steps)
    out = np.zeros((2 * n, 2 * k))
    for c, other in enumerate(others):
        d = P[:, col[other], :] - P[:, i, :]
        r = np.hypot(d[:, 0], d[:, 1])
        unit = d / r[:, None] / k
        out[:n, c], out[n:, c] = unit[:, 0], unit[:, 1]
        out[:n, k + c], out[n:, k + c] = -unit[:, 0] / r, -unit[:, 1] / r
    return out


def build(sync: Synced, agent: str, basis: Basis, social: bool = True,
          steps: NDArray[np.int64] | None = None) -> Regression:
    """Phi_i, Y_i of (7.15) for ``agent``; ``social=False`` leaves the
    agent-to-agent term out (a model of damping and environment only)."""
    i = sync.ids.index(agent)
    if steps is None:
        steps = usable_steps(sync)
    dt = sync.dt
    p = sync.pos[:, i, :]
    vel = (p[steps + 1] - p[steps]) / dt
    nxt = (p[steps + 2] - p[steps + 1]) / dt
    others = tuple(a for a in sync.ids if a != agent)
    n = len(steps)
    cols = [np.concatenate([vel[:, 0], vel[:, 1]])[:, None]]
    col = {a: k for k, a in enumerate(sync.ids)}
    dist = np.zeros((n, 0))
    if social:
        cols.append(social_columns(sync, i, others, steps))
        d = sync.pos[steps][:, [col[o] for o in others], :] - sync.pos[steps][:, i:i + 1, :]
        dist = np.hypot(d[..., 0], d[..., 1])
    phi_g = gaussians(p[steps], basis.centers, basis.sigma)
    zeros = np.zeros_like(phi_g)
    cols.append(np.block([[phi_g, zeros], [zeros, phi_g]]))
    return Regression(agent=agent, others=others if social else (), basis=basis, steps=steps,
                      phi=np.hstack(cols), y=np.concatenate([nxt[:, 0], nxt[:, 1]]),
                      social=social, dist=dist)
