"""Campaign files (hil/campaigns/*.toml): many runs as one job.

A campaign is scenarios x seeds x variants; each task is one run directory of
`make hil` (``mode = "hil"``: the SwarmBot or quad-rotor HIL, by the
scenario's algorithm) or of `make demo` (``mode = "demo"``: the closed-loop
cores)::

    name = "sec4-8"
    mode = "demo"                       # or "hil" (default)
    scenarios = ["sim20-consensus", "sim20-basic"]
    seeds = {first = 1, count = 20}     # or a list: [1, 2, 3]
    steps = 1000                        # optional: the scenario's otherwise
    target = "host"                     # or "cortex-m3", "arm7tdmi": the nodes' images under QEMU
    timeout_s = 1800                    # per task (a variant may set its own)
    reference = false                   # demo only: skip the independent reference
                                        # swarm (every step is still shadow-checked)

    [[variant]]                         # optional; default: one plain variant
    name = "radio-10"
    inject = ["radio_loss=0.1"]         # [hil] fields (--inject), HIL only
    faults = ["3:kill:10"]              # --fault, HIL only
    set = {"controller.gamma" = 0.5}    # scenario fields, TABLE.KEY = value

    [compare]                           # optional: paired comparison over seeds
    a = "sim20-consensus"
    b = "sim20-basic"
    metrics = ["metrics.firmware.param_error_final"]

    [series]                            # optional: mean +- sigma over seeds
    columns = ["fw_param_error"]        # of each run's timeseries.csv

    [sweep]                             # optional: per variant, in file order
    metrics = ["metrics.cost_final"]    # mean +- sigma, runs passed, first failing

Everything is checked before any task runs (every scenario loads with its
overrides; every injection and fault is valid); a problem raises
:class:`CampaignError` naming the file, the field and what was expected.
"""

from __future__ import annotations

import argparse
import copy
import hashlib
import json
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hil.lockstep.qemu_node import TARGETS
from hil.scenarios import scenario as scen
from hil.scenarios import scenario_camera as scam
from hil.scenarios.scenario_reader import SCENARIO_DIR, ScenarioError, read_file

CAMPAIGN_DIR = Path(__file__).resolve().parent
MODES = ("hil", "demo")
_TOP = {"name", "description", "mode", "scenarios", "seeds", "steps", "target", "timeout_s",
        "reference", "variant", "compare", "series", "sweep"}
_VARIANT = {"name", "inject", "faults", "set", "timeout_s"}
_COMPARE = {"a", "b", "metrics"}
_SERIES = {"columns"}


class CampaignError(ScenarioError):
    """A campaign file is malformed: file, field and what was expected."""


@dataclass(frozen=True)
class Variant:
    """One combination of injections, faults and scenario overrides."""

    name: str = "plain"
    inject: tuple[str, ...] = ()
    faults: tuple[str, ...] = ()
    overrides: tuple[tuple[str, Any], ...] = ()  # (TABLE.KEY, value)
    timeout_s: float | None = None  # per task; None: the campaign's


