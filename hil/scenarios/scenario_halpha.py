"""Chapter 3 scenario files (``algorithm = "halpha"``): robots following one
member of the H_alpha family (Voronoi, H_alpha with a given alpha, the
potential field) from seeded starts, as in §3.5.

    [environment] polygon                   convex, as for Algorithm 1
    [sensory]     centres, sigma, weights   phi: a sum of Gaussians (halpha.gaussian_phi);
                                            absent for the potential field, whose phi is
                                            the robots' delta functions (3.13)
    [controller]  law = "voronoi" | "halpha" | "potential"; alpha (law "halpha");
                  gain (fraction of the way to the centroid per step); pitch (grid of Q);
                  dt, max_step (the potential field's time step and longest move)
    [robots]      count, start_margin

Every problem raises ScenarioError naming the file, the field and what was
expected.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np
import numpy.typing as npt
from shapely.geometry import Polygon

from hil.reference import halpha
from hil.reference.halpha_flow import LAWS, FlowSetup, Law
from hil.scenarios.scenario_reader import Reader, ScenarioError, read_file, uniform_starts

FArray = npt.NDArray[np.float64]

_TOP = {"name", "algorithm", "description", "thesis_section", "steps", "seed",
        "environment", "sensory", "controller", "robots"}
_SECTIONS: dict[str, set[str]] = {
    "environment": {"polygon"},
    "sensory": {"centres", "sigma", "weights"},
    "controller": {"law", "alpha", "gain", "pitch", "dt", "max_step"},
    "robots": {"count", "start_margin"},
}


@dataclass(frozen=True)
class HalphaScenario:
    path: Path
    name: str
    description: str
    steps: int
    seed: int
    env: FArray
    law: Law
    alpha: float | None
    gain: float
    pitch: float
    dt: float
    max_step: float
    centres: FArray | None  # phi's Gaussians (None: the potential field)
    sigma: float | None
    weights: FArray | None
    n_robots: int
    start_margin: float

    def flow_setup(self) -> FlowSetup:
        """The reference's set-up: Q's grid and phi on it."""
        q = halpha.grid(self.env, self.pitch)
        if self.centres is None or self.sigma is None:
            phi = np.ones(q.shape[0])
        else:
            phi = halpha.gaussian_phi(self.centres, self.sigma, self.weights)(q)
        return FlowSetup(self.law, q, phi, self.pitch, alpha=self.alpha, gain=self.gain,
                         dt=self.dt, max_step=self.max_step)

    def start_positions(self, seed: int | None = None) -> FArray:
        return uniform_starts(self.env, self.n_robots, self.start_margin,
                              self.seed if seed is None else seed)


def load_halpha(name_or_path: str | Path) -> HalphaScenario:
    """A Chapter 3 scenario by name (``halpha10-minvar``) or path."""
    path, data = read_file(name_or_path)
    return parse(path, data)


def parse(path: Path, data: dict[str, Any]) -> HalphaScenario:
    r = Reader(path, data, _SECTIONS)
    if data.get("algorithm") != "halpha":
        raise r.err("algorithm", f"'halpha' (this loader reads Chapter 3 scenarios), got "
                    f"{data.get('algorithm')!r}")
    name = r.named(_TOP)
    steps = r.integer(data, "", "steps", lo=1)
    seed = r.integer(data, "", "seed", default=0, lo=0)
    env = r.polygon()
    poly = Polygon(env)
    if not poly.is_valid or poly.area <= 0 or not poly.equals(poly.convex_hull):
        raise r.err("environment.polygon", "a convex polygon with positive area")

    c = r.section("controller")
    law = c.get("law")
    if law not in LAWS:
        raise r.err("controller.law", f"one of {list(LAWS)}, got {law!r}")
    alpha: float | None = None
    if law == "halpha":
        alpha = r.number(c, "controller", "alpha")
        if alpha == 0.0:
            raise r.err("controller.alpha", "a number != 0 (alpha = 0 is no mixing function, "
                        "(3.2))")
    elif "alpha" in c:
        raise r.err("controller.alpha", f"no alpha for law {law!r} (only for 'halpha')")
    gain = r.number(c, "controller", "gain", default=0.5, lo=0.0, lo_open=True, hi=1.0)
    pitch = r.number(c, "controller", "pitch", default=0.02, lo=0.0, lo_open=True)
    x0, y0, x1, y1 = poly.bounds
    if pitch > min(x1 - x0, y1 - y0) / 4:
        raise r.err("controller.pitch", f"a pitch of at most a quarter of Q's side, got {pitch}")
    dt = r.number(c, "controller", "dt", default=1e-3, lo=0.0, lo_open=True)
    max_step = r.number(c, "controller", "max_step", default=0.005, lo=0.0, lo_open=True)

    s = r.section("sensory", required=law != "potential")
    centres = sigma = wts = None
    if law == "potential":
        if s:
            raise r.err("sensory", "no [sensory] table for the potential field (its phi is "
                        "the robots' delta functions, (3.13))")
    else:
        if "centres" not in s:
            raise r.err("sensory.centres", "a list of [x, y] Gaussian centres (missing)")
        centres = r.points(s["centres"], "sensory.centres")
        sigma = r.number(s, "sensory", "sigma", lo=0.0, lo_open=True)
        if "weights" in s:
            wts = np.asarray(s["weights"], dtype=np.float64) \
                if isinstance(s["weights"], list) else None
            if wts is None or wts.shape != (centres.shape[0],) or not np.all(wts > 0):
                raise r.err("sensory.weights", f"{centres.shape[0]} positive numbers, one per "
                            "centre")

    rob = r.section("robots")
    n = r.integer(rob, "robots", "count", lo=1)
    margin = r.number(rob, "robots", "start_margin", default=0.05, lo=0.0)
    if poly.buffer(-margin).is_empty:
        raise r.err("robots.start_margin", f"a margin that leaves room inside Q, got {margin}")
    desc = data.get("description", "")
    if not isinstance(desc, str):
        raise r.err("description", "a string")
    return HalphaScenario(path, name, desc, steps, seed, env, cast(Law, law), alpha, gain, pitch,
                          dt, max_step, centres, sigma, wts, n, margin)


def is_halpha(name_or_path: str | Path) -> bool:
    """Whether a scenario file is a Chapter 3 one (no error if not)."""
    try:
        _, data = read_file(name_or_path)
    except ScenarioError:
        return False
    return data.get("algorithm") == "halpha"
