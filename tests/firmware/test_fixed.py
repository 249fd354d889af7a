"""Accuracy and saturation promises of covctl/fixed.h.

The heavy lifting is tests/firmware/fx_sweep.c (compiled against the host
build), which measures every function's maximum error against float64 over
its whole input domain and checks the saturation counter; this module
asserts its results against the bounds documented in fixed.h, and checks the
defined behaviour at zero and outside the domain through ctypes.
"""

from __future__ import annotations

import ctypes
import json
import re
from collections.abc import Callable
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

FIXED_H = FIRMWARE_INCLUDE / "covctl" / "fixed.h"

# Maximum error in LSB of the result that the test asserts for each function
# of fixed.h; the same numbers appear in brackets in fixed.h's "Error bounds"
# table (test_header_documents_the_asserted_bounds keeps them in step).
BOUNDS: dict[str, float] = {
    "fx_sat32": 0.0,
    "fx_add": 0.0,
    "fx_sub": 0.0,
    "fx_mul": 0.5,
    "fx30_mul": 0.5,
    "fx_div": 0.5,
    "fx_div64": 0.5,
    "fx_mul64_shift": 0.5,
    "fx_rshift_round": 0.5,
    "fx_sqrt": 0.5,
    "fx_isqrt64": 0.0,
    # Derived in fixed_exp.c's header (< 0.65 LSB of Q2.30); measured 0.625.
    "fx_exp_neg": 0.65,
    "fx_exp_neg_q32": 0.65,
}

# Lower limits on the number of inputs each sweep must have checked, so that
# a sweep that silently shrank is caught.
MIN_INPUTS: dict[str, int] = {
    "fx_sat32": 1_000_000,
    "fx_add": 1_000_000,
    "fx_sub": 1_000_000,
    "fx_mul": 20_000_000,
    "fx30_mul": 20_000_000,
    "fx_div": 20_000_000,
    "fx_div64": 10_000_000,
    "fx_mul64_shift": 10_000_000,
    "fx_rshift_round": 10_000_000,
    "fx_sqrt": (1 << 22) + 10_000_000,
    "fx_isqrt64": 1 << 24,
    "fx_exp_neg": 1 << 32,  # every int32 input
    "fx_exp_neg_q32": 20_000_000,
}

FX_ONE = 1 << 16
FX_MAX = 2**31 - 1
FX_MIN = -(2**31)
FX30_ONE = 1 << 30
INT64_MAX = 2**63 - 1
INT64_MIN = -(2**63)


# ---------------------------------------------------------------- helpers


def _strip_comments(text: str) -> str:
    return re.sub(r"/\*.*?\*/|//[^\n]*", " ", text, flags=re.S)


def declared_functions() -> set[str]:
    """Names of the functions fixed.h declares."""
    code = _strip_comments(FIXED_H.read_text())
    return set(re.findall(r"^\s*[A-Za-z_][\w ]*?\b(\w+)\s*\([^;{]*\)\s*;", code, flags=re.M))


def documented_bounds() -> dict[str, float]:
    """The bracketed bounds of the "Error bounds" table in fixed.h."""
    text = FIXED_H.read_text()
    block = text.split("Error bounds", 1)[1].split("*/", 1)[0]
    entries: list[str] = []
    for line in block.splitlines():
        body = line.lstrip(" *")
        if re.match(r"fx\w*\b", body) and line.lstrip().startswith("*   "):
            entries.append(body)
        elif entries and "[" not in entries[-1]:
            entries[-1] += " " + body
    bounds: dict[str, float] = {}
    for entry in entries:
        names = re.match(r"((?:fx\w+)(?:,\s*fx\w+)*)", entry)
        value = re.search(r"\[([0-9.]+)(?:\s*LSB)?\]", entry)
        assert names is not None and value is not None, f"unparsable bound entry: {entry!r}"
        for name in re.split(r",\s*", names.group(1)):
            bounds[name] = float(value.group(1))
    return bounds


# ---------------------------------------------------------------- the sweep


@pytest.fixture(scope="module")
def sweep() -> dict[str, dict[str, Any]]:
    lib = build_host()
    exe = compile_program(
        "fx_sweep",
        [TESTS_FIRMWARE / "fx_sweep.c"],
        link=[lib, "-lm"],
    )
    proc = run([exe, "1"], timeout=600)
    assert proc.returncode == 0, describe(proc)
    results: dict[str, dict[str, Any]] = {}
    for line in proc.stdout.splitlines():
        rec = json.loads(line)
        assert rec["fn"] not in results, f"{rec['fn']} reported twice"
        results[rec["fn"]] = rec
    return results


