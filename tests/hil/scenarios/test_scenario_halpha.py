"""Chapter 3 scenario files (hil/scenarios/scenario_halpha.py) and their
program (python -m hil.halpha_run): every shipped file loads; a bad file
stops with an error naming the file, the field and what was expected; the
HIL and make demo refuse them naming make halpha; a run writes the run
record with controller {law, alpha} and the final cost."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path
from typing import Any

import pytest

from hil import halpha_run
from hil.analysis.run_record import validate
from hil.scenarios import scenario as scen
from hil.scenarios.scenario_halpha import load_halpha
from hil.scenarios.scenario_reader import SCENARIO_DIR, ScenarioError


def _write(tmp_path: Path, base: str, edit: dict[str, Any]) -> Path:
    """``base``'s file with ``edit`` applied ("table.key": value, None: delete)."""
    data = tomllib.loads((SCENARIO_DIR / f"{base}.toml").read_text())
    for key, value in edit.items():
        table, _, name = key.rpartition(".")
        d = data.setdefault(table, {}) if table else data
        if value is None:
            d.pop(name, None)
        else:
            d[name] = value
    lines = []
    top = {k: v for k, v in data.items() if not isinstance(v, dict)}
    lines += [f"{k} = {json.dumps(v)}" for k, v in top.items()]
    for t, d in data.items():
        if isinstance(d, dict):
            lines.append(f"[{t}]")
            lines += [f"{k} = {json.dumps(v)}" for k, v in d.items()]
    path = tmp_path / "bad.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_every_chapter_scenario_loads() -> None:
    laws = {n: (load_halpha(n).law, load_halpha(n).alpha) for n in halpha_run.CHAPTER}
    assert laws == {"halpha10-voronoi": ("voronoi", None), "halpha10-minvar": ("halpha", -1.0),
                    "halpha10-minvar-var02": ("halpha", -1.0),
                    "halpha10-potential": ("potential", None),
                    "halpha10-consensus": ("halpha", 2.0)}
    assert load_halpha("halpha10-minvar").sigma == 0.2
    assert load_halpha("halpha10-minvar-var02").sigma == pytest.approx(0.2**0.5)
    assert all(load_halpha(n).n_robots == 10 for n in halpha_run.CHAPTER)


BAD = [
    ("halpha10-minvar", {"extra": 1}, "extra", "unknown key"),
    ("halpha10-minvar", {"controller.law": "lloyd"}, "controller.law", "one of"),
    ("halpha10-minvar", {"controller.alpha": 0.0}, "controller.alpha", "!= 0"),
    ("halpha10-minvar", {"controller.alpha": None}, "controller.alpha", "missing"),
    ("halpha10-voronoi", {"controller.alpha": -1.0}, "controller.alpha", "only for 'halpha'"),
    ("halpha10-minvar", {"controller.gain": 1.5}, "controller.gain", "<= 1.0"),
    ("halpha10-minvar", {"controller.gain": 0.0}, "controller.gain", "> 0.0"),
    ("halpha10-minvar", {"controller.pitch": 0.5}, "controller.pitch", "quarter"),
    ("halpha10-minvar", {"controller.speed": 1}, "controller.speed", "unknown key"),
    ("halpha10-minvar", {"sensory.centres": None}, "sensory.centres", "missing"),
    ("halpha10-minvar", {"sensory.sigma": -0.2}, "sensory.sigma", "> 0.0"),
    ("halpha10-minvar", {"sensory.weights": [1.0]}, "sensory.weights", "2 positive"),
    ("halpha10-potential", {"sensory.sigma": 0.2}, "sensory", "no [sensory] table"),
    ("halpha10-minvar", {"robots.count": 0}, "robots.count", ">= 1"),
    ("halpha10-minvar", {"robots.start_margin": 0.6}, "robots.start_margin", "room inside"),
    ("halpha10-minvar", {"environment.polygon": [[0, 0], [1, 0], [0.2, 0.2], [0, 1]]},
     "environment.polygon", "convex"),
    ("halpha10-minvar", {"algorithm": "coverage"}, "algorithm", "'halpha'"),
    ("halpha10-minvar", {"steps": 0}, "steps", ">= 1"),
]


@pytest.mark.parametrize(("base", "edit", "field", "expected"), BAD)
def test_a_bad_file_names_file_field_and_expectation(
        tmp_path: Path, base: str, edit: dict[str, Any], field: str, expected: str) -> None:
    path = _write(tmp_path, base, edit)
    with pytest.raises(ScenarioError) as e:
        load_halpha(path)
    assert e.value.field == field and expected in e.value.expected, str(e.value)
    assert str(path) in str(e.value)


def test_the_hil_and_demo_loaders_refuse_a_chapter_scenario_naming_make_halpha() -> None:
    with pytest.raises(ScenarioError, match="make halpha SCENARIO=halpha10-minvar"):
        scen.load_coverage("halpha10-minvar")


def test_a_run_writes_the_run_record(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    assert halpha_run.main(["--scenario", "halpha10-minvar", "--steps", "40", "--seed", "3",
                            "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    validate(s)
    assert s["algorithm"] == "halpha" and s["seed"] == 3 and s["steps"] == 40
    assert s["controller"] == {"law": "halpha", "alpha": -1.0, "gain": 0.5, "pitch": 0.02}
    m = s["metrics"]
    assert m["cost_final"] < m["cost_initial"] and m["cost_max_rise_rel"] <= 1e-12
    rows = (out / "timeseries.csv").read_text().splitlines()
    assert rows[0] == "step,cost" and len(rows) == 1 + 41
    assert float(rows[-1].split(",")[1]) == pytest.approx(m["cost_final"], rel=1e-9)
    assert (out / "trajectories.png").stat().st_size > 10_000
    assert "halpha10-minvar" in capsys.readouterr().out
    # same seed, same run
    again = tmp_path / "again"
    halpha_run.main(["--scenario", "halpha10-minvar", "--steps", "40", "--seed", "3",
                     "--out", str(again)])
    assert (again / "timeseries.csv").read_bytes() == (out / "timeseries.csv").read_bytes()


@pytest.mark.parametrize(("argv", "message"), [
    (["--scenario", "halpha10-nope"], "existing scenario file"),
    (["--scenario", "sim20-consensus"], "'halpha'"),
])
def test_program_errors_name_what_was_wrong(argv: list[str], message: str,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    assert halpha_run.main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Chapter 3 scenarios: halpha10-" in err


@pytest.mark.parametrize("argv", [["--scenario", "halpha10-minvar", "--steps", "0"],
                                  ["--scenario", "halpha10-minvar", "--seed", "-1"], []])
def test_program_refuses_bad_arguments(argv: list[str]) -> None:
    with pytest.raises(SystemExit) as e:
        halpha_run.main(argv)
    assert e.value.code == 2
