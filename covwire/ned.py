"""East-North <-> NED, the one place on the Python side (firmware/node/ned.c
is the C twin).

Inside: x East, y North, heading counter-clockwise from East.  MAVLink local
frames: x North, y East, z Down, yaw clockwise from North.
"""

from __future__ import annotations

import math


def en_to_ned(x_east: float, y_north: float) -> tuple[float, float]:
    """(x, y) of MAVLink's NED frame for an East-North point or vector."""
    return y_north, x_east


def ned_to_en(x_north: float, y_east: float) -> tuple[float, float]:
    """East-North (x, y) of a NED point or vector."""
    return y_east, x_north


def heading_to_yaw(heading: float) -> float:
    """NED yaw in [-pi, pi) of an East-North heading."""
    return wrap(math.pi / 2.0 - heading)


def yaw_to_heading(yaw: float) -> float:
    """East-North heading in [-pi, pi) of a NED yaw."""
    return wrap(math.pi / 2.0 - yaw)


def quat_from_heading(heading: float) -> list[float]:
    """NED attitude quaternion [w, x, y, z] of a level body with that heading."""
    yaw = heading_to_yaw(heading)
    return [math.cos(yaw / 2.0), 0.0, 0.0, math.sin(yaw / 2.0)]


def wrap(a: float) -> float:
    """a modulo 2 pi in [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi
