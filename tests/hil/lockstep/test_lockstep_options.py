"""The HIL programs' common options (hil.lockstep.lockstep): a malformed
--fault is refused at the command line naming what is wrong, never at run
time (a signal fault without a valid signal name used to fail mid-run)."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from hil.lockstep.lockstep import add_run_arguments, run_options


@pytest.mark.parametrize(("text", "why"), [
    ("3:kill", "expected ROBOT:kill|revive|signal:AT_S"),
    ("3:explode:4", "expected ROBOT:kill|revive|signal:AT_S"),
    ("x:kill:4", "integer ROBOT"),
    ("3:kill:soon", "a number AT_S"),
    ("3:kill:-1", "AT_S must be a time >= 0 s"),
    ("3:kill:nan", "AT_S must be a time >= 0 s"),
    ("3:signal:4", "a signal name such as 'SIGSEGV'"),
    ("3:signal:4:SIGNOPE", "a signal name such as 'SIGSEGV'"),
    ("3:kill:4:SIGSEGV", "no signal unless action = 'signal'"),
])
def test_malformed_fault_options_are_refused_naming_the_problem(
        text: str, why: str, capsys: pytest.CaptureFixture[str]) -> None:
    ap = argparse.ArgumentParser()
    add_run_arguments(ap, scenario="swarmbot-sim16", binary=Path("node"), steps_help="steps",
                      inject_example="radio_loss=0.05")
    with pytest.raises(SystemExit) as ex:
        ap.parse_args(["--fault", text])
    assert ex.value.code == 2
    assert why in capsys.readouterr().err


def test_well_formed_faults_are_taken() -> None:
    ap = argparse.ArgumentParser()
    add_run_arguments(ap, scenario="swarmbot-sim16", binary=Path("node"), steps_help="steps",
                      inject_example="radio_loss=0.05")
    args = ap.parse_args(["--fault", "3:kill:10", "--fault", "4:signal:2.5:SIGSEGV"])
    assert [(f.robot, f.action, f.at_s, f.signal) for f in args.fault] == [
        (3, "kill", 10.0, ""), (4, "signal", 2.5, "SIGSEGV")]
    with pytest.raises(ValueError, match=r"--fault robot 17: expected 1\.\.16"):
        run_options(ap.parse_args(["--fault", "17:kill:1"]), "swarmbot-sim16", 16, 1, 10)
