"""The covctl MAVLink 2 dialect for pymavlink.

``make protocol`` generates it from protocol/covctl.xml into
build/gen/mavlink/python/covctl.py (mavgen, --wire-protocol=2.0); this module
loads it and registers it as ``pymavlink.dialects.v20.covctl`` so that
``mavutil.mavlink_connection(..., dialect="covctl")`` finds the build's own
copy in this process.  ``make venv`` also installs it into the venv's
pymavlink (mk/protocol.mk, ``protocol-install``) for programs that do not
import this module: mavlogdump.py, MAVExplorer.py, mavproxy.py.
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from functools import lru_cache
from pathlib import Path
from types import ModuleType
from typing import Any

REPO = Path(__file__).resolve().parents[1]
DIALECT_PY = REPO / "build" / "gen" / "mavlink" / "python" / "covctl.py"
MODULE_NAME = "pymavlink.dialects.v20.covctl"


def ensure_generated() -> Path:
    """Runs `make protocol` when the generated module is missing."""
    if not DIALECT_PY.is_file():
        subprocess.run(["make", "-C", str(REPO), "protocol"], check=True, capture_output=True)
    return DIALECT_PY


@lru_cache(maxsize=1)
def load() -> ModuleType:
    """The generated dialect module (MAVLink 2), registered with pymavlink."""
    os.environ["MAVLINK20"] = "1"
    path = ensure_generated()
    spec = importlib.util.spec_from_file_location(MODULE_NAME, path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot load {path}")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[MODULE_NAME] = mod
    spec.loader.exec_module(mod)
    import pymavlink.dialects.v20 as v20

    setattr(v20, "covctl", mod)  # noqa: B010
    return mod


def mavlink(system: int = 255, component: int = 190) -> Any:
    """A MAVLink encoder/decoder of the dialect with a given source id (no file)."""
    mod = load()
    m = mod.MAVLink(None, srcSystem=system, srcComponent=component)
    m.robust_parsing = True
    return m
