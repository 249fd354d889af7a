"""ctypes binding of the firmware's H_alpha core (covctl/halpha.h): one
robot's gradient step on Chapter 3's H_alpha, or the potential field (3.16).

The environment, lattice and sensory function are the Algorithm 1 core's
(a ``cov_config_t`` from :func:`hil.bindings.coverage_core.make_config`);
the struct mirrors are checked against the library's ``covctl_struct_size``
at load time.
"""

from __future__ import annotations

import ctypes as C  # noqa: N812  (C.Structure reads like the C it mirrors)
from dataclasses import dataclass
from enum import IntEnum
from functools import lru_cache

import numpy as np
import numpy.typing as npt

from hil.bindings.coverage_core import GRID_MAX, Vec, make_config
from hil.bindings.coverage_core import Config as CovConfig
from hil.bindings.coverage_core import load_library as load_coverage_library
from hil.bindings.firmware_lib import check_abi
from hil.problem.coverage_params import MAX_BASIS, MAX_NEIGHBOURS, CoverageParams
from hil.problem.qformat import FX_ONE, to_fx

Q32 = float(1 << 32)
ALPHA_MAX = 4096.0  # HA_ALPHA_MAX
ALPHA_POS_MIN = 0.5  # HA_ALPHA_POS_MIN
RANGE_MAX = 256.0  # HA_RANGE_MAX, m
ENV_MAX = 256.0  # HA_ENV_MAX, m


class HAlphaLaw(IntEnum):
    """enum halpha_law."""

    MIXING = 0  # (3.4) with g_alpha over the lattice
    POTENTIAL = 1  # (3.16)


FLAG_NAMES = {
    1 << 0: "no_neighbours",
    1 << 1: "neighbour_coincident",
    1 << 2: "saturated",
    1 << 3: "zero_phi",
}

ERROR_NAMES = {
    1: "a required pointer is NULL",
    2: "the coverage config is not initialised",
    3: "unknown law",
    4: f"alpha must be in [-{ALPHA_MAX:g}, 0) or [{ALPHA_POS_MIN:g}, {ALPHA_MAX:g}]",
    5: "gain must be >= 0",
    6: f"range must be in (0, {RANGE_MAX:g}] m",
    7: f"environment wider or higher than {ENV_MAX:g} m",
    8: f"more than {GRID_MAX} lattice columns or rows",
    9: "config not initialised, or made with another coverage config",
    10: f"more than {MAX_NEIGHBOURS} neighbours",
    11: f"robot more than {ENV_MAX:g} m from the lattice",
}


class HAlphaConfig(C.Structure):
    _fields_ = [
        ("law", C.c_uint8),
        ("alpha", C.c_int32),
        ("gain", C.c_int32),
        ("range", C.c_int32),
        ("beta", C.c_int64),
        ("h2", C.c_int64),
        ("pitch", C.c_int32),
        ("origin", Vec),
        ("m", C.c_uint16),
        ("cols", C.c_uint16),
        ("rows", C.c_uint16),
        ("col_lo", C.c_int16 * GRID_MAX),
        ("col_hi", C.c_int16 * GRID_MAX),
        ("n_grid", C.c_uint32),
        ("magic", C.c_uint32),
    ]


class HAlphaWork(C.Structure):
    _fields_ = [
        ("gx", (C.c_int32 * GRID_MAX) * MAX_BASIS),
        ("gy", (C.c_int32 * GRID_MAX) * MAX_BASIS),
        ("phi_row", C.c_int32 * GRID_MAX),
        ("nb", Vec * MAX_NEIGHBOURS),
        ("z", C.c_int64 * MAX_NEIGHBOURS),
    ]


class HAlphaOutput(C.Structure):
    _fields_ = [
        ("grad", C.c_int64 * 2),
        ("waypoint", Vec),
        ("n_points", C.c_uint32),
        ("flags", C.c_uint32),
        ("n_used", C.c_uint16),
        ("used", C.c_uint8 * MAX_NEIGHBOURS),
        ("sat_step", C.c_uint32),
    ]


class HAlphaError(ValueError):
    """The firmware rejected an H_alpha configuration or step."""


@lru_cache(maxsize=4)
def load_library(path: str | None = None) -> C.CDLL:
    """libcovctl.so with the H_alpha signatures (struct sizes checked)."""
    lib = load_coverage_library(path)
    check_abi(lib, "covctl_struct_size",
              ((6, HAlphaConfig), (7, HAlphaWork), (8, HAlphaOutput)), "halpha ")
    lib.halpha_config_init.restype = C.c_int
    lib.halpha_config_init.argtypes = [C.POINTER(HAlphaConfig), C.POINTER(CovConfig)]
    lib.halpha_step.restype = C.c_int
    lib.halpha_step.argtypes = [
        C.POINTER(HAlphaConfig),
        C.POINTER(CovConfig),
        C.POINTER(HAlphaWork),
        Vec,
        C.POINTER(C.c_int32),
        C.POINTER(Vec),
        C.c_uint,
        C.POINTER(HAlphaOutput),
    ]
    return lib


