"""A short recorded HIL run shared by the console tests (run once per session)."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that nothing is bound to (just now)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = int(s.getsockname()[1])
    s.close()
    return port


@pytest.fixture(scope="session")
def recorded_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("gcs-run") / "run"
    proc = subprocess.run(
        [sys.executable, "-m", "hil.hil_run", "--steps", "20", "--seed", "3", "--out", str(out),
         "--udp", "", "--no-progress"], cwd=REPO, capture_output=True, text=True, timeout=300,
        env={**os.environ, "MAVLINK20": "1"}, check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out
