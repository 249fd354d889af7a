"""The SwarmBot node's parameters as a scenario sets them: names, the values
wanted, and whether a PARAM_VALUE echo confirms one.  Names and kinds come
from the parameter contract (protocol/params/swarmbot.toml, read by
covwire.params): a name missing from it fails when this module is imported.

Q16.16 quantities travel as REAL32 (every Q16.16 value of these ranges is
exact in REAL32); counts, flags and periods as integral REAL32.  Array slots
beyond ENV_N and BAS_M are not set: the core never reads them.
"""

from __future__ import annotations

import numpy as np

from covwire import params
from hil.problem.coverage_params import CoverageParams, Mode
from hil.problem.qformat import FX_ONE
from hil.scenarios.scenario import HilConfig

SPEC = params.spec("swarmbot")
# Integral parameters (the rest are Q16.16).
INTEGRAL = SPEC.integral
ENV_X, ENV_Y = SPEC.group("ENV_X{i}"), SPEC.group("ENV_Y{i}")
BAS_X, BAS_Y, BAS_S = SPEC.group("BAS_X{i}"), SPEC.group("BAS_Y{i}"), SPEC.group("BAS_S{i}")
# CoverageParams field -> parameter, in the order they are set
COVERAGE = dict(zip(("gamma", "zeta", "a_min", "pitch"),
                    SPEC.require("COV_GAMMA", "COV_ZETA", "COV_AMIN", "COV_PITCH"), strict=True))
# HilConfig field -> controller / node parameter, in the order they are set
CONFIG = dict(zip(
    ("ctl_kv", "ctl_kw", "ctl_vmax", "ctl_wmax", "ctl_deadzone", "ctl_base", "node_period_ms",
     "node_motor_ms", "node_pose_to_ms", "node_phi_to_ms", "node_nb_to_ms", "node_telem"),
    SPEC.require("CTL_KV", "CTL_KW", "CTL_VMAX", "CTL_WMAX", "CTL_DEADZONE", "CTL_BASE",
                 "NODE_PERIOD_MS", "NODE_MOTOR_MS", "NODE_POSE_TO_MS", "NODE_PHI_TO_MS",
                 "NODE_NB_TO_MS", "NODE_TELEM"), strict=True))
NODE_PERIOD_MS = CONFIG["node_period_ms"]
COV_WEIGHTING, COV_FORGET, COV_INTEGRATION, COV_LAW, COV_DATA_WEIGHT, ENV_N, BAS_M = SPEC.require(
    "COV_WEIGHTING", "COV_FORGET", "COV_INTEGRATION", "COV_LAW", "COV_DATA_WEIGHT", "ENV_N",
    "BAS_M")


def _q(v: float) -> float:
    """A real value as the node holds it: Q16.16 (round to nearest), as REAL32."""
    return float(np.float32(round(float(v) * FX_ONE) / FX_ONE))


def environment_params(env: np.ndarray) -> dict[str, float]:
    """ENV_X*, ENV_Y* of the vertices, then ENV_N."""
    out: dict[str, float] = {}
    for k, (x, y) in enumerate(np.asarray(env, dtype=np.float64)):
        out[ENV_X[k]] = _q(x)
        out[ENV_Y[k]] = _q(y)
    out[ENV_N] = float(len(env))
    return out


def _value(name: str, v: float) -> float:
    return float(int(v)) if name in INTEGRAL else _q(v)


def wanted(p: CoverageParams, cfg: HilConfig) -> dict[str, float]:
    """Every parameter the scenario sets, by name, as the node should echo it
    (a discrete Algorithm 1 scenario: the node has no continuous mode)."""
    if p.mode != Mode.DISCRETE:
        raise ValueError(f"controller mode {p.mode.name.lower()}: the SwarmBot node runs the "
                         "discrete Algorithm 1 only")
    out = {name: _q(getattr(p, key)) for key, name in COVERAGE.items()}
    out[COV_WEIGHTING] = float(int(p.weighting))
    out[COV_FORGET] = float(p.forget_shift)
    out[COV_INTEGRATION] = float(int(p.integration))
    out[COV_LAW] = float(int(p.law))
    out[COV_DATA_WEIGHT] = float(int(p.data_weight))
    out.update(environment_params(p.env))
    for k in range(p.m):
        out[BAS_X[k]] = _q(p.mu[k, 0])
        out[BAS_Y[k]] = _q(p.mu[k, 1])
        out[BAS_S[k]] = _q(p.sigma[k])
    out[BAS_M] = float(p.m)
    out.update({name: _value(name, getattr(cfg, key)) for key, name in CONFIG.items()})
    return out


def confirms(name: str, want: float, echoed: float) -> bool:
    """Whether an echoed value is the one wanted (exactly, up to REAL32)."""
    if name in INTEGRAL:
        return echoed == want
    return abs(echoed - want) <= 0.5 / FX_ONE + 1e-7 * abs(want)
