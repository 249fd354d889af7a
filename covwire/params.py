"""The node parameters of each robot type, read from their spec.

One TOML file per robot type, ``protocol/params/<robot>.toml``, is the
parameter contract: for every parameter its name, kind (``q16``: a Q16.16
real, ``int``: an integer; on the wire every value is a MAVLink REAL32),
unit, range, default, description and the C field it sets.  The node's C
tables are generated from it (``tools/gen_params.py``, at build time, into
``build/gen/params/<robot>_params.{c,h}``); the harness, the shadow check
and the console read it here instead of writing the names by hand.

An entry with ``count = N`` stands for N parameters ``name.format(i=k)``,
k = 0 .. N-1 (e.g. ``ENV_X{i}``), whose ``field`` takes the same ``{i}``
and whose ``default`` is one value for all or a list (missing entries 0).
The order of the entries is the order of PARAM_VALUE ``param_index``.

Values are given in their unit; a Q16.16 value stands for the nearest
multiple of 2^-16 (halves away from zero), which is what the node stores:
``Param.min_raw`` etc. are those stored integers.
"""

from __future__ import annotations

import difflib
import tomllib
from collections.abc import Iterable
from dataclasses import dataclass
from fractions import Fraction
from functools import cache
from pathlib import Path

SPEC_DIR = Path(__file__).resolve().parent.parent / "protocol" / "params"
ROBOTS = ("swarmbot", "quad")
KINDS = ("q16", "int")
NAME_MAX = 16  # PARAM_VALUE.param_id
Q16_ONE = 65536


def round_half_away(x: Fraction) -> int:
    """The integer nearest x, halves away from zero (as the node rounds)."""
    n = abs(x)
    r = int(n + Fraction(1, 2))
    return r if x >= 0 else -r


def to_raw(value: float, kind: str) -> int:
    """The stored integer of a value in its unit."""
    if kind == "q16":
        return round_half_away(Fraction(value) * Q16_ONE)
    if Fraction(value).denominator != 1:
        raise ValueError(f"integer parameter value {value!r} is not an integer")
    return int(value)


def from_raw(raw: int, kind: str) -> float:
    """The value in its unit of a stored integer (what PARAM_VALUE carries,
    exactly for |raw| < 2^24)."""
    return raw / Q16_ONE if kind == "q16" else float(raw)


@dataclass(frozen=True)
class Param:
    name: str
    index: int
    kind: str            # "q16" or "int"
    unit: str
    min: float
    max: float
    default: float
    description: str
    field: str           # C member designator in the program's state
    cls: str             # the program's class of parameter
    group: str           # the spec entry (e.g. "ENV_X{i}")

    @property
    def integral(self) -> bool:
        return self.kind == "int"

    @property
    def min_raw(self) -> int:
        return to_raw(self.min, self.kind)

    @property
    def max_raw(self) -> int:
        return to_raw(self.max, self.kind)

    @property
    def default_raw(self) -> int:
        return to_raw(self.default, self.kind)


class UnknownParameterError(KeyError):
    """A parameter name that is not in a robot type's spec."""

    def __init__(self, robot: str, name: str, known: Iterable[str]) -> None:
        close = difflib.get_close_matches(name, list(known), n=1)
        hint = f"; did you mean {close[0]}?" if close else ""
        self.robot = robot
        self.name = name
        self.message = (f"{name!r} is not a {robot} node parameter "
                        f"(protocol/params/{robot}.toml){hint}")
        super().__init__(self.message)

    def __str__(self) -> str:
        return self.message


@dataclass(frozen=True)
class ParamGroup:
    """The parameters of one spec entry with ``count``: ``group[k]`` is the
    k-th name (e.g. ``ENV_X{i}`` -> ``ENV_X3``), checked against the count."""

    robot: str
    pattern: str
    names: tuple[str, ...]

    def __len__(self) -> int:
        return len(self.names)

    def __getitem__(self, k: int) -> str:
        if not 0 <= k < len(self.names):
            raise UnknownParameterError(self.robot, self.pattern.format(i=k), self.names)
        return self.names[k]


