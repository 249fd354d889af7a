"""Writers of the two track formats the readers take: the CSV ``t,id,lat,lon``
and NMEA 0183 logs (a GGA and an RMC sentence per fix, by pynmea2).

Positions are written to 1e-9 deg in CSV (0.1 mm) and to 1e-7 minute in
NMEA (0.2 mm): the identification differences positions twice, so the
usual 1e-4 minute of a receiver (0.19 m) would swamp a 0.3 m/s herd's
velocity noise.
"""

from __future__ import annotations

import datetime as _dt
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pynmea2

from herd.model import Array
from herd.tracks import ground_distance

KNOT = 1852.0 / 3600.0


def write_csv(path: Path, ids: Sequence[str], t: Array, lat: Array, lon: Array) -> None:
    """One row per sample and animal, in time order: t (T,), lat and lon (T, m)."""
    with path.open("w") as fh:
        fh.write("t,id,lat,lon\n")
        for k in range(len(t)):
            for i, a in enumerate(ids):
                fh.write(f"{t[k]:.3f},{a},{lat[k, i]:.9f},{lon[k, i]:.9f}\n")


def _angle(x: float, hemis: str) -> tuple[str, str]:
    """ddmm.mmmmmmm (latitude: 2 degree digits; longitude: 3) and the hemisphere."""
    h = hemis[0] if x >= 0 else hemis[1]
    x = abs(x)
    deg = int(x)
    minutes = round((x - deg) * 60.0, 7)
    if minutes >= 60.0:
        deg, minutes = deg + 1, minutes - 60.0
    width = 2 if hemis == "NS" else 3
    return f"{deg:0{width}d}{minutes:010.7f}", h


def nmea_sentences(t: float, lat: float, lon: float, speed: float, course: float) -> list[str]:
    """GGA and RMC of one fix at UTC POSIX time t (s)."""
    when = _dt.datetime.fromtimestamp(t, tz=_dt.UTC)
    hms = when.strftime("%H%M%S") + f".{when.microsecond // 10000:02d}"
    la, la_h = _angle(lat, "NS")
    lo, lo_h = _angle(lon, "EW")
    gga = pynmea2.GGA("GP", "GGA", (hms, la, la_h, lo, lo_h, "1", "08", "1.0", "1260.0", "M",
                                    "-25.0", "M", "", ""))
    rmc = pynmea2.RMC("GP", "RMC", (hms, "A", la, la_h, lo, lo_h, f"{speed / KNOT:.2f}",
                                    f"{course:.1f}", when.strftime("%d%m%y"), "", ""))
    return [str(gga), str(rmc)]


def write_nmea(path: Path, t: Array, lat: Array, lon: Array) -> None:
    """One animal's log: t (UTC POSIX seconds), lat, lon (T,)."""
    with path.open("w") as fh:
        for k in range(len(t)):
            if k:
                d = ground_distance(lat[k - 1], lon[k - 1], lat[k], lon[k])
                speed = d / max(t[k] - t[k - 1], 1e-9)
                dn = math.radians(lat[k] - lat[k - 1])
                de = math.radians(lon[k] - lon[k - 1]) * math.cos(math.radians(lat[k]))
                course = math.degrees(math.atan2(de, dn)) % 360.0
            else:
                speed, course = 0.0, 0.0
            for s in nmea_sentences(float(t[k]), float(lat[k]), float(lon[k]), speed, course):
                fh.write(s + "\r\n")


def write_nmea_dir(folder: Path, ids: Sequence[str], t: Array, lat: Array, lon: Array) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for i, a in enumerate(ids):
        write_nmea(folder / f"{a}.nmea", np.asarray(t), lat[:, i], lon[:, i])
