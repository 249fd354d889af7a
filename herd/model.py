"""The herd model of Sec. 7.2, (7.1)-(7.6), and its JSON form.

Agent i's state is its position p_i = [e_i, n_i] (metres East and North of
the frame's origin) and velocity [u_i, v_i]; one step of dt seconds is (7.1):

    p_i' = p_i + dt [u_i, v_i]
    [u_i', v_i'] = a_i [u_i, v_i] + sum_{j != i} f_ij(p_i, p_j) + g_i(p_i) + w_i

with the pairwise force (7.2)

    f_ij = (theta1_ij - theta2_ij / |p_j - p_i|) n_ij / (m - 1),
    n_ij = (p_j - p_i) / |p_j - p_i|,

the environment field (7.4)-(7.5)

    g_i(p) = sum_k [theta_u_ik, theta_v_ik] phi_k(p),
    phi_k(p) = exp(-|p - gamma_k|^2 / (2 sigma_k^2)) / (2 pi sigma_k^2),

and w_i white Gaussian noise of covariance Q_i (``noise_cov``).  The force
terms are velocity increments per step, as in (7.11).  (m - 1) is the number
of neighbours an agent has parameters for (``len(theta1)``).

The JSON form (identified.json, truth.json)::

    {"dt": s, "frame": {"lat0": deg, "lon0": deg},
     "agents": [{"id", "a", "theta1": {other_id: x}, "theta2": {other_id: x},
                 "basis": {"centers": [[e, n], ...], "sigma": [...]},
                 "theta_u": [...], "theta_v": [...],
                 "noise_cov": [[., .], [., .]],
                 "whiteness": {"velocity": {"EE", "EN", "NE", "NN"},
                               "residual": {...}}}]}
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


class ModelError(ValueError):
    """A model file or model object that does not follow the schema."""


def gaussians(p: Array, centers: Array, sigma: Array) -> Array:
    """phi_k(p) of (7.5) for every point (rows of p, shape (T, 2)) and every
    centre (rows of centers, (n, 2)): shape (T, n)."""
    p = np.atleast_2d(np.asarray(p, dtype=float))
    if centers.shape[0] == 0:
        return np.zeros((p.shape[0], 0))
    d2 = ((p[:, None, :] - centers[None, :, :]) ** 2).sum(axis=2)
    s2 = sigma[None, :] ** 2
    out: Array = np.exp(-d2 / (2.0 * s2)) / (2.0 * math.pi * s2)
    return out


@dataclass(frozen=True)
class AgentModel:
    """One agent's parameters: a_i, theta_f (theta1, theta2 per neighbour id),
    the Gaussian network of g_i and its weights, the noise covariance Q_i."""

    id: str
    a: float
    theta1: Mapping[str, float]
    theta2: Mapping[str, float]
    centers: Array
    sigma: Array
    theta_u: Array
    theta_v: Array
    noise_cov: Array
    whiteness: Mapping[str, Mapping[str, float]] | None = None

    def __post_init__(self) -> None:
        if set(self.theta1) != set(self.theta2):
            raise ModelError(f"agent {self.id}: theta1 and theta2 name different neighbours")
        if self.id in self.theta1:
            raise ModelError(f"agent {self.id}: a force of the agent on itself")
        n = self.centers.shape[0]
        if self.centers.shape != (n, 2) or self.sigma.shape != (n,):
            raise ModelError(f"agent {self.id}: basis centers must be (n, 2) and sigma (n,)")
        if self.theta_u.shape != (n,) or self.theta_v.shape != (n,):
            raise ModelError(f"agent {self.id}: theta_u and theta_v need one weight per centre")
        if self.noise_cov.shape != (2, 2):
            raise ModelError(f"agent {self.id}: noise_cov must be 2 x 2")
        if n and not np.all(self.sigma > 0):
            raise ModelError(f"agent {self.id}: every sigma must be > 0")

    @property
    def neighbours(self) -> tuple[str, ...]:
        return tuple(self.theta1)

    def pair_force(self, other: str, dist: Array | float) -> Array:
        """Signed magnitude of f_ij at distance dist for one neighbour
        (m - 1 = 1, as Figs. 7-6 and 7-8 draw it): > 0 attracts."""
        d = np.asarray(dist, dtype=float)
        out: Array = self.theta1[other] - self.theta2[other] / d
        return out

    def env_force(self, p: Array) -> Array:
        """g_i at each row of p: (T, 2)."""
        phi = gaussians(p, self.centers, self.sigma)
        out: Array = np.stack([phi @ self.theta_u, phi @ self.theta_v], axis=1)
        return out


@dataclass(frozen=True)
class HerdModel:
    """The agents of one herd and the frame their positions are in."""

    dt: float
    lat0: float
    lon0: float
    agents: tuple[AgentModel, ...]

    def __post_init__(self) -> None:
        ids = [a.id for a in self.agents]
        if len(set(ids)) != len(ids):
            raise ModelError("agent ids must be unique")
        known = set(ids)
        for a in self.agents:
            unknown = set(a.neighbours) - known
            if unknown:
                raise ModelError(f"agent {a.id}: forces from unknown agents {sorted(unknown)}")
        if not self.dt > 0:
            raise ModelError("dt must be > 0")

    @property
    def ids(self) -> tuple[str, ...]:
        return tuple(a.id for a in self.agents)

    def agent(self, agent_id: str) -> AgentModel:
        for a in self.agents:
            if a.id == agent_id:
                return a
        raise KeyError(agent_id)

    def social_force(self, i: int, P: Array) -> Array:
        """sum_{j != i} f_ij of (7.2)-(7.3) on agent i (index into ids) for
        positions P of shape (T, m, 2) in ids order: (T, 2)."""
        ag = self.agents[i]
        P = np.asarray(P, dtype=float)
        out = np.zeros((P.shape[0], 2))
        k = len(ag.neighbours)
        if k == 0:
            return out
        index = {a: n for n, a in enumerate(self.ids)}
        for other in ag.neighbours:
            d = P[:, index[other], :] - P[:, i, :]
            r = np.hypot(d[:, 0], d[:, 1])
            out += ((ag.theta1[other] - ag.theta2[other] / r) / r)[:, None] * d
        return out / k

    def env_force(self, i: int, P: Array) -> Array:
        """g_i at agent i's positions in P (T, m, 2): (T, 2)."""
        return self.agents[i].env_force(np.asarray(P, dtype=float)[:, i, :])

    def forces(self, P: Array) -> tuple[Array, Array]:
        """(social, environment) forces on every agent, each (T, m, 2)."""
        soc = np.stack([self.social_force(i, P) for i in range(len(self.agents))], axis=1)
        env = np.stack([self.env_force(i, P) for i in range(len(self.agents))], axis=1)
        return soc, env

    def damping(self) -> Array:
        return np.array([a.a for a in self.agents])

    def with_agents(self, agents: Sequence[AgentModel]) -> HerdModel:
        return replace(self, agents=tuple(agents))


