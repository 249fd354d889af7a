"""The synthetic herd's true parameters (the thesis gives none; these are ours).

The environment is one non-gradient field (7.4)-(7.5), the same shape for
the whole herd: three rings of Gaussians (sigma 50 m) round the origin,

* 8 on the 100 m ring pushing counter-clockwise along it (tangential),
* 8 on the 170 m ring pushing inwards, 4 on the 35 m ring pushing outwards,

so the field circulates (what no potential gradient can do, Sec. 7.2.3)
round a stable loop near r = 100 m, a cow's round between water, shade and
grass.  At r = 100 m the push along the loop is PUSH = 0.055 m/s per step and
the rings at 170 m and 35 m push towards the loop by RADIAL = 0.03: with
a near 0.85 the herd walks at 0.3-0.4 m/s and goes round the 630 m loop
about twice in 4000 s.  Going round more than once is what lets the data
tell the damping from the field (a velocity that is a function of position
alone is a field); with one lap of a 200 m loop a_i came out about 0.01 low
and the whole force up to 22 % off.

Each animal i (ids "1", "2", ...):

* a_i uniform in [0.80, 0.90] (a velocity memory of 5 to 10 s; from 4000
  samples least squares knows a_i to sqrt((1 - a^2) / 2N) ~ 0.006, and is
  biased low by about p / N, p the regressors);
* its own scale s_i of the field, uniform in [0.8, 1.2]: some animals want
  to walk faster than others, and the herd is held together by its social
  forces, which are visible beside the field: RMS social / RMS environment
  0.16-0.29 over seeds 1-3;
* theta1_ij uniform in [0.035, 0.07] m/s per step, theta2_ij = theta1_ij
  d*_ij with the pair's preferred distance d*_ij uniform in [10, 25] m
  (pairs need not be symmetric, as in Fig. 7-6): over 4000 s three animals
  keep within 8-38 m of each other and ten within 2-74 m (seeds 1-3), inside
  88-119 m of the origin;
* w_i isotropic, standard deviation uniform in [0.025, 0.04] m/s per step
  per axis.

Animals start at rest in a disc of 20 m round (100, 0) m, on the loop.

Preset "loose": social forces a tenth as strong (theta1 in [0.0035, 0.01])
and the animals' own paces further apart (s_i in [0.6, 1.4]): the animals
string out along the loop (up to 210 m apart) and overtake each other
(1.2 to 3.8 laps in 4000 s), so the directions to the others at a place
differ from lap to lap and the data separate the social force (RMS 0.07-0.09
of the field's) from the field; the tight default keeps one formation, and
they do not (see ``herd.identifiability``).

The frame's origin is paddock 10B of the Jornada Experimental Range,
32 deg 37' N, 106 deg 45' W (Sec. 7.4.2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from herd.model import AgentModel, Array, HerdModel, gaussians

LAT0 = 32.0 + 37.0 / 60.0
LON0 = -(106.0 + 45.0 / 60.0)
DT = 1.0
SIGMA = 50.0
LOOP_R = 100.0
OUTER_R = 170.0
INNER_R = 35.0
PUSH = 0.055
RADIAL = 0.03
START = (LOOP_R, 0.0)
START_SPREAD = 20.0


@dataclass(frozen=True)
class Preset:
    a: tuple[float, float] = (0.80, 0.90)
    scale: tuple[float, float] = (0.8, 1.2)
    theta1: tuple[float, float] = (0.035, 0.07)
    dstar: tuple[float, float] = (10.0, 25.0)
    noise: tuple[float, float] = (0.025, 0.04)


PRESETS = {
    "tight": Preset(),
    "loose": Preset(scale=(0.6, 1.4), theta1=(0.0035, 0.01)),
}


def _ring(n: int, r: float) -> tuple[Array, Array]:
    ang = 2.0 * math.pi * (np.arange(n) + 0.5) / n
    return r * np.stack([np.cos(ang), np.sin(ang)], axis=1), ang


def field_basis() -> tuple[Array, Array, Array]:
    """Centres (n, 2), sigmas (n,) and weights (n, 2) [theta_u, theta_v] of
    the unscaled field.  Each ring's weight is set by the field it makes at
    (r, 0), a point between two of its centres: along the loop there (North)
    for the 100 m ring, along the radius (East) for the other two."""
    rings = [(8, LOOP_R, PUSH, 1, lambda a: np.stack([-np.sin(a), np.cos(a)], axis=1)),
             (8, OUTER_R, RADIAL, 0, lambda a: -np.stack([np.cos(a), np.sin(a)], axis=1)),
             (4, INNER_R, RADIAL, 0, lambda a: np.stack([np.cos(a), np.sin(a)], axis=1))]
    centers, weights = [], []
    for n, r, target, axis, direction in rings:
        c, ang = _ring(n, r)
        vec = direction(ang)
        unit = gaussians(np.array([[r, 0.0]]), c, np.full(n, SIGMA))[0] @ vec
        centers.append(c)
        weights.append(vec * (target / abs(unit[axis])))
    cs = np.concatenate(centers)
    return cs, np.full(len(cs), SIGMA), np.concatenate(weights)


def true_model(agents: int, seed: int, preset: str = "tight") -> HerdModel:
    """The synthetic herd of ``agents`` animals."""
    if agents < 2:
        raise ValueError("a herd needs at least 2 animals")
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r} (known: {', '.join(PRESETS)})")
    pr = PRESETS[preset]
    rng = np.random.default_rng(seed)
    centers, sigma, w = field_basis()
    ids = [str(k + 1) for k in range(agents)]
    out = []
    for me in ids:
        a = float(rng.uniform(*pr.a))
        s = float(rng.uniform(*pr.scale))
        sd = float(rng.uniform(*pr.noise))
        others = [j for j in ids if j != me]
        th1 = rng.uniform(*pr.theta1, size=len(others))
        dstar = rng.uniform(*pr.dstar, size=len(others))
        out.append(AgentModel(
            id=me, a=a,
            theta1={j: float(x) for j, x in zip(others, th1, strict=True)},
            theta2={j: float(x) for j, x in zip(others, th1 * dstar, strict=True)},
            centers=centers.copy(), sigma=sigma.copy(),
            theta_u=s * w[:, 0], theta_v=s * w[:, 1],
            noise_cov=np.eye(2) * sd ** 2))
    return HerdModel(dt=DT, lat0=LAT0, lon0=LON0, agents=tuple(out))


def start_positions(agents: int, seed: int) -> Array:
    """Animals in a disc of START_SPREAD round START (drawn from their own
    stream, so the start does not move the parameters)."""
    rng = np.random.default_rng([seed, 1])
    r = START_SPREAD * np.sqrt(rng.uniform(size=agents))
    ang = rng.uniform(0, 2 * math.pi, size=agents)
    out: Array = np.array(START) + np.stack([r * np.cos(ang), r * np.sin(ang)], axis=1)
    return out
