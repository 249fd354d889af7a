"""Packing of the SwarmBot CAN frames the harness's boards send and receive,
by struct for speed (tests/hil/test_hil_swarmbot.py checks every layout
against the cantools databases of protocol/): raw units as on the wire."""

from __future__ import annotations

import math
import struct

from hil.problem.qformat import FX_ONE

BEARING_LSB = 2.0 * math.pi / 65536.0


def ir_range_bearing(sender: int, range_m: float, bearing: float, seq: int,
                     quality: int = 200) -> bytes:
    """IR_RANGE_BEARING: range in mm, bearing in 2 pi / 65536 rad."""
    r = min(65535, max(0, round(range_m * 1000.0)))
    b = (round(bearing / BEARING_LSB) + 32768) % 65536 - 32768
    return struct.pack("<BHhBBx", sender, r, b, seq & 0xFF, quality)


def light_phi(phi: float, seq: int, status: int = 0) -> bytes:
    """LIGHT_PHI: phi as Q16.16 (saturated)."""
    raw = max(-(2**31), min(2**31 - 1, round(phi * FX_ONE)))
    return struct.pack("<iBB", raw, seq & 0xFF, status)


def motor_odom(left: float, right: float, seq: int, fault: int = 0) -> bytes:
    """MOTOR_ODOM: wheel speeds in mm/s (|v| <= 1 m/s)."""
    lw = max(-1000, min(1000, round(left * 1000.0)))
    rw = max(-1000, min(1000, round(right * 1000.0)))
    return struct.pack("<hhBB", lw, rw, seq & 0xFF, fault)


def motor_cmd(data: bytes) -> tuple[float, float, int, bool]:
    """MOTOR_CMD: (left m/s, right m/s, seq, enable)."""
    lw, rw, seq, en = struct.unpack_from("<hhBB", data)
    return lw / 1000.0, rw / 1000.0, seq, bool(en & 1)
