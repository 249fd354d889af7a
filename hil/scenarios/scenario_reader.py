"""Reading scenario files: the file lookup, TOML parsing, the typed,
range-checked field reader and the [hil] faults list that the Algorithm 1
(hil/scenarios/scenario.py) and Algorithm 2 (hil/scenarios/scenario_camera.py)
loaders share.

Every problem raises :class:`ScenarioError` naming the file, the field and
what was expected.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from shapely.geometry import Point, Polygon

SCENARIO_DIR = Path(__file__).resolve().parent  # the TOML files beside this module
FArray = npt.NDArray[np.float64]


class ScenarioError(ValueError):
    """A scenario file is malformed; the message names file, field and expectation."""

    def __init__(self, path: Path | str, fieldname: str, expected: str) -> None:
        super().__init__(f"{path}: field '{fieldname}': expected {expected}")
        self.path = str(path)
        self.field = fieldname
        self.expected = expected


def read_file(name_or_path: str | Path, directory: Path = SCENARIO_DIR, kind: str = "scenario",
              error: type[ScenarioError] = ScenarioError) -> tuple[Path, dict[str, Any]]:
    """The ``kind`` file ``name`` (a file of ``directory``) or a path, parsed;
    a missing file or bad TOML raises ``error`` naming it."""
    path = Path(name_or_path)
    if not path.suffix:
        path = directory / f"{name_or_path}.toml"
    if not path.is_file():
        known = sorted(p.stem for p in directory.glob("*.toml"))
        raise error(path, "(file)", f"an existing {kind} file; known: {known}")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise error(path, "(syntax)", f"valid TOML ({e})") from None
    return path, data


class Reader:
    """Typed access to one parsed file whose tables may hold only the keys
    ``sections`` names."""

    def __init__(self, path: Path, data: dict[str, Any], sections: dict[str, set[str]]) -> None:
        self.path = path
        self.data = data
        self.sections = sections

    def err(self, name: str, expected: str) -> ScenarioError:
        return ScenarioError(self.path, name, expected)

    def named(self, top: set[str]) -> str:
        """The file's name, once every top-level key is one of ``top``."""
        unknown = set(self.data) - top
        if unknown:
            raise self.err(sorted(unknown)[0], f"one of {sorted(top)} (unknown key)")
        name = self.data.get("name")
        if not isinstance(name, str) or not name:
            raise self.err("name", "a non-empty string")
        return name

    def section(self, name: str, required: bool = True) -> dict[str, Any]:
        sec = self.data.get(name)
        if sec is None:
            if required:
                raise self.err(name, f"a [{name}] table (missing)")
            return {}
        if not isinstance(sec, dict):
            raise self.err(name, "a table")
        unknown = set(sec) - self.sections[name]
        if unknown:
            raise self.err(f"{name}.{sorted(unknown)[0]}",
                           f"one of {sorted(self.sections[name])} (unknown key)")
        return sec

    def number(self, sec: dict[str, Any], secname: str, key: str, *, default: float | None = None,
               lo: float | None = None, lo_open: bool = False, hi: float | None = None,
               hi_open: bool = False) -> float:
        name = f"{secname}.{key}" if secname else key
        if key not in sec:
            if default is None:
                raise self.err(name, "a number (missing)")
            return default
        v = sec[key]
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise self.err(name, f"a finite number, got {v!r}")
        if lo is not None and (v < lo or (lo_open and v <= lo)):
            raise self.err(name, f"a number {'>' if lo_open else '>='} {lo}, got {v}")
        if hi is not None and (v > hi or (hi_open and v >= hi)):
            raise self.err(name, f"a number {'<' if hi_open else '<='} {hi}, got {v}")
        return float(v)

    def integer(self, sec: dict[str, Any], secname: str, key: str, *, default: int | None = None,
                lo: int | None = None, hi: int | None = None) -> int:
        name = f"{secname}.{key}" if secname else key
        if key not in sec:
            if default is None:
                raise self.err(name, "an integer (missing)")
            return default
        v = sec[key]
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.err(name, f"an integer, got {v!r}")
        if lo is not None and v < lo:
            raise self.err(name, f"an integer >= {lo}, got {v}")
        if hi is not None and v > hi:
            raise self.err(name, f"an integer <= {hi}, got {v}")
        return v

    def array(self, v: Any, name: str, width: int, min_len: int = 1) -> FArray:
        """A list of at least ``min_len`` finite points of ``width`` coordinates."""
        what = "[x, y]" if width == 2 else "[x, y, z]"
        try:
            a = np.asarray(v, dtype=np.float64)
        except (TypeError, ValueError):
            raise self.err(name, f"a list of {what} lists") from None
        if a.ndim != 2 or a.shape[1] != width or a.shape[0] < min_len \
                or not np.isfinite(a).all():
            raise self.err(name, f"a list of at least {min_len} finite {what} lists")
        return a

    def polygon(self) -> FArray:
        """The [environment] table's ``polygon``: at least three [x, y]."""
        sec = self.section("environment")
        if "polygon" not in sec:
            raise self.err("environment.polygon", "a list of [x, y] vertices (missing)")
        return self.points(sec["polygon"], "environment.polygon", 3)

    def points(self, v: Any, name: str, min_len: int = 1) -> FArray:
        return self.array(v, name, 2, min_len)


