"""The common clock of Sec. 7.5.1: every animal's track linearly interpolated
to t0 + k dt over the span all animals cover, in the local frame.

A sample whose bracketing fixes are more than ``max_gap`` seconds apart is
marked invalid (interpolating across a long outage would invent a straight
walk); the regression uses only steps whose three samples are valid for
every animal.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from herd.geodesy import Frame
from herd.model import Array
from herd.tracks import Track, TrackError

MAX_GAP = 10.0


@dataclass(frozen=True)
class Synced:
    """Positions of all animals on one clock: t (T,), pos (T, m, 2) metres in
    ``frame``, valid (T, m)."""

    ids: tuple[str, ...]
    t: Array
    pos: Array
    valid: NDArray[np.bool_]
    frame: Frame
    dt: float

    @property
    def all_valid(self) -> NDArray[np.bool_]:
        return np.asarray(self.valid.all(axis=1), dtype=bool)


def _sort_key(animal: str) -> tuple[int, float, str]:
    """Numeric ids in numeric order, then the rest by name."""
    try:
        return (0, float(animal), animal)
    except ValueError:
        return (1, 0.0, animal)


def synchronise(tracks: Mapping[str, Track], frame: Frame, dt: float = 1.0,
                max_gap: float = MAX_GAP) -> Synced:
    if len(tracks) < 2:
        raise TrackError(f"need tracks of at least 2 animals, have {len(tracks)}")
    ids = tuple(sorted(tracks, key=_sort_key))
    short = [a for a in ids if len(tracks[a].t) < 2]
    if short:
        raise TrackError(f"animals with fewer than 2 good fixes: {short}")
    t0 = max(float(tracks[a].t[0]) for a in ids)
    t1 = min(float(tracks[a].t[-1]) for a in ids)
    if t1 < t0 + 2 * dt:
        spans = ", ".join(f"{a}: {tracks[a].t[0]:.0f}-{tracks[a].t[-1]:.0f} s" for a in ids)
        raise TrackError(f"the animals' tracks do not overlap by 3 samples ({spans})")
    n = math.floor((t1 - t0) / dt + 1e-9) + 1
    t: Array = t0 + dt * np.arange(n, dtype=float)
    pos = np.zeros((n, len(ids), 2))
    valid = np.zeros((n, len(ids)), dtype=bool)
    for i, a in enumerate(ids):
        tr = tracks[a]
        en = frame.to_en(tr.lat, tr.lon)
        pos[:, i, 0] = np.interp(t, tr.t, en[:, 0])
        pos[:, i, 1] = np.interp(t, tr.t, en[:, 1])
        k = np.clip(np.searchsorted(tr.t, t, side="right"), 1, len(tr.t) - 1)
        exact = np.isclose(tr.t[k - 1], t, rtol=0, atol=1e-9)
        gap = tr.t[k] - tr.t[k - 1]
        valid[:, i] = exact | (gap <= max_gap)
    return Synced(ids=ids, t=t, pos=pos, valid=valid, frame=frame, dt=dt)
