"""Scenario files (hil/scenarios/*.toml): loading and validation.

A scenario is checked completely before anything runs.  Any problem raises
:class:`ScenarioError` naming the file, the field and what was expected.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
from shapely.geometry import Point, Polygon

from hil.problem.coverage_params import (
    DATA_WEIGHT_NAMES,
    INTEGRATION_NAMES,
    LAW_NAMES,
    MAX_BASIS,
    MAX_ENV_VERTS,
    MODE_NAMES,
    CoverageParams,
    Mode,
    Weighting,
)
from hil.scenarios.scenario_reader import FAULT_ACTIONS as FAULT_ACTIONS
from hil.scenarios.scenario_reader import SCENARIO_DIR as SCENARIO_DIR
from hil.scenarios.scenario_reader import Fault as Fault
from hil.scenarios.scenario_reader import (
    Reader,
    ScenarioError,
    override_table,
    read_file,
    uniform_starts,
)
from hil.scenarios.scenario_reader import read_faults as read_faults
from hil.sensors.sensor_light import Light as Light

if TYPE_CHECKING:
    from hil.scenarios.scenario_camera import CameraScenario

FArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class HilConfig:
    """What the hardware-in-the-loop run (hil/hil_run.py) needs beyond the
    coverage set-up: the [hil] table of a scenario; every field optional."""

    tick_ms: int = 20  # harness tick; the overhead camera runs at 1000 / tick_ms Hz
    ir_range: float = math.inf  # m
    ir_range_noise: float = 0.0  # m, standard deviation
    ir_bearing_noise: float = 0.0  # rad, standard deviation
    ir_rate_hz: float = 10.0  # IR range/bearing updates
    ir_loss: float = 0.0  # probability that one IR frame is lost
    camera_noise: float = 0.0  # m, standard deviation per axis
    camera_heading_noise: float = 0.0  # rad
    camera_latency_ms: int = 0
    camera_dropout: float = 0.0  # probability that one pose message is lost
    wheel_max: float = 0.2  # m/s, wheel-speed limit of the motor board
    actuator_noise: float = 0.0  # relative standard deviation of each wheel's speed
    can_bitrate: int = 500_000  # bit/s of each robot's on-board bus
    can_loss: float = 0.0  # probability that one CAN frame is lost on the wire
    radio_loss: float = 0.0  # probability that one radio message to a node is lost
    radio_bit_error: float = 0.0  # probability that one radio message gets a bit flipped
    light_noise: float = 0.0  # phi units, standard deviation of one light-sensor reading
    # The node's own settings (firmware/node/swarmbot.c parameter table), set
    # by PARAM_SET before the first control step; defaults are the firmware's.
    ctl_kv: float = 1.0  # 1/s, forward gain of the unicycle controller (CTL_KV)
    ctl_kw: float = 2.0  # 1/s, turning gain (CTL_KW)
    ctl_vmax: float = 0.2  # m/s, forward speed limit (CTL_VMAX)
    ctl_wmax: float = 2.0  # rad/s, turn rate limit (CTL_WMAX)
    ctl_deadzone: float = 0.05  # m, no motion this close to the waypoint (CTL_DEADZONE)
    ctl_base: float = 0.12  # m, wheel separation the controller assumes (CTL_BASE)
    node_period_ms: int = 500  # control step period (NODE_PERIOD_MS); default: dynamics.dt
    node_motor_ms: int = 100  # motor command period (NODE_MOTOR_MS)
    node_pose_to_ms: int = 1000  # pose older than this stops the robot (NODE_POSE_TO_MS)
    node_phi_to_ms: int = 1000  # phi older than this is not learnt from (NODE_PHI_TO_MS)
    node_nb_to_ms: int = 1500  # neighbour sightings older than this are dropped (NODE_NB_TO_MS)
    node_telem: int = 1  # step telemetry on (NODE_TELEM)
    faults: tuple[Fault, ...] = ()


@dataclass(frozen=True)
class CoverageScenario:
    """An Algorithm 1 scenario (thesis Secs. 4.8 and 5.3)."""

    name: str
    path: Path
    description: str
    thesis_section: str
    steps: int
    seed: int
    params: CoverageParams
    a_true: FArray | None
    n_robots: int
    start: FArray | None  # explicit start positions, or None for seeded uniform
    start_margin: float
    k_p: float
    max_step: float
    sensing_range: float
    dt: float = 1.0  # seconds per control step
    motion: str = "integrator"  # or "exact": p <- waypoint (controller.mode = "continuous")
    extra: dict[str, Any] = field(default_factory=dict)
    lights: tuple[Light, ...] = ()  # measured phi (sensory.lights) instead of sensory.a
    hil: HilConfig = field(default_factory=lambda: HilConfig())

    def start_positions(self, seed: int | None = None) -> FArray:
        """Explicit positions, or ``n_robots`` seeded uniform draws inside the
        environment, at least ``start_margin`` from its boundary."""
        if self.start is not None:
            return self.start.copy()
        return uniform_starts(self.params.env, self.n_robots, self.start_margin,
                              self.seed if seed is None else seed)


_TOP = {"name", "algorithm", "description", "thesis_section", "steps", "seed",
        "environment", "basis", "sensory", "controller", "robots", "dynamics", "hil"}
_SECTIONS: dict[str, set[str]] = {
    "environment": {"polygon"},
    "basis": {"grid", "centers", "sigma"},
    "sensory": {"a", "lights"},
    "controller": {"gamma", "zeta", "a_min", "pitch", "weighting", "forget_shift", "law",
                   "data_weight", "mode", "k_gain", "cell_grid", "integration"},
    "robots": {"count", "positions", "start_margin", "sensing_range"},
    "dynamics": {"model", "k_p", "max_step", "dt"},
    "hil": {"tick_ms", "ir_range", "ir_range_noise", "ir_bearing_noise", "ir_rate_hz", "ir_loss",
            "camera_noise", "camera_heading_noise", "camera_latency_ms", "camera_dropout",
            "wheel_max", "actuator_noise", "can_bitrate", "can_loss", "radio_loss",
            "radio_bit_error", "light_noise", "ctl_kv", "ctl_kw", "ctl_vmax", "ctl_wmax",
            "ctl_deadzone", "ctl_base", "node_period_ms", "node_motor_ms", "node_pose_to_ms",
            "node_phi_to_ms", "node_nb_to_ms", "node_telem", "faults"},
}
_LIGHT_KEYS = {"x", "y", "height", "intensity"}


class _Reader(Reader):
    def __init__(self, path: Path, data: dict[str, Any]) -> None:
        super().__init__(path, data, _SECTIONS)


def load(name_or_path: str | Path) -> CoverageScenario | CameraScenario:
    """Load a scenario by name (``swarmbot-sim16``) or path, validating it all;
    ``algorithm = "camera"`` files (Algorithm 2) are read by
    hil/scenarios/scenario_camera.py."""
    path, data = read_file(name_or_path)
    if data.get("algorithm") == "halpha":
        raise ScenarioError(path, "algorithm", "'coverage' or 'camera' here; a 'halpha' "
                            "(Chapter 3) scenario runs on the float reference with `make halpha "
                            f"SCENARIO={path.stem}` (the nodes do not run the H_alpha family)")
    if data.get("algorithm") == "camera":
        from hil.scenarios import scenario_camera

        return scenario_camera.parse(path, data)
    return parse(path, data)


def load_coverage(name_or_path: str | Path) -> CoverageScenario:
    """:func:`load` for the callers that need an Algorithm 1 scenario (the
    SwarmBot HIL, the demo): a camera scenario is an error naming it."""
    sc = load(name_or_path)
    if not isinstance(sc, CoverageScenario):
        raise ScenarioError(sc.path, "algorithm", "'coverage' (an Algorithm 1 scenario), got "
                            "'camera' (run it with the quad-rotor HIL)")
    return sc


def parse(path: Path, data: dict[str, Any]) -> CoverageScenario:
    """Validate parsed TOML ``data`` read from ``path``."""
    r = _Reader(path, data)
    name = r.named(_TOP)
    algorithm = data.get("algorithm")
    if algorithm != "coverage":
        raise r.err("algorithm", f"'coverage' (this loader reads Algorithm 1 scenarios), "
                    f"got {algorithm!r}")
    steps = r.integer(data, "", "steps", lo=1)
    seed = r.integer(data, "", "seed", default=0, lo=0)

    env = r.polygon()
    if env.shape[0] > MAX_ENV_VERTS:
        raise r.err("environment.polygon", f"at most {MAX_ENV_VERTS} vertices, got {env.shape[0]}")
    poly = Polygon(env)
    if not poly.is_valid or poly.area <= 0:
        raise r.err("environment.polygon", "a simple polygon with positive area")
    if not poly.equals(poly.convex_hull) or _has_reflex(env):
        raise r.err("environment.polygon",
                    "a convex polygon (Algorithm 1 needs a convex environment, thesis Sec. 4.3)")

    b = r.section("basis")
    if "centers" in b and "grid" in b:
        raise r.err("basis.grid", "either basis.grid or basis.centers, not both")
    if "sigma" not in b:
        raise r.err("basis.sigma", "a positive number or a list of them (missing)")
    if "centers" in b:
        mu = r.points(b["centers"], "basis.centers")
    elif "grid" in b:
        g = r.integer(b, "basis", "grid", lo=1)
        x0, y0 = env.min(axis=0)
        x1, y1 = env.max(axis=0)
        cx = x0 + (np.arange(g) + 0.5) * (x1 - x0) / g
        cy = y0 + (np.arange(g) + 0.5) * (y1 - y0) / g
        xx, yy = np.meshgrid(cx, cy)
        mu = np.column_stack([xx.ravel(), yy.ravel()])
    else:
        raise r.err("basis.grid", "basis.grid (n for an n x n grid) or basis.centers")
    m = mu.shape[0]
    if m > MAX_BASIS:
        raise r.err("basis", f"at most {MAX_BASIS} basis functions, got {m}")
    sig_raw = b["sigma"]
    sig_list = sig_raw if isinstance(sig_raw, list) else [sig_raw] * m
    if len(sig_list) != m:
        raise r.err("basis.sigma", f"one sigma or a list of {m}, got {len(sig_list)}")
    for k, s in enumerate(sig_list):
        if isinstance(s, bool) or not isinstance(s, int | float) or not s > 0:
            raise r.err(f"basis.sigma[{k}]", f"a number > 0, got {s!r}")
    sigma = np.asarray(sig_list, dtype=np.float64)

    s_sec = r.section("sensory", required=False)
    a_true = None
    if "a" in s_sec and "lights" in s_sec:
        raise r.err("sensory.lights", "either sensory.a (phi in the basis) or sensory.lights "
                    "(measured light field), not both")
    lights = _lights(r, s_sec, poly) if "lights" in s_sec else ()
    if "a" in s_sec:
        a_true = np.asarray(s_sec["a"], dtype=np.float64)
        if a_true.shape != (m,) or not np.isfinite(a_true).all() or (a_true <= 0).any():
            raise r.err("sensory.a", f"{m} positive numbers, one per basis function")

    c = r.section("controller")
    weighting_s = c.get("weighting", "binary")
    if weighting_s not in ("binary", "edge_length"):
        raise r.err("controller.weighting", f"'binary' or 'edge_length', got {weighting_s!r}")
    integ_s = c.get("integration", "strips")
    if not isinstance(integ_s, str) or integ_s not in INTEGRATION_NAMES:
        raise r.err("controller.integration",
                    f"one of {', '.join(map(repr, INTEGRATION_NAMES))}, got {integ_s!r}")
    law_s = c.get("law", "lms")
    if not isinstance(law_s, str) or law_s not in LAW_NAMES:
        raise r.err("controller.law", f"one of {', '.join(map(repr, LAW_NAMES))}, got {law_s!r}")
    dw_s = c.get("data_weight", "uniform_forget")
    if not isinstance(dw_s, str) or dw_s not in DATA_WEIGHT_NAMES:
        raise r.err("controller.data_weight",
                    f"one of {', '.join(map(repr, DATA_WEIGHT_NAMES))}, got {dw_s!r}")
    mode_s = c.get("mode", "discrete")
    if mode_s not in MODE_NAMES:
        raise r.err("controller.mode", f"one of {', '.join(map(repr, MODE_NAMES))}, "
                    f"got {mode_s!r}")
    mode = MODE_NAMES[mode_s]
    dyn = r.section("dynamics", required=False)
    model = dyn.get("model", "integrator")
    if model not in ("integrator", "exact"):
        raise r.err("dynamics.model", f"'integrator' or 'exact', got {model!r}")
    dt = r.number(dyn, "dynamics", "dt", default=1.0, lo=0.0, lo_open=True)
    continuous = mode == Mode.CONTINUOUS
    if continuous != (model == "exact"):
        raise r.err("dynamics.model", "'exact' with controller.mode = 'continuous' (the "
                    "controller integrates (4.10) over dt itself) and 'integrator' otherwise, "
                    f"got {model!r} with mode {mode_s!r}")
    if continuous:
        if "dt" not in dyn:
            raise r.err("dynamics.dt", "the integration step in seconds (missing: the "
                        "continuous-time controller needs it)")
        for key in ("k_p", "max_step"):
            if key in dyn:
                raise r.err(f"dynamics.{key}", "absent with dynamics.model = 'exact' (the "
                            "robots move as (4.10) with controller.k_gain)")
    elif "k_gain" in c or "cell_grid" in c:
        raise r.err("controller.k_gain" if "k_gain" in c else "controller.cell_grid",
                    "only with controller.mode = 'continuous'")
    params = CoverageParams(
        env=env,
        mu=mu,
        sigma=sigma,
        gamma=r.number(c, "controller", "gamma", lo=0.0),
        zeta=r.number(c, "controller", "zeta", lo=0.0),
        a_min=r.number(c, "controller", "a_min", lo=0.0, lo_open=True),
        pitch=r.number(c, "controller", "pitch", lo=0.0, lo_open=True,
                       hi=float(np.ptp(env, axis=0).min())),
        weighting=Weighting.EDGE_LENGTH if weighting_s == "edge_length" else Weighting.BINARY,
        integration=INTEGRATION_NAMES[integ_s],
        forget_shift=r.integer(c, "controller", "forget_shift", default=12, lo=1, hi=20),
        law=LAW_NAMES[law_s],
        data_weight=DATA_WEIGHT_NAMES[dw_s],
        mode=mode,
        dt=dt if continuous else 0.0,
        k_gain=r.number(c, "controller", "k_gain", lo=0.0, lo_open=True, hi=1000.0)
        if continuous else 0.0,
        cell_grid=r.integer(c, "controller", "cell_grid", default=0, lo=0, hi=16)
        if continuous else 0,
    )
    if not continuous and params.gamma > 1.0:
        raise r.err("controller.gamma", f"a number in [0, 1] for the discrete step (the "
                    f"contraction bound, firmware/docs/learning.md), got {params.gamma}")
    if params.cell_grid == 1:
        raise r.err("controller.cell_grid", "0 (the pitch lattice) or 2..16 points per side")
    if a_true is not None and (a_true < params.a_min).any():
        raise r.err("sensory.a", f"every entry >= controller.a_min = {params.a_min} "
                    "(Assumption 4.1)")

    rob = r.section("robots")
    n = r.integer(rob, "robots", "count", lo=1, hi=256)
    start = None
    if "positions" in rob:
        start = r.points(rob["positions"], "robots.positions")
        if start.shape[0] != n:
            raise r.err("robots.positions", f"{n} positions (robots.count), got {start.shape[0]}")
        for k, q in enumerate(start):
            if not poly.covers(Point(q)):
                raise r.err(f"robots.positions[{k}]",
                            f"a point inside the environment, got {q.tolist()}")
    margin = r.number(rob, "robots", "start_margin", default=0.05, lo=0.0)
    rng_ = r.number(rob, "robots", "sensing_range", default=math.inf, lo=0.0, lo_open=True)

    hil = _hil(r, n, default_period_ms=round(dt * 1000.0))
    return CoverageScenario(
        name=name,
        path=path,
        description=str(data.get("description", "")),
        thesis_section=str(data.get("thesis_section", "")),
        steps=steps,
        seed=seed,
        params=params,
        a_true=a_true,
        n_robots=n,
        start=start,
        start_margin=margin,
        k_p=r.number(dyn, "dynamics", "k_p", default=0.5, lo=0.0, lo_open=True, hi=1.0),
        max_step=r.number(dyn, "dynamics", "max_step", default=0.05, lo=0.0, lo_open=True),
        motion=model,
        sensing_range=rng_,
        dt=dt,
        hil=hil,
        lights=lights,
    )


def _lights(r: _Reader, sec: dict[str, Any], env: Polygon) -> tuple[Light, ...]:
    """sensory.lights: a non-empty list of {x, y, height, intensity} tables,
    each light above a point of the environment."""
    raw = sec["lights"]
    if not isinstance(raw, list) or not raw:
        raise r.err("sensory.lights", "a non-empty list of {x, y, height, intensity} tables")
    out: list[Light] = []
    for k, t in enumerate(raw):
        name = f"sensory.lights[{k}]"
        if not isinstance(t, dict):
            raise r.err(name, "a table {x, y, height, intensity}")
        unknown = set(t) - _LIGHT_KEYS
        if unknown:
            raise r.err(f"{name}.{sorted(unknown)[0]}",
                        f"one of {sorted(_LIGHT_KEYS)} (unknown key)")
        lt = Light(x=r.number(t, name, "x"), y=r.number(t, name, "y"),
                   height=r.number(t, name, "height", lo=0.0, lo_open=True),
                   intensity=r.number(t, name, "intensity", lo=0.0, lo_open=True))
        if not env.covers(Point(lt.x, lt.y)):
            raise r.err(name, f"a light above a point of the environment, got "
                        f"({lt.x}, {lt.y})")
        out.append(lt)
    return tuple(out)


def _hil(r: _Reader, n_robots: int, default_period_ms: int = 500) -> HilConfig:
    """The optional [hil] table (the node's control period defaults to
    dynamics.dt)."""
    h = r.section("hil", required=False)
    d = HilConfig()
    faults = read_faults(r, h, n_robots)
    tick_ms = r.integer(h, "hil", "tick_ms", default=d.tick_ms, lo=1, hi=1000)
    if "node_period_ms" not in h and "hil" not in r.data and (
            default_period_ms % tick_ms != 0 or default_period_ms < 10):
        default_period_ms = d.node_period_ms  # no [hil] table: not a HIL scenario
    period = r.integer(h, "hil", "node_period_ms", default=default_period_ms, lo=10, hi=60000)
    if period % tick_ms != 0:
        where = "hil.node_period_ms" if "node_period_ms" in h else \
            "hil.node_period_ms (default: dynamics.dt)"
        raise r.err(where, f"a multiple of hil.tick_ms = {tick_ms} ms (the node steps on "
                    f"harness ticks), got {period} ms")
    return HilConfig(
        tick_ms=tick_ms,
        ir_range=r.number(h, "hil", "ir_range", default=d.ir_range, lo=0.0, lo_open=True,
                          hi=65.535) if "ir_range" in h else d.ir_range,
        ir_range_noise=r.number(h, "hil", "ir_range_noise", default=0.0, lo=0.0),
        ir_bearing_noise=r.number(h, "hil", "ir_bearing_noise", default=0.0, lo=0.0),
        ir_rate_hz=r.number(h, "hil", "ir_rate_hz", default=d.ir_rate_hz, lo=0.0, lo_open=True,
                            hi=1000.0),
        ir_loss=r.number(h, "hil", "ir_loss", default=0.0, lo=0.0, hi=1.0),
        camera_noise=r.number(h, "hil", "camera_noise", default=0.0, lo=0.0),
        camera_heading_noise=r.number(h, "hil", "camera_heading_noise", default=0.0, lo=0.0),
        camera_latency_ms=r.integer(h, "hil", "camera_latency_ms", default=0, lo=0, hi=10000),
        camera_dropout=r.number(h, "hil", "camera_dropout", default=0.0, lo=0.0, hi=1.0),
        wheel_max=r.number(h, "hil", "wheel_max", default=d.wheel_max, lo=0.0, lo_open=True,
                           hi=1.0),
        actuator_noise=r.number(h, "hil", "actuator_noise", default=0.0, lo=0.0, hi=1.0),
        can_bitrate=r.integer(h, "hil", "can_bitrate", default=d.can_bitrate, lo=10_000,
                              hi=1_000_000),
        can_loss=r.number(h, "hil", "can_loss", default=0.0, lo=0.0, hi=1.0),
        radio_loss=r.number(h, "hil", "radio_loss", default=0.0, lo=0.0, hi=1.0),
        radio_bit_error=r.number(h, "hil", "radio_bit_error", default=0.0, lo=0.0, hi=1.0),
        light_noise=r.number(h, "hil", "light_noise", default=0.0, lo=0.0),
        ctl_kv=r.number(h, "hil", "ctl_kv", default=d.ctl_kv, lo=0.0, hi=100.0),
        ctl_kw=r.number(h, "hil", "ctl_kw", default=d.ctl_kw, lo=0.0, hi=100.0),
        ctl_vmax=r.number(h, "hil", "ctl_vmax", default=d.ctl_vmax, lo=0.0, hi=1.0),
        ctl_wmax=r.number(h, "hil", "ctl_wmax", default=d.ctl_wmax, lo=0.0, hi=20.0),
        ctl_deadzone=r.number(h, "hil", "ctl_deadzone", default=d.ctl_deadzone, lo=0.0,
                              hi=10.0),
        ctl_base=r.number(h, "hil", "ctl_base", default=d.ctl_base, lo=0.01, hi=2.0),
        node_period_ms=period,
        node_motor_ms=r.integer(h, "hil", "node_motor_ms", default=d.node_motor_ms, lo=10,
                                hi=60000),
        node_pose_to_ms=r.integer(h, "hil", "node_pose_to_ms", default=d.node_pose_to_ms,
                                  lo=10, hi=600000),
        node_phi_to_ms=r.integer(h, "hil", "node_phi_to_ms", default=d.node_phi_to_ms, lo=10,
                                 hi=600000),
        node_nb_to_ms=r.integer(h, "hil", "node_nb_to_ms", default=d.node_nb_to_ms, lo=10,
                                hi=600000),
        node_telem=r.integer(h, "hil", "node_telem", default=d.node_telem, lo=0, hi=255),
        faults=tuple(faults),
    )


INJECTABLE = tuple(f.name for f in dataclasses.fields(HilConfig) if f.name != "faults")


def with_hil_overrides(sc: CoverageScenario, items: Sequence[str],
                       source: str = "--inject") -> CoverageScenario:
    """The scenario with [hil] fields replaced by ``NAME=VALUE`` items (the
    command line's ``--inject radio_loss=0.05``), validated exactly as the
    scenario file's [hil] table is; a bad item raises :class:`ScenarioError`
    naming it."""
    if not items:
        return sc
    table = override_table(sc.hil, items, source)
    data = {"hil": table}
    return dataclasses.replace(sc, hil=_hil(_Reader(Path(source), data), sc.n_robots,
                                            default_period_ms=sc.hil.node_period_ms))


def _has_reflex(v: FArray) -> bool:
    d1 = np.roll(v, -1, axis=0) - v
    d2 = np.roll(v, -2, axis=0) - np.roll(v, -1, axis=0)
    cr = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    return bool((cr > 1e-12).any() and (cr < -1e-12).any())


def is_convex(v: FArray) -> bool:
    """Whether the polygon of vertices ``v`` (either orientation) is convex."""
    poly = Polygon(v)
    return bool(poly.is_valid and poly.equals(poly.convex_hull) and not _has_reflex(v))
