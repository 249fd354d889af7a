"""Accuracy promises of covctl/fixed_trig.h over the whole input domain.

tests/firmware/trig_sweep.c (compiled against the host build) measures each
function's maximum error against long double libm and checks the exact
symmetries and saturation rules; this module asserts its results against
the bounds documented in the header, and spot-checks the ctypes view.
"""

from __future__ import annotations

import ctypes
import json
import math
import re
from typing import Any

import pytest

from tests.firmware.build_helpers import (
    FIRMWARE_INCLUDE,
    HOST_LIB_SHARED,
    TESTS_FIRMWARE,
    build_host,
    compile_program,
    describe,
    run,
)

TRIG_H = FIRMWARE_INCLUDE / "covctl" / "fixed_trig.h"

# The bracketed bounds of fixed_trig.h (test_header_documents_the_bounds keeps
# them in step), in the unit the sweep reports for each function.
BOUNDS: dict[str, float] = {
    "fx_sincos": 0.8,
    "fx_angle_from_rad": 0.75,
    "fx_angle_to_rad": 0.501,
    "fx_tan_q32": 3.0,
    "fx_tan": 0.65,
    "fx_atan2": 0.75,
}
UNITS = {
    "fx_sincos": "lsb_q30",
    "fx_angle_from_rad": "lsb_turn",
    "fx_angle_to_rad": "lsb_q16",
    "fx_tan_q32": "rel_lsb_q32",
    "fx_tan": "lsb_q16",
    "fx_atan2": "lsb_turn",
}
MIN_INPUTS = {
    "fx_sincos": 12_000_000,
    "fx_angle_from_rad": 9_000_000,
    "fx_angle_to_rad": 9_000_000,
    "fx_tan_q32": 2 * 102943 + 1,  # every input of the domain
    "fx_tan": 205_000,
    "fx_atan2": 5_000_000,
}


@pytest.fixture(scope="module")
def sweep() -> dict[str, dict[str, Any]]:
    lib = build_host()
    exe = compile_program(
        "trig_sweep", [TESTS_FIRMWARE / "trig_sweep.c"], link=[lib, "-lm"]
    )
    proc = run([exe, "1"], timeout=300)
    assert proc.returncode == 0, describe(proc)
    out: dict[str, dict[str, Any]] = {}
    for line in proc.stdout.splitlines():
        rec = json.loads(line)
        out[rec["fn"]] = rec
    return out


def documented_bounds() -> dict[str, float]:
    text = TRIG_H.read_text()
    block = text.split("Error bounds", 1)[1].split("Domains covered", 1)[0]
    bounds: dict[str, float] = {}
    for line in block.splitlines():
        m = re.match(r"\s*\*\s+((?:fx_\w+)(?:,\s*fx_\w+)*)\s.*\[([0-9.]+)\s*LSB\]", line)
        if m is None:
            continue
        names = re.split(r",\s*", m.group(1))
        bounds[names[0]] = float(m.group(2))
    return bounds


def test_header_documents_the_bounds() -> None:
    assert documented_bounds() == BOUNDS


def test_every_function_swept(sweep: dict[str, dict[str, Any]]) -> None:
    assert set(sweep) == set(BOUNDS)


@pytest.mark.parametrize("fn", sorted(BOUNDS))
def test_max_error_within_bound(sweep: dict[str, dict[str, Any]], fn: str) -> None:
    rec = sweep[fn]
    assert rec["unit"] == UNITS[fn]
    assert rec["n"] >= MIN_INPUTS[fn], rec
    assert rec["max_err"] <= BOUNDS[fn], (
        f"{fn}: {rec['max_err']} {rec['unit']} at {rec['where']} exceeds {BOUNDS[fn]}"
    )


@pytest.mark.parametrize("fn", sorted(BOUNDS))
def test_symmetries_and_saturation(sweep: dict[str, dict[str, Any]], fn: str) -> None:
    rec = sweep[fn]
    assert rec["violations"] == 0, rec["violation_where"]


# ---------------------------------------------------------------- ctypes


@pytest.fixture(scope="module")
def lib() -> ctypes.CDLL:
    build_host()
    dll = ctypes.CDLL(str(HOST_LIB_SHARED))
    dll.fx_angle_from_rad.restype = ctypes.c_uint32
    dll.fx_angle_from_rad.argtypes = [ctypes.c_int32]
    dll.fx_angle_to_rad.restype = ctypes.c_int32
    dll.fx_angle_to_rad.argtypes = [ctypes.c_uint32]
    dll.fx_sin.restype = ctypes.c_int32
    dll.fx_sin.argtypes = [ctypes.c_uint32]
    dll.fx_cos.restype = ctypes.c_int32
    dll.fx_cos.argtypes = [ctypes.c_uint32]
    dll.fx_tan.restype = ctypes.c_int32
    dll.fx_tan.argtypes = [ctypes.c_int32, ctypes.POINTER(ctypes.c_uint32)]
    dll.fx_atan2.restype = ctypes.c_uint32
    dll.fx_atan2.argtypes = [ctypes.c_int64, ctypes.c_int64]
    return dll


def test_known_values(lib: ctypes.CDLL) -> None:
    one = 1 << 30
    assert lib.fx_sin(0) == 0 and lib.fx_cos(0) == one
    assert lib.fx_sin(1 << 30) == one and lib.fx_cos(1 << 30) == 0
    assert lib.fx_sin(1 << 31) == 0 and lib.fx_cos(1 << 31) == -one
    # 35 degrees, the thesis's half-angle
    x35 = round(math.radians(35) * 65536)
    a = lib.fx_angle_from_rad(x35)
    assert abs(a - x35 / 65536 / (2 * math.pi) * 2**32) <= 0.75
    sat = ctypes.c_uint32(0)
    t = lib.fx_tan(round(math.radians(35) * 65536), ctypes.byref(sat))
    assert abs(t / 65536 - math.tan(round(math.radians(35) * 65536) / 65536)) <= 0.65 / 65536
    assert sat.value == 0
    assert lib.fx_tan(1 << 20, ctypes.byref(sat)) == 2**31 - 1 and sat.value == 1
    assert lib.fx_atan2(0, 0) == 0
    assert lib.fx_atan2(1, 1) == 1 << 29
    assert lib.fx_atan2(0, -5) == 1 << 31
    assert lib.fx_atan2(-3, 0) == 3 << 30
    assert lib.fx_angle_to_rad(1 << 31) == -205887  # -pi: the range is [-pi, pi)


@pytest.mark.parametrize("deg", [-180.0, -91.0, -35.0, 0.0, 12.5, 90.0, 179.0])
def test_round_trip_through_binary_angle(lib: ctypes.CDLL, deg: float) -> None:
    x = round(math.radians(deg) * 65536)
    back = lib.fx_angle_to_rad(lib.fx_angle_from_rad(x))
    want = math.remainder(x / 65536, 2 * math.pi)
    assert abs(back / 65536 - want) <= 1.5 / 65536 or abs(abs(want) - math.pi) < 1e-4