@dataclass
class HAlphaStep:
    """One step's output in SI units."""

    grad: npt.NDArray[np.float64]  # dH/dp_i
    waypoint: npt.NDArray[np.float64]  # p_i + k u_i, m
    n_points: int
    n_used: int
    used: npt.NDArray[np.bool_]  # per input neighbour: within range and used
    flags: set[str]
    sat_step: int


class HAlphaRobot:
    """One robot's H_alpha controller in the firmware core.

    ``params`` gives Q, the lattice and the bases (the Algorithm 1 core's
    config; ``None`` for the potential law); ``alpha`` (mixing law), the gain
    ``k`` of ``waypoint = p + k u`` and the communication ``range`` (m) are
    rounded to Q16.16 as the firmware holds them.
    """

    def __init__(self, params: CoverageParams | None, *, law: HAlphaLaw = HAlphaLaw.MIXING,
                 alpha: float = -1.0, gain: float = 1.0, range_m: float = RANGE_MAX,
                 lib: C.CDLL | None = None) -> None:
        self.lib = lib or load_library()
        self.params = params
        self.cov = None if params is None else make_config(params, self.lib)
        self.cfg = HAlphaConfig()
        self.cfg.law = int(law)
        self.cfg.alpha = to_fx(alpha)
        self.cfg.gain = to_fx(gain)
        self.cfg.range = to_fx(range_m)
        rc = self.lib.halpha_config_init(C.byref(self.cfg), self._cov_ref())
        if rc != 0:
            raise HAlphaError(f"halpha_config_init: {ERROR_NAMES.get(rc, f'error {rc}')}")
        self.work = HAlphaWork()
        self.out = HAlphaOutput()
        self._nb = (Vec * MAX_NEIGHBOURS)()
        self._a = (C.c_int32 * MAX_BASIS)()

    def _cov_ref(self) -> C._Pointer[CovConfig] | None:
        return None if self.cov is None else C.pointer(self.cov)

    @property
    def alpha(self) -> float:
        """alpha as the firmware holds it (Q16.16)."""
        return self.cfg.alpha / FX_ONE

    @property
    def n_grid(self) -> int:
        """Grid centres strictly inside Q (the mixing law's lattice)."""
        return int(self.cfg.n_grid)

    def step(self, pos: npt.ArrayLike, nb_pos: npt.ArrayLike,
             a: npt.ArrayLike | None = None) -> HAlphaStep:
        """One step at ``pos`` with neighbours ``nb_pos`` (n x 2, m) and the
        parameter vector ``a`` (thesis units; the mixing law)."""
        p = np.asarray(pos, dtype=np.float64)
        nbp = np.asarray(nb_pos, dtype=np.float64).reshape(-1, 2)
        n = nbp.shape[0]
        if n > MAX_NEIGHBOURS:
            raise HAlphaError(f"halpha_step: {ERROR_NAMES[10]} ({n})")
        for j in range(n):
            self._nb[j] = Vec(to_fx(nbp[j, 0]), to_fx(nbp[j, 1]))
        a_ptr = None
        if a is not None:
            av = np.asarray(a, dtype=np.float64).reshape(-1)
            for j, v in enumerate(av[:MAX_BASIS]):
                self._a[j] = to_fx(v)
            a_ptr = self._a
        rc = self.lib.halpha_step(C.byref(self.cfg), self._cov_ref(), C.byref(self.work),
                                  Vec(to_fx(p[0]), to_fx(p[1])), a_ptr, self._nb, n,
                                  C.byref(self.out))
        if rc != 0:
            raise HAlphaError(f"halpha_step: {ERROR_NAMES.get(rc, f'error {rc}')}")
        o = self.out
        return HAlphaStep(
            grad=np.array(o.grad[:], dtype=np.float64) / Q32,
            waypoint=np.array([o.waypoint.x, o.waypoint.y], dtype=np.float64) / FX_ONE,
            n_points=int(o.n_points),
            n_used=int(o.n_used),
            used=np.array(o.used[:n], dtype=bool),
            flags={name for bit, name in FLAG_NAMES.items() if o.flags & bit},
            sat_step=int(o.sat_step),
        )
