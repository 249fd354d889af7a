"""ctypes binding of the firmware's Algorithm 1 core (covctl/coverage.h).

The host build (``make firmware``) produces ``build/host/libcovctl.so``; this
module mirrors its structs, checks their sizes against the library's own
``covctl_struct_size`` at load time, and wraps one robot's state.
"""

from __future__ import annotations

import ctypes as C  # noqa: N812  (C.Structure reads like the C it mirrors)
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import numpy.typing as npt

from hil.bindings.firmware_lib import check_abi, open_library
from hil.problem.coverage_params import (
    MAX_BASIS,
    MAX_ENV_VERTS,
    MAX_NEIGHBOURS,
    CoverageParams,
)
from hil.problem.qformat import FX_ONE, to_fx

GEO_MAX_VERTS = 56
GRID_MAX = 256
LINE_SEEDS = 18
LAMBDA_LEN = MAX_BASIS * (MAX_BASIS + 1) // 2


FLAG_NAMES = {
    1 << 0: "no_neighbours",
    1 << 1: "neighbour_coincident",
    1 << 2: "neighbour_outside",
    1 << 3: "outside_env",
    1 << 4: "empty_cell",
    1 << 5: "zero_mass",
    1 << 6: "grid_coarsened",
    1 << 7: "normalised",
    1 << 8: "saturated",
    1 << 9: "poly_overflow",
}

ERROR_NAMES = {
    1: "a required pointer is NULL",
    2: "environment must have 3..16 vertices",
    3: "environment is not convex (or has zero area)",
    4: "an environment vertex is beyond +/-8192 m",
    5: "number of basis functions must be 1..16",
    6: "a sigma is outside [0.002, 1000] m",
    7: "pitch must be > 0 and no larger than the environment",
    8: "gamma must be in [0, 1] and zeta >= 0",
    9: "a_min must be > 0",
    10: "forget_shift must be 1..20",
    11: "unknown weighting",
    12: "more than 32 neighbours",
    13: "state not initialised for this config",
    14: "unknown integration rule",
    15: "robot position more than 4096 m from the environment",
    16: "unknown learning law (or not compiled in)",
    17: "unknown data weighting",
    18: "unknown mode (or the continuous mode not compiled in)",
    19: "continuous mode: dt must be in (0, 1] s",
    20: "continuous mode: k_gain must be in (0, 256] 1/s",
    21: "cell_grid must be 0 or 2..16 (or a cell grid not compiled in)",
    22: "continuous mode or cell grid: environment wider than 256 m, or gamma dt^2, "
        "dt k_gain or dt zeta beyond the step's fixed-point range",
}


class Vec(C.Structure):
    _fields_ = [("x", C.c_int32), ("y", C.c_int32)]


class Poly(C.Structure):
    _fields_ = [
        ("n", C.c_uint16),
        ("v", Vec * GEO_MAX_VERTS),
        ("label", C.c_int16 * GEO_MAX_VERTS),
    ]


class Basis(C.Structure):
    _fields_ = [
        ("mu", Vec),
        ("sigma", C.c_int32),
        ("inv2s2", C.c_int64),
        ("cut2", C.c_int64),
        ("c", C.c_int64),
        ("c2", C.c_int64),
        ("lim", C.c_int32),
        ("line_h", C.c_int32),
        ("line_c", C.c_int32),
    ]


class LineSeeds(C.Structure):
    _fields_ = [
        ("n_lat", C.c_int32),
        ("kc", C.c_int32),
        ("k_lo", C.c_int32),
        ("k_hi", C.c_int32),
        ("up0", C.c_int32),
        ("down0", C.c_int32),
        ("n_up", C.c_uint8),
        ("n_down", C.c_uint8),
        ("g", C.c_int32 * LINE_SEEDS),
        ("r", C.c_int32 * LINE_SEEDS),
    ]