@dataclass(frozen=True)
class Check:
    """A C constant the spec depends on (checked when the tables compile)."""
    expr: str
    value: int
    why: str


@dataclass(frozen=True)
class ParamSpec:
    robot: str
    prefix: str          # C symbols: <prefix>_params, <PREFIX>_N_PARAMS
    state: str           # the C struct the fields are members of
    header: str          # the C header that declares it
    classes: tuple[str, ...]
    params: tuple[Param, ...]
    checks: tuple[Check, ...]

    @property
    def names(self) -> list[str]:
        return [p.name for p in self.params]

    def __len__(self) -> int:
        return len(self.params)

    def __contains__(self, name: object) -> bool:
        return any(p.name == name for p in self.params)

    def __getitem__(self, name: str) -> Param:
        for p in self.params:
            if p.name == name:
                return p
        raise UnknownParameterError(self.robot, name, self.names)

    def index(self, name: str) -> int:
        return self[name].index

    def require(self, *names: str) -> tuple[str, ...]:
        """``names`` unchanged, each checked to be a parameter of this spec
        (UnknownParameterError naming the robot type and the name if not)."""
        for name in names:
            self[name]
        return names

    def name(self, name: str) -> str:
        """One checked name (``spec.name("COV_GAMMA")``)."""
        return self.require(name)[0]

    def group(self, pattern: str) -> ParamGroup:
        """The names of the entry with ``count`` named ``pattern`` (e.g.
        ``"ENV_X{i}"``), in index order."""
        names = tuple(p.name for p in self.params if p.group == pattern)
        if not names or "{i}" not in pattern:
            groups = sorted({p.group for p in self.params if "{i}" in p.group})
            raise UnknownParameterError(self.robot, pattern, groups)
        return ParamGroup(self.robot, pattern, names)

    def is_integral(self, name: str) -> bool:
        """Whether ``name`` is an integer parameter (else Q16.16)."""
        return self[name].integral

    @property
    def integral(self) -> frozenset[str]:
        """The names of the integer parameters."""
        return frozenset(p.name for p in self.params if p.integral)

    def in_range(self, name: str, value: float) -> bool:
        """Whether ``value`` (in the parameter's unit) is one the node takes:
        an integer for an integer parameter, and inside the range as stored."""
        p = self[name]
        try:
            raw = to_raw(value, p.kind)
        except ValueError:
            return False
        return p.min_raw <= raw <= p.max_raw

    def check_value(self, name: str, value: float) -> None:
        """ValueError naming the robot type, parameter, value and range if
        the node would refuse ``value``."""
        p = self[name]
        if not self.in_range(name, value):
            what = "an integer in" if p.integral else "in"
            raise ValueError(f"{self.robot} parameter {name} = {value!r}: expected {what} "
                             f"[{p.min:g}, {p.max:g}]{' ' + p.unit if p.unit else ''}")


def _num(entry: dict[str, object], key: str, where: str) -> float:
    v = entry.get(key)
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ValueError(f"{where}: {key} must be a number")
    return float(v) if isinstance(v, float) else v


def _str(entry: dict[str, object], key: str, where: str, default: str | None = None) -> str:
    v = entry.get(key, default)
    if not isinstance(v, str):
        raise ValueError(f"{where}: {key} must be a string")
    return v


