"""One animal's GPS fixes, the rows a reader leaves out, and the checks every
reader applies (time must increase, speed must be possible).

A reader (``tracks_csv``, ``tracks_nmea``) turns its files into accepted
fixes per animal plus :class:`BadRow` records: every row it leaves out is
reported with its file and line and counted by reason; none is used.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from herd.model import Array

# Reasons a row is left out.
UNPARSABLE = "unparsable"              # not a number / not a sentence / out of range
BAD_CHECKSUM = "bad_checksum"          # NMEA checksum wrong or missing
MISSING_FIELD = "missing_field"        # a field the fix needs is empty or absent
NO_FIX = "no_fix"                      # NMEA: receiver reports no fix (GGA quality 0, RMC V)
TIME_NOT_INCREASING = "time_not_increasing"  # time goes back or repeats
IMPOSSIBLE_SPEED = "impossible_speed"  # faster than max_speed from the last accepted fix
REASONS = (UNPARSABLE, BAD_CHECKSUM, MISSING_FIELD, NO_FIX, TIME_NOT_INCREASING,
           IMPOSSIBLE_SPEED)

# Fastest credible animal: a galloping cow manages about 11 m/s.
MAX_SPEED = 15.0
EARTH_R = 6371008.8


class TrackError(ValueError):
    """Input that cannot be read at all (no file, no header, no animal)."""


@dataclass(frozen=True)
class BadRow:
    file: str
    line: int
    reason: str
    detail: str

    def __str__(self) -> str:
        return f"{self.file}:{self.line}: {self.reason}: {self.detail}"


@dataclass(frozen=True)
class Track:
    """Accepted fixes of one animal in time order: t in seconds, WGS84
    degrees, and the file and line each came from."""

    id: str
    t: Array
    lat: Array
    lon: Array
    file: str
    lines: NDArray[np.int64]


@dataclass
class ReadResult:
    tracks: dict[str, Track] = field(default_factory=dict)
    bad: list[BadRow] = field(default_factory=list)
    rows_read: int = 0
    ignored: Counter[str] = field(default_factory=Counter)   # counted, not errors
    notes: list[str] = field(default_factory=list)

    def bad_by_reason(self) -> dict[str, int]:
        c = Counter(b.reason for b in self.bad)
        return {r: c.get(r, 0) for r in REASONS}

    def merge(self, other: ReadResult) -> None:
        for k, tr in other.tracks.items():
            if k in self.tracks:
                raise TrackError(f"animal {k} appears in {self.tracks[k].file} and {tr.file}")
            self.tracks[k] = tr
        self.bad.extend(other.bad)
        self.rows_read += other.rows_read
        self.ignored.update(other.ignored)
        self.notes.extend(other.notes)


def ground_distance(lat1: float, lon1: float, lat2: float, lon2: float) -> float:
    """Great-circle distance in metres (haversine on the mean sphere: within
    0.5 % of WGS84, enough for a speed check)."""
    p1, p2 = math.radians(lat1), math.radians(lat2)
    dp = p2 - p1
    dl = math.radians(lon2 - lon1)
    h = math.sin(dp / 2) ** 2 + math.cos(p1) * math.cos(p2) * math.sin(dl / 2) ** 2
    return 2.0 * EARTH_R * math.asin(min(1.0, math.sqrt(h)))


def screen(animal: str, file: str, t: list[float], lat: list[float], lon: list[float],
           lines: list[int], max_speed: float = MAX_SPEED) -> tuple[Track | None, list[BadRow]]:
    """Accept fixes in the order given: one whose time is not after the last
    accepted fix's, or that is more than max_speed m/s from it, is left out
    and reported.  The first fix is itself checked against the next two
    (a wild first fix would otherwise reject the whole track)."""
    bad: list[BadRow] = []
    keep: list[int] = []
    start = 0
    if len(t) >= 3:
        def speed(a: int, b: int) -> float:
            dt = t[b] - t[a]
            return math.inf if dt <= 0 else ground_distance(lat[a], lon[a], lat[b], lon[b]) / dt
        if speed(0, 1) > max_speed and speed(0, 2) > max_speed and speed(1, 2) <= max_speed:
            bad.append(BadRow(file, lines[0], IMPOSSIBLE_SPEED,
                              f"animal {animal}: first fix {speed(0, 1):.1f} m/s from the next"
                              f" two (> {max_speed:g} m/s)"))
            start = 1
    for k in range(start, len(t)):
        if keep:
            last = keep[-1]
            dt = t[k] - t[last]
            if dt <= 0:
                bad.append(BadRow(file, lines[k], TIME_NOT_INCREASING,
                                  f"animal {animal}: t = {t[k]:.3f} s after t = {t[last]:.3f} s"
                                  f" (line {lines[last]})"))
                continue
            v = ground_distance(lat[last], lon[last], lat[k], lon[k]) / dt
            if v > max_speed:
                bad.append(BadRow(file, lines[k], IMPOSSIBLE_SPEED,
                                  f"animal {animal}: {v:.1f} m/s from line {lines[last]}"
                                  f" (> {max_speed:g} m/s)"))
                continue
        keep.append(k)
    if not keep:
        return None, bad
    idx = np.array(keep)
    return Track(id=animal, t=np.asarray(t, dtype=float)[idx],
                 lat=np.asarray(lat, dtype=float)[idx], lon=np.asarray(lon, dtype=float)[idx],
                 file=file, lines=np.asarray(lines, dtype=int)[idx]), bad
