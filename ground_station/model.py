"""What the console knows: one state per robot built from its MAVLink
messages, the environment and basis from the nodes' parameters (or a run's
summary.json), the true sensory parameters when known, and the cost series.

Positions are East-North inside (covwire/ned.py converts at the
boundary); dialect values are Q16.16."""

from __future__ import annotations

import json
import math
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from shapely.geometry import Polygon

from covwire import ned, params
from ground_station import geometry

FArray = npt.NDArray[np.float64]
Q16 = 65536.0
HARNESS_SYSID = 250
GCS_SYSID = 255
MAV_CMD_USER_2 = 31011
ARMED_FLAG = 128  # MAV_MODE_FLAG_SAFETY_ARMED
MAV_TYPE_QUADROTOR = 2
CAM_HALF_ANGLE_DEFAULT = math.radians(35.0)
COST_GRID = 96
LINK_FIELDS = ("radio_rx", "radio_bad_crc", "radio_bad_field", "radio_unsigned",
               "radio_bad_sig", "radio_replay", "radio_ignored", "can_rx", "can_bad_frame",
               "can_bad_field", "can_unknown", "tx_dropped", "storage_errors")


# The node parameters the console draws from, by the parameter contract
# (protocol/params/<robot>.toml): a SwarmBot's environment (ENV_N vertices)
# and basis, a quad-rotor's environment (ENV_NP polygons of ENV_NV<j>).
_SB, _QD = params.spec("swarmbot"), params.spec("quad")
SB_ENV_N, SB_BAS_M = _SB.require("ENV_N", "BAS_M")
SB_ENV_X, SB_ENV_Y = _SB.group("ENV_X{i}"), _SB.group("ENV_Y{i}")
SB_BAS = {"X": _SB.group("BAS_X{i}"), "Y": _SB.group("BAS_Y{i}"), "S": _SB.group("BAS_S{i}")}
QD_ENV_NP = _QD.name("ENV_NP")
QD_CAM_FOV, QD_CAM_THETA1, QD_CAM_THETA2 = _QD.require("CAM_FOV", "CAM_THETA1", "CAM_THETA2")
QD_FOV_RECT = 1  # CAM_FOV of a rectangle (enum cam_fov, covctl/camera.h)
QD_ENV_NV, QD_ENV_X, QD_ENV_Y = _QD.group("ENV_NV{i}"), _QD.group("ENV_X{i}"), \
    _QD.group("ENV_Y{i}")
#: PARAM_VALUE names whose change redraws the environment or the basis
GEOMETRY_PARAMS = frozenset(n for spec in (_SB, _QD) for n in spec.names
                            if n.startswith(("ENV_", "BAS_")))
#: PARAM_VALUE names whose change redraws a quad's field of view
FOV_PARAMS = frozenset((QD_CAM_FOV, QD_CAM_THETA1, QD_CAM_THETA2))


def _all_in(p: dict[str, float], n: int, *groups: params.ParamGroup) -> bool:
    """Whether the first ``n`` names of every group have values in ``p``."""
    return all(n <= len(g) and all(g[k] in p for k in range(n)) for g in groups)


class RunDirError(ValueError):
    """A run directory or its summary.json is not usable (names file and field)."""


@dataclass
class RobotState:
    rid: int
    mav_type: int | None = None
    armed: bool = False
    node_flags: int = 0
    last_heartbeat: float | None = None
    pos: tuple[float, float] | None = None
    z: float | None = None
    heading: float | None = None
    centroid: tuple[float, float] | None = None
    waypoint: tuple[float, float] | None = None
    a_hat: FArray | None = None
    step: int = 0
    bad_radio: int = 0
    bad_can: int = 0
    rc: int = 0
    link: dict[str, int] = field(default_factory=dict)
    link_time_s: float | None = None
    rx_rate: float | None = None
    bad_rate: float | None = None
    messages: int = 0
    params: dict[str, float] = field(default_factory=dict)

    @property
    def is_quad(self) -> bool:
        return self.mav_type == MAV_TYPE_QUADROTOR

    @property
    def centroid_dist(self) -> float | None:
        if self.pos is None or self.centroid is None:
            return None
        return math.hypot(self.centroid[0] - self.pos[0], self.centroid[1] - self.pos[1])

    @property
    def link_bad_total(self) -> int:
        return sum(v for k, v in self.link.items() if k not in ("radio_rx", "can_rx"))


@dataclass
class Event:
    t: float
    text: str


class SwarmModel:
    """Thread-safe: the reader worker calls ``handle``; the UI takes ``lock``
    while it reads (``snapshot`` copies what a redraw needs)."""

    def __init__(self, cost_history: int = 600) -> None:
        self.lock = threading.RLock()
        self.robots: dict[int, RobotState] = {}
        self.harness: RobotState | None = None
        self.env: Polygon | None = None
        self.env_source = ""
        self.basis_mu: FArray | None = None
        self.basis_sigma: FArray | None = None
        self.a_true: FArray | None = None
        self.truth_source = ""
        # HIL_A* echoes of a sensory change being staged are not the truth
        # until the harness accepts the change (COMMAND_ACK of MAV_CMD_USER_2)
        self.truth_staging = False
        # a quad's field of view until its node reports its own (CAM_FOV ...)
        self.cam_fov = geometry.FieldOfView(rect=False, theta1=CAM_HALF_ANGLE_DEFAULT)
        self.clock = 0.0
        self.cost: deque[tuple[int, float]] = deque(maxlen=cost_history)
        self._cost_step = -1
        self._open_step = -1
        self._grid: tuple[FArray, FArray, float] | None = None
        self.events: deque[Event] = deque(maxlen=200)
        self.messages = 0
        self.bad_frames = 0
        self.version = 0  # bumps on every change; the UI redraws when it moved
        self.geo_version = 0  # bumps when a position, a-hat or the environment changes
        self.dirty_since: float | None = None  # monotonic time of the oldest unshown change
        self.ack_listeners: list[Any] = []
        self._chunks: dict[tuple[int, int], dict[int, str]] = {}

    # ---------------------------------------------------------------- input
    def load_run_dir(self, run_dir: Path) -> None:
        """Environment, basis and true a from a run's summary.json."""
        path = Path(run_dir) / "summary.json" if Path(run_dir).is_dir() else Path(run_dir)
        try:
            s = json.loads(path.read_text())
        except FileNotFoundError as e:
            raise RunDirError(f"{path}: no such file (expected a run directory with "
                              "summary.json)") from e
        except json.JSONDecodeError as e:
            raise RunDirError(f"{path}: not JSON ({e})") from e
        try:
            poly = s["environment"]["polygons"][0]
            env = Polygon([(float(x), float(y)) for x, y in poly])
        except (KeyError, IndexError, TypeError, ValueError) as e:
            raise RunDirError(f"{path}: environment.polygons[0]: expected [[x, y], ...] "
                              f"({e!r})") from e
        if not env.is_valid or env.area <= 0:
            raise RunDirError(f"{path}: environment.polygons[0]: not a valid polygon")
        with self.lock:
            self.env, self.env_source = env, f"{path}"
            self._grid = None
            basis = s.get("basis") or {}
            if "centers" in basis and "sigma" in basis:
                self.basis_mu = np.asarray(basis["centers"], dtype=np.float64).reshape(-1, 2)
                self.basis_sigma = np.asarray(basis["sigma"], dtype=np.float64)
            sens = s.get("sensory") or {}
            if sens.get("a") is not None:
                self.a_true = np.asarray(sens["a"], dtype=np.float64)
                self.truth_source = f"{path}"
            cam = s.get("camera") or {}
            if cam.get("fov") == "rect" and "theta1" in cam and "theta2" in cam:
                self.cam_fov = geometry.FieldOfView(True, float(cam["theta1"]),
                                                    float(cam["theta2"]))
            elif "theta" in cam:
                self.cam_fov = geometry.FieldOfView(False, float(cam["theta"]))
            self.version += 1

    def robot(self, rid: int) -> RobotState:
        r = self.robots.get(rid)
        if r is None:
            r = self.robots[rid] = RobotState(rid)
        return r

    def handle(self, msg: Any, t: float) -> None:
        """One received message at source time t (s)."""
        with self.lock:
            self.clock = max(self.clock, t)
            self.messages += 1
            if self.dirty_since is None:
                self.dirty_since = time.monotonic()
            name = msg.get_type()
            if name == "BAD_DATA":
                self.bad_frames += 1
                return
            sysid = msg.get_srcSystem()
            if sysid == GCS_SYSID or sysid == 0:
                return
            if sysid == HARNESS_SYSID:
                self._harness(msg, name, t)
                self.version += 1
                return
            r = self.robot(sysid)
            r.messages += 1
            fn = _HANDLERS.get(name)
            if fn is not None:
                fn(self, r, msg, t)
            self.version += 1

    def tick(self, t: float) -> None:
        with self.lock:
            if t > self.clock:
                self.clock = t
                self.version += 1

    def note(self, text: str) -> None:
        with self.lock:
            self.events.append(Event(self.clock, text))
            self.version += 1

    # ---------------------------------------------------------------- handlers
    def _harness(self, msg: Any, name: str, t: float) -> None:
        if self.harness is None:
            self.harness = RobotState(HARNESS_SYSID)
        h = self.harness
        h.messages += 1
        if name == "HEARTBEAT":
            h.last_heartbeat = t
        elif name == "PARAM_VALUE":
            h.params[_pid(msg.param_id)] = float(msg.param_value)
            if not self.truth_staging:
                self._truth_from_harness()
            for fn in list(self.ack_listeners):
                fn(HARNESS_SYSID, msg)
        elif name == "STATUSTEXT":
            text = self._chunk(HARNESS_SYSID, msg)
            if text is not None:
                self.events.append(Event(t, f"harness: {text}"))
        elif name == "COVCTL_LINK_STATS":
            _link_stats(self, h, msg, t)
        elif name == "COMMAND_ACK":
            if int(msg.command) == MAV_CMD_USER_2:  # apply the staged sensory a
                self.truth_staging = False
                if int(msg.result) == 0:
                    self._truth_from_harness()
                else:  # the values in force again (answered by a list)
                    h.params = {}
            for fn in list(self.ack_listeners):
                fn(HARNESS_SYSID, msg)

    def _truth_from_harness(self) -> None:
        assert self.harness is not None
        p = self.harness.params
        m = int(p.get("HIL_A_N", 0))
        if m and all(f"HIL_A{k}" in p for k in range(m)):
            self.a_true = np.array([p[f"HIL_A{k}"] for k in range(m)])
            self.truth_source = "harness HIL_A*"

    def _env_from_params(self, r: RobotState) -> None:
        p = r.params
        if QD_ENV_NP in p and not self.env_source.endswith("json"):
            self._quad_env(r)
            return
        n = int(p.get(SB_ENV_N, 0))
        if n >= 3 and _all_in(p, n, SB_ENV_X, SB_ENV_Y):
            env = Polygon([(p[SB_ENV_X[k]], p[SB_ENV_Y[k]]) for k in range(n)])
            if env.is_valid and env.area > 0 and not self.env_source.endswith("json") \
                    and (self.env is None or not env.equals(self.env)):
                self.env, self.env_source = env, f"robot {r.rid} ENV_* parameters"
                self._grid = None
                self.geo_version += 1
        m = int(p.get(SB_BAS_M, 0))
        if m and _all_in(p, m, *SB_BAS.values()):
            self.basis_mu = np.array([[p[SB_BAS["X"][k]], p[SB_BAS["Y"][k]]] for k in range(m)])
            self.basis_sigma = np.array([p[SB_BAS["S"][k]] for k in range(m)])

    def step_seen(self, step: int) -> None:
        """A robot reports control step ``step``: the first report of a new
        step closes the previous one, whose cost is sampled with every
        robot's position of that step."""
        if step > self._open_step:
            if self._open_step >= 0:
                self.sample_cost(self._open_step)
            self._open_step = step

    def flush_cost(self) -> None:
        """At the end of a replay: the last step's cost."""
        with self.lock:
            if self._open_step >= 0:
                self.sample_cost(self._open_step)
                self.version += 1

    def _quad_env(self, r: RobotState) -> None:
        """The quad-rotor node's environment: ENV_NP polygons of ENV_NV<j>
        vertices each, the vertices in ENV_X<k>, ENV_Y<k> one after another;
        drawn as the first (outer) polygon."""
        p = r.params
        n_poly = int(p[QD_ENV_NP])
        counts = [int(p.get(QD_ENV_NV[j], 0)) if j < len(QD_ENV_NV) else 0
                  for j in range(n_poly)]
        total = sum(counts)
        if n_poly < 1 or counts[0] < 3 or not _all_in(p, total, QD_ENV_X, QD_ENV_Y):
            return
        env = Polygon([(p[QD_ENV_X[k]], p[QD_ENV_Y[k]]) for k in range(counts[0])])
        if env.is_valid and env.area > 0 and (self.env is None or not env.equals(self.env)):
            self.env, self.env_source = env, f"robot {r.rid} ENV_* parameters"
            self._grid = None
            self.geo_version += 1

    def sample_cost(self, step: int) -> None:
        if step <= self._cost_step or self.env is None:
            return
        pts = [r.pos for r in self.robots.values() if r.pos is not None]
        if not pts:
            return
        a = self.a_true if self.a_true is not None else self.mean_a_hat()
        if self._grid is None:
            self._grid = geometry.grid(self.env, COST_GRID, COST_GRID)
        q, inside, da = self._grid
        if a is not None and self.basis_mu is not None and self.basis_sigma is not None \
                and len(a) == len(self.basis_sigma):
            w = geometry.phi_hat(self.basis_mu, self.basis_sigma, a, q) * inside * da
        else:
            w = inside * da
        self._cost_step = step
        self.cost.append((step, geometry.coverage_cost(q, w, np.array(pts))))

    def _chunk(self, sysid: int, msg: Any) -> str | None:
        """The text of a STATUSTEXT, or None while a chunked one (MAVLink 2
        ``id`` != 0) is incomplete: chunks of 50 bytes, the last shorter."""
        text = _text(msg.text)
        sid = int(getattr(msg, "id", 0) or 0)
        if sid == 0:
            return text
        key = (sysid, sid)
        parts = self._chunks.setdefault(key, {})
        parts[int(getattr(msg, "chunk_seq", 0))] = text
        if len(text) >= 50:
            return None
        del self._chunks[key]
        return "".join(parts[k] for k in sorted(parts))

    def fov_of(self, r: RobotState) -> geometry.FieldOfView:
        """A quad-rotor's field of view: what its node reports by PARAM_VALUE
        (CAM_FOV and its half-angles), else the run's or the default."""
        p = r.params
        if QD_CAM_FOV not in p or QD_CAM_THETA1 not in p:
            return self.cam_fov
        if int(p[QD_CAM_FOV]) == QD_FOV_RECT:
            if QD_CAM_THETA2 not in p:
                return self.cam_fov
            return geometry.FieldOfView(True, p[QD_CAM_THETA1], p[QD_CAM_THETA2])
        return geometry.FieldOfView(False, p[QD_CAM_THETA1])

    def mean_a_hat(self) -> FArray | None:
        vs = [r.a_hat for r in self.robots.values() if r.a_hat is not None]
        return np.mean(np.array(vs), axis=0) if vs else None

    # ---------------------------------------------------------------- derived
    def param_error(self, r: RobotState) -> float | None:
        if self.a_true is None or r.a_hat is None or len(r.a_hat) != len(self.a_true):
            return None
        return float(np.linalg.norm(r.a_hat - self.a_true))

    def cells(self) -> dict[int, Polygon]:
        """Voronoi cells of the ground robots with a known position."""
        if self.env is None:
            return {}
        ids = [rid for rid, r in sorted(self.robots.items()) if r.pos is not None
               and not r.is_quad]
        pts = np.array([self.robots[i].pos for i in ids], dtype=np.float64).reshape(-1, 2)
        return dict(zip(ids, geometry.voronoi_cells(self.env, pts), strict=True))

    def disagreement(self, cells: dict[int, Polygon]) -> dict[int, float]:
        """a_i^T sum_{j in N_i} (a_i - a_j) over the console's Voronoi neighbours."""
        ids = list(cells)
        nbs = geometry.voronoi_neighbours([cells[i] for i in ids])
        out: dict[int, float] = {}
        for k, i in enumerate(ids):
            ai = self.robots[i].a_hat
            if ai is None:
                continue
            s = np.zeros_like(ai)
            for j in nbs[k]:
                aj = self.robots[ids[j]].a_hat
                if aj is not None and len(aj) == len(ai):
                    s += ai - aj
            out[i] = float(ai @ s)
        return out