def parse(data: dict[str, object], robot: str) -> ParamSpec:
    """A spec from its parsed TOML (checked: names, kinds, ranges, defaults)."""
    classes_v = data.get("classes", ["setting"])
    if not isinstance(classes_v, list) or not all(isinstance(c, str) for c in classes_v):
        raise ValueError(f"{robot}: classes must be a list of names")
    classes = tuple(classes_v)
    entries = data.get("param")
    if not isinstance(entries, list):
        raise ValueError(f"{robot}: no [[param]] entries")
    checks: list[Check] = []
    params: list[Param] = []
    for entry in entries:
        if not isinstance(entry, dict):
            raise ValueError(f"{robot}: a [[param]] entry is not a table")
        group = _str(entry, "name", robot)
        where = f"{robot}: {group}"
        kind = _str(entry, "kind", where)
        if kind not in KINDS:
            raise ValueError(f"{where}: kind {kind!r} is not one of {KINDS}")
        cls = _str(entry, "class", where, classes[0])
        if cls not in classes:
            raise ValueError(f"{where}: class {cls!r} is not one of {classes}")
        count_v = entry.get("count", 0)
        if not isinstance(count_v, int) or count_v < 0:
            raise ValueError(f"{where}: count must be a whole number")
        indexed = count_v > 0
        count = count_v if indexed else 1
        if indexed and ("{i}" not in group or "{i}" not in _str(entry, "field", where)):
            raise ValueError(f"{where}: an entry with count names {{i}} in name and field")
        lo = _num(entry, "min", where)
        hi = _num(entry, "max", where)
        defaults_v = entry.get("default")
        if isinstance(defaults_v, list):
            if len(defaults_v) > count:
                raise ValueError(f"{where}: more defaults than parameters")
            defaults = [float(d) if isinstance(d, float) else d for d in defaults_v]
            defaults += [0] * (count - len(defaults))
        else:
            defaults = [_num(entry, "default", where)] * count
        for key, cexpr_key in (("min", "min_c"), ("max", "max_c"), ("count", "count_c")):
            cexpr = entry.get(cexpr_key)
            if cexpr is None:
                continue
            if not isinstance(cexpr, str):
                raise ValueError(f"{where}: {cexpr_key} must name a C constant")
            value = count if key == "count" else to_raw(lo if key == "min" else hi, kind)
            checks.append(Check(cexpr, value, f"{group} {key}"))
        for k in range(count):
            name = group.format(i=k) if indexed else group
            field = _str(entry, "field", where)
            p = Param(
                name=name,
                index=len(params),
                kind=kind,
                unit=_str(entry, "unit", where, ""),
                min=lo,
                max=hi,
                default=defaults[k],
                description=_str(entry, "description", where),
                field=field.format(i=k) if indexed else field,
                cls=cls,
                group=group,
            )
            if not name.isascii() or not 0 < len(name) <= NAME_MAX:
                raise ValueError(f"{where}: name {name!r} longer than {NAME_MAX}")
            if not -(2**31) <= p.min_raw <= p.max_raw <= 2**31 - 1:
                raise ValueError(f"{where}: range {lo}..{hi} is empty or not int32")
            if not p.min_raw <= p.default_raw <= p.max_raw:
                raise ValueError(f"{where}: default of {name} outside its range")
            params.append(p)
    names = [p.name for p in params]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"{robot}: parameters named twice: {dup}")
    return ParamSpec(
        robot=robot,
        prefix=_str(data, "prefix", robot, robot),
        state=_str(data, "state", robot),
        header=_str(data, "header", robot),
        classes=classes,
        params=tuple(params),
        checks=tuple(checks),
    )


def load_file(path: Path) -> ParamSpec:
    with path.open("rb") as f:
        data = tomllib.load(f)
    return parse(data, path.stem)


def load(robot: str) -> ParamSpec:
    """The spec of a robot type (one of ROBOTS), read afresh."""
    if robot not in ROBOTS:
        raise ValueError(f"unknown robot type {robot!r} (one of {ROBOTS})")
    return load_file(SPEC_DIR / f"{robot}.toml")


@cache
def spec(robot: str) -> ParamSpec:
    """The spec of a robot type, read once (what the harness and the console
    use: ``spec("swarmbot").name("COV_GAMMA")``, ``.group("ENV_X{i}")[k]``,
    ``.is_integral(name)``)."""
    return load(robot)


def any_robot_has(name: str) -> bool:
    """Whether ``name`` is a parameter of some robot type."""
    return any(name in spec(r) for r in ROBOTS)
