"""The NMEA 0183 reader (one file per animal, GGA and RMC by pynmea2): every
bad sentence reported with file and line, counted by reason, left out."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pynmea2
import pytest

from herd.tracks import (
    BAD_CHECKSUM,
    IMPOSSIBLE_SPEED,
    MISSING_FIELD,
    NO_FIX,
    TIME_NOT_INCREASING,
    UNPARSABLE,
    TrackError,
)
from herd.tracks_nmea import read_nmea_dir, read_nmea_file
from herd.tracks_write import nmea_sentences, write_nmea

T0 = 1183980780.0          # 2007-07-09 11:33:00 UTC
LAT0, LON0 = 32.6, -106.75
DEG_N = 1.0 / 111_000.0


def _log(tmp: Path, n: int = 20, name: str = "cow7.nmea") -> Path:
    t = T0 + np.arange(n, dtype=float)
    lat = LAT0 + 0.5 * DEG_N * np.arange(n, dtype=float)
    lon = np.full(n, LON0)
    p = tmp / name
    write_nmea(p, t, lat, lon)
    return p


def _with(p: Path, line_no: int, sentence: str) -> Path:
    """Replace file line line_no (1-based) by sentence."""
    lines = p.read_text().splitlines()
    lines[line_no - 1] = sentence
    p.write_text("\r\n".join(lines) + "\r\n")
    return p


def _sentence(kind: str, fields: list[str]) -> str:
    return str(getattr(pynmea2, kind)("GP", kind, tuple(fields)))


def test_log_round_trip(tmp_path: Path) -> None:
    res = read_nmea_file(_log(tmp_path))
    tr = res.tracks["cow7"]
    assert not res.bad and res.rows_read == 40
    assert res.ignored["GGA and RMC of one fix (merged)"] == 20
    np.testing.assert_allclose(tr.t, T0 + np.arange(20))
    np.testing.assert_allclose(tr.lat, LAT0 + 0.5 * DEG_N * np.arange(20), atol=2e-9)


def test_other_sentences_counted_not_errors(tmp_path: Path) -> None:
    p = _log(tmp_path)
    p.write_text(p.read_text() + "$GPGSA,A,3,04,05,,09,12,,,24,,,,,2.5,1.3,2.1*39\r\n")
    res = read_nmea_file(p)
    assert not res.bad and res.ignored["GSA sentences"] == 1


def _gga(t: str, lat: str = "3236.0000000", lon: str = "10645.0000000",
         qual: str = "1") -> str:
    return _sentence("GGA", [t, lat, "N", lon, "W", qual, "08", "1.0", "1260.0", "M",
                             "-25.0", "M", "", ""])


def _rmc(t: str, status: str = "A", lat: str = "3236.0000000", date: str = "090707") -> str:
    return _sentence("RMC", [t, status, lat, "N", "10645.0000000", "W", "0.5", "0.0", date,
                             "", ""])


def _bad_cases() -> list[tuple[str, str]]:
    good = nmea_sentences(T0 + 10, LAT0 + 5 * DEG_N, LON0, 0.5, 0.0)[0]
    bad_sum = good[:-2] + ("00" if not good.endswith("00") else "11")
    return [
        (bad_sum, BAD_CHECKSUM),
        (good.split("*")[0], BAD_CHECKSUM),                       # checksum missing
        ("GPGGA,garbage", UNPARSABLE),
        ("$GPGGA,zz*00", BAD_CHECKSUM),
        (_gga("113310.00", lat=""), MISSING_FIELD),               # no latitude
        (_rmc("113310.00", date=""), MISSING_FIELD),              # RMC without its date
        (_gga("113310.00", qual="0"), NO_FIX),
        (_rmc("113310.00", status="V"), NO_FIX),
        (_gga("113301.00", lat="3236.0002000"), TIME_NOT_INCREASING),  # back to 11:33:01
        (_gga("113310.50", lat="3237.0000000"), IMPOSSIBLE_SPEED),    # 1.85 km in 0.5 s
    ]


@pytest.mark.parametrize(("sentence", "reason"), _bad_cases())
def test_bad_sentence_reported_with_file_and_line(tmp_path: Path, sentence: str,
                                                  reason: str) -> None:
    p = _log(tmp_path)
    # Line 21 is the GGA of t0 + 10 s; its RMC (line 22) stays, so the fix is
    # still there once, from the RMC.
    _with(p, 21, sentence)
    res = read_nmea_file(p)
    assert [(b.file, b.line, b.reason) for b in res.bad] == [(str(p), 21, reason)], res.bad
    assert res.bad_by_reason()[reason] == 1 and len(res.bad) == 1
    assert 21 not in res.tracks["cow7"].lines
    assert len(res.tracks["cow7"].t) == 20


def test_time_going_back_by_rmc(tmp_path: Path) -> None:
    p = _log(tmp_path)
    lines = p.read_text().splitlines()
    lines.insert(30, _rmc("113302.00", lat="3236.0100000"))   # an RMC of 11:33:02 after 11:33:14
    p.write_text("\r\n".join(lines) + "\r\n")
    res = read_nmea_file(p)
    assert [(b.line, b.reason) for b in res.bad] == [(31, TIME_NOT_INCREASING)]


def test_midnight_rollover_and_missing_date(tmp_path: Path) -> None:
    p = tmp_path / "night.nmea"
    p.write_text("\r\n".join([_gga("235959.00"), _gga("000000.00", lat="3236.0001000")]) + "\r\n")
    res = read_nmea_file(p)
    tr = res.tracks["night"]
    assert not res.bad and np.diff(tr.t).tolist() == [1.0]
    assert any("no RMC date" in n for n in res.notes)


def test_folder_one_animal_per_file(tmp_path: Path) -> None:
    _log(tmp_path, name="1.nmea")
    _log(tmp_path, name="2.log")
    (tmp_path / ".hidden").write_text("x")
    res = read_nmea_dir(tmp_path)
    assert sorted(res.tracks) == ["1", "2"]
    (tmp_path / "empty").mkdir()
    with pytest.raises(TrackError, match="no NMEA files"):
        read_nmea_dir(tmp_path / "empty")
