"""ctypes binding of the herd box's recursive least squares (covctl/herd_rls.h):
Algorithm 4 (7.18)-(7.20) in fixed point for one animal, one update per GPS
sample, the regressor built on board from positions.

Positions go in as metres (rounded to Q16.16 here; pass values already on
the Q16.16 grid, ``hil.problem.qformat.quantise``, for an exact comparison
with a float reference), the parameters come out in the scaled units of
herd/identify_rls.py (its theta divided by ``column_units``).
"""

from __future__ import annotations

import ctypes as C  # noqa: N812  (C.Structure reads like the C it mirrors)
import re
from functools import lru_cache

import numpy as np
import numpy.typing as npt

from hil.bindings.firmware_lib import REPO, check_abi, open_library
from hil.problem.qformat import FX_ONE, to_fx, to_fx_array

HEADER = REPO / "firmware" / "include" / "covctl" / "herd_rls.h"


def _define(name: str) -> int:
    m = re.search(rf"#define {name} (\d+)", HEADER.read_text())
    if m is None:
        raise RuntimeError(f"{name} not in {HEADER}")
    return int(m.group(1))


MAX_AGENTS = _define("HERD_MAX_AGENTS")
MAX_BASIS = _define("HERD_MAX_BASIS")
MAX_PARAMS = 1 + 2 * (MAX_AGENTS - 1) + 2 * MAX_BASIS
P_PACKED = MAX_PARAMS * (MAX_PARAMS + 1) // 2
Q_PHI = _define("HERD_Q_PHI")
Q_THETA = _define("HERD_Q_THETA")
Q_P = _define("HERD_Q_P")
Q_LAMBDA = _define("HERD_Q_LAMBDA")

ERRORS = {
    1: "a required pointer is NULL",
    2: "n_nb or n_basis beyond the build limits",
    3: "lambda outside [0.5, 1]",
    4: "delta, dt, sigma or a centre out of range",
    5: "config or state not initialised",
    6: "an input position outside +-8192 m",
    7: "a neighbour within 1/8 m",
    8: "a regressor entry or y of 16 or more",
}


class Pos(C.Structure):
    _fields_ = [("e", C.c_int32), ("n", C.c_int32)]


class Config(C.Structure):
    _fields_ = [
        ("center", Pos * MAX_BASIS),
        ("sigma", C.c_int32 * MAX_BASIS),
        ("lam", C.c_int32),
        ("delta", C.c_int32),
        ("dt", C.c_int32),
        ("n_nb", C.c_uint8),
        ("n_basis", C.c_uint8),
        ("n_params", C.c_uint8),
        ("inv2s2", C.c_int64 * MAX_BASIS),
        ("inv_lambda", C.c_int64),
        ("magic", C.c_uint32),
    ]


class State(C.Structure):
    _fields_ = [
        ("theta", C.c_int64 * MAX_PARAMS),
        ("P", C.c_int64 * P_PACKED),
        ("phi", (C.c_int64 * MAX_PARAMS) * 2),
        ("m", C.c_int64 * MAX_PARAMS),
        ("k", C.c_int64 * MAX_PARAMS),
        ("updates", C.c_uint32),
        ("rejected", C.c_uint32),
        ("sat", C.c_uint32),
        ("magic", C.c_uint32),
    ]


class Output(C.Structure):
    _fields_ = [
        ("y", C.c_int64 * 2),
        ("innov", C.c_int64 * 2),
        ("sat_step", C.c_uint32),
    ]


class HerdRlsError(ValueError):
    """The firmware refused a configuration or an update (code in .code)."""

    def __init__(self, code: int, where: str) -> None:
        super().__init__(f"{where}: {ERRORS.get(code, str(code))}")
        self.code = code


@lru_cache(maxsize=1)
def load_library() -> C.CDLL:
    lib = open_library()
    check_abi(lib, "herd_rls_struct_size", ((0, Config), (1, State), (2, Output), (3, Pos)),
              "herd_rls ")
    lib.herd_rls_config_init.restype = C.c_int
    lib.herd_rls_config_init.argtypes = [C.POINTER(Config)]
    lib.herd_rls_state_init.restype = C.c_int
    lib.herd_rls_state_init.argtypes = [C.POINTER(State), C.POINTER(Config)]
    lib.herd_rls_update.restype = C.c_int
    lib.herd_rls_update.argtypes = [C.POINTER(Config), C.POINTER(State), C.POINTER(Pos),
                                    C.POINTER(Pos), C.POINTER(Output)]
    return lib


