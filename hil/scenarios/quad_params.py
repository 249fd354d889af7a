"""The quad-rotor node's parameters as a camera scenario sets them: the
PARAM_SETs in order (step rule, hover thrust, period, then the environment:
vertices staged, the counts commit it) and the value a PARAM_VALUE echo
should carry.  Names, kinds and the environment's capacity come from the
parameter contract (protocol/params/quad.toml, read by covwire.params): a
name missing from it fails when this module is imported, an index beyond
an indexed entry's count when the list is built.
"""

from __future__ import annotations

from covwire import params
from hil.problem.qformat import FX_ONE
from hil.scenarios.scenario_camera import CameraScenario

SPEC = params.spec("quad")
# StepRule field -> parameter, in the order they are set
RULE = dict(zip(
    ("gain", "max_step", "max_yaw_step", "z_max", "z_min", "adapt_up", "adapt_down",
     "gain_min", "gain_max"),
    SPEC.require("CAM_GAIN", "CAM_MAX_STEP", "CAM_MAX_YAW", "CAM_Z_MAX", "CAM_Z_MIN",
                 "CAM_ADAPT_UP", "CAM_ADAPT_DN", "CAM_GAIN_MIN", "CAM_GAIN_MAX"), strict=True))
FC_HOVER, NODE_PERIOD_MS, ENV_NP = SPEC.require("FC_HOVER", "NODE_PERIOD_MS", "ENV_NP")
ENV_X, ENV_Y, ENV_NV = SPEC.group("ENV_X{i}"), SPEC.group("ENV_Y{i}"), SPEC.group("ENV_NV{i}")
# what the node holds: polygons, vertices of one polygon, vertices in all
MAX_POLYS = int(SPEC[ENV_NP].max)
MAX_VERTS = int(SPEC[ENV_NV[0]].max)
MAX_TOTAL_VERTS = len(ENV_X)


def fxq(v: float) -> float:
    """v as a Q16.16 parameter holds it."""
    return round(v * FX_ONE) / FX_ONE


def wanted(sc: CameraScenario, period_ms: int) -> list[tuple[str, float]]:
    """The PARAM_SETs that configure a node for the scenario, in order
    (vertices staged, then the counts commit the environment)."""
    r = sc.rule
    out = [(name, float(getattr(r, key))) for key, name in RULE.items()]
    out += [(FC_HOVER, sc.hover), (NODE_PERIOD_MS, float(period_ms))]
    k = 0
    for p in sc.env.polygons:
        for x, y in p:
            out += [(ENV_X[k], float(x)), (ENV_Y[k], float(y))]
            k += 1
    for j, p in enumerate(sc.env.polygons):
        out.append((ENV_NV[j], float(len(p))))
    out.append((ENV_NP, float(len(sc.env.polygons))))
    return out


def echoed(name: str, v: float) -> float:
    """The value a node holding ``name`` = ``v`` reports (Q16.16 rounded;
    integers as they are)."""
    return v if SPEC.is_integral(name) else fxq(v)


def polygons(p: dict[str, float]) -> list[list[list[float]]]:
    """The environment a node reports by PARAM_VALUE."""
    polys: list[list[list[float]]] = []
    k = 0
    for j in range(int(p[ENV_NP])):
        nv = int(p[ENV_NV[j]])
        polys.append([[p[ENV_X[k + i]], p[ENV_Y[k + i]]] for i in range(nv)])
        k += nv
    return polys


def rule_values(p: dict[str, float]) -> dict[str, float]:
    """StepRule's fields from a node's PARAM_VALUEs."""
    return {key: p[name] for key, name in RULE.items()}