def _pid(raw: Any) -> str:
    s = raw.decode(errors="replace") if isinstance(raw, bytes | bytearray) else str(raw)
    return s.rstrip("\x00")


def _text(raw: Any) -> str:
    return _pid(raw)


def _heartbeat(m: SwarmModel, r: RobotState, msg: Any, t: float) -> None:
    r.last_heartbeat = t
    r.mav_type = int(msg.type)
    r.armed = bool(msg.base_mode & ARMED_FLAG)
    r.node_flags = int(msg.custom_mode)


def _local_position(m: SwarmModel, r: RobotState, msg: Any, t: float) -> None:
    m.geo_version += 1
    r.pos = ned.ned_to_en(float(msg.x), float(msg.y))
    if r.is_quad:
        r.z = -float(msg.z)


def _step(m: SwarmModel, r: RobotState, msg: Any, t: float) -> None:
    m.geo_version += 1
    m.step_seen(int(msg.step))
    r.pos = (msg.pos_x / Q16, msg.pos_y / Q16)
    r.heading = msg.heading / Q16
    r.centroid = (msg.centroid_x / Q16, msg.centroid_y / Q16)
    r.waypoint = (msg.waypoint_x / Q16, msg.waypoint_y / Q16)
    r.step = int(msg.step)
    r.bad_radio, r.bad_can, r.rc = int(msg.bad_radio), int(msg.bad_can), int(msg.rc)
    r.node_flags = int(msg.node_flags)


