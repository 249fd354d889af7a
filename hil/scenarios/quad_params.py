"""The quad-rotor node's parameters as a camera scenario sets them: the
PARAM_SETs in order (step rule, field of view: half-angles, then the shape;
hover thrust, period, then the environment: vertices staged, the counts
commit it) and the value a PARAM_VALUE echo
should carry.  Names, kinds and the environment's capacity come from the
parameter contract (protocol/params/quad.toml, read by covwire.params): a
name missing from it fails when this module is imported, an index beyond
an indexed entry's count when the list is built.
"""

from __future__ import annotations

from covwire import params
from hil.problem.qformat import FX_ONE
from hil.reference.camera_model import CircularFov, RectangularFov
from hil.scenarios.scenario_camera import FOV_CIRCLE, FOV_RECT, CameraScenario

SPEC = params.spec("quad")
# StepRule field -> parameter, in the order they are set
RULE = dict(zip(
    ("gain", "max_step", "max_yaw_step", "z_max", "z_min", "adapt_up", "adapt_down",
     "gain_min", "gain_max"),
    SPEC.require("CAM_GAIN", "CAM_MAX_STEP", "CAM_MAX_YAW", "CAM_Z_MAX", "CAM_Z_MIN",
                 "CAM_ADAPT_UP", "CAM_ADAPT_DN", "CAM_GAIN_MIN", "CAM_GAIN_MAX"), strict=True))
FC_HOVER, NODE_PERIOD_MS, ENV_NP = SPEC.require("FC_HOVER", "NODE_PERIOD_MS", "ENV_NP")
CAM_FOV, CAM_THETA1, CAM_THETA2 = SPEC.require("CAM_FOV", "CAM_THETA1", "CAM_THETA2")
# CAM_FOV's values (enum cam_fov of covctl/camera.h)
FOV_CODE = {FOV_CIRCLE: 0, FOV_RECT: 1}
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
    # the half-angles first: every setting is applied with the others in
    # force, and the shape's last change then meets its own angles (a circle
    # leaves CAM_THETA2, which it does not use, as the node has it)
    out += list(zip((CAM_THETA1, CAM_THETA2), sc.half_angles, strict=False))
    out.append((CAM_FOV, float(FOV_CODE[sc.fov_kind])))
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


def fov_of(p: dict[str, float]) -> CircularFov | RectangularFov:
    """The field of view a node reports by PARAM_VALUE (CAM_FOV and its
    half-angles, as the node holds them)."""
    if int(p[CAM_FOV]) == FOV_CODE[FOV_RECT]:
        return RectangularFov(p[CAM_THETA1], p[CAM_THETA2])
    return CircularFov(p[CAM_THETA1])


def rule_values(p: dict[str, float]) -> dict[str, float]:
    """StepRule's fields from a node's PARAM_VALUEs."""
    return {key: p[name] for key, name in RULE.items()}
