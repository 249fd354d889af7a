"""ctypes binding of the firmware's Algorithm 2 core (covctl/camera.h).

The host build (``make firmware``) produces ``build/host/libcovctl.so``; this
module mirrors the camera structs, checks their sizes against the library's
own ``camera_struct_size`` (covctl/abi_camera.h) at load time, and wraps one
robot's state.

The problem is described with the float reference's objects
(:mod:`hil.reference.camera`). :func:`quantise_problem` returns the same
problem as the firmware sees it (every number rounded to its fixed-point
format, the camera in prior units), so that the reference can be run on
exactly the firmware's inputs.
"""

from __future__ import annotations

import ctypes as C  # noqa: N812  (C.Structure reads like the C it mirrors)
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import numpy.typing as npt

from hil.bindings.firmware_lib import check_abi, open_library
from hil.problem.qformat import FX_ONE, to_fx
from hil.reference.camera import (
    Camera,
    CircularFov,
    Discretisation,
    Environment,
    GainState,
    Importance,
    RectangularFov,
    StepRule,
)

MAX_POLYS = 4
MAX_POLY_VERTS = 16
MAX_ENV_VERTS = MAX_POLYS * MAX_POLY_VERTS
MAX_NEIGHBOURS = 32
MAX_BASIS = 8
LINE_RANGES = MAX_POLYS * (MAX_POLY_VERTS // 2 + 2 * MAX_POLY_VERTS)
LINE_BREAKS = 2 * (LINE_RANGES + MAX_NEIGHBOURS) + 2
Q32 = float(1 << 32)


FLAG_NAMES = {
    1 << 0: "no_neighbours",
    1 << 1: "neighbour_ignored",
    1 << 2: "z_clamped",
    1 << 3: "neighbour_z_clamped",
    1 << 4: "outside_q",
    1 << 5: "step_limited",
    1 << 6: "yaw_limited",
    1 << 7: "z_limited",
    1 << 8: "gain_up",
    1 << 9: "gain_down",
    1 << 10: "empty_lattice",
    1 << 11: "saturated",
}

ERROR_NAMES = {
    1: "a required pointer is NULL",
    2: "unknown field-of-view type",
    3: f"environment must have 1..{MAX_POLYS} polygons",
    4: f"each polygon needs 3..{MAX_POLY_VERTS} vertices",
    5: "a vertex is beyond +/-16384 m",
    6: "a polygon is not simple (self-intersecting, repeated vertex or zero area)",
    7: "need a/w > 0 and b >= 0",
    8: "half-angles must be in (0, 80 deg]",
    9: "need b < z_min < z_max",
    10: "a~ (z - b)^2 leaves [2^-16, 2^20] on [z_min, z_max]",
    11: "phi: negative constant or weight, centre out of range, phi == 0, "
    "too many Gaussians or peaks above 4096",
    12: "a sigma is outside [0.002, 1000] m",
    13: "dq and pitch must be positive and give few enough points and squares",
    14: "step rule: bad gain, step limits, adaptation factors or gain bounds",
    15: "environment plus fields of view too large for the camera frame",
    16: f"more than {MAX_NEIGHBOURS} neighbours",
    17: "config or state not initialised",
}


class Vec(C.Structure):
    _fields_ = [("x", C.c_int32), ("y", C.c_int32)]


class Gauss(C.Structure):
    _fields_ = [
        ("inv2s2", C.c_int64),
        ("cut2", C.c_int64),
        ("cut_lin", C.c_int64),
        ("peak", C.c_int64),
        ("inv_sigma", C.c_int64),
    ]


class Config(C.Structure):
    _fields_ = [
        ("fov", C.c_uint8),
        ("n_polys", C.c_uint8),
        ("n_verts", C.c_uint8 * MAX_POLYS),
        ("verts", (Vec * MAX_POLY_VERTS) * MAX_POLYS),
        ("a_w", C.c_int32),
        ("b", C.c_int32),
        ("theta", C.c_int32 * 2),
        ("phi_c0", C.c_int32),
        ("n_basis", C.c_uint8),
        ("mu", Vec * MAX_BASIS),
        ("sigma", C.c_int32 * MAX_BASIS),
        ("weight", C.c_int32 * MAX_BASIS),
        ("dq", C.c_int32),
        ("pitch", C.c_int32),
        ("gain", C.c_int32),
        ("max_step", C.c_int32),
        ("max_yaw_step", C.c_int32),
        ("z_min", C.c_int32),
        ("z_max", C.c_int32),
        ("adapt_up", C.c_int32),
        ("adapt_down", C.c_int32),
        ("gain_min", C.c_int32),
        ("gain_max", C.c_int32),
        ("frame_shift", C.c_uint8),
        ("phi_constant", C.c_uint8),
        ("adaptive", C.c_uint8),
        ("tan_q32", C.c_int64 * 2),
        ("ext_tan_q32", C.c_int64),
        ("bb_lo", Vec),
        ("bb_hi", Vec),
        ("gauss", Gauss * MAX_BASIS),
        ("magic", C.c_uint32),
    ]


class State(C.Structure):
    _fields_ = [
        ("gain", C.c_int32),
        ("has_last", C.c_uint8),
        ("last_grad", C.c_int64 * 4),
        ("steps", C.c_uint32),
        ("sat", C.c_uint32),
        ("magic", C.c_uint32),
    ]


class Pose(C.Structure):
    _fields_ = [("c", Vec), ("z", C.c_int32), ("psi", C.c_int32)]


class NbFrame(C.Structure):
    _fields_ = [
        ("dx", C.c_int64),
        ("dy", C.c_int64),
        ("r2", C.c_int64),
        ("r", C.c_int64),
        ("h1", C.c_int64),
        ("h2", C.c_int64),
        ("cs", C.c_int32),
        ("sn", C.c_int32),
        ("inv_f", C.c_int64),
    ]


class Work(C.Structure):
    _fields_ = [
        ("ex", C.c_int64 * MAX_ENV_VERTS),
        ("ey", C.c_int64 * MAX_ENV_VERTS),
        ("mx", C.c_int64 * MAX_BASIS),
        ("my", C.c_int64 * MAX_BASIS),
        ("nb", NbFrame * MAX_NEIGHBOURS),
        ("n_nb", C.c_uint16),
        ("cr_lo", C.c_int64 * MAX_POLY_VERTS),
        ("cr_hi", C.c_int64 * MAX_POLY_VERTS),
        ("q_lo", C.c_int32 * LINE_RANGES),
        ("q_hi", C.c_int32 * LINE_RANGES),
        ("n_lo", C.c_int32 * MAX_NEIGHBOURS),
        ("n_hi", C.c_int32 * MAX_NEIGHBOURS),
        ("n_idx", C.c_uint8 * MAX_NEIGHBOURS),
        ("brk", C.c_int32 * LINE_BREAKS),
    ]


class Output(C.Structure):
    _fields_ = [
        ("grad", C.c_int64 * 4),
        ("boundary", C.c_int64 * 4),
        ("area", C.c_int64),
        ("waypoint", Pose),
        ("gain_used", C.c_int32),
        ("step_len", C.c_int32),
        ("n_boundary", C.c_uint32),
        ("n_boundary_in", C.c_uint32),
        ("n_cells", C.c_uint32),
        ("n_cells_in", C.c_uint32),
        ("n_used", C.c_uint16),
        ("flags", C.c_uint32),
        ("sat_step", C.c_uint32),
    ]


class CoreError(ValueError):
    """The firmware rejected a configuration or a step."""


ABI_STRUCTS: tuple[tuple[int, type[C.Structure]], ...] = (
    (1, Config),
    (2, State),
    (3, Pose),
    (4, Work),
    (5, Output),
    (6, NbFrame),
)


@lru_cache(maxsize=4)
def load_library(path: str | None = None) -> C.CDLL:
    """Load libcovctl.so (``COVCTL_LIB`` overrides the path) and check the ABI."""
    lib = open_library(path)
    check_abi(lib, "camera_struct_size", ABI_STRUCTS)
    lib.cam_config_init.restype = C.c_int
    lib.cam_config_init.argtypes = [C.POINTER(Config)]
    lib.cam_state_init.restype = C.c_int
    lib.cam_state_init.argtypes = [C.POINTER(State), C.POINTER(Config)]
    work, pose, out = C.POINTER(Work), C.POINTER(Pose), C.POINTER(Output)
    lib.cam_gradient.restype = C.c_int
    lib.cam_gradient.argtypes = [C.POINTER(Config), work, pose, pose, C.c_uint, out]
    lib.cam_step.restype = C.c_int
    lib.cam_step.argtypes = [C.POINTER(Config), C.POINTER(State), work, pose, pose, C.c_uint, out]
    lib.cam_phi.restype = C.c_int32
    lib.cam_phi.argtypes = [C.POINTER(Config), Vec, C.POINTER(C.c_uint32)]
    return lib


# ---------------------------------------------------------------- the problem


def _q(x: float) -> float:
    """``x`` as the firmware holds it in Q16.16."""
    return to_fx(x) / FX_ONE


@dataclass(frozen=True)
class CameraProblem:
    """An Algorithm 2 set-up in the reference's objects, in prior units.

    Built by :func:`quantise_problem`: every number is exactly the value the
    firmware's Q16.16 configuration holds, so the reference run on it sees
    the firmware's inputs.
    """

    env: Environment
    camera: Camera
    phi: Importance
    disc: Discretisation
    rule: StepRule

    @property
    def state_dim(self) -> int:
        return self.camera.state_dim


def quantise_problem(
    env: Environment,
    camera: Camera,
    phi: Importance,
    disc: Discretisation,
    rule: StepRule,
) -> CameraProblem:
    """The problem as the firmware sees it (see :class:`CameraProblem`).

    ``camera`` may be in SI or prior units; the result is in prior units
    (``a -> a / w``, ``w = 1``). The grid pitch is rounded down to an even
    number of Q16.16 LSB as the firmware does.
    """
    cam = camera.scaled()
    fov: CircularFov | RectangularFov
    if isinstance(cam.fov, CircularFov):
        fov = CircularFov(_q(cam.fov.theta))
    else:
        fov = RectangularFov(_q(cam.fov.theta1), _q(cam.fov.theta2))
    qcam = Camera(a=_q(cam.a), b=_q(cam.b), w=1.0, fov=fov)
    polys = [[[_q(x), _q(y)] for x, y in p] for p in env.polygons]
    centers = tuple((_q(x), _q(y)) for x, y in phi.centers)
    qphi = Importance(
        constant=_q(phi.constant),
        centers=centers,
        sigma=tuple(_q(s) for s in phi.sigma),
        weights=tuple(_q(w) for w in phi.weights),
    )
    pitch = (to_fx(disc.pitch) & ~1) / FX_ONE
    qdisc = Discretisation(dq=_q(disc.dq), pitch=pitch)
    qrule = StepRule(
        gain=_q(rule.gain),
        max_step=_q(rule.max_step),
        max_yaw_step=_q(rule.max_yaw_step),
        z_min=_q(rule.z_min),
        z_max=_q(rule.z_max),
        adapt_up=_q(rule.adapt_up),
        adapt_down=_q(rule.adapt_down),
        gain_min=_q(rule.gain_min),
        gain_max=_q(rule.gain_max),
    )
    return CameraProblem(Environment(polys), qcam, qphi, qdisc, qrule)


def make_config(problem: CameraProblem, lib: C.CDLL | None = None) -> Config:
    """A validated firmware config; raises CoreError naming the problem."""
    lib = lib or load_library()
    polys = problem.env.polygons
    if not 1 <= len(polys) <= MAX_POLYS:
        raise CoreError(ERROR_NAMES[3])
    if len(problem.phi.centers) > MAX_BASIS:
        raise CoreError(ERROR_NAMES[11])
    cfg = Config()
    cam = problem.camera
    cfg.fov = 0 if isinstance(cam.fov, CircularFov) else 1
    cfg.n_polys = len(polys)
    for p, verts in enumerate(polys):
        if not 3 <= len(verts) <= MAX_POLY_VERTS:
            raise CoreError(ERROR_NAMES[4])
        cfg.n_verts[p] = len(verts)
        for k, (x, y) in enumerate(verts):
            cfg.verts[p][k] = Vec(to_fx(x), to_fx(y))
    cfg.a_w = to_fx(cam.a / cam.w)
    cfg.b = to_fx(cam.b)
    if isinstance(cam.fov, CircularFov):
        cfg.theta[0] = to_fx(cam.fov.theta)
    else:
        cfg.theta[0] = to_fx(cam.fov.theta1)
        cfg.theta[1] = to_fx(cam.fov.theta2)
    phi = problem.phi
    cfg.phi_c0 = to_fx(phi.constant)
    cfg.n_basis = len(phi.centers)
    for j, ((mx, my), s, w) in enumerate(zip(phi.centers, phi.sigma, phi.weights, strict=True)):
        cfg.mu[j] = Vec(to_fx(mx), to_fx(my))
        cfg.sigma[j] = to_fx(s)
        cfg.weight[j] = to_fx(w)
    cfg.dq = to_fx(problem.disc.dq)
    cfg.pitch = to_fx(problem.disc.pitch)
    r = problem.rule
    for name in (
        "gain",
        "max_step",
        "max_yaw_step",
        "z_min",
        "z_max",
        "adapt_up",
        "adapt_down",
        "gain_min",
        "gain_max",
    ):
        setattr(cfg, name, to_fx(getattr(r, name)))
    return init_config(cfg, lib)


def init_config(cfg: Config, lib: C.CDLL | None = None) -> Config:
    """``cfg`` validated by cam_config_init; raises CoreError naming the problem."""
    rc = (lib or load_library()).cam_config_init(C.byref(cfg))
    if rc != 0:
        raise CoreError(f"cam_config_init: {ERROR_NAMES.get(rc, f'error {rc}')}")
    return cfg


# ---------------------------------------------------------------- one robot


@dataclass
class CameraStep:
    """What one firmware step returned, as floats (prior units, metres, rad)."""

    grad: npt.NDArray[np.float64]
    boundary: npt.NDArray[np.float64]
    area: float
    waypoint: npt.NDArray[np.float64]
    gain_used: float
    step_len: float
    n_boundary: int
    n_boundary_in: int
    n_cells: int
    n_cells_in: int
    n_used: int
    flags: set[str]
    sat_step: int


def flag_names(flags: int) -> set[str]:
    return {name for bit, name in FLAG_NAMES.items() if flags & bit}


def flag_bit(name: str) -> int:
    """The CAM_FLAG_* bit called ``name`` (see FLAG_NAMES)."""
    return next(bit for bit, n in FLAG_NAMES.items() if n == name)


def _pose(state: npt.ArrayLike) -> Pose:
    s = np.asarray(state, dtype=np.float64).reshape(-1)
    psi = float(s[3]) if s.size > 3 else 0.0
    return Pose(Vec(to_fx(s[0]), to_fx(s[1])), to_fx(s[2]), to_fx(psi))


class CameraRobot:
    """One robot's Algorithm 2 state in the firmware core."""

    def __init__(self, problem: CameraProblem, lib: C.CDLL | None = None,
                 config: Config | None = None) -> None:
        """``config``: the firmware configuration to run, if not the one
        :func:`make_config` builds from ``problem`` (validated either way)."""
        self.lib = lib or load_library()
        self.problem = problem
        self.dim = problem.state_dim
        if config is None:
            self.cfg = make_config(problem, self.lib)
        else:
            self.cfg = init_config(config, self.lib)
        self.state = State()
        self.work = Work()
        self.out = Output()
        rc = self.lib.cam_state_init(C.byref(self.state), C.byref(self.cfg))
        if rc != 0:
            raise CoreError(f"cam_state_init: {ERROR_NAMES.get(rc, rc)}")
        self._nb = (Pose * MAX_NEIGHBOURS)()

    # -- the reference's GainState, both ways
    @property
    def memory(self) -> GainState:
        last = None
        if self.state.has_last:
            last = np.array(self.state.last_grad[: self.dim], dtype=np.float64) / Q32
        return GainState(gain=self.state.gain / FX_ONE, last_grad=last)

    @memory.setter
    def memory(self, mem: GainState) -> None:
        self.state.gain = to_fx(mem.gain)
        if mem.last_grad is None:
            self.state.has_last = 0
            for k in range(4):
                self.state.last_grad[k] = 0
            return
        g = np.asarray(mem.last_grad, dtype=np.float64).reshape(-1)
        self.state.has_last = 1
        for k in range(4):
            self.state.last_grad[k] = round(float(g[k]) * Q32) if k < g.size else 0

    @property
    def saturations(self) -> int:
        return int(self.state.sat)

    def _fill(self, others: npt.ArrayLike) -> int:
        oth = np.asarray(others, dtype=np.float64).reshape(-1, self.dim)
        if oth.shape[0] > MAX_NEIGHBOURS:
            raise CoreError(ERROR_NAMES[16])
        for j, p in enumerate(oth):
            self._nb[j] = _pose(p)
        return int(oth.shape[0])

    def _result(self) -> CameraStep:
        o = self.out
        d = self.dim
        wp = o.waypoint
        way = np.array([wp.c.x, wp.c.y, wp.z, wp.psi][:d], dtype=np.float64) / FX_ONE
        return CameraStep(
            grad=np.array(o.grad[:d], dtype=np.float64) / Q32,
            boundary=np.array(o.boundary[:d], dtype=np.float64) / Q32,
            area=o.area / Q32,
            waypoint=way,
            gain_used=o.gain_used / FX_ONE,
            step_len=o.step_len / FX_ONE,
            n_boundary=int(o.n_boundary),
            n_boundary_in=int(o.n_boundary_in),
            n_cells=int(o.n_cells),
            n_cells_in=int(o.n_cells_in),
            n_used=int(o.n_used),
            flags=flag_names(o.flags),
            sat_step=int(o.sat_step),
        )

    def gradient(self, own: npt.ArrayLike, others: npt.ArrayLike) -> CameraStep:
        """``dH~/dp_i`` for the pose ``own`` (no step, the state unchanged)."""
        n = self._fill(others)
        pose = _pose(own)
        rc = self.lib.cam_gradient(
            C.byref(self.cfg), C.byref(self.work), C.byref(pose), self._nb, n,
            C.byref(self.out),
        )
        if rc != 0:
            raise CoreError(f"cam_gradient: {ERROR_NAMES.get(rc, rc)}")
        return self._result()

    def step(self, own: npt.ArrayLike, others: npt.ArrayLike) -> CameraStep:
        """One Algorithm 2 update: the gradient, the gain adaptation and the
        waypoint (``others``: the other robots' states, ``(M, d)``)."""
        n = self._fill(others)
        pose = _pose(own)
        rc = self.lib.cam_step(
            C.byref(self.cfg), C.byref(self.state), C.byref(self.work), C.byref(pose),
            self._nb, n, C.byref(self.out),
        )
        if rc != 0:
            raise CoreError(f"cam_step: {ERROR_NAMES.get(rc, rc)}")
        return self._result()

    def phi(self, x: float, y: float) -> float:
        """phi at a point, as the firmware evaluates it."""
        sat = C.c_uint32(0)
        return int(self.lib.cam_phi(C.byref(self.cfg), Vec(to_fx(x), to_fx(y)), C.byref(sat))) / (
            FX_ONE
        )


def quantise_state(state: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """A state vector as the firmware sees it (Q16.16 per component)."""
    s = np.asarray(state, dtype=np.float64)
    return np.round(s * FX_ONE) / FX_ONE


def wrap_angle(psi: float) -> float:
    """psi in [-pi, pi] (the reference's remainder)."""
    return math.remainder(psi, 2.0 * math.pi)


# ---------------------------------------------------------------- closed loop


@dataclass(frozen=True)
class CoreRun:
    """A closed-loop run of the firmware core; index ``t`` is the state
    before update ``t`` (as :class:`hil.reference.camera_sim.SimulationResult`).

    Attributes:
        states: ``(T + 1, N, d)`` robot states (failed robots frozen).
        alive: ``(T + 1, N)``.
        cost: ``(T + 1,)`` H~ of eq. (6.6) over the live robots, prior units
            (:func:`hil.reference.camera.cost_exact` on the problem's camera).
        flags: ``(T + 1, N)`` the step flags (CAM_FLAG_* bits) of the update
            that produced index ``t`` (0 at ``t = 0`` and for failed robots);
            :func:`flag_bit` names them.
        saturations: total saturation events the robots' cores counted.
    """

    states: npt.NDArray[np.float64]
    alive: npt.NDArray[np.bool_]
    cost: npt.NDArray[np.float64]
    flags: npt.NDArray[np.uint32]
    saturations: int


def simulate_core(
    problem: CameraProblem,
    initial: npt.ArrayLike,
    steps: int,
    *,
    removals: dict[int, list[int]] | None = None,
    velocity_noise_std: float = 0.0,
    dt: float = 1.0,
    comm_range: float | None = None,
    seed: int = 0,
    cost_n_arc: int = 256,
    lib: C.CDLL | None = None,
) -> CoreRun:
    """Algorithm 2 in closed loop with every robot running the firmware core.

    The same model as :func:`hil.reference.camera_sim.simulate`: synchronous
    1 Hz updates from one snapshot, each robot reaching its waypoint before
    the next update (the PID time-scale separation of §6.4), optional white
    velocity noise and distance-dependent link failures drawn from
    ``numpy.random.default_rng(seed)`` in the same order, robot removals
    just before the given indices.  The cores see the states rounded to
    Q16.16, as from Vicon.
    """
    from hil.reference.camera import cost_exact  # local: keeps the import surface small

    st = np.asarray(initial, dtype=np.float64).reshape(-1, problem.state_dim).copy()
    n = st.shape[0]
    robots = [CameraRobot(problem, lib) for _ in range(n)]
    rng = np.random.default_rng(seed)
    rem = {} if removals is None else removals
    alive = np.ones(n, dtype=np.bool_)
    rule = problem.rule
    env, cam, phi = problem.env, problem.camera, problem.phi
    hist_s = [st.copy()]
    hist_a = [alive.copy()]
    hist_c = [cost_exact(st[alive], env, cam, phi, cost_n_arc)]
    hist_f = [np.zeros(n, dtype=np.uint32)]
    sd = velocity_noise_std * math.sqrt(dt)
    for t in range(1, steps + 1):
        nxt = st.copy()
        fl = np.zeros(n, dtype=np.uint32)
        live = [int(i) for i in np.flatnonzero(alive)]
        for i in live:
            others = [j for j in live if j != i]
            if comm_range is not None and others:
                d = np.linalg.norm(st[others, :3] - st[i, :3], axis=1)
                heard = rng.random(len(others)) < np.clip(1.0 - d / comm_range, 0.0, 1.0)
                others = [j for j, h in zip(others, heard, strict=True) if h]
            nxt[i] = robots[i].step(st[i], st[others]).waypoint
            fl[i] = robots[i].out.flags
            if sd > 0.0:
                nxt[i, :3] += rng.normal(0.0, sd, 3)
                nxt[i, 2] = float(np.clip(nxt[i, 2], rule.z_min, rule.z_max))
        st = nxt
        for j in rem.get(t, []):
            alive[j] = False
        hist_s.append(st.copy())
        hist_a.append(alive.copy())
        hist_c.append(cost_exact(st[alive], env, cam, phi, cost_n_arc))
        hist_f.append(fl)
    return CoreRun(
        states=np.stack(hist_s),
        alive=np.stack(hist_a),
        cost=np.asarray(hist_c),
        flags=np.stack(hist_f),
        saturations=sum(r.saturations for r in robots),
    )
