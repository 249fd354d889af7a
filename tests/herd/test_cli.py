"""The three programs end to end, as make herd-sim, herd-id, herd-synth run
them (python -m herd ...): files, schema, figures, NMEA input, errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from herd.cli import main
from herd.model import load

SAMPLES = "1500"


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    base = tmp_path_factory.mktemp("cli")
    assert main(["sim", "--out", str(base / "sim"), "--agents", "3", "--samples", SAMPLES,
                 "--seed", "4", "--nmea"]) == 0
    assert main(["id", "--data", str(base / "sim" / "tracks.csv"), "--out",
                 str(base / "id")]) == 0
    assert main(["synth", "--model", str(base / "id" / "identified.json"), "--out",
                 str(base / "synth"), "--seed", "2", "--samples", "800"]) == 0
    return base


def test_sim_writes_tracks_and_truth(runs: Path) -> None:
    lines = (runs / "sim" / "tracks.csv").read_text().splitlines()
    assert lines[0] == "t,id,lat,lon" and len(lines) == 1 + 3 * int(SAMPLES)
    t, a, lat, _lon = lines[1].split(",")
    assert (t, a) == ("0.000", "1") and abs(float(lat) - 32.6167) < 0.01
    truth = load(runs / "sim" / "truth.json")
    assert truth.ids == ("1", "2", "3") and truth.agents[0].whiteness is not None
    assert sorted(p.name for p in (runs / "sim" / "nmea").iterdir()) == [
        "1.nmea", "2.nmea", "3.nmea"]
    summ = json.loads((runs / "sim" / "summary.json").read_text())
    assert summ["herd"]["social_over_environment_rms"] > 0.1


def test_identified_json_schema(runs: Path) -> None:
    doc = json.loads((runs / "id" / "identified.json").read_text())
    assert set(doc) == {"dt", "frame", "agents"} and doc["dt"] == 1.0
    assert set(doc["frame"]) == {"lat0", "lon0"}
    ag = doc["agents"][0]
    assert set(ag) == {"id", "a", "theta1", "theta2", "basis", "theta_u", "theta_v",
                       "noise_cov", "whiteness"}
    assert set(ag["theta1"]) == {"2", "3"} == set(ag["theta2"])
    n = len(ag["basis"]["centers"])
    assert len(ag["basis"]["sigma"]) == len(ag["theta_u"]) == len(ag["theta_v"]) == n
    assert np.array(ag["noise_cov"]).shape == (2, 2)
    assert set(ag["whiteness"]) == {"velocity", "residual"}
    assert set(ag["whiteness"]["residual"]) == {"EE", "EN", "NE", "NN"}


def test_summary_and_figures(runs: Path) -> None:
    s = json.loads((runs / "id" / "summary.json").read_text())
    assert s["rows_read"] == 3 * int(SAMPLES) and s["bad_rows"]["total"] == 0
    assert s["samples_used"] == int(SAMPLES) - 2
    for e in s["agents"].values():
        assert e["cond_PhiTPhi"] > 0 and "verdict" in e
    assert "verdict" in s["identifiability"]
    assert s["frame"]["origin"] == "centroid of the fixes"
    for name in ("force_curves.png", "vector_fields.png", "autocov_1.png", "rls_a.png"):
        assert (runs / "id" / name).stat().st_size > 10_000, name
    assert (runs / "id" / "tracks_enu.csv").exists()
    assert (runs / "id" / "bad_rows.csv").read_text().startswith("file,line,reason")


def test_synth_outputs(runs: Path) -> None:
    s = json.loads((runs / "synth" / "summary.json").read_text())
    assert s["samples"] == 800 and s["finite"]
    lines = (runs / "synth" / "synthetic_tracks.csv").read_text().splitlines()
    assert lines[0] == "t,id,lat,lon" and len(lines) == 1 + 3 * 800
    for name in ("synth_tracks.png", "synth_stats.png"):
        assert (runs / "synth" / name).stat().st_size > 10_000


def test_nmea_folder_identifies_as_the_csv(runs: Path, tmp_path: Path) -> None:
    # The same fixes through GGA/RMC at 1e-7 minute: measured |a difference|
    # ~1e-5.
    assert main(["id", "--data", str(runs / "sim" / "nmea"), "--out", str(tmp_path),
                 "--no-figures", "--rls-lambda", "0"]) == 0
    a = load(tmp_path / "identified.json")
    b = load(runs / "id" / "identified.json")
    for x, y in zip(a.agents, b.agents, strict=True):
        assert x.id == y.id and abs(x.a - y.a) < 1e-3
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["ignored"]["GGA and RMC of one fix (merged)"] == 3 * int(SAMPLES)


def test_errors_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["id", "--data", str(tmp_path / "none.csv"), "--out", str(tmp_path)]) == 2
    assert "no such file" in capsys.readouterr().err
    assert main(["synth", "--model", str(tmp_path / "none.json"), "--out", str(tmp_path)]) == 2
