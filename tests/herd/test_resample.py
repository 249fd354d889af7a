"""The common 1 Hz clock (Sec. 7.5.1)."""

from __future__ import annotations

import numpy as np
import pytest

from herd.geodesy import Frame
from herd.resample import synchronise
from herd.tracks import Track, TrackError

F = Frame(32.6, -106.75)


def _track(a: str, t: np.ndarray, north_m: np.ndarray) -> Track:
    lat = F.lat0 + north_m / 110_900.0
    return Track(a, t, lat, np.full_like(t, F.lon0), "f", np.arange(len(t)))


def test_interpolated_to_common_clock() -> None:
    t1 = np.arange(0.0, 20.0)
    t2 = np.arange(0.3, 21.0)                  # another box's clock, 0.3 s late
    s = synchronise({"a": _track("a", t1, 2.0 * t1), "b": _track("b", t2, 3.0 * t2)}, F)
    assert s.ids == ("a", "b")
    np.testing.assert_allclose(s.t, 0.3 + np.arange(19))
    # a straight walk interpolates exactly
    np.testing.assert_allclose(s.pos[:, 0, 1], 2.0 * s.t, atol=2e-3)
    np.testing.assert_allclose(s.pos[:, 1, 1], 3.0 * s.t, atol=2e-3)
    assert s.valid.all()


def test_long_gap_is_invalid() -> None:
    t = np.r_[np.arange(0.0, 10.0), np.arange(30.0, 40.0)]
    s = synchronise({"a": _track("a", t, t), "b": _track("b", np.arange(40.0), np.arange(40.0))},
                    F, max_gap=10.0)
    assert not s.valid[10:29, 0].any() and s.valid[:10, 0].all() and s.valid[30:, 0].all()


def test_no_overlap_is_an_error() -> None:
    with pytest.raises(TrackError, match="overlap"):
        synchronise({"a": _track("a", np.arange(10.0), np.zeros(10)),
                     "b": _track("b", np.arange(20.0, 30.0), np.zeros(10))}, F)


def test_numeric_ids_in_numeric_order() -> None:
    t = np.arange(5.0)
    s = synchronise({k: _track(k, t, t) for k in ("10", "2", "1")}, F)
    assert s.ids == ("1", "2", "10")
