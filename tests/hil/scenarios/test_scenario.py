"""Scenario files: the shipped ones load; bad ones stop with file, field, expectation."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from hil.problem.coverage_params import DataWeight, Integration, Law, Mode, Weighting
from hil.scenarios import scenario
from hil.scenarios.scenario import SCENARIO_DIR, ScenarioError

COVERAGE = ["swarmbot-sim16", "swarmbot-light16", "sim20-consensus", "sim20-basic", "ch4-consensus",
            "ch4-basic"]
LAMP = {"x": 0.3, "y": 0.6, "height": 0.5, "intensity": 40.0}


@pytest.mark.parametrize("name", COVERAGE)
def test_shipped_scenarios_load(name: str) -> None:
    sc = scenario.load_coverage(name)
    assert sc.name == name
    start = sc.start_positions()
    assert start.shape == (sc.n_robots, 2)
    # deterministic: the same seed gives the same start
    assert (sc.start_positions() == start).all()
    assert not (sc.start_positions(sc.seed + 1) == start).all()


def test_sim16_matches_the_thesis_setup() -> None:
    sc = scenario.load_coverage("swarmbot-sim16")
    p = sc.params
    assert sc.n_robots == 16
    assert p.env.max() == pytest.approx(2.44)
    assert p.m == 9 and set(p.sigma) == {0.37}
    assert sc.a_true is not None
    big = p.mu[sc.a_true == 200.0]
    # upper-left and lower-right Gaussians carry a = 200
    assert sorted(map(tuple, big.round(3))) == [(0.407, 2.033), (2.033, 0.407)]
    assert p.a_min == 1.0


def test_sim20_matches_the_thesis_setup() -> None:
    for name in ("sim20-consensus", "sim20-basic"):
        sc = scenario.load_coverage(name)
        assert sc.n_robots == 20 and sc.params.a_min == 0.1
        assert sc.a_true is not None
        big = sc.params.mu[sc.a_true == 100.0]
        assert sorted(map(tuple, big.round(3))) == [(0.167, 0.167), (0.833, 0.833)]
    assert scenario.load_coverage("sim20-basic").params.zeta == 0.0
    assert scenario.load_coverage("sim20-consensus").params.zeta > 0.0


def _write(tmp_path: Path, change: dict[str, object], drop: tuple[str, str] | None = None,
           base: str = "swarmbot-sim16") -> Path:
    """``base``'s scenario file with ``change`` applied and ``drop`` removed."""
    data = tomllib.loads((SCENARIO_DIR / f"{base}.toml").read_text())
    for key, value in change.items():
        sec, _, field = key.partition(".")
        if field:
            data[sec][field] = value
        else:
            data[sec] = value
    if drop is not None:
        del data[drop[0]][drop[1]]
    path = tmp_path / "bad.toml"
    lines = []
    top = {k: v for k, v in data.items() if not isinstance(v, dict)}
    for k, v in top.items():
        lines.append(f"{k} = {_toml(v)}")
    for sec, body in data.items():
        if isinstance(body, dict):
            lines.append(f"[{sec}]")
            lines.extend(f"{k} = {_toml(v)}" for k, v in body.items())
    path.write_text("\n".join(lines) + "\n")
    return path


def _toml(v: object) -> str:
    if isinstance(v, str):
        return '"' + v.replace('"', '\\"') + '"'
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, list):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml(x)}" for k, x in v.items()) + "}"
    return repr(v)


