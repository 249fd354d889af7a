"""Static and dynamic analysis of the firmware core.

(a) cppcheck over firmware/src and firmware/include reports nothing;
(b) clang-tidy (checks in /.clang-tidy) is clean on every firmware/src/*.c;
(c) no float or double anywhere in firmware/ outside comments;
(d) `make check-float`: the ARM objects reference no soft-float helper;
(e) all of firmware/src plus tests/firmware/sanitize_driver.c built with
    -fsanitize=address,undefined -fno-sanitize-recover=all runs clean;
and every public and private header compiles on its own.

The file lists are taken at run time, so modules added later are covered.
A missing tool fails its test, naming the tool (build_helpers.missing).
"""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

import pytest

from tests.firmware.build_helpers import (
    BUILD_TEST,
    FIRMWARE,
    FIRMWARE_INCLUDE,
    FIRMWARE_SRC,
    REPO,
    TESTS_FIRMWARE,
    compile_program,
    describe,
    firmware_sources,
    make,
    missing,
    require_tool,
    run,
)
from tools.cflags import warn_core

CLANG_TIDY_CONFIG = REPO / ".clang-tidy"

# The Makefile's warning set, WARN (without -Werror: the analysers report
# warnings through their own channels).
WARN = warn_core(werror=False)

SANITIZE = (
    "-fsanitize=address,undefined",
    "-fno-sanitize-recover=all",
    "-fno-omit-frame-pointer",
)


def _rel(path: Path) -> str:
    return str(path.relative_to(REPO))


def test_firmware_sources_present() -> None:
    names = {p.name for p in firmware_sources()}
    assert {"fixed_basic.c", "fixed_div.c", "fixed_exp.c", "fixed_sqrt.c"} <= names


# ---------------------------------------------------------------- (a) cppcheck


def test_cppcheck_clean() -> None:
    cppcheck = require_tool("cppcheck")
    proc = run(
        [
            cppcheck,
            "--enable=warning,style,performance,portability",
            "--std=c99",
            "--error-exitcode=1",
            "--inline-suppr",
            "--suppress=missingIncludeSystem",
            "--quiet",
            "--template={file}:{line}:{column}: {severity} [{id}] {message}",
            f"-I{_rel(FIRMWARE_INCLUDE)}",
            _rel(FIRMWARE_SRC),
            _rel(FIRMWARE_INCLUDE),
        ],
        timeout=300,
    )
    assert proc.returncode == 0, describe(proc)
    assert proc.stderr.strip() == "", describe(proc)


# ---------------------------------------------------------------- (b) clang-tidy


@pytest.mark.parametrize("src", firmware_sources(), ids=lambda p: p.name)
def test_clang_tidy_clean(src: Path) -> None:
    clang_tidy = require_tool("clang-tidy")
    assert CLANG_TIDY_CONFIG.is_file(), "missing .clang-tidy at the repository root"
    proc = run(
        [
            clang_tidy,
            "--quiet",
            f"--config-file={CLANG_TIDY_CONFIG}",
            _rel(src),
            "--",
            *WARN,
            f"-I{_rel(FIRMWARE_INCLUDE)}",
        ],
        timeout=300,
    )
    findings = [ln for ln in proc.stdout.splitlines() if re.search(r"\b(warning|error):", ln)]
    assert proc.returncode == 0 and not findings, describe(proc)


def test_clang_tidy_config_keeps_key_checks() -> None:
    """The firmware rules that clang-tidy enforces stay enabled."""
    clang_tidy = require_tool("clang-tidy")
    src = FIRMWARE_SRC / "fixed_basic.c"
    proc = run(
        [
            clang_tidy,
            f"--config-file={CLANG_TIDY_CONFIG}",
            "--list-checks",
            _rel(src),
            "--",
            "-std=c99",
            f"-I{_rel(FIRMWARE_INCLUDE)}",
        ]
    )
    assert proc.returncode == 0, describe(proc)
    enabled = set(proc.stdout.split())
    for check in (
        "misc-no-recursion",
        "bugprone-narrowing-conversions",
        "clang-analyzer-core.DivideZero",
        "cert-dcl16-c",
        "readability-braces-around-statements",
    ):
        assert check in enabled, check


