"""The Python users of the parameter contract and of the CAN databases:

* covwire.params's look-ups: an unknown name, or an index beyond an indexed
  entry's count, is an error naming the robot type and the name; kinds and
  ranges as the spec says;
* every string literal in hil/, ground_station/ and tools/ that looks like a
  node parameter name is a name of some robot type's spec (or a prefix of
  some), a CAN message of protocol/*.dbc, or a C symbol the generator
  writes: a misspelt name in the source fails here, not on the wire (an
  indexed name is built by ``spec.group("ENV_X{i}")[k]``, not an f-string,
  so that its pieces are checked too).
"""

from __future__ import annotations

import ast
import re
from collections.abc import Iterator
from pathlib import Path

import pytest

from covwire import can_db, params

REPO = Path(__file__).resolve().parents[2]
PARAM_LIKE = re.compile(r"(COV|ENV|BAS|CTL|NODE|CAM|PID|FC|QD)_[A-Z0-9_]*")
# C symbols of tools/gen_params.py's output, not parameter names
C_SYMBOLS = {"NODE_PARAM_FX", "NODE_PARAM_INT"}


def _sources(*tops: str) -> Iterator[Path]:
    for top in tops:
        yield from sorted((REPO / top).rglob("*.py"))


# ------------------------------------------------------------------ look-ups
def test_unknown_name_names_robot_and_parameter() -> None:
    sb = params.spec("swarmbot")
    with pytest.raises(params.UnknownParameterError,
                       match=r"'COV_GAMA' is not a swarmbot node parameter "
                             r"\(protocol/params/swarmbot.toml\); did you mean COV_GAMMA\?"):
        sb.require("COV_GAMMA", "COV_GAMA")
    with pytest.raises(KeyError, match="quad"):  # still a KeyError for dict-like users
        params.spec("quad")["COV_GAMMA"]
    assert "COV_GAMMA" in sb and "CAM_GAIN" not in sb
    assert sb.name("COV_ZETA") == "COV_ZETA"
    assert params.any_robot_has("CAM_GAIN") and not params.any_robot_has("CAM_GAINS")


def test_groups_follow_the_count() -> None:
    sb = params.spec("swarmbot")
    env_x = sb.group("ENV_X{i}")
    assert len(env_x) == 16 and env_x[0] == "ENV_X0" and env_x[15] == "ENV_X15"
    assert [sb.index(env_x[k]) for k in range(3)] == [sb.index("ENV_X0") + k for k in range(3)]
    with pytest.raises(params.UnknownParameterError, match="'ENV_X16' is not a swarmbot"):
        env_x[16]
    with pytest.raises(params.UnknownParameterError, match=r"'ENV_Z\{i\}'.*did you mean"):
        sb.group("ENV_Z{i}")
    with pytest.raises(params.UnknownParameterError):
        sb.group("ENV_N")  # not an indexed entry


def test_kinds_and_ranges() -> None:
    sb = params.spec("swarmbot")
    assert sb.is_integral("COV_FORGET") and not sb.is_integral("COV_GAMMA")
    assert sb.integral == {p.name for p in sb.params if p.kind == "int"}
    p = sb["COV_FORGET"]
    assert sb.in_range("COV_FORGET", p.min) and sb.in_range("COV_FORGET", p.max)
    assert not sb.in_range("COV_FORGET", p.max + 1)
    assert not sb.in_range("COV_FORGET", p.min + 0.5)  # not an integer
    assert sb.in_range("COV_GAMMA", 1.0) and not sb.in_range("COV_GAMMA", 1.0 + 1 / 65536)
    assert sb.in_range("COV_GAMMA", 1.0 + 0.4 / 65536)  # stored as 1.0
    with pytest.raises(ValueError, match=r"swarmbot parameter COV_FORGET = 25: expected an "
                                         r"integer in \[1, 20\]"):
        sb.check_value("COV_FORGET", 25)
    assert params.spec("swarmbot") is sb  # read once


# ------------------------------------------------------------------ names in the source
def _dbc_messages() -> set[str]:
    return {m.name for db in can_db.DATABASES for m in can_db.load(db).messages}



def _literals(path: Path) -> Iterator[tuple[int, str]]:
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            yield node.lineno, node.value


def test_parameter_like_literals_are_in_a_spec() -> None:
    names = {n for r in params.ROBOTS for n in params.spec(r).names}
    groups = {p.group for r in params.ROBOTS for p in params.spec(r).params}
    known = names | groups | _dbc_messages() | C_SYMBOLS
    bad = []
    for path in _sources("hil", "ground_station", "tools"):
        for line, s in _literals(path):
            if not PARAM_LIKE.fullmatch(s) or s in known:
                continue
            if s.endswith("_") and any(n.startswith(s) for n in names):
                continue  # a prefix (e.g. the shadow check's "COV_")
            bad.append(f"{path.relative_to(REPO)}:{line}: {s!r}")
    assert not bad, ("names in no parameter spec (protocol/params/*.toml; an indexed name: "
                     "spec.group(...)[k]):\n" + "\n".join(bad))
