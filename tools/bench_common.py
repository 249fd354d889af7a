"""What the benchmark scripts share: paths, running a command, reading the
``key=value`` lines a benchmark program prints."""

from __future__ import annotations

import subprocess
from collections.abc import Sequence
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
BUILD = REPO / "build"
OUT = BUILD / "bench"


def run(
    cmd: Sequence[str | Path], timeout: float = 600.0, cwd: Path = REPO
) -> subprocess.CompletedProcess[str]:
    """Runs cmd (from the repository root unless told otherwise); raises with
    its output on failure."""
    args = [str(c) for c in cmd]
    proc = subprocess.run(
        args,
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
        stdin=subprocess.DEVNULL,
        check=False,
    )
    if proc.returncode != 0:
        raise RuntimeError(
            f"command failed ({proc.returncode}): {' '.join(args)}\n{proc.stdout}\n{proc.stderr}"
        )
    return proc


def key_values(text: str) -> dict[str, str]:
    """``key=value`` lines of a benchmark's output."""
    out: dict[str, str] = {}
    for line in text.splitlines():
        key, sep, value = line.partition("=")
        if sep and key and " " not in key:
            out[key.strip()] = value.strip()
    return out
