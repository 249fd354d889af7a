"""The CSV reader: rows in any order, every bad row reported with file and
line, counted by reason and left out."""

from __future__ import annotations

import random
from pathlib import Path

import numpy as np
import pytest

from herd import sim
from herd.geodesy import Frame
from herd.identify import Options, identify, read_tracks
from herd.identify_batch import IdentifyError
from herd.tracks import (
    IMPOSSIBLE_SPEED,
    MISSING_FIELD,
    TIME_NOT_INCREASING,
    UNPARSABLE,
    TrackError,
)
from herd.tracks_csv import read_csv

LAT0, LON0 = 32.6, -106.75
DEG_N = 1.0 / 111_000.0       # about a metre North, in degrees


def _rows(n: int = 20, ids: tuple[str, ...] = ("a", "b")) -> list[str]:
    """Two animals walking North at 0.5 m/s, 10 m apart East."""
    out = []
    for k in range(n):
        for i, a in enumerate(ids):
            out.append(f"{k},{a},{LAT0 + 0.5 * k * DEG_N:.9f},{LON0 + i * 1e-4:.9f}")
    return out


def _write(tmp: Path, lines: list[str], name: str = "t.csv") -> Path:
    p = tmp / name
    p.write_text("t,id,lat,lon\n" + "\n".join(lines) + "\n")
    return p


def test_good_file_in_any_row_order(tmp_path: Path) -> None:
    rows = _rows()
    random.Random(3).shuffle(rows)
    res = read_csv(_write(tmp_path, rows))
    assert not res.bad and res.rows_read == 40
    assert sorted(res.tracks) == ["a", "b"]
    tr = res.tracks["a"]
    assert np.all(np.diff(tr.t) > 0) and len(tr.t) == 20


def test_columns_by_name_and_extra_columns(tmp_path: Path) -> None:
    p = tmp_path / "x.csv"
    p.write_text("lat,lon,id,t,hdop\n" + "\n".join(
        f"{LAT0 + k * DEG_N},{LON0},z,{k},1.0" for k in range(5)) + "\n")
    res = read_csv(p)
    assert not res.bad and len(res.tracks["z"].t) == 5


def test_header_missing_column_is_an_error(tmp_path: Path) -> None:
    p = tmp_path / "h.csv"
    p.write_text("t,id,lat\n1,a,2\n")
    with pytest.raises(TrackError, match="lacks"):
        read_csv(p)


@pytest.mark.parametrize(("bad", "reason"), [
    ("5,a,,-106.75", MISSING_FIELD),                 # empty lat
    ("5,a,32.6", MISSING_FIELD),                     # too few fields
    ("5,a,north,-106.75", UNPARSABLE),
    ("5,a,95.0,-106.75", UNPARSABLE),                # latitude out of range
    ("5,a,nan,-106.75", UNPARSABLE),
    (f"3,a,{LAT0 + 1.5 * DEG_N:.9f},{LON0:.9f}", TIME_NOT_INCREASING),   # t = 3 twice
    (f"7.5,a,{LAT0 + 0.01:.9f},{LON0:.9f}", IMPOSSIBLE_SPEED),           # 1.1 km in 0.5 s
])
def test_bad_row_reported_with_file_and_line(tmp_path: Path, bad: str, reason: str) -> None:
    rows = _rows()
    rows.insert(10, bad)                  # data line 11 = file line 12
    p = _write(tmp_path, rows)
    res = read_csv(p)
    assert [(b.file, b.line, b.reason) for b in res.bad] == [(str(p), 12, reason)]
    assert res.bad_by_reason()[reason] == 1
    assert sum(res.bad_by_reason().values()) == 1
    assert res.rows_read == 41
    assert len(res.tracks["a"].t) == 20      # the bad row is not used
    assert 12 not in res.tracks["a"].lines


def _herd_rows(samples: int = 600) -> list[str]:
    """A short synthetic herd of 3 (seed 1) as CSV rows, in time order."""
    model, run = sim.herd_run(3, samples, 1)
    lat, lon = Frame(model.lat0, model.lon0).to_geodetic(run.pos)
    return [f"{k},{a},{lat[k, i]:.9f},{lon[k, i]:.9f}"
            for k in range(samples) for i, a in enumerate(model.ids)]


def test_bad_rows_counted_in_summary(tmp_path: Path) -> None:
    rows = _herd_rows()
    rows[30] = "10,1,,"                                      # missing fields
    rows[31] = "x,y,z,w"                                     # unparsable
    rows.append(f"300.5,3,{LAT0 + 1.0:.9f},{LON0:.9f}")      # 100 km away
    p = _write(tmp_path, rows)
    res = identify(read_tracks(p), Options(figures=False, rls_lambda=0), str(p))
    s = res.summary
    assert s["rows_read"] == 1801
    assert s["bad_rows"]["total"] == 3
    by = s["bad_rows"]["by_reason"]
    assert (by[MISSING_FIELD], by[UNPARSABLE], by[IMPOSSIBLE_SPEED]) == (1, 1, 1)
    assert sum(by.values()) == 3
    # rows 30 and 31 were animal 1 at t = 10 and animal 2 at t = 10
    assert s["fixes_accepted"] == {"1": 599, "2": 599, "3": 600}
    assert s["samples_used"] == 598
    assert (tmp_path / "t.csv").exists()


def test_rigid_formation_is_a_clear_error(tmp_path: Path) -> None:
    # Animals that keep exactly the same offsets: the social columns are
    # constant, so they cannot be told from each other.
    p = _write(tmp_path, _rows(400, ("a", "b", "c")))
    with pytest.raises(IdentifyError, match="singular"):
        identify(read_tracks(p), Options(spacing=400.0, figures=False, rls_lambda=0))


def test_too_little_data_for_the_basis_is_a_clear_error(tmp_path: Path) -> None:
    # 30 samples: 56 equations; a 10 m grid over the 15 m walk gives more
    # Gaussians than that can fit.
    p = _write(tmp_path, _rows(30))
    with pytest.raises(IdentifyError, match=r"equations for .* parameters"):
        identify(read_tracks(p), Options(spacing=2.0, figures=False, rls_lambda=0))


def test_one_animal_is_an_error(tmp_path: Path) -> None:
    p = _write(tmp_path, _rows(20, ("a",)))
    with pytest.raises(TrackError, match="at least 2"):
        identify(read_tracks(p), Options(figures=False))