class Config(C.Structure):
    _fields_ = [
        ("n_env", C.c_uint16),
        ("env", Vec * MAX_ENV_VERTS),
        ("m", C.c_uint16),
        ("mu", Vec * MAX_BASIS),
        ("sigma", C.c_int32 * MAX_BASIS),
        ("gamma", C.c_int32),
        ("zeta", C.c_int32),
        ("a_min", C.c_int32),
        ("pitch", C.c_int32),
        ("weighting", C.c_uint8),
        ("forget_shift", C.c_uint8),
        ("integration", C.c_uint8),
        ("law", C.c_uint8),
        ("data_weight", C.c_uint8),
        ("mode", C.c_uint8),
        ("cell_grid", C.c_uint8),
        ("dt", C.c_int32),
        ("k_gain", C.c_int32),
        ("q", Poly),
        ("basis", Basis * MAX_BASIS),
        ("origin", Vec),
        ("sum_order", C.c_uint8 * MAX_BASIS),
        ("new_x", C.c_uint8 * MAX_BASIS),
        ("seeds", (LineSeeds * 2) * MAX_BASIS),
        # continuous mode (the host library is built with COV_WITH_CONTINUOUS)
        ("dt_k", C.c_int64),
        ("dt_zeta", C.c_int64),
        ("gamma_dt2", C.c_int64),
        ("exp_kdt", C.c_int32),
        ("magic", C.c_uint32),
    ]


class State(C.Structure):
    _fields_ = [
        ("a_hat", C.c_int32 * MAX_BASIS),
        ("Lambda", C.c_int64 * LAMBDA_LEN),
        ("lambda_", C.c_int64 * MAX_BASIS),
        ("steps", C.c_uint32),
        ("sat", C.c_uint32),
        ("prev_pos", Vec),
        ("magic", C.c_uint32),
    ]


class Neighbour(C.Structure):
    _fields_ = [
        ("pos", Vec),
        ("has_ahat", C.c_uint8),
        ("a_hat", C.c_int32 * MAX_BASIS),
    ]


class Work(C.Structure):
    _fields_ = [
        ("cell", Poly),
        ("local", Poly),
        ("shift", C.c_uint32),
        ("col_lo", C.c_int32 * GRID_MAX),
        ("col_hi", C.c_int32 * GRID_MAX),
        ("frac_lo", C.c_int32 * GRID_MAX),
        ("frac_hi", C.c_int32 * GRID_MAX),
        ("frac_y", C.c_int32 * GRID_MAX),
        ("pre", C.c_int64 * (GRID_MAX + 1)),
        ("prex", C.c_int64 * (GRID_MAX + 1)),
        ("gx", C.c_int32 * GRID_MAX),
        ("gy", C.c_int32 * GRID_MAX),
        ("rs", C.c_int32 * GRID_MAX),
        ("rsx", C.c_int32 * GRID_MAX),
        ("tmp", Poly),
    ]


class Output(C.Structure):
    _fields_ = [
        ("waypoint", Vec),
        ("centroid", Vec),
        ("mass", C.c_int64),
        ("cell_area", C.c_int64),
        ("grid_squares", C.c_uint32),
        ("pitch_used", C.c_int32),
        ("flags", C.c_uint32),
        ("n_voronoi", C.c_uint16),
        ("voronoi", C.c_uint8 * MAX_NEIGHBOURS),
        ("weight", C.c_int32 * MAX_NEIGHBOURS),
        ("edge_len", C.c_int32 * MAX_NEIGHBOURS),
        ("nu", C.c_int32),
        ("sat_step", C.c_uint32),
    ]


class CoreError(ValueError):
    """The firmware rejected a configuration or a step."""


@lru_cache(maxsize=4)
def load_library(path: str | None = None) -> C.CDLL:
    """Load libcovctl.so (``COVCTL_LIB`` overrides the path) and check the ABI."""
    lib = open_library(path)
    check_abi(lib, "covctl_struct_size",
              ((1, Config), (2, State), (3, Neighbour), (4, Work), (5, Output)))
    lib.cov_config_init.restype = C.c_int
    lib.cov_config_init.argtypes = [C.POINTER(Config)]
    lib.cov_state_init.restype = C.c_int
    lib.cov_state_init.argtypes = [C.POINTER(State), C.POINTER(Config)]
    lib.cov_step.restype = C.c_int
    lib.cov_step.argtypes = [
        C.POINTER(Config),
        C.POINTER(State),
        C.POINTER(Work),
        Vec,
        C.c_int32,
        C.POINTER(Neighbour),
        C.c_uint,
        C.POINTER(Output),
    ]
    lib.cov_cell.restype = C.c_int
    lib.cov_cell.argtypes = [
        C.POINTER(Config),
        C.POINTER(Work),
        Vec,
        C.POINTER(C.c_int32),
        C.POINTER(Neighbour),
        C.c_uint,
        C.POINTER(Output),
        C.POINTER(C.c_uint32),
    ]
    lib.cov_phi_hat.restype = C.c_int32
    lib.cov_phi_hat.argtypes = [C.POINTER(Config), C.POINTER(C.c_int32), Vec, C.POINTER(C.c_uint32)]
    return lib


