"""The CSV track format: a header naming the columns ``t,id,lat,lon`` (in
any order; other columns are ignored), then one fix per row: t in seconds
(any epoch, the same for every animal), id any string, lat and lon WGS84
decimal degrees.  Rows may come in any order, animals interleaved and times
unsorted; each animal's rows are put in time order before the checks of
:func:`herd.tracks.screen`, so here "time not increasing" is a repeated
time for one animal (the later line is left out).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

from herd.tracks import (
    MAX_SPEED,
    MISSING_FIELD,
    TIME_NOT_INCREASING,
    UNPARSABLE,
    BadRow,
    ReadResult,
    TrackError,
    screen,
)

COLUMNS = ("t", "id", "lat", "lon")


def read_csv(path: Path, max_speed: float = MAX_SPEED) -> ReadResult:
    name = str(path)
    out = ReadResult()
    rows: dict[str, list[tuple[float, float, float, int]]] = {}
    try:
        fh = path.open(newline="", encoding="utf-8", errors="replace")
    except OSError as e:
        raise TrackError(f"{name}: {e.strerror}") from None
    with fh:
        reader = csv.reader(fh)
        header = next(reader, None)
        if header is None:
            raise TrackError(f"{name}: empty file (expected a header {','.join(COLUMNS)})")
        cols = [h.strip() for h in header]
        missing = [c for c in COLUMNS if c not in cols]
        if missing:
            raise TrackError(f"{name}:1: header {header!r} lacks {missing}"
                             f" (expected {','.join(COLUMNS)})")
        at = {c: cols.index(c) for c in COLUMNS}
        for row in reader:
            line = reader.line_num
            if not row or all(not x.strip() for x in row):
                continue
            out.rows_read += 1
            vals = {c: (row[k].strip() if k < len(row) else "") for c, k in at.items()}
            empty = [c for c, v in vals.items() if not v]
            if empty:
                out.bad.append(BadRow(name, line, MISSING_FIELD, f"empty {', '.join(empty)}"))
                continue
            try:
                t, lat, lon = float(vals["t"]), float(vals["lat"]), float(vals["lon"])
            except ValueError as e:
                out.bad.append(BadRow(name, line, UNPARSABLE, str(e)))
                continue
            if not all(math.isfinite(x) for x in (t, lat, lon)):
                out.bad.append(BadRow(name, line, UNPARSABLE, "not finite"))
                continue
            if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
                out.bad.append(BadRow(name, line, UNPARSABLE,
                                      f"lat {lat} / lon {lon} out of range"))
                continue
            rows.setdefault(vals["id"], []).append((t, lat, lon, line))
    for animal, rs in rows.items():
        rs.sort(key=lambda r: (r[0], r[3]))
        uniq: list[tuple[float, float, float, int]] = []
        for r in rs:
            if uniq and r[0] == uniq[-1][0]:
                out.bad.append(BadRow(name, r[3], TIME_NOT_INCREASING, f"animal {animal}:"
                                      f" t = {r[0]:g} s repeats line {uniq[-1][3]}"))
                continue
            uniq.append(r)
        track, bad = screen(animal, name, [r[0] for r in uniq], [r[1] for r in uniq],
                            [r[2] for r in uniq], [r[3] for r in uniq], max_speed)
        out.bad.extend(bad)
        if track is not None:
            out.tracks[animal] = track
    out.bad.sort(key=lambda b: b.line)
    return out