@dataclass(frozen=True)
class Task:
    """One run: everything that determines its result, and its directory."""

    scenario: str
    seed: int
    variant: Variant
    mode: str
    steps: int | None
    target: str
    scenario_toml: str  # the scenario file's text with the overrides applied
    reference: bool = True  # demo: the independent reference swarm too

    @property
    def run_name(self) -> str:
        return f"{self.scenario}__{self.variant.name}__seed{self.seed}"

    @property
    def key(self) -> str:
        """A digest of what determines the result: a rerun with the same key
        skips the task once it has completed."""
        what: dict[str, Any] = {"scenario": self.scenario_toml, "seed": self.seed,
                                "steps": self.steps, "mode": self.mode, "target": self.target,
                                "inject": list(self.variant.inject),
                                "faults": list(self.variant.faults)}
        if not self.reference:
            what["reference"] = False  # (absent by default: older keys unchanged)
        blob = json.dumps(what, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Compare:
    a: str
    b: str
    metrics: tuple[str, ...]


@dataclass(frozen=True)
class Campaign:
    name: str
    path: Path
    description: str
    mode: str
    scenarios: tuple[str, ...]
    seeds: tuple[int, ...]
    steps: int | None
    target: str
    timeout_s: float
    variants: tuple[Variant, ...]
    compare: Compare | None = None
    series: tuple[str, ...] = ()
    sweep: tuple[str, ...] = ()
    tasks: tuple[Task, ...] = field(default=())


def load(name_or_path: str | Path) -> Campaign:
    """A campaign by name (a file of hil/campaigns/) or path, checked in full."""
    path, data = read_file(name_or_path, CAMPAIGN_DIR, "campaign", CampaignError)
    return parse(path, data)


def _err(path: Path, name: str, expected: str) -> CampaignError:
    return CampaignError(path, name, expected)


def _str_list(path: Path, v: Any, name: str, allow_empty: bool = True) -> tuple[str, ...]:
    if not isinstance(v, list) or not all(isinstance(x, str) and x for x in v):
        raise _err(path, name, "a list of non-empty strings")
    if not v and not allow_empty:
        raise _err(path, name, "a non-empty list")
    return tuple(v)


def _seeds(path: Path, v: Any) -> tuple[int, ...]:
    if isinstance(v, list):
        if not v or not all(isinstance(x, int) and not isinstance(x, bool) and x >= 0
                            for x in v):
            raise _err(path, "seeds", "a non-empty list of integers >= 0")
        if len(set(v)) != len(v):
            raise _err(path, "seeds", "distinct seeds")
        return tuple(v)
    if isinstance(v, dict):
        unknown = set(v) - {"first", "count"}
        if unknown:
            raise _err(path, f"seeds.{sorted(unknown)[0]}", "'first' or 'count' (unknown key)")
        first, count = v.get("first", 0), v.get("count")
        if not isinstance(first, int) or isinstance(first, bool) or first < 0:
            raise _err(path, "seeds.first", f"an integer >= 0, got {first!r}")
        if not isinstance(count, int) or isinstance(count, bool) or count < 1:
            raise _err(path, "seeds.count", f"an integer >= 1 (an empty seed range runs "
                       f"nothing), got {count!r}")
        return tuple(range(first, first + count))
    raise _err(path, "seeds", "a list of integers or {first = N, count = K}")


def _variant(path: Path, k: int, v: Any, mode: str) -> Variant:
    where = f"variant[{k}]"
    if not isinstance(v, dict):
        raise _err(path, where, "a table {name, inject, faults, set}")
    unknown = set(v) - _VARIANT
    if unknown:
        raise _err(path, f"{where}.{sorted(unknown)[0]}", f"one of {sorted(_VARIANT)} "
                   "(unknown key)")
    name = v.get("name", f"v{k}")
    if not isinstance(name, str) or not name or any(c in name for c in "/\\ "):
        raise _err(path, f"{where}.name", "a non-empty name without '/', '\\' or spaces")
    inject = _str_list(path, v.get("inject", []), f"{where}.inject")
    faults = _str_list(path, v.get("faults", []), f"{where}.faults")
    if mode == "demo" and (inject or faults):
        raise _err(path, f"{where}.inject" if inject else f"{where}.faults",
                   "none with mode = 'demo' (the closed-loop cores have no links or node "
                   "processes to fault)")
    sets = v.get("set", {})
    if not isinstance(sets, dict):
        raise _err(path, f"{where}.set", "a table of TABLE.KEY = value")
    for key in sets:
        if key.count(".") != 1:
            raise _err(path, f"{where}.set.{key}", "a TABLE.KEY name, e.g. 'controller.gamma'")
    timeout = v.get("timeout_s")
    if timeout is not None and (isinstance(timeout, bool) or not isinstance(timeout, int | float)
                                or not timeout > 0):
        raise _err(path, f"{where}.timeout_s", f"a number of seconds > 0, got {timeout!r}")
    return Variant(name=name, inject=inject, faults=faults,
                   overrides=tuple(sorted(sets.items())),
                   timeout_s=None if timeout is None else float(timeout))


def scenario_text(scenario: str, overrides: Sequence[tuple[str, Any]]) -> str:
    """The scenario file's TOML with ``overrides`` applied (as TOML text)."""
    path, data = read_file(scenario)
    if not overrides:
        return path.read_text()
    data = copy.deepcopy(data)
    for key, value in overrides:
        table, _, name = key.partition(".")
        data.setdefault(table, {})
        if not isinstance(data[table], dict):
            raise ScenarioError(path, key, f"a field of a table; '{table}' is not a table")
        data[table][name] = value
    return _dumps(data)


def _dumps(data: dict[str, Any]) -> str:
    """A minimal TOML writer for scenario tables (strings, numbers, booleans,
    arrays, inline tables)."""
    def val(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, int | float):
            return repr(v)
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{" + ", ".join(f"{json.dumps(k)} = {val(x)}" for k, x in v.items()) + "}"
        raise TypeError(f"cannot write {type(v).__name__} as TOML")

    lines = [f"{k} = {val(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for k, v in data.items():
        if isinstance(v, dict):
            lines.append(f"\n[{k}]")
            lines.extend(f"{kk} = {val(vv)}" for kk, vv in v.items())
    return "\n".join(lines) + "\n"


def _check_task(path: Path, t: Task, k: int) -> None:
    """Load the task's scenario (with overrides) and its injections and
    faults exactly as the programs will, naming the variant on an error."""
    where = f"variant[{k}] ({t.variant.name}) on {t.scenario}"
    tmp = tomllib.loads(t.scenario_toml)
    try:
        sc_path = SCENARIO_DIR / f"{t.scenario}.toml"
        if tmp.get("algorithm") == "camera":
            cam = scam.parse(sc_path, tmp)
            if t.mode == "demo":
                raise _err(path, "mode", f"'hil' for {t.scenario} (an Algorithm 2 scenario: "
                           "make demo runs Algorithm 1 only)")
            if t.variant.inject:
                scam.with_hil_overrides(cam, list(t.variant.inject))
        else:
            cov = scen.parse(sc_path, tmp)
            if t.mode == "demo" and cov.a_true is None:
                raise _err(path, "mode", f"'hil' for {t.scenario} (its true phi is a light "
                           "field: make demo needs sensory.a)")
            if t.mode == "hil" and cov.params.mode != scen.Mode.DISCRETE:
                raise _err(path, "mode", f"'demo' for {t.scenario} (the continuous-time "
                           "controller runs on the core only)")
            if t.variant.inject:
                scen.with_hil_overrides(cov, list(t.variant.inject))
        if t.variant.faults:
            from hil.lockstep.lockstep import fault_arg

            for f in t.variant.faults:
                fault_arg(f)
    except CampaignError:
        raise
    except (ScenarioError, ValueError, argparse.ArgumentTypeError) as e:
        raise _err(path, f"{where}", f"a valid run: {e}") from None


def parse(path: Path, data: dict[str, Any]) -> Campaign:
    unknown = set(data) - _TOP
    if unknown:
        raise _err(path, sorted(unknown)[0], f"one of {sorted(_TOP)} (unknown key)")
    name = data.get("name")
    if not isinstance(name, str) or not name:
        raise _err(path, "name", "a non-empty string")
    mode = data.get("mode", "hil")
    if mode not in MODES:
        raise _err(path, "mode", f"one of {MODES}, got {mode!r}")
    if "scenarios" not in data:
        raise _err(path, "scenarios", "a list of scenario names (missing)")
    scenarios = _str_list(path, data["scenarios"], "scenarios", allow_empty=False)
    known = sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))
    for k, s in enumerate(scenarios):
        if s not in known:
            raise _err(path, f"scenarios[{k}]", f"a scenario of hil/scenarios ({known}), got "
                       f"{s!r}")
    if "seeds" not in data:
        raise _err(path, "seeds", "a list of integers or {first = N, count = K} (missing)")
    seeds = _seeds(path, data["seeds"])
    steps = data.get("steps")
    if steps is not None and (not isinstance(steps, int) or isinstance(steps, bool)
                              or steps < 1):
        raise _err(path, "steps", f"an integer >= 1, got {steps!r}")
    target = data.get("target", "host")
    if target not in TARGETS:
        raise _err(path, "target", f"one of {TARGETS}, got {target!r}")
    if target != "host" and mode == "demo":
        raise _err(path, "target", "'host' with mode = 'demo' (the cores run in-process; "
                   "the HIL runs a target's node images)")
    reference = data.get("reference", True)
    if not isinstance(reference, bool):
        raise _err(path, "reference", f"true or false, got {reference!r}")
    if not reference and mode != "demo":
        raise _err(path, "reference", "true (or absent) with mode = 'hil' (the HIL's "
                   "reference is its shadow check)")
    timeout = data.get("timeout_s", 3600)
    if isinstance(timeout, bool) or not isinstance(timeout, int | float) or not timeout > 0:
        raise _err(path, "timeout_s", f"a number of seconds > 0, got {timeout!r}")
    raw_v = data.get("variant", [{}])
    if not isinstance(raw_v, list) or not raw_v:
        raise _err(path, "variant", "a non-empty array of tables ([[variant]])")
    variants = tuple(_variant(path, k, v, mode) for k, v in enumerate(raw_v))
    if len({v.name for v in variants}) != len(variants):
        raise _err(path, "variant", "distinct variant names")
    compare = None
    if "compare" in data:
        c = data["compare"]
        if not isinstance(c, dict) or set(c) - _COMPARE:
            raise _err(path, "compare", f"a table with {sorted(_COMPARE)}")
        for side in ("a", "b"):
            if c.get(side) not in scenarios:
                raise _err(path, f"compare.{side}", f"one of the campaign's scenarios "
                           f"{list(scenarios)}, got {c.get(side)!r}")
        metrics = _str_list(path, c.get("metrics", []), "compare.metrics", allow_empty=False)
        compare = Compare(c["a"], c["b"], metrics)
    series: tuple[str, ...] = ()
    if "series" in data:
        s = data["series"]
        if not isinstance(s, dict) or set(s) - _SERIES:
            raise _err(path, "series", f"a table with {sorted(_SERIES)}")
        series = _str_list(path, s.get("columns", []), "series.columns", allow_empty=False)
    sweep_m: tuple[str, ...] = ()
    if "sweep" in data:
        sw = data["sweep"]
        if not isinstance(sw, dict) or set(sw) - {"metrics"}:
            raise _err(path, "sweep", "a table with ['metrics']")
        sweep_m = _str_list(path, sw.get("metrics", []), "sweep.metrics", allow_empty=False)
    tasks: list[Task] = []
    for k, v in enumerate(variants):
        for sc_name in scenarios:
            try:
                text = scenario_text(sc_name, v.overrides)
            except ScenarioError as e:
                raise _err(path, f"variant[{k}].set", str(e)) from None
            first = Task(sc_name, seeds[0], v, mode, steps, target, text, reference)
            _check_task(path, first, k)
            tasks.extend(Task(sc_name, seed, v, mode, steps, target, text, reference)
                         for seed in seeds)
    return Campaign(name=name, path=path, description=str(data.get("description", "")),
                    mode=mode, scenarios=scenarios, seeds=seeds, steps=steps, target=target,
                    timeout_s=float(timeout), variants=variants, compare=compare,
                    series=series, sweep=sweep_m, tasks=tuple(tasks))
