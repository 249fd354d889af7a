"""Static analysis of the node programs and their HALs.

cppcheck and clang-tidy (the repository's .clang-tidy, warnings as errors)
over firmware/node/*.c and firmware/targets/*/*.c, with the include paths
and definitions of mk/node.mk (read from make, so they cannot drift) and
the generated protocol headers of ``make protocol`` (build/gen).  Nothing
may be reported; where a tool is wrong the source carries a one-line inline
suppression saying why.

Findings inside the generated code (mavgen's and cantools' output in
build/gen) are not ours to fix; only the kinds of finding seen there are
suppressed, by id and by path, so a header the tool cannot parse
(syntaxError) still fails.  clang-tidy reports on firmware/node/*.h as well
as the core headers the configuration names.

A missing tool fails its test, naming the tool (build_helpers.missing).
"""

from __future__ import annotations

import functools
import re
import shlex
from pathlib import Path

import pytest

from tests.firmware.build_helpers import REPO, describe, make, require_tool, run

CLANG_TIDY_CONFIG = REPO / ".clang-tidy"

# Finding kinds in build/gen (mavgen's packed-struct helpers and
# byte-swapping macros): generated third-party code.
GEN_SUPPRESS = ("uninitvar", "invalidPointerCast", "knownConditionTrueFalse")


def node_sources() -> list[Path]:
    files = sorted((REPO / "firmware" / "node").glob("*.c"))
    files += sorted((REPO / "firmware" / "targets").glob("*/*.c"))
    return files


@functools.cache
def make_vars() -> dict[str, list[str]]:
    """NODE_INC, NODE_DEFS and WARN as the Makefile defines them."""
    names = ("NODE_INC", "NODE_DEFS", "WARN")
    proc = run(["make", "-s", "--no-print-directory", "--eval", "print-%: ; @echo $($*)",
                *(f"print-{n}" for n in names)])
    assert proc.returncode == 0, describe(proc)
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == len(names), describe(proc)
    return {n: shlex.split(ln) for n, ln in zip(names, lines, strict=True)}


@pytest.fixture(scope="module", autouse=True)
def generated_headers() -> None:
    proc = make("protocol")
    assert proc.returncode == 0, describe(proc)
    assert (REPO / "build" / "gen" / "mavlink" / "c" / "covctl" / "mavlink.h").is_file()


def _rel(p: Path) -> str:
    return str(p.relative_to(REPO))


def test_sources_found() -> None:
    names = {p.name for p in node_sources()}
    assert {"swarmbot.c", "quad.c", "node_main.c", "node_runtime.c", "hal_cm3.c",
            "hal_host.c"} <= names


def test_cppcheck_clean() -> None:
    cppcheck = require_tool("cppcheck")
    v = make_vars()
    # cppcheck takes -I only: -isystem dirs become -I (and their findings
    # are filtered below); __GNUC__ picks the GCC branch of MAVPACKED, as
    # the compilers see it.
    inc = [a for a in v["NODE_INC"] if a != "-isystem"]
    inc = [a if a.startswith("-I") else f"-I{a}" for a in inc]
    proc = run(
        [
            cppcheck,
            "--enable=warning,style,performance,portability",
            "--std=c99",
            "--error-exitcode=1",
            "--inline-suppr",
            "--suppress=missingIncludeSystem",
            *(f"--suppress={s}:build/gen/*" for s in GEN_SUPPRESS),
            "--quiet",
            "-j2",
            "-D__GNUC__",
            "--template={file}:{line}:{column}: {severity} [{id}] {message}",
            *inc,
            *v["NODE_DEFS"],
            *(_rel(p) for p in node_sources()),
        ],
        timeout=600,
    )
    assert proc.returncode == 0, describe(proc)
    assert proc.stderr.strip() == "", describe(proc)


@pytest.mark.parametrize("src", node_sources(), ids=lambda p: p.name)
def test_clang_tidy_clean(src: Path) -> None:
    clang_tidy = require_tool("clang-tidy")
    assert CLANG_TIDY_CONFIG.is_file()
    v = make_vars()
    warn = [w for w in v["WARN"] if w != "-Werror"]  # the analyser reports them itself
    proc = run(
        [
            clang_tidy,
            "--quiet",
            f"--config-file={CLANG_TIDY_CONFIG}",
            "--header-filter=firmware/(include/covctl|node)/.*",
            _rel(src),
            "--",
            *warn,
            *v["NODE_INC"],
            *v["NODE_DEFS"],
        ],
        timeout=300,
    )
    findings = [ln for ln in proc.stdout.splitlines() if re.search(r"\b(warning|error):", ln)]
    assert proc.returncode == 0 and not findings, describe(proc)