def uniform_starts(env: npt.ArrayLike, n: int, margin: float, seed: int) -> FArray:
    """``n`` seeded uniform draws inside the polygon ``env``, at least
    ``margin`` from its boundary (rejection sampling in its bounding box)."""
    rng = np.random.default_rng(seed)
    inner = Polygon(np.asarray(env, dtype=np.float64)).buffer(-margin)
    x0, y0, x1, y1 = inner.bounds
    pts: list[list[float]] = []
    while len(pts) < n:
        q = rng.uniform([x0, y0], [x1, y1])
        if inner.contains(Point(q)):
            pts.append([float(q[0]), float(q[1])])
    return np.array(pts)


def override_table(config: Any, items: Sequence[str], source: str) -> dict[str, Any]:
    """A scenario's [hil] table as the file would hold it (``config``, a
    dataclass; faults as tables, infinite values left out) with the
    ``NAME=VALUE`` items of the command line (``--inject radio_loss=0.05``)
    put in, for the loader to validate as it validates the file.  Raises
    :class:`ScenarioError` for an item that is not NAME=VALUE, a name that is
    not a field of the table (faults are given by --fault) or a value that
    is not TOML."""
    table: dict[str, Any] = {}
    names = [f.name for f in dataclasses.fields(config) if f.name != "faults"]
    for f in dataclasses.fields(config):
        v = getattr(config, f.name)
        if f.name == "faults":
            table["faults"] = [{"robot": x.robot, "action": x.action, "at_s": x.at_s,
                                **({"signal": x.signal} if x.signal else {})} for x in v]
        elif not (isinstance(v, float) and math.isinf(v)):
            table[f.name] = v
    for item in items:
        name, eq, text = item.partition("=")
        name = name.strip()
        if not eq or not name:
            raise ScenarioError(source, item, "NAME=VALUE, e.g. radio_loss=0.05")
        if name not in names:
            raise ScenarioError(source, name, f"one of {sorted(names)} (unknown name)")
        try:
            table[name] = tomllib.loads(f"v = {text.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            raise ScenarioError(source, f"hil.{name}", f"a number, got {text!r}") from None
    return table


@dataclass(frozen=True)
class Fault:
    """One scheduled fault of the HIL run: ``kill`` stops a robot's node
    (SIGKILL) at ``at_s``; ``revive`` starts it again; ``signal`` sends it a
    signal (e.g. SIGSEGV), an unscheduled-crash drill."""

    robot: int  # robot id, 1..count
    action: str  # "kill" | "revive" | "signal"
    at_s: float
    signal: str = ""


FAULT_ACTIONS = ("kill", "revive", "signal")
_FAULT_KEYS = {"robot", "action", "at_s", "signal"}


def signal_problem(action: str, sig: object) -> str | None:
    """What is wrong with a fault's signal name, or None: a ``signal`` fault
    needs a signal name such as 'SIGSEGV', the other actions none."""
    import signal as _signal

    if action == "signal":
        if not isinstance(sig, str) or not sig.startswith("SIG") or not hasattr(_signal, sig):
            return f"a signal name such as 'SIGSEGV', got {sig!r}"
    elif sig:
        return "no signal unless action = 'signal'"
    return None


def read_faults(r: Reader, h: dict[str, Any], n_robots: int) -> tuple[Fault, ...]:
    """The ``faults`` list of a [hil] table ``h`` (both scenario kinds), in
    time order."""
    faults: list[Fault] = []
    raw = h.get("faults", [])
    if not isinstance(raw, list):
        raise r.err("hil.faults", "a list of {robot, action, at_s} tables")
    for k, f in enumerate(raw):
        name = f"hil.faults[{k}]"
        if not isinstance(f, dict):
            raise r.err(name, "a table {robot, action, at_s}")
        unknown = set(f) - _FAULT_KEYS
        if unknown:
            raise r.err(f"{name}.{sorted(unknown)[0]}",
                        f"one of {sorted(_FAULT_KEYS)} (unknown key)")
        action = f.get("action")
        if action not in FAULT_ACTIONS:
            raise r.err(f"{name}.action", f"one of {list(FAULT_ACTIONS)}, got {action!r}")
        sig = f.get("signal", "")
        problem = signal_problem(str(action), sig if "signal" in f or action == "signal" else "")
        if problem is None and action != "signal" and "signal" in f:
            problem = "no signal unless action = 'signal'"
        if problem:
            raise r.err(f"{name}.signal", problem)
        faults.append(Fault(robot=r.integer(f, name, "robot", lo=1, hi=n_robots),
                            action=str(action), at_s=r.number(f, name, "at_s", lo=0.0),
                            signal=str(sig)))
    return tuple(sorted(faults, key=lambda x: (x.at_s, x.robot)))
