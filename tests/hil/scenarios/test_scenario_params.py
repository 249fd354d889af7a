"""What the harness sets on the nodes against the parameter contract
(protocol/params/<robot>.toml): for every shipped scenario, every parameter
the HIL sends by PARAM_SET is one of the robot type's parameters, with a
value the node takes (inside the spec's range as stored, an integer for an
integer parameter), and the harness reads each echo with the spec's kind."""

from __future__ import annotations

import tomllib
from dataclasses import replace

import pytest

from covwire import params
from hil.problem.coverage_params import Mode
from hil.problem.qformat import FX_ONE
from hil.reference.camera_model import Environment
from hil.scenarios import node_params, quad_params
from hil.scenarios import scenario as scen
from hil.scenarios import scenario_camera as scam
from hil.scenarios.scenario import SCENARIO_DIR


def _algorithm(path_stem: str) -> str:
    with (SCENARIO_DIR / f"{path_stem}.toml").open("rb") as f:
        return str(tomllib.load(f).get("algorithm"))


SCENARIOS = sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))
COVERAGE = [s for s in SCENARIOS if _algorithm(s) == "coverage"]
CAMERA = [s for s in SCENARIOS if _algorithm(s) == "camera"]
HALPHA = [s for s in SCENARIOS if _algorithm(s) == "halpha"]  # Chapter 3: no node parameters
# the SwarmBot node runs the discrete Algorithm 1: the continuous-time Sec. 4.8
# scenarios (controller.mode = "continuous") run on the core only (make demo)
SWARMBOT = [s for s in COVERAGE if scen.load_coverage(s).params.mode == Mode.DISCRETE]


def test_every_scenario_is_of_one_algorithm() -> None:
    assert COVERAGE and CAMERA and HALPHA
    assert sorted(COVERAGE + CAMERA + HALPHA) == SCENARIOS


def _check(spec: params.ParamSpec, sent: list[tuple[str, float]]) -> None:
    names = [n for n, _ in sent]
    assert len(set(names)) == len(names), "a parameter set twice"
    for name, value in sent:
        assert name in spec, f"{spec.robot}: {name} is not in the spec"
        p = spec[name]
        assert spec.in_range(name, value), (
            f"{spec.robot}: {name} = {value} outside [{p.min}, {p.max}] (or not an integer)")
        spec.check_value(name, value)


def test_the_node_scenarios_are_the_discrete_ones() -> None:
    assert set(COVERAGE) - set(SWARMBOT) == {"ch4-basic", "ch4-consensus"}


@pytest.mark.parametrize("name", SWARMBOT)
def test_swarmbot_scenario_parameters_are_in_the_spec(name: str) -> None:
    sc = scen.load_coverage(name)
    want = node_params.wanted(sc.params.quantised(), sc.hil)
    spec = params.spec("swarmbot")
    _check(spec, list(want.items()))
    for n, v in want.items():  # as the node echoes them: Q16.16 or integral
        raw = v * FX_ONE if not spec.is_integral(n) else v
        assert raw == int(raw), n
    # the arrays as far as the scenario uses them, and nothing beyond
    assert want["ENV_N"] == len(sc.params.env) and want["BAS_M"] == sc.params.m
    assert f"ENV_X{len(sc.params.env)}" not in want and f"BAS_S{sc.params.m}" not in want


@pytest.mark.parametrize("name", CAMERA)
def test_quad_scenario_parameters_are_in_the_spec(name: str) -> None:
    sc = scam.load(name)
    sent = quad_params.wanted(sc, sc.period_ms)
    _check(params.spec("quad"), sent)
    assert sent[-1] == ("ENV_NP", float(len(sc.env.polygons)))  # the count commits


def test_integral_set_is_the_specs() -> None:
    spec = params.spec("swarmbot")
    ints = {p.name for p in spec.params if p.kind == "int"}
    assert ints == node_params.INTEGRAL
    assert node_params.confirms("NODE_TELEM", 1.0, 1.0)
    assert not node_params.confirms("NODE_TELEM", 1.0, 1.0 + 1e-6)
    assert node_params.confirms("COV_GAMMA", 0.5, 0.5 + 0.4 / FX_ONE)


def test_quad_echo_kinds_are_the_specs() -> None:
    assert quad_params.echoed("NODE_PERIOD_MS", 1000.0) == 1000.0
    assert quad_params.echoed("ENV_NV0", 4.0) == 4.0
    assert quad_params.echoed("CAM_GAIN", 0.1) == round(0.1 * FX_ONE) / FX_ONE
    qd = params.spec("quad")
    held = (quad_params.MAX_POLYS, quad_params.MAX_VERTS, quad_params.MAX_TOTAL_VERTS)
    assert held == (qd["ENV_NP"].max, qd["ENV_NV0"].max, len(qd.group("ENV_X{i}")))


def test_an_index_beyond_the_spec_fails_before_the_wire() -> None:
    sc = scam.load("quad3-failures")
    two = Environment([sc.env.polygons[0], [[3.0, 3.0], [4.0, 3.0], [4.0, 4.0]]])
    with pytest.raises(params.UnknownParameterError, match="'ENV_NV1' is not a quad node"):
        quad_params.wanted(replace(sc, env=two), sc.period_ms)
