"""Scenario files: the shipped ones load; bad ones stop with file, field, expectation."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from hil import scenario
from hil.scenario import SCENARIO_DIR, ScenarioError

COVERAGE = ["swarmbot-sim16", "sim20-consensus", "sim20-basic"]


@pytest.mark.parametrize("name", COVERAGE)
def test_shipped_scenarios_load(name: str) -> None:
    sc = scenario.load(name)
    assert sc.name == name
    start = sc.start_positions()
    assert start.shape == (sc.n_robots, 2)
    # deterministic: the same seed gives the same start
    assert (sc.start_positions() == start).all()
    assert not (sc.start_positions(sc.seed + 1) == start).all()


def test_sim16_matches_the_thesis_setup() -> None:
    sc = scenario.load("swarmbot-sim16")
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
        sc = scenario.load(name)
        assert sc.n_robots == 20 and sc.params.a_min == 0.1
        assert sc.a_true is not None
        big = sc.params.mu[sc.a_true == 100.0]
        assert sorted(map(tuple, big.round(3))) == [(0.167, 0.167), (0.833, 0.833)]
    assert scenario.load("sim20-basic").params.zeta == 0.0
    assert scenario.load("sim20-consensus").params.zeta > 0.0


def _write(tmp_path: Path, change: dict[str, object], drop: tuple[str, str] | None = None) -> Path:
    data = tomllib.loads((SCENARIO_DIR / "swarmbot-sim16.toml").read_text())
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
        ({"sensory.a": [1.0, 2.0]}, None, "sensory.a", "9 positive numbers"),
        ({"steps": "many"}, None, "steps", "integer"),
    ],
)
def test_bad_scenario_names_file_field_and_expectation(
    tmp_path: Path, change: dict[str, object], drop: tuple[str, str] | None, field: str,
    expected: str,
) -> None:
    path = _write(tmp_path, change, drop)
    with pytest.raises(ScenarioError) as e:
        scenario.load(path)
    msg = str(e.value)
    assert str(path) in msg
    assert f"'{field}'" in msg
    assert expected in msg


def test_unknown_scenario_lists_the_known_ones() -> None:
    with pytest.raises(ScenarioError, match="swarmbot-sim16"):
        scenario.load("no-such-scenario")
