"""WGS84 <-> the local East-North frame, in metres (pymap3d).

The frame is the East-North-Up tangent plane at (lat0, lon0, 0 m): a fix
(lat, lon) on the ellipsoid maps to its East and North components; Up (the
drop of the ellipsoid below the plane, (e^2 + n^2) / 2R: 8 cm at 1 km) is
left out.  The round trip enu -> geodetic -> enu at height 0 moves a point of a
1 km paddock by about 1e-5 m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pymap3d

from herd.model import Array


@dataclass(frozen=True)
class Frame:
    """The local frame's origin in WGS84 decimal degrees."""

    lat0: float
    lon0: float

    def to_en(self, lat: Array, lon: Array) -> Array:
        """(T, 2) East and North metres of fixes (lat, lon) in degrees."""
        e, n, _ = pymap3d.geodetic2enu(np.asarray(lat, dtype=float),
                                       np.asarray(lon, dtype=float), 0.0,
                                       self.lat0, self.lon0, 0.0)
        out: Array = np.stack([np.asarray(e, dtype=float), np.asarray(n, dtype=float)], axis=-1)
        return out

    def to_geodetic(self, en: Array) -> tuple[Array, Array]:
        """(lat, lon) in degrees of points (T, 2) in the plane (Up = 0)."""
        en = np.asarray(en, dtype=float)
        lat, lon, _ = pymap3d.enu2geodetic(en[..., 0], en[..., 1], 0.0,
                                           self.lat0, self.lon0, 0.0)
        return np.asarray(lat, dtype=float), np.asarray(lon, dtype=float)


def centroid_frame(lat: Array, lon: Array) -> Frame:
    """A frame at the mean of the fixes (rounded to 1e-6 deg, 0.1 m), the
    default origin of ``make herd-id``."""
    return Frame(round(float(np.mean(lat)), 6), round(float(np.mean(lon)), 6))