def test_every_declared_function_is_swept_and_bounded(sweep: dict[str, dict[str, Any]]) -> None:
    declared = declared_functions()
    assert declared, "no prototypes parsed from fixed.h"
    assert declared == set(BOUNDS), "fixed.h and BOUNDS list different functions"
    assert set(sweep) == declared, "fx_sweep.c does not cover exactly fixed.h's functions"


def test_header_documents_the_asserted_bounds() -> None:
    assert documented_bounds() == BOUNDS


@pytest.mark.parametrize("fn", sorted(BOUNDS))
def test_max_error_within_bound(sweep: dict[str, dict[str, Any]], fn: str) -> None:
    rec = sweep[fn]
    assert rec["n"] >= MIN_INPUTS[fn], rec
    assert rec["max_err_lsb"] <= BOUNDS[fn], (
        f"{fn}: max error {rec['max_err_lsb']} LSB ({rec['lsb']}) at {rec['where']} "
        f"exceeds the bound {BOUNDS[fn]}"
    )


@pytest.mark.parametrize("fn", sorted(BOUNDS))
def test_saturation_promises(sweep: dict[str, dict[str, Any]], fn: str) -> None:
    rec = sweep[fn]
    assert rec["saturations_expected_ok"] is True, (
        f"{fn}: {rec['sat_violations']} saturation violations, first: {rec['sat_violation_where']}"
    )
    assert rec["sat_violations"] == 0


@pytest.mark.parametrize(
    "fn",
    sorted(
        fn
        for fn in BOUNDS
        if fn not in ("fx_exp_neg", "fx_exp_neg_q32", "fx_sat32", "fx_add", "fx_sub")
    ),
)
def test_correctly_rounded(sweep: dict[str, dict[str, Any]], fn: str) -> None:
    """Ties away from zero, as fixed.h promises, and never the other neighbour."""
    rec = sweep[fn]
    assert rec["rounding_mismatches"] == 0, rec["rounding_mismatch_where"]


def test_saturating_inputs_were_exercised(sweep: dict[str, dict[str, Any]]) -> None:
    for fn in (
        "fx_sat32",
        "fx_add",
        "fx_sub",
        "fx_mul",
        "fx30_mul",
        "fx_div",
        "fx_div64",
        "fx_mul64_shift",
        "fx_sqrt",
        "fx_exp_neg",
        "fx_exp_neg_q32",
    ):
        assert sweep[fn]["n_saturating"] > 1000, fn


def test_exp_is_monotone(sweep: dict[str, dict[str, Any]]) -> None:
    assert sweep["fx_exp_neg"]["monotone"] is True


# ---------------------------------------------------------------- ctypes


class Fixed:
    """ctypes view of the fixed.h functions in build/host/libcovctl.so."""

    def __init__(self, lib: ctypes.CDLL) -> None:
        i32, i64, u32 = ctypes.c_int32, ctypes.c_int64, ctypes.c_uint32
        psat = ctypes.POINTER(u32)
        sigs: dict[str, tuple[Any, list[Any]]] = {
            "fx_sat32": (i32, [i64, psat]),
            "fx_add": (i32, [i32, i32, psat]),
            "fx_sub": (i32, [i32, i32, psat]),
            "fx_mul": (i32, [i32, i32, psat]),
            "fx30_mul": (i32, [i32, i32, psat]),
            "fx_div": (i32, [i32, i32, psat]),
            "fx_div64": (i64, [i64, i64, psat]),
            "fx_mul64_shift": (i64, [i64, i64, ctypes.c_uint, psat]),
            "fx_sqrt": (i32, [i32, psat]),
            "fx_exp_neg": (i32, [i32, psat]),
            "fx_exp_neg_q32": (i32, [i64, psat]),
        }
        self.fns: dict[str, Callable[..., int]] = {}
        for name, (res, args) in sigs.items():
            f = getattr(lib, name)
            f.restype = res
            f.argtypes = args
            self.fns[name] = f

    def call(self, name: str, *args: int, start: int = 0) -> tuple[int, int]:
        """(result, saturations counted) with the counter starting at `start`."""
        sat = ctypes.c_uint32(start)
        result = self.fns[name](*args, ctypes.byref(sat))
        return int(result), sat.value - start

    def call_null(self, name: str, *args: int) -> int:
        """The same call with a NULL counter."""
        return int(self.fns[name](*args, None))


@pytest.fixture(scope="module")
def fx() -> Fixed:
    build_host()
    return Fixed(ctypes.CDLL(str(HOST_LIB_SHARED)))


