"""Float64 runs of Chapter 3's gradient controllers (§3.5): robots moving
down H_alpha, the Voronoi cost, or the potential field, from a start.

The controllers of §3.3 are gradient flows, dp_i/dt = -k dH/dp_i. With
(3.5) the gradient is m_i (p_i - c_i) (halpha.mass_centroid: the Voronoi
cell's mass and centroid for the Voronoi law, their weighted
generalisation for H_alpha), and the flow is integrated as the thesis's
Voronoi simulations are (Lloyd-like: a fixed fraction of the way to the
centroid each step),

    p_i <- p_i + gain (c_i - p_i),      0 < gain <= 1,

which is the gradient step -gain dH/dp_i / m_i: along the negative gradient,
with a step that does not depend on phi's scale. The potential field (3.16)
needs no grid; its step is (3.16) times a time step, capped so that no
robot moves more than ``max_step`` (the law grows as d^-3 when two robots
are close). Each run records the positions and the law's own cost (H_alpha,
H_V or H_pot) at every step.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from hil.reference import halpha

FArray = npt.NDArray[np.float64]
Law = Literal["voronoi", "halpha", "potential"]
LAWS: tuple[Law, ...] = ("voronoi", "halpha", "potential")


@dataclass(frozen=True)
class FlowSetup:
    law: Law
    q: FArray  # grid points of Q (halpha.grid), unused by the potential field
    phi: FArray  # phi at them
    pitch: float
    alpha: float | None = None  # the mixing parameter (law "halpha")
    gain: float = 0.2  # fraction of the way to the centroid per step
    dt: float = 1e-3  # potential field: time step of (3.16)
    max_step: float = 0.005  # potential field: longest move per step (m)

    def __post_init__(self) -> None:
        if self.law not in LAWS:
            raise ValueError(f"law {self.law!r}: expected one of {LAWS}")
        if self.law == "halpha" and (self.alpha is None or self.alpha == 0.0):
            raise ValueError("law 'halpha' needs a mixing parameter alpha != 0 (3.2)")
        if not 0.0 < self.gain <= 1.0:
            raise ValueError(f"gain {self.gain}: expected 0 < gain <= 1")
        if self.dt <= 0.0 or self.max_step <= 0.0:
            raise ValueError("dt and max_step must be > 0")


@dataclass(frozen=True)
class Flow:
    P: FArray  # (steps + 1) x n x 2 positions
    cost: FArray  # the law's cost at each of them


def cost(setup: FlowSetup, P: FArray) -> float:
    """The cost the law descends, at positions ``P``."""
    if setup.law == "potential":
        return halpha.potential_cost(P)
    if setup.law == "voronoi":
        return halpha.voronoi_cost(P, setup.q, setup.phi, setup.pitch)
    assert setup.alpha is not None
    return halpha.cost(P, setup.q, setup.phi, setup.pitch, setup.alpha)


def step(setup: FlowSetup, P: FArray) -> FArray:
    """One step of the law from positions ``P`` (n x 2)."""
    if setup.law == "potential":
        v = halpha.potential_law(P) * setup.dt
        longest = float(np.sqrt((v**2).sum(axis=1)).max())
        return np.asarray(P + v * min(1.0, setup.max_step / longest) if longest > 0 else P)
    if setup.law == "voronoi":
        _, c = halpha.voronoi_mass_centroid(P, setup.q, setup.phi, setup.pitch)
    else:
        assert setup.alpha is not None
        _, c = halpha.mass_centroid(P, setup.q, setup.phi, setup.pitch, setup.alpha)
    return np.asarray(P + setup.gain * (c - P))


def run(setup: FlowSetup, start: npt.ArrayLike, steps: int) -> Flow:
    """``steps`` steps of the law from ``start`` (n x 2)."""
    if steps < 0:
        raise ValueError(f"steps {steps}: expected >= 0")
    P = np.asarray(start, dtype=np.float64).copy()
    out = [P]
    costs = [cost(setup, P)]
    for _ in range(steps):
        P = step(setup, P)
        out.append(P)
        costs.append(cost(setup, P))
    return Flow(np.asarray(out), np.asarray(costs))


def nearest_neighbour_distances(P: npt.ArrayLike) -> FArray:
    """Each robot's distance to its nearest other robot."""
    p = np.asarray(P, dtype=np.float64)
    d = np.sqrt(((p[:, None, :] - p[None, :, :]) ** 2).sum(axis=2))
    np.fill_diagonal(d, np.inf)
    return np.asarray(d.min(axis=1))


def spread(P: npt.ArrayLike) -> float:
    """The largest distance of a robot from the robots' mean (0: consensus)."""
    p = np.asarray(P, dtype=np.float64)
    return float(np.sqrt(((p - p.mean(axis=0)) ** 2).sum(axis=1)).max())


def voronoi_indicator(P: npt.ArrayLike, q: FArray, alpha: float) -> FArray:
    """(f_i / g_alpha)^(alpha - 1) at the points ``q`` for every robot (n x
    K): Fig. 3-3's approximation of the Voronoi cells' indicators."""
    return halpha.weights(P, q, np.ones(q.shape[0]), alpha)
