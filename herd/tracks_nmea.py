"""NMEA 0183 logs, one file per animal (the animal's id is the file's name
without its suffix): GGA and RMC sentences (any talker: GP, GN, ...) are
fixes, every other sentence is counted and skipped.

Each sentence is parsed by pynmea2 with its checksum checked (a missing
checksum counts as bad).  GGA has no date: a file's times are UTC seconds
since 1970 from the dates of its RMC sentences (a GGA takes the latest RMC
date, or the file's first one before any RMC, rolling over at midnight);
a file without RMC gives seconds of the day, noted in the read's notes.
A GGA and an RMC of the same second and the same position are one fix.
"""

from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass
from pathlib import Path

import pynmea2

from herd.tracks import (
    BAD_CHECKSUM,
    MAX_SPEED,
    MISSING_FIELD,
    NO_FIX,
    UNPARSABLE,
    BadRow,
    ReadResult,
    TrackError,
    screen,
)

DAY = 86400.0
SAME_FIX_DEG = 1e-7


@dataclass(frozen=True)
class _Fix:
    line: int
    tod: float                    # seconds of the UTC day
    date: _dt.date | None         # RMC only
    lat: float
    lon: float


def _tod(t: _dt.time) -> float:
    return t.hour * 3600.0 + t.minute * 60.0 + t.second + t.microsecond * 1e-6


def _parse(name: str, line: int, text: str, out: ReadResult) -> _Fix | None:
    """One line: a fix, or None (the reason recorded in out)."""
    if not text.startswith(("$", "!")):
        out.bad.append(BadRow(name, line, UNPARSABLE, "not an NMEA sentence"))
        return None
    try:
        msg = pynmea2.parse(text, check=True)
    except pynmea2.ChecksumError as e:
        out.bad.append(BadRow(name, line, BAD_CHECKSUM, str(e.args[0])))
        return None
    except pynmea2.ParseError as e:
        out.bad.append(BadRow(name, line, UNPARSABLE, str(e.args[0])))
        return None
    kind = getattr(msg, "sentence_type", "")
    if kind not in ("GGA", "RMC"):
        out.ignored[f"{kind or 'unknown'} sentences"] += 1
        return None
    need: tuple[str, ...] = (("timestamp", "lat", "lat_dir", "lon", "lon_dir", "gps_qual")
                             if kind == "GGA" else
                             ("timestamp", "status", "lat", "lat_dir", "lon", "lon_dir",
                              "datestamp"))
    try:
        values = {f: getattr(msg, f, None) for f in need}
    except (ValueError, TypeError) as e:
        out.bad.append(BadRow(name, line, UNPARSABLE, f"{kind}: {e}"))
        return None
    if kind == "GGA" and values["gps_qual"] in (0, "0"):
        out.bad.append(BadRow(name, line, NO_FIX, "GGA fix quality 0"))
        return None
    if kind == "RMC" and values["status"] == "V":
        out.bad.append(BadRow(name, line, NO_FIX, "RMC status V (void)"))
        return None
    empty = [f for f, v in values.items() if v is None or v == ""]
    if empty:
        out.bad.append(BadRow(name, line, MISSING_FIELD, f"{kind}: empty {', '.join(empty)}"))
        return None
    try:
        lat, lon = float(msg.latitude), float(msg.longitude)
    except (ValueError, TypeError) as e:
        out.bad.append(BadRow(name, line, UNPARSABLE, f"{kind}: position {e}"))
        return None
    if values["lat_dir"] not in ("N", "S") or values["lon_dir"] not in ("E", "W") \
            or not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        out.bad.append(BadRow(name, line, UNPARSABLE, f"{kind}: position out of range"))
        return None
    stamp = values["timestamp"]
    if not isinstance(stamp, _dt.time):
        out.bad.append(BadRow(name, line, UNPARSABLE, f"{kind}: time {stamp!r}"))
        return None
    date = values["datestamp"] if kind == "RMC" else None
    if date is not None and not isinstance(date, _dt.date):
        out.bad.append(BadRow(name, line, UNPARSABLE, f"{kind}: date {date!r}"))
        return None
    return _Fix(line, _tod(stamp), date, lat, lon)


def read_nmea_file(path: Path, max_speed: float = MAX_SPEED) -> ReadResult:
    name = str(path)
    out = ReadResult()
    try:
        text = path.read_text(encoding="ascii", errors="replace")
    except OSError as e:
        raise TrackError(f"{name}: {e.strerror}") from None
    fixes: list[_Fix] = []
    for k, raw in enumerate(text.splitlines(), start=1):
        s = raw.strip()
        if not s:
            continue
        out.rows_read += 1
        fix = _parse(name, k, s, out)
        if fix is not None:
            fixes.append(fix)
    dates = [f.date for f in fixes if f.date is not None]
    epoch = _dt.date(1970, 1, 1)
    if fixes and not dates:
        out.notes.append(f"{name}: no RMC date; times are seconds of the UTC day")
    day = dates[0] if dates else epoch
    t: list[float] = []
    lat: list[float] = []
    lon: list[float] = []
    lines: list[int] = []
    for f in fixes:
        if f.date is not None:
            day = f.date
            tk = (day - epoch).days * DAY + f.tod
        else:
            tk = (day - epoch).days * DAY + f.tod
            if t and tk < t[-1] - DAY / 2:      # midnight passed before the next RMC
                day = day + _dt.timedelta(days=1)
                tk += DAY
        if t and tk == t[-1] and abs(f.lat - lat[-1]) < SAME_FIX_DEG \
                and abs(f.lon - lon[-1]) < SAME_FIX_DEG:
            out.ignored["GGA and RMC of one fix (merged)"] += 1
            continue
        t.append(tk)
        lat.append(f.lat)
        lon.append(f.lon)
        lines.append(f.line)
    animal = path.stem
    track, bad = screen(animal, name, t, lat, lon, lines, max_speed)
    out.bad.extend(bad)
    out.bad.sort(key=lambda b: b.line)
    if track is not None:
        out.tracks[animal] = track
    return out


def read_nmea_dir(folder: Path, max_speed: float = MAX_SPEED) -> ReadResult:
    """Every regular file of the folder not starting with '.', one animal each."""
    files = sorted(p for p in folder.iterdir() if p.is_file() and not p.name.startswith("."))
    if not files:
        raise TrackError(f"{folder}: no NMEA files")
    out = ReadResult()
    for p in files:
        out.merge(read_nmea_file(p, max_speed))
    return out