def lambda_q(lam: float) -> int:
    """The forgetting factor as the firmware holds it (Q30)."""
    return round(lam * (1 << Q_LAMBDA))


class HerdRls:
    """One animal's on-board estimator."""

    def __init__(self, centers: npt.ArrayLike, sigma: npt.ArrayLike, n_nb: int, lam: float = 1.0,
                 delta: float = 1e4, dt: float = 1.0, lam_raw: int | None = None) -> None:
        self.lib = load_library()
        c = np.asarray(centers, dtype=float).reshape(-1, 2)
        s = np.asarray(sigma, dtype=float).reshape(-1)
        if c.shape[0] > MAX_BASIS:
            raise HerdRlsError(2, "HerdRls")
        cfg = Config()
        for j, (ce, cn) in enumerate(to_fx_array(c)):
            cfg.center[j] = Pos(int(ce), int(cn))
        for j, sj in enumerate(to_fx_array(s)):
            cfg.sigma[j] = int(sj)
        cfg.lam = lambda_q(lam) if lam_raw is None else lam_raw
        cfg.delta = to_fx(delta)
        cfg.dt = to_fx(dt)
        cfg.n_nb = n_nb
        cfg.n_basis = c.shape[0]
        rc = self.lib.herd_rls_config_init(C.byref(cfg))
        if rc:
            raise HerdRlsError(rc, "herd_rls_config_init")
        self.cfg = cfg
        self.state = State()
        rc = self.lib.herd_rls_state_init(C.byref(self.state), C.byref(cfg))
        if rc:
            raise HerdRlsError(rc, "herd_rls_state_init")
        self.out = Output()
        self._self = (Pos * 3)()
        self._nb = (Pos * max(1, n_nb))()

    @property
    def n_params(self) -> int:
        return int(self.cfg.n_params)

    def update(self, own: npt.ArrayLike, neighbours: npt.ArrayLike) -> Output:
        """own: (3, 2) positions at tau, tau+1, tau+2; neighbours (k, 2) at tau."""
        o = to_fx_array(np.asarray(own, dtype=float).reshape(3, 2))
        nb = to_fx_array(np.asarray(neighbours, dtype=float).reshape(-1, 2))
        for j in range(3):
            self._self[j] = Pos(int(o[j, 0]), int(o[j, 1]))
        for j in range(nb.shape[0]):
            self._nb[j] = Pos(int(nb[j, 0]), int(nb[j, 1]))
        rc = self.lib.herd_rls_update(C.byref(self.cfg), C.byref(self.state), self._self,
                                      self._nb, C.byref(self.out))
        if rc:
            raise HerdRlsError(rc, "herd_rls_update")
        return self.out

    @property
    def theta(self) -> npt.NDArray[np.float64]:
        """Parameters in scaled units."""
        raw = np.ctypeslib.as_array(self.state.theta)[: self.n_params]
        return raw.astype(np.float64) / float(1 << Q_THETA)

    @property
    def P(self) -> npt.NDArray[np.float64]:  # noqa: N802  (the thesis's name)
        p = self.n_params
        packed = np.ctypeslib.as_array(self.state.P).astype(np.float64) / float(1 << Q_P)
        out = np.zeros((p, p))
        k = 0
        for i in range(p):
            out[i, i:] = packed[k:k + p - i]
            k += p - i
        return out + np.triu(out, 1).T

    def rows(self) -> npt.NDArray[np.float64]:
        """The last update's regressor rows (2, p)."""
        phi = np.ctypeslib.as_array(self.state.phi)[:, : self.n_params]
        return phi.astype(np.float64) / float(1 << Q_PHI)

    @property
    def counts(self) -> dict[str, int]:
        s = self.state
        return {"updates": int(s.updates), "rejected": int(s.rejected), "sat": int(s.sat)}


__all__ = ["FX_ONE", "HerdRls", "HerdRlsError", "lambda_q"]