@pytest.mark.parametrize(
    ("change", "drop", "field", "expected"),
    [
        ({"controller.gamma_typo": 0.1}, None, "controller.gamma_typo", "unknown key"),
        ({"colour": "red"}, None, "colour", "unknown key"),
        ({}, ("controller", "gamma"), "controller.gamma", "missing"),
        ({}, ("robots", "count"), "robots.count", "missing"),
        ({"environment.polygon": [[0, 0], [2, 0], [1, 0.5], [2, 2], [0, 2]]}, None,
         "environment.polygon", "convex"),
        ({"basis.sigma": 0.0}, None, "basis.sigma[0]", "> 0"),
        ({"basis.sigma": -0.37}, None, "basis.sigma[0]", "> 0"),
        ({"robots.positions": [[3.0, 1.0]] * 16}, None, "robots.positions[0]", "inside"),
        ({"controller.pitch": 0.0}, None, "controller.pitch", "> 0"),
        ({"controller.weighting": "cosine"}, None, "controller.weighting", "binary"),
        ({"controller.law": "kalman"}, None, "controller.law", "'least_squares'"),
        ({"controller.law": 2}, None, "controller.law", "'lms'"),
        ({"controller.data_weight": "sigmoid"}, None, "controller.data_weight", "'window'"),
        ({"controller.integration": "simpson"}, None, "controller.integration", "'centres'"),
        ({"sensory.a": [1.0, 2.0]}, None, "sensory.a", "9 positive numbers"),
        ({"steps": "many"}, None, "steps", "integer"),
        ({"sensory.lights": [LAMP]}, None, "sensory.lights", "not both"),
        ({"sensory": {"lights": []}}, None, "sensory.lights", "non-empty list"),
        ({"sensory": {"lights": [{**LAMP, "x": 3.0}]}}, None, "sensory.lights[0]",
         "above a point of the environment"),
        ({"sensory": {"lights": [{**LAMP, "height": 0.0}]}}, None, "sensory.lights[0].height",
         "> 0"),
        ({"sensory": {"lights": [{**LAMP, "intensity": -1.0}]}}, None,
         "sensory.lights[0].intensity", "> 0"),
        ({"sensory": {"lights": [{**LAMP, "power": 1.0}]}}, None, "sensory.lights[0].power",
         "unknown key"),
        ({"sensory": {"lights": [{"x": 0.3, "y": 0.6, "height": 0.5}]}}, None,
         "sensory.lights[0].intensity", "missing"),
        ({"hil.node_period_ms": 30}, None, "hil.node_period_ms", "a multiple of hil.tick_ms"),
        ({"dynamics.dt": 0.01}, None, "hil.node_period_ms (default: dynamics.dt)",
         "a multiple of hil.tick_ms = 20 ms"),
        ({"hil.ctl_vmax": 2.0}, None, "hil.ctl_vmax", "<= 1.0"),
        ({"hil.light_noise": -1.0}, None, "hil.light_noise", ">= 0"),
        ({"controller.gamma": 2.0}, None, "controller.gamma", "[0, 1] for the discrete step"),
        ({"controller.mode": "hybrid"}, None, "controller.mode", "'continuous'"),
        ({"controller.mode": "continuous"}, None, "dynamics.model", "'exact' with"),
        ({"dynamics.model": "exact"}, None, "dynamics.model", "'exact' with"),
        ({"dynamics.model": "unicycle"}, None, "dynamics.model", "'integrator' or 'exact'"),
        ({"controller.k_gain": 3.0}, None, "controller.k_gain", "only with"),
        ({"controller.cell_grid": 7}, None, "controller.cell_grid", "only with"),
    ],
)
def test_bad_scenario_names_file_field_and_expectation(
    tmp_path: Path, change: dict[str, object], drop: tuple[str, str] | None, field: str,
    expected: str,
) -> None:
    path = _write(tmp_path, change, drop)
    with pytest.raises(ScenarioError) as e:
        scenario.load_coverage(path)
    msg = str(e.value)
    assert str(path) in msg
    assert f"'{field}'" in msg
    assert expected in msg


def test_law_and_data_weight_default_and_select(tmp_path: Path) -> None:
    for name in COVERAGE:
        p = scenario.load_coverage(name).params
        assert p.law == Law.LMS and p.data_weight == DataWeight.UNIFORM_FORGET
    path = _write(tmp_path, {"controller.law": "least_squares", "controller.data_weight": "window"})
    p = scenario.load_coverage(path).params
    assert p.law == Law.LEAST_SQUARES and p.data_weight == DataWeight.WINDOW
    for text, law in (("lms", Law.LMS), ("gradient", Law.GRADIENT), ("instant", Law.INSTANT)):
        p = scenario.load_coverage(_write(tmp_path, {"controller.law": text})).params
        assert p.law == law
    p = scenario.load_coverage(_write(tmp_path, {"controller.data_weight": "exponential"})).params
    assert p.data_weight == DataWeight.EXPONENTIAL
    p = scenario.load_coverage(_write(tmp_path, {"controller.data_weight": "speed"})).params
    assert p.data_weight == DataWeight.SPEED


def test_integration_default_and_select(tmp_path: Path) -> None:
    for name in COVERAGE:
        assert scenario.load_coverage(name).params.integration == Integration.STRIPS
    p = scenario.load_coverage(_write(tmp_path, {"controller.integration": "centres"})).params
    assert p.integration == Integration.CENTRES


def test_unknown_scenario_lists_the_known_ones() -> None:
    with pytest.raises(ScenarioError, match="swarmbot-sim16"):
        scenario.load_coverage("no-such-scenario")


def test_light16_follows_the_thesis_setup() -> None:
    """Sec. 5.3.2: the Sec. 5.3.1 arena and basis; phi is two lamps at the
    lower-left corner, no basis weights; the nodes step at 2 Hz."""
    sc = scenario.load_coverage("swarmbot-light16")
    assert sc.a_true is None and len(sc.lights) == 2
    assert sc.n_robots == 16 and sc.params.m == 9 and set(sc.params.sigma) == {0.37}
    assert all(lt.x < 1.22 and lt.y < 1.22 for lt in sc.lights)  # the lower-left quarter
    assert sc.hil.node_period_ms == 500 and sc.hil.light_noise > 0


