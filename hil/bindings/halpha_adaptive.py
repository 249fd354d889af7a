"""ctypes binding of the firmware's adaptive H_alpha step
(covctl/halpha_adaptive.h): one robot's §4.5 controller on H_alpha's mixing
law, on top of the H_alpha core's binding (hil.bindings.halpha_core).

The firmware keeps Lambda and lambda as sums over steps (count units, Q40);
the thesis's (and hil.reference.halpha_adaptive's) time integrals are dt
times those.  ``state`` and ``set_state`` convert, with the dt the firmware
holds.
"""

from __future__ import annotations

import ctypes as C  # noqa: N812  (C.Structure reads like the C it mirrors)
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import numpy.typing as npt

from hil.bindings.coverage_core import LAMBDA_LEN, Neighbour, Vec
from hil.bindings.coverage_core import Config as CovConfig
from hil.bindings.firmware_lib import check_abi
from hil.bindings.halpha_core import (
    ERROR_NAMES,
    FLAG_NAMES,
    Q32,
    HAlphaConfig,
    HAlphaError,
    HAlphaOutput,
    HAlphaRobot,
    HAlphaWork,
)
from hil.bindings.halpha_core import load_library as load_halpha_library
from hil.problem.coverage_params import MAX_BASIS, MAX_NEIGHBOURS, CoverageParams
from hil.problem.qformat import FX_ONE, to_fx

Q40 = float(1 << 40)
ADAPT_ERROR = "adaptive step: dt outside (0, 1], a gain < 0, a_min <= 0 or a coefficient too large"
ADAPT_FLAGS = {**FLAG_NAMES, 1 << 4: "projected"}


class AdaptConfig(C.Structure):
    _fields_ = [
        ("k", C.c_int32),
        ("gain", C.c_int32),
        ("gamma", C.c_int32),
        ("zeta", C.c_int32),
        ("a_min", C.c_int32),
        ("dt", C.c_int32),
        ("window", C.c_uint32),
        ("dt_k", C.c_int64),
        ("c_f", C.c_int64),
        ("c_data", C.c_int64),
        ("c_cons", C.c_int64),
        ("magic", C.c_uint32),
    ]


class AdaptState(C.Structure):
    _fields_ = [
        ("a_hat", C.c_int32 * MAX_BASIS),
        ("Lambda", C.c_int64 * LAMBDA_LEN),
        ("lam", C.c_int64 * MAX_BASIS),
        ("steps", C.c_uint32),
        ("sat", C.c_uint32),
        ("magic", C.c_uint32),
    ]


class AdaptOutput(C.Structure):
    _fields_ = [
        ("step", HAlphaOutput),
        ("kappa", (C.c_int64 * 2) * MAX_BASIS),
        ("n_consensus", C.c_uint16),
        ("omega", C.c_int32),
    ]


@lru_cache(maxsize=4)
def load_library(path: str | None = None) -> C.CDLL:
    """libcovctl.so with the adaptive H_alpha signatures (struct sizes checked)."""
    lib = load_halpha_library(path)
    check_abi(lib, "covctl_struct_size",
              ((9, AdaptConfig), (10, AdaptState), (11, AdaptOutput)), "halpha adaptive ")
    lib.halpha_adapt_config_init.restype = C.c_int
    lib.halpha_adapt_config_init.argtypes = [C.POINTER(AdaptConfig)]
    lib.halpha_adapt_state_init.restype = C.c_int
    lib.halpha_adapt_state_init.argtypes = [C.POINTER(AdaptState), C.POINTER(AdaptConfig),
                                            C.POINTER(HAlphaConfig)]
    lib.halpha_adapt_step.restype = C.c_int
    lib.halpha_adapt_step.argtypes = [
        C.POINTER(AdaptConfig), C.POINTER(HAlphaConfig), C.POINTER(CovConfig),
        C.POINTER(HAlphaWork), C.POINTER(AdaptState), Vec, C.POINTER(C.c_int64),
        C.POINTER(Neighbour), C.c_uint, C.POINTER(AdaptOutput),
    ]
    return lib


def _error(name: str, rc: int) -> HAlphaError:
    return HAlphaError(f"{name}: {ADAPT_ERROR if rc == 12 else ERROR_NAMES.get(rc, f'error {rc}')}")


def lam_index(m: int, j: int, k: int) -> int:
    """cov_lam_index: the packed upper triangle, row by row (j <= k)."""
    return j * (2 * m - j + 1) // 2 + (k - j)


@dataclass
class AdaptStep:
    """One step's output in SI / thesis units."""

    kappa: npt.NDArray[np.float64]  # m x 2
    grad_est: npt.NDArray[np.float64]  # kappa^T a_hat (start of the step)
    waypoint: npt.NDArray[np.float64]
    a_hat: npt.NDArray[np.float64]  # after the step
    used: npt.NDArray[np.bool_]  # per input neighbour: within range
    n_consensus: int
    omega: float
    n_points: int
    flags: set[str]
    sat_step: int


