"""pymavlink's mavlogdump.py as a user runs it: the venv's script, with the
covctl dialect that `make venv` installed into pymavlink (mk/protocol.mk),
in an environment that knows nothing of the repository."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pymavlink

from covwire.mavlink_dialect import DIALECT_PY

MAVLOGDUMP = Path(sys.executable).parent / "mavlogdump.py"
INSTALLED = Path(pymavlink.__file__).parent / "dialects" / "v20" / "covctl.py"


def check_installed() -> None:
    """The dialect pymavlink finds is the one generated from protocol/covctl.xml."""
    assert MAVLOGDUMP.is_file(), f"{MAVLOGDUMP} missing (pymavlink installs it)"
    assert INSTALLED.is_file(), f"{INSTALLED} missing: run `make protocol-install`"
    assert INSTALLED.read_bytes() == DIALECT_PY.read_bytes(), \
        f"{INSTALLED} is not build/gen's covctl.py: run `make protocol-install`"


def mavlogdump(*args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    """``mavlogdump.py ARGS`` run from / with only PATH and HOME set."""
    env = {k: os.environ[k] for k in ("PATH", "HOME") if k in os.environ}
    return subprocess.run([str(MAVLOGDUMP), *args], capture_output=True, text=True,
                          timeout=timeout, env=env, cwd="/", check=False)