def _ahat(m: SwarmModel, r: RobotState, msg: Any, t: float) -> None:
    m.geo_version += 1
    n = max(0, min(int(msg.m), len(msg.a_hat)))
    r.a_hat = np.array(msg.a_hat[:n], dtype=np.float64) / Q16


def _link_stats(m: SwarmModel, r: RobotState, msg: Any, t: float) -> None:
    new = {k: int(getattr(msg, k)) for k in LINK_FIELDS}
    ts = msg.time_usec / 1e6
    if r.link and r.link_time_s is not None and ts > r.link_time_s:
        dt = ts - r.link_time_s
        r.rx_rate = (new["radio_rx"] - r.link.get("radio_rx", 0)) / dt
        bad_new = sum(v for k, v in new.items() if k not in ("radio_rx", "can_rx"))
        r.bad_rate = (bad_new - r.link_bad_total) / dt
    r.link, r.link_time_s = new, ts


def _cam_step(m: SwarmModel, r: RobotState, msg: Any, t: float) -> None:
    m.geo_version += 1
    x, y, z, psi = (v / Q16 for v in msg.pose)
    r.pos, r.z, r.heading = (x, y), z, psi
    r.waypoint = (msg.waypoint[0] / Q16, msg.waypoint[1] / Q16)
    r.step = int(msg.step)
    r.bad_radio, r.bad_can, r.rc = int(msg.bad_radio), int(msg.bad_can), int(msg.rc)
    r.node_flags = int(msg.node_flags)


def _param_value(m: SwarmModel, r: RobotState, msg: Any, t: float) -> None:
    pid = _pid(msg.param_id)
    r.params[pid] = float(msg.param_value)
    if pid in GEOMETRY_PARAMS:
        m._env_from_params(r)
    if pid in FOV_PARAMS:
        m.geo_version += 1
    for fn in list(m.ack_listeners):
        fn(r.rid, msg)


def _statustext(m: SwarmModel, r: RobotState, msg: Any, t: float) -> None:
    text = m._chunk(r.rid, msg)
    if text is not None:
        m.events.append(Event(t, f"robot {r.rid}: {text}"))


def _command_ack(m: SwarmModel, r: RobotState, msg: Any, t: float) -> None:
    for fn in list(m.ack_listeners):
        fn(r.rid, msg)


_HANDLERS = {
    "HEARTBEAT": _heartbeat,
    "LOCAL_POSITION_NED": _local_position,
    "COVCTL_STEP": _step,
    "COVCTL_AHAT": _ahat,
    "COVCTL_LINK_STATS": _link_stats,
    "COVCTL_CAM_STEP": _cam_step,
    "PARAM_VALUE": _param_value,
    "STATUSTEXT": _statustext,
    "COMMAND_ACK": _command_ack,
}