def test_light_field_falls_off_with_the_inverse_square() -> None:
    from hil.sensors.sensor_light import light_field

    lamp = scenario.Light(x=1.0, y=1.0, height=0.5, intensity=40.0)
    assert light_field([lamp], [1.0, 1.0])[0] == pytest.approx(40.0 / 0.25)
    d = np.array([0.0, 0.5, 1.0, 2.0])
    q = np.column_stack([1.0 + d, np.full(4, 1.0)])
    assert light_field([lamp], q) == pytest.approx(40.0 / (d**2 + 0.25))
    two = light_field([lamp, lamp], q)
    assert two == pytest.approx(2 * light_field([lamp], q))


def test_sim20_hil_tables() -> None:
    for name in ("sim20-consensus", "sim20-basic"):
        h = scenario.load_coverage(name).hil
        assert h.node_period_ms == 100 and h.ctl_deadzone == 0.01 and h.ctl_vmax == 0.1


def test_hil_overrides_validated_like_the_table() -> None:
    sc = scenario.load_coverage("swarmbot-sim16")
    out = scenario.with_hil_overrides(sc, ["radio_loss=0.05", "camera_latency_ms=40",
                                           "ir_range=1.0"])
    assert out.hil.radio_loss == 0.05 and out.hil.camera_latency_ms == 40
    assert out.hil.ir_range == 1.0
    assert out.hil.camera_noise == sc.hil.camera_noise  # the rest kept
    assert scenario.with_hil_overrides(sc, []) is sc
    for item, field, expected in [
        ("radio_loss=1.5", "hil.radio_loss", "<= 1.0"),
        ("ir_range=inf", "hil.ir_range", "a finite number"),
        ("camera_latency_ms=2.5", "hil.camera_latency_ms", "an integer"),
        ("faults=[]", "faults", "unknown name"),
        ("tick_ms=30", "hil.node_period_ms", "a multiple of hil.tick_ms = 30"),
    ]:
        with pytest.raises(ScenarioError) as e:
            scenario.with_hil_overrides(sc, [item])
        msg = str(e.value)
        assert msg.startswith("--inject: ") and f"'{field}'" in msg and expected in msg, msg


@pytest.mark.parametrize(
    ("change", "drop", "field", "expected"),
    [
        ({}, ("dynamics", "dt"), "dynamics.dt", "missing"),
        ({"dynamics.k_p": 0.5}, None, "dynamics.k_p", "absent with dynamics.model = 'exact'"),
        ({"controller.k_gain": 0.0}, None, "controller.k_gain", "> 0"),
        ({"controller.cell_grid": 1}, None, "controller.cell_grid", "2..16"),
        ({"controller.cell_grid": 17}, None, "controller.cell_grid", "<= 16"),
        ({}, ("controller", "k_gain"), "controller.k_gain", "missing"),
    ],
)
def test_bad_continuous_scenario(tmp_path: Path, change: dict[str, object],
                                 drop: tuple[str, str] | None, field: str, expected: str) -> None:
    path = _write(tmp_path, change, drop, base="ch4-consensus")
    with pytest.raises(ScenarioError) as e:
        scenario.load_coverage(path)
    msg = str(e.value)
    assert str(path) in msg and f"'{field}'" in msg and expected in msg


def test_ch4_follows_the_thesis_setup() -> None:
    """Sec. 4.8: 20 robots in the unit square, sigma 0.18, a = 100 at the
    lower-left and upper-right Gaussians, K = 3 I, 0.01 s steps, 7 x 7 cell
    sums; gamma 100, zeta 50 with edge-length weights (consensus), gamma 300
    and no consensus (basic)."""
    for name, gamma, zeta in (("ch4-consensus", 100.0, 50.0), ("ch4-basic", 300.0, 0.0)):
        sc = scenario.load_coverage(name)
        p = sc.params
        assert (sc.n_robots, sc.dt, sc.motion) == (20, 0.01, "exact")
        assert (p.mode, p.k_gain, p.cell_grid, p.gamma, p.zeta) == (
            Mode.CONTINUOUS, 3.0, 7, gamma, zeta)
        assert p.weighting == Weighting.EDGE_LENGTH and p.a_min == 0.1
        assert np.allclose(p.sigma, 0.18) and np.allclose(p.env.min(0), 0) \
            and np.allclose(p.env.max(0), 1)
        assert sc.a_true is not None
        big = p.mu[sc.a_true == 100.0]
        assert sorted(map(tuple, big.round(3))) == [(0.167, 0.167), (0.833, 0.833)]
        assert (sc.a_true == 0.1).sum() == 7
