"""The soft-float check (Makefile SOFT_FLOAT_RE, `make soft-float-scan`)
catches every kind of float helper an ARM object can pull in, and passes an
integer-only one: fed objects compiled here that use one helper each."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from tests.firmware.build_helpers import REPO, require_tool

# C snippets and the helper each makes gcc call on Cortex-M3 (soft float)
USES = {
    "int_to_float": ("float f(int x) { return (float)x; }", "__aeabi_i2f"),
    "unsigned_to_double": ("double f(unsigned x) { return (double)x; }", "__aeabi_ui2d"),
    "long_long_to_float": ("float f(long long x) { return (float)x; }", "__aeabi_l2f"),
    "float_add": ("float f(float a, float b) { return a + b; }", "__aeabi_fadd"),
    "double_compare": ("int f(double a, double b) { return a < b; }", "__aeabi_dcmplt"),
    "float_to_int": ("int f(float a) { return (int)a; }", "__aeabi_f2iz"),
    "float_to_double": ("double f(float a) { return a; }", "__aeabi_f2d"),
}


def _object(tmp_path: Path, name: str, code: str) -> Path:
    gcc = require_tool("arm-none-eabi-gcc")
    src = tmp_path / f"{name}.c"
    obj = tmp_path / f"{name}.o"
    src.write_text(code + "\n")
    subprocess.run([gcc, "-mcpu=cortex-m3", "-mthumb", "-mfloat-abi=soft", "-O2", "-c",
                    str(src), "-o", str(obj)], check=True)
    return obj


def _scan(obj: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["make", "-s", "--no-print-directory", "soft-float-scan",
                           f"OBJ={obj}"], cwd=REPO, capture_output=True, text=True,
                          check=False)


@pytest.mark.parametrize("name", list(USES))
def test_scan_catches_the_helper(tmp_path: Path, name: str) -> None:
    code, helper = USES[name]
    done = _scan(_object(tmp_path, name, code))
    assert done.returncode != 0, done.stdout + done.stderr
    assert f"U {helper}" in done.stdout, done.stdout


def test_scan_passes_integer_code(tmp_path: Path) -> None:
    obj = _object(tmp_path, "ints", "long long f(int a, int b) { return (long long)a * b / 3; }")
    done = _scan(obj)
    assert done.returncode == 0, done.stdout + done.stderr
