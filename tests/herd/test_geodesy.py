"""WGS84 <-> local East-North (pymap3d)."""

from __future__ import annotations

import numpy as np

from herd.geodesy import Frame, centroid_frame
from herd.synthetic import LAT0, LON0


def test_origin_and_axes() -> None:
    f = Frame(LAT0, LON0)
    np.testing.assert_allclose(f.to_en(np.array([LAT0]), np.array([LON0])), [[0.0, 0.0]],
                               atol=1e-9)
    en = f.to_en(np.array([LAT0 + 0.001, LAT0]), np.array([LON0, LON0 + 0.001]))
    # 0.001 deg North ~ 110.9 m at 32.6 N; East 0.001 deg ~ 93.8 m
    assert abs(en[0, 0]) < 1e-6 and 110.0 < en[0, 1] < 111.5
    assert 93.0 < en[1, 0] < 94.5 and abs(en[1, 1]) < 0.01


def test_round_trip_over_a_paddock() -> None:
    # Measured: 1.1e-5 m at 1 km (Up left out of the plane).
    f = Frame(LAT0, LON0)
    pts = np.random.default_rng(0).uniform(-1000, 1000, (200, 2))
    lat, lon = f.to_geodetic(pts)
    assert np.abs(f.to_en(lat, lon) - pts).max() < 1e-4


def test_centroid_frame() -> None:
    fr = centroid_frame(np.array([32.0, 33.0]), np.array([-106.0, -107.0]))
    assert (fr.lat0, fr.lon0) == (32.5, -106.5)