@pytest.mark.parametrize(
    ("name", "args", "want", "count"),
    [
        # division by zero is defined and counted
        ("fx_div", (0, 0), 0, 1),
        ("fx_div", (1, 0), FX_MAX, 1),
        ("fx_div", (FX_ONE, 0), FX_MAX, 1),
        ("fx_div", (FX_MAX, 0), FX_MAX, 1),
        ("fx_div", (-1, 0), FX_MIN, 1),
        ("fx_div", (FX_MIN, 0), FX_MIN, 1),
        ("fx_div64", (0, 0), 0, 1),
        ("fx_div64", (5, 0), INT64_MAX, 1),
        ("fx_div64", (-5, 0), INT64_MIN, 1),
        ("fx_div64", (INT64_MIN, -1), INT64_MAX, 1),
        ("fx_div64", (INT64_MIN, 1), INT64_MIN, 0),
        # ordinary quotients count nothing
        ("fx_div", (0, FX_ONE), 0, 0),
        ("fx_div", (FX_ONE, 2 * FX_ONE), FX_ONE // 2, 0),
        ("fx_div", (-3 * FX_ONE, 2 * FX_ONE), -(3 * FX_ONE) // 2, 0),
        ("fx_div", (FX_MAX, 1), FX_MAX, 1),
        ("fx_div", (FX_MIN, -FX_ONE), FX_MAX, 1),
        ("fx_div", (FX_MIN, FX_ONE), FX_MIN, 0),
        # sqrt: negative input gives 0 and counts
        ("fx_sqrt", (-1,), 0, 1),
        ("fx_sqrt", (FX_MIN,), 0, 1),
        ("fx_sqrt", (-FX_ONE,), 0, 1),
        ("fx_sqrt", (0,), 0, 0),
        ("fx_sqrt", (FX_ONE,), FX_ONE, 0),
        ("fx_sqrt", (4 * FX_ONE,), 2 * FX_ONE, 0),
        ("fx_sqrt", (FX_ONE // 4,), FX_ONE // 2, 0),
        # exp: negative input is treated as 0 (result 1.0) and counts
        ("fx_exp_neg", (-1,), FX30_ONE, 1),
        ("fx_exp_neg", (FX_MIN,), FX30_ONE, 1),
        ("fx_exp_neg", (-FX_ONE,), FX30_ONE, 1),
        ("fx_exp_neg", (0,), FX30_ONE, 0),
        ("fx_exp_neg", (22 * FX_ONE,), 0, 0),
        ("fx_exp_neg", (FX_MAX,), 0, 0),
        ("fx_exp_neg_q32", (-1,), FX30_ONE, 1),
        ("fx_exp_neg_q32", (INT64_MIN,), FX30_ONE, 1),
        ("fx_exp_neg_q32", (0,), FX30_ONE, 0),
        ("fx_exp_neg_q32", (INT64_MAX,), 0, 0),
        # products and sums saturate, and count, instead of wrapping
        ("fx_mul", (FX_MAX, 2 * FX_ONE), FX_MAX, 1),
        ("fx_mul", (FX_MIN, FX_MIN), FX_MAX, 1),
        ("fx_mul", (FX_MIN, FX_ONE), FX_MIN, 0),
        ("fx_mul", (FX_MIN, -FX_ONE), FX_MAX, 1),
        ("fx30_mul", (FX_MIN, FX_MIN), FX_MAX, 1),
        ("fx30_mul", (FX30_ONE, FX30_ONE), FX30_ONE, 0),
        ("fx_add", (FX_MAX, 1), FX_MAX, 1),
        ("fx_sub", (FX_MIN, 1), FX_MIN, 1),
        ("fx_sat32", (2**40,), FX_MAX, 1),
        ("fx_sat32", (-(2**40),), FX_MIN, 1),
        ("fx_mul64_shift", (INT64_MAX, INT64_MAX, 0), INT64_MAX, 1),
        ("fx_mul64_shift", (INT64_MIN, INT64_MIN, 126), 1, 0),
    ],
)
def test_defined_behaviour(
    fx: Fixed, name: str, args: tuple[int, ...], want: int, count: int
) -> None:
    got, counted = fx.call(name, *args)
    assert (got, counted) == (want, count), f"{name}{args}"
    # the counter is incremented, not set
    got2, counted2 = fx.call(name, *args, start=41)
    assert (got2, counted2) == (want, count), f"{name}{args} with the counter at 41"
    # a NULL counter is allowed and changes nothing else
    assert fx.call_null(name, *args) == want, f"{name}{args} with a NULL counter"
