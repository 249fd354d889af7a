"""CAN identifiers in hil/ and tools/ are looked up by message name in the
DBC files (protocol/*.dbc, covwire.can_db.frame_id), never written as
numbers (the node's C side: test_params_spec.test_can_ids_only_from_dbc)."""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

import pytest

from covwire import can_db

REPO = Path(__file__).resolve().parents[2]


def _sources(*tops: str) -> Iterator[Path]:
    for top in tops:
        yield from sorted((REPO / top).rglob("*.py"))


FRAME_ID_CALLS = {"send_frame", "get_message_by_frame_id", "decode_message", "frame_bits",
                  "encode", "decode"}
ID_NAMES = {"arbitration_id", "frame_id", "ident"}


def _name(node: ast.AST) -> str | None:
    if isinstance(node, ast.Attribute):
        return node.attr
    if isinstance(node, ast.Name):
        return node.id
    return None


def _is_int(node: ast.AST) -> bool:
    return isinstance(node, ast.Constant) and type(node.value) is int


def _can_id_literals(path: Path, root: Path = REPO) -> Iterator[str]:
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        where = f"{path.relative_to(root)}:{getattr(node, 'lineno', 0)}"
        if isinstance(node, ast.Assign) and _is_int(node.value):
            for t in node.targets:
                if (_name(t) or "").startswith("ID_"):
                    yield f"{where}: {_name(t)} = a number"
        elif isinstance(node, ast.Compare):
            sides = [node.left, *node.comparators]
            if any(_name(s) in ID_NAMES for s in sides) and any(_is_int(s) for s in sides):
                yield f"{where}: a CAN id compared with a number"
        elif isinstance(node, ast.Call):
            for kw in node.keywords:
                if kw.arg in ID_NAMES and _is_int(kw.value):
                    yield f"{where}: {kw.arg}= a number"
            fn = _name(node.func)
            if fn in FRAME_ID_CALLS and any(_is_int(a) and a.value >= 0x100
                                            for a in node.args[:2]):
                yield f"{where}: {fn}() of a numeric CAN id"


def test_can_ids_in_harness_and_tools_come_from_dbc() -> None:
    bad = [b for path in _sources("hil", "tools") for b in _can_id_literals(path)]
    assert not bad, "CAN ids written as numbers (use covwire.can_db.frame_id):\n" + "\n".join(bad)


def test_the_scan_sees_numeric_ids(tmp_path: Path) -> None:
    src = tmp_path / "x.py"
    src.write_text("ID_A = 0x100\nif f.arbitration_id == 0x220: bus.send_frame(0x300, b'')\n"
                   "can.Message(arbitration_id=256)\n")
    found = sorted(b.split(": ", 1)[1] for b in _can_id_literals(src, tmp_path))
    assert found == ["ID_A = a number", "a CAN id compared with a number",
                     "arbitration_id= a number", "send_frame() of a numeric CAN id"]


def test_frame_id_by_name() -> None:
    assert can_db.frame_id("MOTOR_CMD") == can_db.load("swarmbot_motor").get_message_by_name(
        "MOTOR_CMD").frame_id
    assert can_db.frame_id("FC_STATE_ATT", "quadrotor_fc") == 0x110
    with pytest.raises(KeyError, match="no message named 'MOTOR_CMDS'"):
        can_db.frame_id("MOTOR_CMDS")
    with pytest.raises(KeyError, match="quadrotor_fc: no message named 'MOTOR_CMD'"):
        can_db.frame_id("MOTOR_CMD", "quadrotor_fc")