class HAlphaAdaptiveRobot:
    """One robot's adaptive H_alpha controller in the firmware core.  The
    gains are rounded to Q16.16 as the firmware holds them (``setup_values``
    gives them back)."""

    def __init__(self, params: CoverageParams, *, alpha: float, range_m: float, k: float,
                 gain: float, gamma: float, zeta: float, a_min: float, dt: float,
                 window: int = 0, lib: C.CDLL | None = None) -> None:
        self.lib = lib or load_library()
        self.core = HAlphaRobot(params, alpha=alpha, gain=0.0, range_m=range_m, lib=self.lib)
        assert self.core.cov is not None  # the mixing law always has one
        self.cov: CovConfig = self.core.cov
        self.m = params.m
        self.cfg = AdaptConfig(k=to_fx(k), gain=to_fx(gain), gamma=to_fx(gamma),
                               zeta=to_fx(zeta), a_min=to_fx(a_min), dt=to_fx(dt), window=window)
        rc = self.lib.halpha_adapt_config_init(C.byref(self.cfg))
        if rc != 0:
            raise _error("halpha_adapt_config_init", rc)
        self.st = AdaptState()
        rc = self.lib.halpha_adapt_state_init(C.byref(self.st), C.byref(self.cfg),
                                              C.byref(self.core.cfg))
        if rc != 0:
            raise _error("halpha_adapt_state_init", rc)
        self.out = AdaptOutput()
        self._nb = (Neighbour * MAX_NEIGHBOURS)()
        self._grad = (C.c_int64 * 2)()

    @property
    def dt(self) -> float:
        return self.cfg.dt / FX_ONE

    def setup_values(self) -> dict[str, float]:
        """The gains as the firmware holds them."""
        return {name: getattr(self.cfg, name) / FX_ONE
                for name in ("k", "gain", "gamma", "zeta", "a_min", "dt")}

    def state(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64],
                             npt.NDArray[np.float64]]:
        """a_hat, Lambda (m x m) and lambda in thesis units (time integrals)."""
        m = self.m
        a = np.array(self.st.a_hat[:m], dtype=np.float64) / FX_ONE
        L = np.zeros((m, m))
        for j in range(m):
            for k in range(j, m):
                L[j, k] = L[k, j] = self.st.Lambda[lam_index(m, j, k)] / Q40 * self.dt
        lam = np.array(self.st.lam[:m], dtype=np.float64) / Q40 * self.dt
        return a, L, lam

    def set_state(self, a_hat: npt.ArrayLike, Lam: npt.ArrayLike, lam: npt.ArrayLike,
                  steps: int = 0) -> None:
        """Sets the state from thesis units, rounded to the firmware's formats
        (``state`` then returns what the firmware holds)."""
        m = self.m
        a = np.asarray(a_hat, dtype=np.float64)
        L = np.asarray(Lam, dtype=np.float64)
        lv = np.asarray(lam, dtype=np.float64)
        for j in range(m):
            self.st.a_hat[j] = to_fx(a[j])
            self.st.lam[j] = round(float(lv[j]) / self.dt * Q40)
            for k in range(j, m):
                self.st.Lambda[lam_index(m, j, k)] = round(float(L[j, k]) / self.dt * Q40)
        self.st.steps = steps

    def step(self, pos: npt.ArrayLike, grad_meas: npt.ArrayLike, nb_pos: npt.ArrayLike,
             nb_ahat: npt.ArrayLike | None = None) -> AdaptStep:
        """One step at ``pos`` with the measured gradient ``grad_meas`` and
        neighbours ``nb_pos`` (n x 2) with their a_hat (n x m; None: none
        has one)."""
        p = np.asarray(pos, dtype=np.float64)
        nbp = np.asarray(nb_pos, dtype=np.float64).reshape(-1, 2)
        n = nbp.shape[0]
        if n > MAX_NEIGHBOURS:
            raise HAlphaError(f"halpha_adapt_step: {ERROR_NAMES[10]} ({n})")
        na = None if nb_ahat is None else np.asarray(nb_ahat, dtype=np.float64).reshape(n, -1)
        for j in range(n):
            nb = self._nb[j]
            nb.pos = Vec(to_fx(nbp[j, 0]), to_fx(nbp[j, 1]))
            nb.has_ahat = 0 if na is None else 1
            if na is not None:
                for k in range(self.m):
                    nb.a_hat[k] = to_fx(na[j, k])
        g = np.asarray(grad_meas, dtype=np.float64)
        self._grad[0], self._grad[1] = (round(float(v) * Q32) for v in g[:2])
        rc = self.lib.halpha_adapt_step(
            C.byref(self.cfg), C.byref(self.core.cfg), C.byref(self.cov),
            C.byref(self.core.work), C.byref(self.st), Vec(to_fx(p[0]), to_fx(p[1])),
            self._grad, self._nb, n, C.byref(self.out))
        if rc != 0:
            raise _error("halpha_adapt_step", rc)
        o = self.out
        return AdaptStep(
            kappa=np.array([[o.kappa[j][0], o.kappa[j][1]] for j in range(self.m)],
                           dtype=np.float64) / Q32,
            grad_est=np.array(o.step.grad[:], dtype=np.float64) / Q32,
            waypoint=np.array([o.step.waypoint.x, o.step.waypoint.y], dtype=np.float64) / FX_ONE,
            a_hat=np.array(self.st.a_hat[:self.m], dtype=np.float64) / FX_ONE,
            used=np.array(o.step.used[:n], dtype=bool),
            n_consensus=int(o.n_consensus),
            omega=o.omega / FX_ONE,
            n_points=int(o.step.n_points),
            flags={name for bit, name in ADAPT_FLAGS.items() if o.step.flags & bit},
            sat_step=int(o.step.sat_step),
        )
