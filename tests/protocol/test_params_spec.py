"""The parameter contract (protocol/params/<robot>.toml) against what is built
from it and what documents it:

* protocol/README.md's parameter tables are exactly the ones generated from
  the spec (``python -m tools.gen_params --readme protocol/README.md``);
* the generated C table, compiled with the node's definitions and read back
  by a small host program, has the spec's names, order, count, kinds and
  ranges (as stored);
* each node program, booted, lists exactly the spec's parameters in index
  order with the spec's defaults (PARAM_REQUEST_LIST);
* CAN identifiers in the node sources come only from the DBC files (the
  cantools-generated *_FRAME_ID macros).
"""

from __future__ import annotations

import re
import shlex
import subprocess
from pathlib import Path
from typing import Any

import pytest

from covwire import params
from tests.firmware.build_helpers import REPO, describe, make, run
from tools import gen_params

# robot -> (make variable with its definitions, generated table stem)
PROGRAMS = {"swarmbot": "NODE_DEFS", "quad": "QUAD_DEFS"}

DRIVER = r"""
#include <stdio.h>
#include "node_runtime.h"
#include "%(prefix)s_params.h"
int main(void)
{
    unsigned i;
    for (i = 0; i < %(up)s_N_PARAMS; i++) {
        const node_param_t *p = &%(prefix)s_params[i];
        printf("%%s %%u %%u %%u %%ld %%ld\n", p->name, (unsigned)p->kind, (unsigned)p->size,
               (unsigned)p->cls, (long)p->lo, (long)p->hi);
    }
    return 0;
}
"""


def make_var(name: str) -> list[str]:
    proc = run(["make", "-s", "--no-print-directory", "--eval", "print-%: ; @echo $($*)",
                f"print-{name}"])
    assert proc.returncode == 0, describe(proc)
    return shlex.split(proc.stdout.strip())


@pytest.fixture(scope="module", autouse=True)
def generated() -> None:
    proc = make("protocol")
    assert proc.returncode == 0, describe(proc)


def test_readme_tables_match_spec() -> None:
    readme = REPO / "protocol" / "README.md"
    text = readme.read_text()
    assert gen_params.readme_with_tables(text) == text, (
        "protocol/README.md's parameter tables differ from protocol/params/*.toml: "
        "python -m tools.gen_params --readme protocol/README.md"
    )


@pytest.mark.parametrize("robot", params.ROBOTS)
def test_spec_is_well_formed(robot: str) -> None:
    spec = params.load(robot)
    assert [p.index for p in spec.params] == list(range(len(spec)))
    for p in spec.params:
        assert 0 < len(p.name) <= 16 and re.fullmatch(r"[A-Z][A-Z0-9_]*", p.name), p.name
        assert p.min_raw <= p.default_raw <= p.max_raw, p.name
        assert p.description, p.name
        assert spec.index(p.name) == p.index


@pytest.mark.parametrize("robot", params.ROBOTS)
def test_generated_c_matches_spec(robot: str, tmp_path: Path) -> None:
    spec = params.load(robot)
    driver = tmp_path / "driver.c"
    driver.write_text(DRIVER % {"prefix": spec.prefix, "up": spec.prefix.upper()})
    exe = tmp_path / "driver"
    gen_c = REPO / "build" / "gen" / "params" / f"{spec.prefix}_params.c"
    proc = run(["gcc", "-std=c99", *make_var("WARN"), *make_var("NODE_INC"),
                *make_var(PROGRAMS[robot]), "-Wno-missing-prototypes", str(driver), str(gen_c),
                "-o", str(exe)])
    assert proc.returncode == 0, describe(proc)
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
    rows = [ln.split() for ln in out.splitlines()]
    assert [r[0] for r in rows] == spec.names
    for r, p in zip(rows, spec.params, strict=True):
        assert int(r[1]) == (1 if p.integral else 0), p.name
        assert int(r[2]) in (2, 4), p.name
        assert int(r[3]) == spec.classes.index(p.cls), p.name
        assert (int(r[4]), int(r[5])) == (p.min_raw, p.max_raw), p.name


def _listed(robot: str) -> list[Any]:
    if robot == "quad":
        from tests.node.test_quad_node import SYSID, QuadNode, parse_log

        with QuadNode() as qnode:
            qnode.wait_for("STATUSTEXT")
            qnode.radio_log.clear()
            qnode.send(qnode.mod.MAVLink_param_request_list_message(SYSID, 1))
            qnode.wait_for("PARAM_VALUE")
            qnode.collect(0.4)
            return [m for m in parse_log(qnode.radio_log) if m.get_type() == "PARAM_VALUE"]
    from tests.node.harness import Node
    from tests.node.test_quad_node import parse_log

    with Node(1) as node:
        node.wait_for("STATUSTEXT")
        node.radio_log.clear()
        node.send(node.mod.MAVLink_param_request_list_message(1, 1))
        node.wait_for("PARAM_VALUE")
        node.collect(0.4)
        return [m for m in parse_log(node.radio_log) if m.get_type() == "PARAM_VALUE"]


@pytest.mark.parametrize("robot", params.ROBOTS)
def test_node_lists_spec_defaults(robot: str) -> None:
    spec = params.load(robot)
    values = _listed(robot)
    assert [m.param_index for m in values] == list(range(len(spec)))
    assert {m.param_count for m in values} == {len(spec)}
    assert [m.param_id for m in values] == spec.names
    for m, p in zip(values, spec.params, strict=True):
        assert float(m.param_value) == params.from_raw(p.default_raw, p.kind), p.name


def test_can_ids_only_from_dbc() -> None:
    """Every CAN id the node sends or dispatches on is a *_FRAME_ID macro."""
    for src in sorted((REPO / "firmware" / "node").glob("*.c")):
        text = src.read_text()
        for m in re.finditer(r"node_can_send\(&[^,]+,\s*([^,]+),", text):
            assert m.group(1).strip().endswith("_FRAME_ID"), f"{src.name}: {m.group(0)}"
        for m in re.finditer(r"switch \(f->id\) \{(.*?)\n    \}", text, re.S):
            for case in re.findall(r"case ([^:]+):", m.group(1)):
                assert case.strip().endswith("_FRAME_ID"), f"{src.name}: case {case}"


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"default": 2.0}, "outside its range"),
        ({"name": "A_NAME_LONGER_THAN_16"}, "longer than"),
        ({"kind": "float"}, "is not one of"),
    ],
)
def test_spec_errors_are_reported(change: dict[str, object], message: str) -> None:
    entry: dict[str, object] = {"name": "P", "kind": "q16", "min": 0, "max": 1, "default": 0.5,
                                "field": "set.p", "description": "a parameter"}
    entry.update(change)
    with pytest.raises(ValueError, match=message):
        params.parse({"state": "s_t", "header": "s.h", "param": [entry]}, "test")


def test_q16_rounds_half_away_from_zero() -> None:
    assert params.to_raw(0.02, "q16") == 1311  # 1310.72
    assert params.to_raw(-0.5 / 65536, "q16") == -1
    assert params.to_raw(0.5 / 65536, "q16") == 1
    assert params.from_raw(1310, "q16") == 1310 / 65536