# ---------------------------------------------------------------- (c) no float

FLOAT_WORDS = re.compile(
    r"\b(float|double|float_t|double_t|_Complex|_Imaginary|"
    r"FLT_\w+|DBL_\w+|LDBL_\w+|HUGE_VAL\w*|INFINITY|NAN)\b"
)
FLOAT_HEADERS = re.compile(r"#\s*include\s*[<\"](math|float|complex|tgmath|fenv)\.h[>\"]")
PP_NUMBER = re.compile(r"\.?\d(?:[eEpP][+-]|[0-9A-Za-z_.])*")


def strip_comments_and_strings(text: str) -> str:
    """C source with comments, string and character literals blanked out.

    Newlines are kept so that line numbers still match."""
    out: list[str] = []
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("/*", i):
            j = text.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
        elif text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i))
            i = j
        elif c in "\"'":
            j = i + 1
            while j < n and text[j] != c and text[j] != "\n":
                j += 2 if text[j] == "\\" else 1
            out.append(c + " " * (min(j, n) - i - 1) + (c if j < n else ""))
            i = j + 1
        else:
            out.append(c)
            i += 1
    return "".join(out)


def is_float_literal(token: str) -> bool:
    t = token.lower()
    if t.startswith("0x"):
        return "p" in t or "." in t
    return "." in t or "e" in t


def float_uses(text: str) -> list[tuple[int, str]]:
    """(line, what) for every floating-point use outside comments."""
    code = strip_comments_and_strings(text)
    found: list[tuple[int, str]] = []
    originals = text.splitlines()
    for lineno, line in enumerate(code.splitlines(), start=1):
        for m in FLOAT_WORDS.finditer(line):
            found.append((lineno, m.group(0)))
        if re.match(r"\s*#\s*include\b", line):
            # the header name may be a "string": look at the original line
            for m in FLOAT_HEADERS.finditer(originals[lineno - 1]):
                found.append((lineno, m.group(0)))
        for m in PP_NUMBER.finditer(line):
            start = m.start()
            if start > 0 and (line[start - 1].isalnum() or line[start - 1] == "_"):
                continue  # a digit inside an identifier such as u128_t
            if is_float_literal(m.group(0)):
                found.append((lineno, m.group(0)))
    return found


def test_float_scanner_finds_what_it_should() -> None:
    sample = (
        "/* double in a comment */ int a; // float here too\n"
        'const char *s = "double";\n'
        "static double x;\n"
        "int y = 1.5;\n"
        "int z = 0x1e5 + 10U + 1e3;\n"
        "#include <math.h>\n"
        "uint64_t u128_t2 = 0x1p3;\n"
        '#include "float.h" /* double */\n'
        "int w = v.x + a[0].y + 'd' + 12ULL;\n"
    )
    found = float_uses(sample)
    assert found == [
        (3, "double"),
        (4, "1.5"),
        (5, "1e3"),
        (6, "#include <math.h>"),
        (7, "0x1p3"),
        (8, '#include "float.h"'),
    ]


def test_no_float_in_firmware() -> None:
    files = sorted(p for p in FIRMWARE.rglob("*") if p.suffix in (".c", ".h") and p.is_file())
    assert files, "no firmware sources found"
    bad = [
        f"{_rel(path)}:{line}: {what}"
        for path in files
        for line, what in float_uses(path.read_text(errors="replace"))
    ]
    assert not bad, "floating point in firmware:\n" + "\n".join(bad)


# ---------------------------------------------------------------- (d) check-float


