"""The SwarmBot node's parameters (the table in firmware/node/swarmbot.c) as a
scenario sets them: names, the values wanted, and whether a PARAM_VALUE echo
confirms one.

Q16.16 quantities travel as REAL32 (every Q16.16 value of these ranges is
exact in REAL32); counts, flags and periods as integral REAL32.  Array slots
beyond ENV_N and BAS_M are not set: the core never reads them.
"""

from __future__ import annotations

import numpy as np

from hil.problem.coverage_params import CoverageParams
from hil.problem.qformat import FX_ONE
from hil.scenarios.scenario import HilConfig

# Integral parameters (the rest are Q16.16).
INTEGRAL = frozenset({"COV_WEIGHTING", "COV_FORGET", "COV_INTEGRATION", "ENV_N", "BAS_M",
                      "NODE_PERIOD_MS", "NODE_MOTOR_MS", "NODE_POSE_TO_MS", "NODE_PHI_TO_MS",
                      "NODE_NB_TO_MS", "NODE_TELEM"})


def _q(v: float) -> float:
    """A real value as the node holds it: Q16.16 (round to nearest), as REAL32."""
    return float(np.float32(round(float(v) * FX_ONE) / FX_ONE))


def environment_params(env: np.ndarray) -> dict[str, float]:
    """ENV_X*, ENV_Y* of the vertices, then ENV_N."""
    out: dict[str, float] = {}
    for k, (x, y) in enumerate(np.asarray(env, dtype=np.float64)):
        out[f"ENV_X{k}"] = _q(x)
        out[f"ENV_Y{k}"] = _q(y)
    out["ENV_N"] = float(len(env))
    return out


def wanted(p: CoverageParams, cfg: HilConfig) -> dict[str, float]:
    """Every parameter the scenario sets, by name, as the node should echo it."""
    out: dict[str, float] = {
        "COV_GAMMA": _q(p.gamma), "COV_ZETA": _q(p.zeta), "COV_AMIN": _q(p.a_min),
        "COV_PITCH": _q(p.pitch), "COV_WEIGHTING": float(int(p.weighting)),
        "COV_FORGET": float(p.forget_shift), "COV_INTEGRATION": float(int(p.integration)),
    }
    out.update(environment_params(p.env))
    for k in range(p.m):
        out[f"BAS_X{k}"] = _q(p.mu[k, 0])
        out[f"BAS_Y{k}"] = _q(p.mu[k, 1])
        out[f"BAS_S{k}"] = _q(p.sigma[k])
    out["BAS_M"] = float(p.m)
    out.update({
        "CTL_KV": _q(cfg.ctl_kv), "CTL_KW": _q(cfg.ctl_kw), "CTL_VMAX": _q(cfg.ctl_vmax),
        "CTL_WMAX": _q(cfg.ctl_wmax), "CTL_DEADZONE": _q(cfg.ctl_deadzone),
        "CTL_BASE": _q(cfg.ctl_base), "NODE_PERIOD_MS": float(cfg.node_period_ms),
        "NODE_MOTOR_MS": float(cfg.node_motor_ms), "NODE_POSE_TO_MS": float(cfg.node_pose_to_ms),
        "NODE_PHI_TO_MS": float(cfg.node_phi_to_ms), "NODE_NB_TO_MS": float(cfg.node_nb_to_ms),
        "NODE_TELEM": float(cfg.node_telem),
    })
    return out


def confirms(name: str, want: float, echoed: float) -> bool:
    """Whether an echoed value is the one wanted (exactly, up to REAL32)."""
    if name in INTEGRAL:
        return echoed == want
    return abs(echoed - want) <= 0.5 / FX_ONE + 1e-7 * abs(want)
