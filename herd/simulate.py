"""(7.1) iterated forward: the synthetic herd and Algorithm 5's robots.

p^{tau+1} = p^tau + dt v^tau and v^{tau+1} = a v^tau + F(p^tau) + w^tau,
with F the social force (7.2)-(7.3) plus the environment field (7.4)-(7.6),
both taken at p^tau, and w^tau ~ N(0, Q_i) drawn for every agent each step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from herd.model import Array, HerdModel


@dataclass(frozen=True)
class Run:
    """A simulated herd, arrays of shape (T, m, 2) in the model's ids order.

    ``social[tau]``, ``env[tau]`` and ``noise[tau]`` are what (7.1) added to
    ``a * vel[tau]`` to make ``vel[tau + 1]`` (the last row is zero)."""

    ids: tuple[str, ...]
    dt: float
    pos: Array
    vel: Array
    social: Array
    env: Array
    noise: Array


def pair_matrices(model: HerdModel) -> tuple[Array, Array, Array]:
    """theta1, theta2 as dense (m, m) matrices (row i: forces on i, zero for
    neighbours without parameters) and each agent's 1 / (m - 1)."""
    ids = model.ids
    m = len(ids)
    t1 = np.zeros((m, m))
    t2 = np.zeros((m, m))
    norm = np.zeros(m)
    col = {a: k for k, a in enumerate(ids)}
    for i, ag in enumerate(model.agents):
        for other in ag.neighbours:
            t1[i, col[other]] = ag.theta1[other]
            t2[i, col[other]] = ag.theta2[other]
        if ag.neighbours:
            norm[i] = 1.0 / len(ag.neighbours)
    return t1, t2, norm


def social_step(p: Array, t1: Array, t2: Array, norm: Array) -> Array:
    """The social force on every agent at one instant (positions (m, 2))."""
    d = p[None, :, :] - p[:, None, :]          # d[i, j] = p_j - p_i
    r = np.hypot(d[..., 0], d[..., 1])
    np.fill_diagonal(r, np.inf)
    c = (t1 - t2 / r) / r * norm[:, None]
    out: Array = (c[:, :, None] * d).sum(axis=1)
    return out


def simulate(model: HerdModel, p0: Array, v0: Array, samples: int,
             rng: np.random.Generator, noise: bool = True) -> Run:
    """Iterate (7.1) from positions p0 and velocities v0 ((m, 2) each) for
    ``samples`` samples (the first is p0)."""
    m = len(model.agents)
    if samples < 1:
        raise ValueError("samples must be >= 1")
    p0 = np.asarray(p0, dtype=float).reshape(m, 2)
    v0 = np.asarray(v0, dtype=float).reshape(m, 2)
    t1, t2, norm = pair_matrices(model)
    a = model.damping()
    chol = np.stack([np.linalg.cholesky(ag.noise_cov) if noise and np.any(ag.noise_cov)
                     else np.zeros((2, 2)) for ag in model.agents])
    pos = np.zeros((samples, m, 2))
    vel = np.zeros((samples, m, 2))
    soc = np.zeros((samples, m, 2))
    env = np.zeros((samples, m, 2))
    w = np.zeros((samples, m, 2))
    pos[0], vel[0] = p0, v0
    for k in range(samples - 1):
        p = pos[k]
        soc[k] = social_step(p, t1, t2, norm)
        for i, ag in enumerate(model.agents):
            env[k, i] = ag.env_force(p[i:i + 1])[0]
        if noise:
            w[k] = np.einsum("mij,mj->mi", chol, rng.standard_normal((m, 2)))
        vel[k + 1] = a[:, None] * vel[k] + soc[k] + env[k] + w[k]
        pos[k + 1] = p + model.dt * vel[k]
    return Run(ids=model.ids, dt=model.dt, pos=pos, vel=vel, social=soc, env=env, noise=w)