def test_make_check_float() -> None:
    require_tool("arm-none-eabi-gcc")
    require_tool("arm-none-eabi-nm")
    proc = make("check-float")
    assert proc.returncode == 0, describe(proc)
    assert "no soft-float helper" in proc.stdout, describe(proc)


# ---------------------------------------------------------------- (e) sanitizers


def sanitizer_compiler() -> str:
    """The first of clang, gcc that can link an ASan + UBSan program.

    (clang needs its runtime package, libclang-rt-*-dev on Debian; gcc
    needs libasan and libubsan.)"""
    BUILD_TEST.mkdir(parents=True, exist_ok=True)
    probe = BUILD_TEST / "sanitize_probe.c"
    probe.write_text("int main(void) { return 0; }\n")
    tried: list[str] = []
    for cc in ("clang", "gcc"):
        if not (path := shutil.which(cc)):
            tried.append(f"{cc}: not installed")
            continue
        exe = BUILD_TEST / f"sanitize_probe_{cc}"
        proc = run([path, *SANITIZE, str(probe), "-o", str(exe)], timeout=120)
        if proc.returncode == 0:
            return cc
        last = (proc.stderr.strip().splitlines() or ["link failed"])[-1]
        tried.append(f"{cc}: {last}")
    reason = "no compiler can link -fsanitize=address,undefined: " + "; ".join(tried)
    missing(reason)


def test_sanitizer_build_runs_clean() -> None:
    cc = sanitizer_compiler()
    exe = compile_program(
        f"sanitize_driver_{cc}",
        [*firmware_sources(), TESTS_FIRMWARE / "sanitize_driver.c"],
        compiler=cc,
        cflags=("-std=c99", "-O1", "-g", "-Wall", "-Wextra"),
        extra_flags=SANITIZE,
    )
    env = dict(os.environ)
    env["ASAN_OPTIONS"] = "detect_leaks=1:abort_on_error=0:halt_on_error=1"
    env["UBSAN_OPTIONS"] = "print_stacktrace=1:halt_on_error=1"
    proc = run([exe, "500000", "1"], timeout=300, env=env)
    assert proc.returncode == 0, describe(proc)
    assert "sanitize_driver: fixed:" in proc.stdout, describe(proc)
    assert " 0 failed checks" in proc.stdout, describe(proc)
    assert "runtime error" not in proc.stderr, describe(proc)


# ---------------------------------------------------------------- headers


@pytest.mark.parametrize(
    "header", sorted((FIRMWARE_INCLUDE / "covctl").glob("*.h")), ids=lambda p: p.name
)
def test_public_header_is_self_contained(header: Path) -> None:
    gcc = require_tool("gcc")
    BUILD_TEST.mkdir(parents=True, exist_ok=True)
    unit = BUILD_TEST / f"header_{header.stem}.c"
    unit.write_text(
        f'#include "covctl/{header.name}"\n#include "covctl/{header.name}"\n'
        "int header_unit_dummy(void);\n"
    )
    proc = run([gcc, *WARN, "-Werror", f"-I{FIRMWARE_INCLUDE}", "-fsyntax-only", str(unit)])
    assert proc.returncode == 0, describe(proc)


@pytest.mark.parametrize("header", sorted(FIRMWARE_SRC.glob("*.h")), ids=lambda p: p.name)
def test_private_header_is_self_contained(header: Path) -> None:
    """The private headers beside the sources (int_util.h, *_internal.h)."""
    gcc = require_tool("gcc")
    BUILD_TEST.mkdir(parents=True, exist_ok=True)
    unit = BUILD_TEST / f"private_header_{header.stem}.c"
    unit.write_text(
        f'#include "{header.name}"\n#include "{header.name}"\n'
        "int header_unit_dummy(void);\n"
    )
    proc = run([gcc, *WARN, "-Werror", f"-I{FIRMWARE_INCLUDE}", f"-I{FIRMWARE_SRC}",
                "-fsyntax-only", str(unit)])
    assert proc.returncode == 0, describe(proc)