def make_config(params: CoverageParams, lib: C.CDLL | None = None) -> Config:
    """A validated firmware config for ``params``; raises CoreError naming the
    problem when the firmware rejects it."""
    lib = lib or load_library()
    env = np.asarray(params.env, dtype=np.float64)
    if not 3 <= env.shape[0] <= MAX_ENV_VERTS:
        raise CoreError(f"environment must have 3..{MAX_ENV_VERTS} vertices, got {env.shape[0]}")
    if not 1 <= params.m <= MAX_BASIS:
        raise CoreError(f"number of basis functions must be 1..{MAX_BASIS}, got {params.m}")
    cfg = Config()
    cfg.n_env = env.shape[0]
    for k, (x, y) in enumerate(env):
        cfg.env[k] = Vec(to_fx(x), to_fx(y))
    cfg.m = params.m
    for j in range(params.m):
        cfg.mu[j] = Vec(to_fx(params.mu[j, 0]), to_fx(params.mu[j, 1]))
        cfg.sigma[j] = to_fx(params.sigma[j])
    cfg.gamma = to_fx(params.gamma)
    cfg.zeta = to_fx(params.zeta)
    cfg.a_min = to_fx(params.a_min)
    cfg.pitch = to_fx(params.pitch)
    cfg.weighting = int(params.weighting)
    cfg.forget_shift = params.forget_shift
    cfg.integration = int(params.integration)
    cfg.law = int(params.law)
    cfg.data_weight = int(params.data_weight)
    cfg.mode = int(params.mode)
    if not 0 <= params.cell_grid <= 255:
        raise CoreError(f"cov_config_init: {ERROR_NAMES[21]}")
    cfg.cell_grid = params.cell_grid
    cfg.dt = to_fx(params.dt)
    cfg.k_gain = to_fx(params.k_gain)
    rc = lib.cov_config_init(C.byref(cfg))
    if rc != 0:
        raise CoreError(f"cov_config_init: {ERROR_NAMES.get(rc, f'error {rc}')}")
    return cfg


@dataclass
class CoreStep:
    """What one firmware step returned, in SI units."""

    waypoint: npt.NDArray[np.float64]
    centroid: npt.NDArray[np.float64]
    mass: float
    cell_area: float
    grid_squares: int
    pitch_used: float
    flags: set[str]
    voronoi: npt.NDArray[np.bool_]
    weight: npt.NDArray[np.float64]
    edge_len: npt.NDArray[np.float64]
    nu: float
    sat_step: int
    cell: npt.NDArray[np.float64]
    a_hat: npt.NDArray[np.float64]


def flag_names(flags: int) -> set[str]:
    return {name for bit, name in FLAG_NAMES.items() if flags & bit}


