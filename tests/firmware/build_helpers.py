"""Builds the host firmware library and compiles C test programs for pytest.

The host library comes from the Makefile (`make host`), so the tests link
exactly what `make firmware` builds.  Test programs go to build/test/.
"""

from __future__ import annotations

import fcntl
import functools
import os
import shutil
import subprocess
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import NoReturn

import pytest

from tools.cflags import warn_base

REPO = Path(__file__).resolve().parents[2]
BUILD = REPO / "build"
BUILD_HOST = BUILD / "host"
BUILD_TEST = BUILD / "test"
FIRMWARE = REPO / "firmware"
FIRMWARE_SRC = FIRMWARE / "src"
FIRMWARE_INCLUDE = FIRMWARE / "include"
TESTS_FIRMWARE = REPO / "tests" / "firmware"

HOST_LIB_STATIC = BUILD_HOST / "libcovctl.a"
HOST_LIB_SHARED = BUILD_HOST / "libcovctl.so"

# Warnings for test programs (host code: double and libm are allowed here):
# the base set of mk/warn-base.flags, not the firmware's stricter one.
TEST_CFLAGS: tuple[str, ...] = (*warn_base(), "-O2", "-g")


ALLOW_MISSING = "COVCTL_ALLOW_MISSING_TOOLS"


def missing(reason: str) -> NoReturn:
    """A tool the suite needs is missing: a failure naming it, since `make
    test` and CI install every one (tools/install-deps.sh).  A developer who
    knowingly lacks one sets COVCTL_ALLOW_MISSING_TOOLS=1 to skip instead;
    the summary then lists the skip with this reason (pytest -rs)."""
    if os.environ.get(ALLOW_MISSING):
        pytest.skip(f"{reason} ({ALLOW_MISSING} is set)")
    pytest.fail(f"{reason}: tools/install-deps.sh installs it (`make test` runs it); "
                f"set {ALLOW_MISSING}=1 to skip such tests instead")


def require_tool(name: str) -> str:
    """Path of an executable; a missing one fails the test (see missing)."""
    path = shutil.which(name)
    if path is None:
        missing(f"{name} is not installed")
    return path


@contextmanager
def build_lock() -> Iterator[None]:
    """Serialises builds started by concurrent test processes."""
    BUILD.mkdir(parents=True, exist_ok=True)
    with (BUILD / ".test-build.lock").open("w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def run(
    cmd: Sequence[str | os.PathLike[str]],
    *,
    timeout: float = 300.0,
    env: dict[str, str] | None = None,
) -> subprocess.CompletedProcess[str]:
    """Runs a command from the repository root, capturing its output."""
    return subprocess.run(
        [os.fspath(c) for c in cmd],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
        check=False,
    )


def describe(proc: subprocess.CompletedProcess[str]) -> str:
    """Command, exit code and output, for assertion messages."""
    cmd = " ".join(str(a) for a in proc.args)
    return f"$ {cmd}\nexit {proc.returncode}\n--- stdout\n{proc.stdout}\n--- stderr\n{proc.stderr}"


def make(*targets: str, timeout: float = 600.0) -> subprocess.CompletedProcess[str]:
    """Runs `make -C <repo> targets...` under the build lock."""
    require_tool("make")
    with build_lock():
        return run(["make", "-C", REPO, *targets], timeout=timeout)


@functools.cache
def build_host() -> Path:
    """Builds build/host/libcovctl.{a,so} once per test session."""
    require_tool("gcc")
    proc = make("host")
    if proc.returncode != 0:
        pytest.fail(f"`make host` failed:\n{describe(proc)}")
    assert HOST_LIB_STATIC.is_file(), HOST_LIB_STATIC
    assert HOST_LIB_SHARED.is_file(), HOST_LIB_SHARED
    return HOST_LIB_STATIC


def compile_program(
    name: str,
    sources: Sequence[Path],
    *,
    compiler: str = "gcc",
    cflags: Sequence[str] = TEST_CFLAGS,
    extra_flags: Sequence[str] = (),
    link: Sequence[str | Path] = (),
    timeout: float = 300.0,
) -> Path:
    """Compiles sources into build/test/<name> and returns the executable.

    `link` comes after the sources (libraries such as the host archive, -lm).
    The output is written to a temporary name and renamed, so a concurrent
    run never executes a half-written binary.
    """
    cc = require_tool(compiler)
    BUILD_TEST.mkdir(parents=True, exist_ok=True)
    out = BUILD_TEST / name
    tmp = BUILD_TEST / f".{name}.{os.getpid()}.tmp"
    cmd: list[str | Path] = [
        cc,
        *cflags,
        *extra_flags,
        f"-I{FIRMWARE_INCLUDE}",
        *sources,
        *link,
        "-o",
        tmp,
    ]
    proc = run(cmd, timeout=timeout)
    if proc.returncode != 0:
        tmp.unlink(missing_ok=True)
        pytest.fail(f"compiling {name} failed:\n{describe(proc)}")
    tmp.replace(out)
    return out


def firmware_sources() -> list[Path]:
    """Every firmware/src/*.c present now (other modules appear over time)."""
    return sorted(FIRMWARE_SRC.glob("*.c"))
