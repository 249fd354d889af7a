"""Algorithm 2 scenario files (``algorithm = "camera"``: thesis Secs. 6.4 and
6.5), checked completely before anything runs, as hil/scenarios/scenario.py checks
the coverage ones: any problem raises :class:`hil.scenarios.scenario.ScenarioError`
naming the file, the field and what was expected.

Layout (SI units; East-North-Up; see hil/scenarios/quad3-failures.toml)::

    name, algorithm = "camera", description, thesis_section, steps, seed
    [environment] polygons = [[[x, y], ...], ...]     simple, disjoint
    [camera]      a, b, w, fov = "circle" (default) with theta_deg, or
                  fov = "rect" with theta1_deg, theta2_deg: the
                  rectangle's half-angles along and across the camera's
                  first axis, which points the robot's yaw from East
    [importance]  constant                            phi (constant)
    [controller]  gain, max_step, max_yaw_step, z_min, z_max, adapt_up,
                  adapt_down, gain_min, gain_max, dq, pitch, period_ms
    [robots]      count, positions = [[x, y, z], ...], yaw (one or per robot)
    [dynamics]    velocity_noise_std, drag, hover
    [links]       comm_range (m; absent: perfect neighbour links)
    [hil]         tick_ms, vicon_rate_hz, vicon_noise, vicon_yaw_noise,
                  vicon_latency_ms, vicon_dropout, relay_rate_hz, can_bitrate,
                  can_loss, radio_loss, radio_bit_error, faults = [...]
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from shapely.geometry import Point, Polygon
from shapely.ops import unary_union

from hil.reference.camera import Discretisation, StepRule
from hil.reference.camera_model import (
    Camera,
    CircularFov,
    Environment,
    Importance,
    RectangularFov,
)
from hil.scenarios.scenario_reader import Fault, Reader, override_table, read_faults, read_file

FArray = npt.NDArray[np.float64]
MAX_POLYS = 4
MAX_POLY_VERTS = 16
MAX_ROBOTS = 64
FOV_CIRCLE, FOV_RECT = "circle", "rect"
THETA_MAX_DEG = 80.0  # the firmware core's largest half-angle (covctl/camera.h)

_TOP = {"name", "algorithm", "description", "thesis_section", "steps", "seed", "environment",
        "camera", "importance", "controller", "robots", "dynamics", "links", "hil"}
_SECTIONS: dict[str, set[str]] = {
    "environment": {"polygons"},
    "camera": {"a", "b", "theta_deg", "w", "fov", "theta1_deg", "theta2_deg"},
    "importance": {"constant"},
    "controller": {"gain", "max_step", "max_yaw_step", "z_min", "z_max", "adapt_up",
                   "adapt_down", "gain_min", "gain_max", "dq", "pitch", "period_ms"},
    "robots": {"count", "positions", "yaw", "start_jitter"},
    "dynamics": {"velocity_noise_std", "drag", "hover"},
    "links": {"comm_range"},
    "hil": {"tick_ms", "vicon_rate_hz", "vicon_noise", "vicon_yaw_noise", "vicon_latency_ms",
            "vicon_dropout", "relay_rate_hz", "can_bitrate", "can_loss", "radio_loss",
            "radio_bit_error", "faults"},
}


@dataclass(frozen=True)
class QuadHilConfig:
    """The [hil] table: what the quad-rotor HIL run needs beyond the set-up."""

    tick_ms: int = 10  # harness tick (Vicon every 1000 / vicon_rate_hz ms)
    vicon_rate_hz: float = 50.0
    vicon_noise: float = 0.0  # m per axis
    vicon_yaw_noise: float = 0.0  # rad
    vicon_latency_ms: int = 0
    vicon_dropout: float = 0.0
    relay_rate_hz: float = 10.0  # neighbour poses (COVCTL_NB_POSE)
    can_bitrate: int = 1_000_000
    can_loss: float = 0.0
    radio_loss: float = 0.0
    radio_bit_error: float = 0.0
    faults: tuple[Fault, ...] = ()


@dataclass(frozen=True)
class CameraScenario:
    """An Algorithm 2 scenario (thesis Secs. 6.4, 6.5)."""

    name: str
    path: Path
    description: str
    thesis_section: str
    steps: int  # coverage updates (one per period_ms)
    seed: int
    env: Environment
    camera: Camera  # SI units
    phi: Importance
    disc: Discretisation
    rule: StepRule
    period_ms: int
    start: FArray  # (N, 4): x, y, z, yaw
    velocity_noise_std: float = 0.0
    start_jitter: float = 0.0  # m: each run's x, y start uniform within +- this, by its seed
    drag: float = 0.3
    hover: float = 0.5
    comm_range: float | None = None
    hil: QuadHilConfig = field(default_factory=QuadHilConfig)

    @property
    def n_robots(self) -> int:
        return int(self.start.shape[0])

    def start_positions(self, seed: int) -> FArray:
        """The (N, 4) start of a run with ``seed``: the scenario's, with x and y
        moved by up to +- start_jitter (uniform, seeded) and kept over the
        environment (a draw that leaves it is drawn again); repeated
        experiments (Fig. 6-7's 20) do not start at the same millimetre."""
        out = self.start.copy()
        if self.start_jitter <= 0.0:
            return out
        rng = np.random.default_rng([seed, 6007])
        region = unary_union([Polygon(p) for p in self.env.polygons])
        for k in range(out.shape[0]):
            for _ in range(1000):
                q = self.start[k, :2] + rng.uniform(-self.start_jitter, self.start_jitter, 2)
                if region.covers(Point(q)):
                    out[k, :2] = q
                    break
        return out

    @property
    def fov_kind(self) -> str:
        """"circle" (Theorem 6.1) or "rect" (Theorem 6.3, with yaw)."""
        return FOV_CIRCLE if isinstance(self.camera.fov, CircularFov) else FOV_RECT

    @property
    def half_angles(self) -> tuple[float, ...]:
        """The field of view's half-angles in radians: (theta,) for a circle,
        (theta1, theta2) for a rectangle."""
        fov = self.camera.fov
        if isinstance(fov, CircularFov):
            return (fov.theta,)
        return (fov.theta1, fov.theta2)

    @property
    def theta(self) -> float:
        """A circular field of view's half-angle (a rectangle has two:
        :attr:`half_angles`)."""
        fov = self.camera.fov
        if not isinstance(fov, CircularFov):
            raise ValueError(f"{self.name}: a rectangular field of view has two half-angles")
        return fov.theta

    @property
    def algorithm(self) -> str:
        return "camera"


class _Reader(Reader):
    def __init__(self, path: Path, data: dict[str, Any]) -> None:
        super().__init__(path, data, _SECTIONS)


def load(name_or_path: str | Path) -> CameraScenario:
    """Load an Algorithm 2 scenario by name or path, validating it all."""
    path, data = read_file(name_or_path)
    return parse(path, data)


def _polygons(r: _Reader, sec: dict[str, Any]) -> Environment:
    raw = sec.get("polygons")
    if raw is None:
        raise r.err("environment.polygons", "a list of polygons [[[x, y], ...], ...] (missing)")
    if not isinstance(raw, list) or not raw:
        raise r.err("environment.polygons", "a non-empty list of polygons")
    if len(raw) > MAX_POLYS:
        raise r.err("environment.polygons", f"at most {MAX_POLYS} polygons, got {len(raw)}")
    polys = []
    shapes: list[Polygon] = []
    for k, p in enumerate(raw):
        name = f"environment.polygons[{k}]"
        v = r.array(p, name, 2, 3)
        if v.shape[0] > MAX_POLY_VERTS:
            raise r.err(name, f"at most {MAX_POLY_VERTS} vertices, got {v.shape[0]}")
        shp = Polygon(v)
        if not shp.is_valid or shp.area <= 0 or len(set(map(tuple, v.tolist()))) != len(v):
            raise r.err(name, "a simple polygon (no self-intersection, no repeated vertex) "
                        "with positive area")
        for j, other in enumerate(shapes):
            if shp.intersection(other).area > 0:
                raise r.err(name, f"a polygon disjoint from environment.polygons[{j}]")
        shapes.append(shp)
        polys.append(v.tolist())
    return Environment(polys)


def _fov(r: _Reader, cam: dict[str, Any]) -> CircularFov | RectangularFov:
    """[camera] fov and its half-angles (degrees in the file, each in (0, 80]
    as the firmware core takes them)."""
    kind = cam.get("fov", FOV_CIRCLE)
    if kind not in (FOV_CIRCLE, FOV_RECT):
        raise r.err("camera.fov", f"'{FOV_CIRCLE}' or '{FOV_RECT}', got {kind!r}")
    own, other = (("theta_deg",), ("theta1_deg", "theta2_deg")) if kind == FOV_CIRCLE \
        else (("theta1_deg", "theta2_deg"), ("theta_deg",))
    for key in other:
        if key in cam:
            raise r.err(f"camera.{key}", f"no {key} with fov = '{kind}' (it takes "
                        f"{' and '.join(own)})")
    t = [math.radians(r.number(cam, "camera", key, lo=0.0, lo_open=True, hi=THETA_MAX_DEG))
         for key in own]
    return CircularFov(t[0]) if kind == FOV_CIRCLE else RectangularFov(t[0], t[1])


def parse(path: Path, data: dict[str, Any]) -> CameraScenario:
    """Validate parsed TOML ``data`` read from ``path``."""
    r = _Reader(path, data)
    # the algorithm first: an Algorithm 1 file's own tables are not unknown keys
    if data.get("algorithm") == "coverage":
        raise r.err("algorithm", "'camera' (an Algorithm 2 scenario), got 'coverage' (an "
                    "Algorithm 1 scenario: run it with python -m hil.hil_run or make demo)")
    if data.get("algorithm") != "camera":
        raise r.err("algorithm", f"'camera' (this loader reads Algorithm 2 scenarios), "
                    f"got {data.get('algorithm')!r}")
    name = r.named(_TOP)
    for key in ("description", "thesis_section"):
        if key in data and not isinstance(data[key], str):
            raise r.err(key, f"a string, got {data[key]!r}")
    steps = r.integer(data, "", "steps", lo=1)
    seed = r.integer(data, "", "seed", default=0, lo=0)

    env = _polygons(r, r.section("environment"))
    region = unary_union([Polygon(p) for p in env.polygons])

    cam = r.section("camera")
    camera = Camera(a=r.number(cam, "camera", "a", lo=0.0, lo_open=True),
                    b=r.number(cam, "camera", "b", lo=0.0),
                    w=r.number(cam, "camera", "w", lo=0.0, lo_open=True),
                    fov=_fov(r, cam))

    imp = r.section("importance", required=False)
    phi = Importance(constant=r.number(imp, "importance", "constant", default=1.0, lo=0.0,
                                       lo_open=True))

    c = r.section("controller")
    d_rule = StepRule()
    kw = {k: r.number(c, "controller", k, default=getattr(d_rule, k), lo=0.0, lo_open=k != "gain")
          for k in ("gain", "max_step", "max_yaw_step", "z_min", "z_max", "adapt_up",
                    "adapt_down", "gain_min", "gain_max")}
    if not kw["z_min"] < kw["z_max"]:
        raise r.err("controller.z_min", f"a number < controller.z_max = {kw['z_max']}, "
                    f"got {kw['z_min']}")
    if kw["z_min"] <= camera.b:
        raise r.err("controller.z_min", f"a number > camera.b = {camera.b} (the lens height)")
    if not kw["adapt_down"] <= 1.0 <= kw["adapt_up"]:
        raise r.err("controller.adapt_up", "adapt_down <= 1 <= adapt_up")
    if not kw["gain_min"] <= kw["gain_max"]:
        raise r.err("controller.gain_min", f"a number <= controller.gain_max = {kw['gain_max']}")
    rule = StepRule(**kw)
    d_disc = Discretisation()
    disc = Discretisation(
        dq=r.number(c, "controller", "dq", default=d_disc.dq, lo=0.0, lo_open=True, hi=1.0),
        pitch=r.number(c, "controller", "pitch", default=d_disc.pitch, lo=0.0, lo_open=True,
                       hi=1.0))
    period_ms = r.integer(c, "controller", "period_ms", default=1000, lo=100, hi=60000)

    rob = r.section("robots")
    n = r.integer(rob, "robots", "count", lo=1, hi=MAX_ROBOTS)
    if "positions" not in rob:
        raise r.err("robots.positions", f"{n} [x, y, z] start positions (missing)")
    pos = r.array(rob["positions"], "robots.positions", 3)
    if pos.shape[0] != n:
        raise r.err("robots.positions", f"{n} positions (robots.count), got {pos.shape[0]}")
    for k, q in enumerate(pos):
        if not region.covers(Point(q[:2])):
            raise r.err(f"robots.positions[{k}]",
                        f"a point over the environment, got {q.tolist()}")
        if not q[2] > camera.b:
            raise r.err(f"robots.positions[{k}]", f"z > camera.b = {camera.b}, got {q[2]}")
    yaw_raw = rob.get("yaw", 0.0)
    yaw_list = yaw_raw if isinstance(yaw_raw, list) else [yaw_raw] * n
    if len(yaw_list) != n:
        raise r.err("robots.yaw", f"one yaw or a list of {n}, got {len(yaw_list)}")
    for k, y in enumerate(yaw_list):
        if isinstance(y, bool) or not isinstance(y, int | float) or not -math.pi <= y <= math.pi:
            raise r.err(f"robots.yaw[{k}]", f"a number in [-pi, pi] rad, got {y!r}")
    start = np.column_stack([pos, np.asarray(yaw_list, dtype=np.float64)])

    dyn = r.section("dynamics", required=False)
    links = r.section("links", required=False)
    comm = r.number(links, "links", "comm_range", lo=0.0, lo_open=True) \
        if "comm_range" in links else None
    return CameraScenario(
        name=name, path=path, description=str(data.get("description", "")),
        thesis_section=str(data.get("thesis_section", "")), steps=steps, seed=seed,
        env=env, camera=camera, phi=phi, disc=disc, rule=rule, period_ms=period_ms, start=start,
        velocity_noise_std=r.number(dyn, "dynamics", "velocity_noise_std", default=0.0, lo=0.0),
        start_jitter=r.number(rob, "robots", "start_jitter", default=0.0, lo=0.0, hi=10.0),
        drag=r.number(dyn, "dynamics", "drag", default=0.3, lo=0.0, lo_open=True),
        hover=r.number(dyn, "dynamics", "hover", default=0.5, lo=0.1, hi=1.0),
        comm_range=comm, hil=_hil(r, n))


def with_hil_overrides(sc: CameraScenario, items: Sequence[str],
                       source: str = "--inject") -> CameraScenario:
    """The scenario with [hil] fields replaced by ``NAME=VALUE`` items
    (``--inject vicon_dropout=0.1``), validated exactly as the file's [hil]
    table is; a bad item raises :class:`ScenarioError` naming it."""
    if not items:
        return sc
    table = override_table(sc.hil, items, source)
    return replace(sc, hil=_hil(_Reader(Path(source), {"hil": table}), sc.n_robots))


def _hil(r: _Reader, n_robots: int) -> QuadHilConfig:
    h = r.section("hil", required=False)
    d = QuadHilConfig()
    faults = read_faults(r, h, n_robots)
    tick = r.integer(h, "hil", "tick_ms", default=d.tick_ms, lo=1, hi=100)
    vicon = r.number(h, "hil", "vicon_rate_hz", default=d.vicon_rate_hz, lo=0.0, lo_open=True,
                     hi=1000.0)
    if abs(1000.0 / vicon / tick - round(1000.0 / vicon / tick)) > 1e-9:
        raise r.err("hil.vicon_rate_hz", f"a rate whose period is a multiple of hil.tick_ms = "
                    f"{tick} ms, got {vicon}")
    relay = r.number(h, "hil", "relay_rate_hz", default=d.relay_rate_hz, lo=0.0, lo_open=True,
                     hi=vicon)
    if abs(1000.0 / relay / tick - round(1000.0 / relay / tick)) > 1e-9:
        raise r.err("hil.relay_rate_hz", f"a rate whose period is a multiple of hil.tick_ms = "
                    f"{tick} ms, got {relay}")
    return QuadHilConfig(
        tick_ms=tick, vicon_rate_hz=vicon,
        vicon_noise=r.number(h, "hil", "vicon_noise", default=0.0, lo=0.0, hi=0.1),
        vicon_yaw_noise=r.number(h, "hil", "vicon_yaw_noise", default=0.0, lo=0.0, hi=0.5),
        vicon_latency_ms=r.integer(h, "hil", "vicon_latency_ms", default=0, lo=0, hi=1000),
        vicon_dropout=r.number(h, "hil", "vicon_dropout", default=0.0, lo=0.0, hi=1.0,
                               hi_open=True),
        relay_rate_hz=relay,
        can_bitrate=r.integer(h, "hil", "can_bitrate", default=d.can_bitrate, lo=10_000,
                              hi=1_000_000),
        can_loss=r.number(h, "hil", "can_loss", default=0.0, lo=0.0, hi=1.0),
        radio_loss=r.number(h, "hil", "radio_loss", default=0.0, lo=0.0, hi=1.0),
        radio_bit_error=r.number(h, "hil", "radio_bit_error", default=0.0, lo=0.0, hi=1.0),
        faults=tuple(faults))
