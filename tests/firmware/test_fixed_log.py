"""Accuracy promises of covctl/fixed_log.h against numpy float64.

tests/firmware/log_sweep.c runs one function of the header over inputs
written to its stdin; the inputs and the reference values come from numpy
here: every small integer and a dense sweep of every binade for log2, dense
strides and every breakpoint of the range reduction for the powers of two,
plus seeded random inputs.  The bounds asserted are the bracketed numbers of
fixed_log.h's "Error bounds" table.
"""

from __future__ import annotations

import re
import subprocess
from functools import cache

import numpy as np
import numpy.typing as npt
import pytest

from tests.firmware.build_helpers import (
    FIRMWARE_INCLUDE,
    TESTS_FIRMWARE,
    build_host,
    compile_program,
)

LOG_H = FIRMWARE_INCLUDE / "covctl" / "fixed_log.h"
Q32 = 2.0**32
Q30 = 2.0**30
I64 = npt.NDArray[np.int64]

# fixed_log.h's bracketed bounds (LSB of the result's format)
BOUNDS = {"fx_log2_u64": 0.55, "fx_exp2_q32": 0.85, "fx_exp2_neg_q32": 0.95}
MIN_INPUTS = 2_000_000


@cache
def sweep_program() -> str:
    lib = build_host()
    return str(compile_program("log_sweep", [TESTS_FIRMWARE / "log_sweep.c"], link=[lib]))


def run_sweep(fn: str, inputs: I64) -> tuple[I64, I64, I64]:
    proc = subprocess.run([sweep_program(), fn], input=inputs.astype("<i8").tobytes(),
                          capture_output=True, timeout=300, check=True)
    out = np.frombuffer(proc.stdout, dtype="<i8").reshape(-1, 3)
    assert out.shape[0] == inputs.size
    return out[:, 0].copy(), out[:, 1].copy(), out[:, 2].copy()


def documented_bounds() -> dict[str, float]:
    block = LOG_H.read_text().split("Error bounds", 1)[1].split("No floating point", 1)[0]
    entries = re.split(r"\n \*   (?=fx_)", block)[1:]
    out: dict[str, float] = {}
    for e in entries:
        name = e.split()[0]
        m = re.search(r"\[([0-9.]+) LSB\]", e)
        assert m is not None, e
        out[name] = float(m.group(1))
    return out


def test_header_documents_the_bounds() -> None:
    assert documented_bounds() == BOUNDS


def log2_inputs() -> npt.NDArray[np.uint64]:
    rng = np.random.default_rng(7)
    parts = [np.arange(1, 1 << 20, dtype=np.uint64)]
    for k in range(20, 64):
        base = np.uint64(1) << np.uint64(k)
        step = max(1, (1 << k) // 20_000)
        parts.append(base + np.arange(0, 1 << k, step, dtype=np.uint64)[:20_000])
        # both sides of every table breakpoint 2^k (1 + j/64)
        j = np.arange(64, dtype=np.uint64)
        brk = base + (j << np.uint64(k)) // np.uint64(64)
        parts += [brk, brk + np.uint64(1), brk - np.uint64(1)]
    parts.append(rng.integers(1, 2**63, size=300_000, dtype=np.uint64) * np.uint64(2)
                 + np.uint64(1))
    parts.append(np.array([2**64 - 1, 2**63, 2**63 - 1], dtype=np.uint64))
    return np.concatenate(parts)


def test_log2_within_bound() -> None:
    x = log2_inputs()
    got, _, sat = run_sweep("log2", x.view(np.int64))
    assert x.size >= MIN_INPUTS
    assert not sat.any()
    # float64 log2 of the rounded input: the conversion moves log2 by < 2^-53
    ref = np.log2(x.astype(np.float64))
    err = np.abs(got.astype(np.float64) - ref * Q32)
    worst = int(err.argmax())
    assert err[worst] <= BOUNDS["fx_log2_u64"], (int(x[worst]), float(err[worst]))
    # exact at the powers of two
    pw = np.uint64(1) << np.arange(64, dtype=np.uint64)
    got_pw, _, _ = run_sweep("log2", pw.view(np.int64))
    assert np.array_equal(got_pw, np.arange(64, dtype=np.int64) << 32)


def test_log2_of_zero_saturates() -> None:
    got, _, sat = run_sweep("log2", np.array([0], dtype=np.int64))
    assert got[0] == np.iinfo(np.int64).min and sat[0] == 1


def exp2_inputs() -> I64:
    rng = np.random.default_rng(11)
    one = 1 << 32
    dense = np.arange(-40 * one, 40 * one, 8191 * 8 + 1, dtype=np.int64)  # odd stride
    ints = np.arange(-64, 65, dtype=np.int64) * one
    near = np.concatenate([ints - 1, ints, ints + 1])
    rand = rng.integers(-(2**40), 2**40, size=300_000, dtype=np.int64)
    return np.concatenate([dense, near, rand])


def test_exp2_mantissa_within_bound() -> None:
    y = exp2_inputs()
    m, e, sat = run_sweep("exp2", y)
    assert y.size >= MIN_INPUTS and not sat.any()
    e_ref = -((-y) >> 32)  # ceil(y / 2^32)
    assert np.array_equal(e, e_ref)
    f = (e_ref << 32) - y  # in [0, 2^32)
    assert f.min() >= 0 and f.max() < 1 << 32
    assert m.min() >= 1 << 29 and m.max() <= 1 << 30
    ref = np.exp2(-f.astype(np.float64) / Q32) * Q30
    err = np.abs(m.astype(np.float64) - ref)
    worst = int(err.argmax())
    assert err[worst] <= BOUNDS["fx_exp2_q32"], (int(y[worst]), float(err[worst]))


def test_exp2_neg_within_bound() -> None:
    y = exp2_inputs()
    y = np.abs(y[y > -(1 << 62)])
    got, _, sat = run_sweep("exp2_neg", y)
    assert y.size >= MIN_INPUTS and not sat.any()
    ref = np.exp2(-y.astype(np.float64) / Q32) * Q30
    err = np.abs(got.astype(np.float64) - ref)
    worst = int(err.argmax())
    assert err[worst] <= BOUNDS["fx_exp2_neg_q32"], (int(y[worst]), float(err[worst]))
    assert got[y >= 32 << 32].max() == 0


def test_exp2_outside_domain_saturates() -> None:
    got, _, sat = run_sweep("exp2_neg", np.array([-1, -(1 << 40)], dtype=np.int64))
    assert list(got) == [1 << 30, 1 << 30] and list(sat) == [1, 1]
    m, e, sat = run_sweep("exp2", np.array([np.iinfo(np.int64).max], dtype=np.int64))
    assert m[0] == 1 << 30 and e[0] == 2**31 - 1 and sat[0] == 1


@pytest.mark.parametrize("fn", ["log2", "exp2"])
def test_sweep_reports_the_measured_error(fn: str) -> None:
    """The measured maxima quoted in fixed_log.h (printed for the record)."""
    if fn == "log2":
        x = log2_inputs()
        got, _, _ = run_sweep("log2", x.view(np.int64))
        err = np.abs(got - np.log2(x.astype(np.float64)) * Q32).max()
    else:
        y = exp2_inputs()
        m, e, _ = run_sweep("exp2", y)
        f = (e.astype(np.int64) << 32) - y
        err = np.abs(m - np.exp2(-f / Q32) * Q30).max()
    print(f"{fn}: max error {err:.4f} LSB")
    assert err > 0.25  # a real rounding is seen: the sweep is not vacuous