# ---------------------------------------------------------------- JSON


def _agent_json(a: AgentModel) -> dict[str, Any]:
    out: dict[str, Any] = {
        "id": a.id,
        "a": float(a.a),
        "theta1": {k: float(v) for k, v in a.theta1.items()},
        "theta2": {k: float(v) for k, v in a.theta2.items()},
        "basis": {"centers": a.centers.tolist(), "sigma": a.sigma.tolist()},
        "theta_u": a.theta_u.tolist(),
        "theta_v": a.theta_v.tolist(),
        "noise_cov": a.noise_cov.tolist(),
    }
    if a.whiteness is not None:
        out["whiteness"] = {k: {c: float(x) for c, x in v.items()}
                            for k, v in a.whiteness.items()}
    return out


def to_json(model: HerdModel) -> dict[str, Any]:
    return {
        "dt": float(model.dt),
        "frame": {"lat0": float(model.lat0), "lon0": float(model.lon0)},
        "agents": [_agent_json(a) for a in model.agents],
    }


def _need(d: Mapping[str, Any], key: str, where: str) -> Any:
    if key not in d:
        raise ModelError(f"{where}: missing '{key}'")
    return d[key]


def _array(x: Any, where: str) -> Array:
    try:
        return np.asarray(x, dtype=float)
    except (TypeError, ValueError) as e:
        raise ModelError(f"{where}: not numbers ({e})") from None


def from_json(doc: Mapping[str, Any], source: str = "model") -> HerdModel:
    frame = _need(doc, "frame", source)
    agents = []
    for k, d in enumerate(_need(doc, "agents", source)):
        where = f"{source}: agents[{k}]"
        basis = _need(d, "basis", where)
        centers = _array(_need(basis, "centers", where), where).reshape(-1, 2)
        agents.append(AgentModel(
            id=str(_need(d, "id", where)),
            a=float(_need(d, "a", where)),
            theta1={str(j): float(x) for j, x in _need(d, "theta1", where).items()},
            theta2={str(j): float(x) for j, x in _need(d, "theta2", where).items()},
            centers=centers,
            sigma=_array(_need(basis, "sigma", where), where).reshape(-1),
            theta_u=_array(_need(d, "theta_u", where), where).reshape(-1),
            theta_v=_array(_need(d, "theta_v", where), where).reshape(-1),
            noise_cov=_array(_need(d, "noise_cov", where), where),
            whiteness=d.get("whiteness"),
        ))
    return HerdModel(dt=float(_need(doc, "dt", source)),
                     lat0=float(_need(frame, "lat0", source)),
                     lon0=float(_need(frame, "lon0", source)),
                     agents=tuple(agents))


def save(model: HerdModel, path: Path) -> None:
    path.write_text(json.dumps(to_json(model), indent=1) + "\n")


def load(path: Path) -> HerdModel:
    try:
        doc = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ModelError(f"{path}: not JSON ({e})") from None
    return from_json(doc, str(path))