class CoverageRobot:
    """One robot's Algorithm 1 state in the firmware core."""

    def __init__(self, params: CoverageParams, lib: C.CDLL | None = None) -> None:
        self.lib = lib or load_library()
        self.params = params
        self.cfg = make_config(params, self.lib)
        self.state = State()
        self.work = Work()
        self.out = Output()
        rc = self.lib.cov_state_init(C.byref(self.state), C.byref(self.cfg))
        if rc != 0:
            raise CoreError(f"cov_state_init: {ERROR_NAMES.get(rc, rc)}")
        self._nb = (Neighbour * MAX_NEIGHBOURS)()

    @property
    def a_hat(self) -> npt.NDArray[np.float64]:
        return np.array(self.state.a_hat[: self.params.m], dtype=np.float64) / FX_ONE

    @property
    def a_hat_fx(self) -> list[int]:
        return list(self.state.a_hat[: self.params.m])

    @property
    def saturations(self) -> int:
        return int(self.state.sat)

    @property
    def prev_pos(self) -> npt.NDArray[np.float64]:
        """The position of the last step (the speed weighting's p_prev), m."""
        v = self.state.prev_pos
        return np.array([v.x, v.y], dtype=np.float64) / FX_ONE

    def learning_state(self) -> tuple[
        npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64], int
    ]:
        """(a_hat, Lambda, lambda, steps) in the thesis's units: the firmware keeps
        Lambda and lambda for the normalised shapes g_j = K_j / c_j, so
        Lambda = C Lambda_g C and lambda = C lambda_g with C = diag(c_j)."""
        m = self.params.m
        c = 1.0 / (2.0 * np.pi * np.asarray(self.params.sigma, dtype=np.float64) ** 2)
        lam_g = np.zeros((m, m))
        idx = 0
        for j in range(m):
            for k in range(j, m):
                lam_g[j, k] = lam_g[k, j] = self.state.Lambda[idx] / 2.0**30
                idx += 1
        lam_vec = np.array(self.state.lambda_[:m], dtype=np.float64) / 2.0**24  # Q24
        Lam = c[:, None] * lam_g * c[None, :]
        return self.a_hat, Lam, c * lam_vec, int(self.state.steps)

    def _fill_neighbours(
        self,
        nb_pos: npt.ArrayLike,
        nb_ahat_fx: Sequence[Sequence[int] | None] | None,
    ) -> int:
        pos = np.asarray(nb_pos, dtype=np.float64).reshape(-1, 2)
        n = pos.shape[0]
        if n > MAX_NEIGHBOURS:
            raise CoreError(f"more than {MAX_NEIGHBOURS} neighbours ({n})")
        for j in range(n):
            nb = self._nb[j]
            nb.pos = Vec(to_fx(pos[j, 0]), to_fx(pos[j, 1]))
            ah = None if nb_ahat_fx is None else nb_ahat_fx[j]
            nb.has_ahat = 0 if ah is None else 1
            if ah is not None:
                for k in range(self.params.m):
                    nb.a_hat[k] = int(ah[k])
        return n

    def _result(self) -> CoreStep:
        o = self.out
        cell = self.work.cell
        verts = np.array([[cell.v[k].x, cell.v[k].y] for k in range(cell.n)], dtype=np.float64)
        return CoreStep(
            waypoint=np.array([o.waypoint.x, o.waypoint.y], dtype=np.float64) / FX_ONE,
            centroid=np.array([o.centroid.x, o.centroid.y], dtype=np.float64) / FX_ONE,
            mass=o.mass / 2.0**32,
            cell_area=o.cell_area / 2.0**32,
            grid_squares=int(o.grid_squares),
            pitch_used=o.pitch_used / FX_ONE,
            flags=flag_names(o.flags),
            voronoi=np.array(o.voronoi[:], dtype=bool),
            weight=np.array(o.weight[:], dtype=np.float64) / FX_ONE,
            edge_len=np.array(o.edge_len[:], dtype=np.float64) / FX_ONE,
            nu=o.nu / FX_ONE,
            sat_step=int(o.sat_step),
            cell=verts.reshape(-1, 2) / FX_ONE,
            a_hat=self.a_hat,
        )

    def step(
        self,
        pos: npt.ArrayLike,
        phi: float,
        nb_pos: npt.ArrayLike,
        nb_ahat_fx: Sequence[Sequence[int] | None] | None = None,
    ) -> CoreStep:
        """One Algorithm 1 step.  ``nb_ahat_fx`` holds each neighbour's a-hat as
        the Q16.16 integers it broadcast (``None`` for a neighbour whose a-hat
        did not arrive)."""
        p = np.asarray(pos, dtype=np.float64)
        n = self._fill_neighbours(nb_pos, nb_ahat_fx)
        rc = self.lib.cov_step(
            C.byref(self.cfg),
            C.byref(self.state),
            C.byref(self.work),
            Vec(to_fx(p[0]), to_fx(p[1])),
            to_fx(phi),
            self._nb,
            n,
            C.byref(self.out),
        )
        if rc != 0:
            raise CoreError(f"cov_step: {ERROR_NAMES.get(rc, rc)}")
        return self._result()

    def cell(self, pos: npt.ArrayLike, nb_pos: npt.ArrayLike) -> CoreStep:
        """The cell, mass and centroid for the current a-hat, without learning."""
        p = np.asarray(pos, dtype=np.float64)
        n = self._fill_neighbours(nb_pos, None)
        sat = C.c_uint32(0)
        rc = self.lib.cov_cell(
            C.byref(self.cfg),
            C.byref(self.work),
            Vec(to_fx(p[0]), to_fx(p[1])),
            self.state.a_hat,
            self._nb,
            n,
            C.byref(self.out),
            C.byref(sat),
        )
        if rc != 0:
            raise CoreError(f"cov_cell: {ERROR_NAMES.get(rc, rc)}")
        return self._result()
