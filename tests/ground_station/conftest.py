"""A short recorded HIL run shared by the console tests (run once per session)."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from ground_station import connection

REPO = Path(__file__).resolve().parents[2]


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that nothing is bound to (just now): only for
    a program that cannot bind port 0 and report what it got (MAVProxy);
    wait for it with udp_bound()."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = int(s.getsockname()[1])
    s.close()
    return port


def udp_bound(port: int) -> bool:
    """Whether some socket on this machine is bound to UDP ``port`` (Linux's
    /proc/net/udp: the observable condition that a server is listening)."""
    for table in ("/proc/net/udp", "/proc/net/udp6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            local = line.split()[1]
            if int(local.rsplit(":", 1)[1], 16) == port:
                return True
    return False


def poll_until(cond: Callable[[], bool], timeout: float) -> bool:
    """Polls ``cond`` every 20 ms until it holds (True) or ``timeout``
    seconds pass (False)."""
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.02)
    return True


def wait_until(cond: Callable[[], bool], timeout: float, what: str) -> None:
    """poll_until, failing the test naming ``what`` on the timeout."""
    if not poll_until(cond, timeout):
        pytest.fail(f"{what}: not within {timeout} s")


def console_endpoint() -> tuple[Any, int]:
    """A console's UDP endpoint bound by the console itself to a free port
    (port 0) and the port it got."""
    conn = connection.open_endpoint(connection.Endpoint("udpin", "udpin:127.0.0.1:0"))
    return conn, int(conn.port.getsockname()[1])


@pytest.fixture(scope="session")
def recorded_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("gcs-run") / "run"
    proc = subprocess.run(
        [sys.executable, "-m", "hil.hil_run", "--steps", "20", "--seed", "3", "--out", str(out),
         "--udp", "", "--no-progress"], cwd=REPO, capture_output=True, text=True, timeout=300,
        env={**os.environ, "MAVLINK20": "1"}, check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out
