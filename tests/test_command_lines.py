"""Every program's bad arguments: `python -m hil.hil_run`, `hil.hil_quad`,
`hil.demo`, `hil.campaign`, `herd` and `ground_station` exit with status 2
and a message naming what was wrong, before anything runs (no run
directory, no node, no console, no Dask cluster) and with no traceback."""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

KEY = "ab" * 32
Case = tuple[list[str], str]  # the bad arguments, what the message says


def _key(tmp: Path, name: str, mode: int, text: str = KEY) -> str:
    p = tmp / name
    p.write_text(text + "\n")
    os.chmod(p, mode)
    return str(p)


# Placeholders in the cases, filled per test from its tmp_path
KEYS: dict[str, tuple[int, str]] = {
    "{key0640}": (0o640, KEY), "{key0604}": (0o604, KEY), "{key0660}": (0o660, KEY),
    "{key_not_hex}": (0o600, "not hex at all"), "{key_short}": (0o600, "ab" * 31),
}


def _fill(tmp: Path, argv: list[str]) -> list[str]:
    out = []
    for a in argv:
        if a in KEYS:
            mode, text = KEYS[a]
            a = _key(tmp, a.strip("{}"), mode, text)
        out.append(a.replace("{tmp}", str(tmp)))
    return out


def _nothing_runs(monkeypatch: pytest.MonkeyPatch) -> None:
    """What each program does once its arguments are taken fails the test."""

    def started(what: str) -> Callable[..., Any]:
        def fail(*a: Any, **k: Any) -> Any:
            raise AssertionError(f"{what} started despite a bad argument")

        return fail

    import ground_station.app
    import hil.campaign
    import hil.demo
    import hil.hil_quad
    import hil.hil_run

    monkeypatch.setattr(hil.hil_run.HilRun, "run", started("the SwarmBot HIL"))
    monkeypatch.setattr(hil.hil_quad.QuadHilRun, "run", started("the quad-rotor HIL"))
    monkeypatch.setattr(hil.demo, "run_firmware", started("the demo"))
    monkeypatch.setattr(hil.campaign, "run_on_dask", started("the campaign"))
    monkeypatch.setattr(ground_station.app.Console, "run", started("the console"))


def _check(module: str, argv: list[str], expected: str, tmp_path: Path,
           monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    _nothing_runs(monkeypatch)
    main = importlib.import_module(module).main
    try:
        code = main(_fill(tmp_path, argv))
    except SystemExit as e:  # argparse's own errors
        code = e.code
    err = capsys.readouterr().err
    assert code == 2, (code, err)
    assert expected in err, err
    assert "Traceback" not in err, err
    assert not (tmp_path / "out").exists(), "a run directory was made"


HIL_COMMON: list[Case] = [
    (["--scenario", "no-such-scenario"], "no-such-scenario.toml: field '(file)': expected an "
     "existing scenario file; known: ["),
    (["--scenario", "{tmp}/missing.toml"], "missing.toml: field '(file)': expected an existing "
     "scenario file"),
    (["--fault", "3:kill"], "argument --fault: '3:kill': expected "
     "ROBOT:kill|revive|signal:AT_S[:SIGNAME]"),
    (["--fault", "x:kill:1"], "'x:kill:1': expected ROBOT:kill|revive|signal:AT_S[:SIGNAME] "
     "with an integer ROBOT and a number AT_S"),
    (["--fault", "3:kill:soon"], "'3:kill:soon': expected ROBOT:kill|revive|signal:AT_S"),
    (["--fault", "3:explode:1"], "'3:explode:1': expected ROBOT:kill|revive|signal:AT_S"),
    (["--fault", "3:kill:-1"], "'3:kill:-1': AT_S must be a time >= 0 s, got -1.0"),
    (["--fault", "3:signal:1:SIGFOO"], "SIGNAME: a signal name such as 'SIGSEGV', got 'SIGFOO'"),
    (["--fault", "99:kill:1"], "--fault robot 99: expected 1.."),
    (["--inject", "radio_loss"], "--inject: field 'radio_loss': expected NAME=VALUE"),
    (["--inject", "no_such_field=1"], "--inject: field 'no_such_field': expected one of"),
    (["--inject", "radio_loss=lots"], "'hil.radio_loss': expected a number, got 'lots'"),
    (["--inject", "radio_loss=2"], "'hil.radio_loss': expected a number <= 1.0, got 2"),
    (["--gcs-key", "{tmp}/absent"], "absent: no such file (expected 64 hex digits, mode 0600)"),
    (["--gcs-key", "{key0640}"], "key0640: mode 0640 lets others read it (expected 0600"),
    (["--gcs-key", "{key0604}"], "key0604: mode 0604 lets others read it"),
    (["--gcs-key", "{key0660}"], "key0660: mode 0660 lets others read it"),
    (["--gcs-key", "{key_not_hex}"], "--gcs-key {tmp}/key_not_hex: expected 64 hex digits"),
    (["--gcs-key", "{key_short}"], "--gcs-key {tmp}/key_short: expected 64 hex digits"),
    (["--steps", "0"], "--steps must be >= 1"),
    (["--steps", "-3"], "--steps must be >= 1"),
    (["--steps", "many"], "argument --steps: invalid int value: 'many'"),
    (["--seed", "x"], "argument --seed: invalid int value: 'x'"),
    (["--udp", "nowhere"], "--udp 'nowhere': expected HOST:PORT"),
    (["--binary", "{tmp}/no-node"], "no-node: no node binary (run `make firmware`)"),
    (["--target", "bogus"], "argument --target: invalid choice: 'bogus'"),
]


HIL_RUN: list[Case] = [
    *HIL_COMMON,
    (["--scenario", "quad3-failures"], "field 'algorithm': expected 'coverage'"),
    (["--pace", "0"], "--pace: expected a number > 0, got 0.0"),
    (["--pace", "nan"], "--pace: expected a number > 0, got nan"),
    (["--metric-stride", "0"], "--metric-stride: expected >= 1, got 0"),
]


HIL_QUAD: list[Case] = [
    *HIL_COMMON,
    (["--scenario", "swarmbot-sim16"], "field 'algorithm': expected 'camera' (an Algorithm 2 "
     "scenario), got 'coverage' (an Algorithm 1 scenario: run it with python -m hil.hil_run"),
]


DEMO: list[Case] = [
    (["--scenario", "no-such-scenario"], "no-such-scenario.toml: field '(file)': expected an "
     "existing scenario file"),
    (["--scenario", "{tmp}/missing.toml"], "missing.toml: field '(file)'"),
    (["--scenario", "quad3-failures"], "field 'algorithm': expected 'coverage'"),
    (["--steps", "0"], "--steps must be >= 1"),
    (["--steps", "x"], "argument --steps: invalid int value: 'x'"),
    (["--seed", "x"], "argument --seed: invalid int value: 'x'"),
    (["--metric-stride", "0"], "--metric-stride: expected >= 1, got 0"),
    (["--metric-stride", "x"], "argument --metric-stride: invalid int value: 'x'"),
]


CAMPAIGN: list[Case] = [
    (["--campaign", "no-such-campaign"], "no-such-campaign.toml: field '(file)': expected an "
     "existing campaign file; known: ["),
    (["--campaign", "{tmp}/missing.toml"], "missing.toml: field '(file)'"),
    (["--campaign", "faults", "--workers", "0"], "--workers must be >= 1"),
    (["--campaign", "faults", "--workers", "x"], "argument --workers: invalid int value: 'x'"),
    ([], "the following arguments are required: --campaign"),
]


HERD: list[Case] = [
    (["id", "--data", "{tmp}/none.csv"], "herd id: error: {tmp}/none.csv: no such file or "
     "folder"),
    (["id", "--data", "{tmp}", "--spacing", "-1"], "argument --spacing: -1: must be > 0"),
    (["id", "--data", "{tmp}", "--spacing", "wide"], "argument --spacing: expected a number > "
     "0, got 'wide'"),
    (["id", "--data", "{tmp}", "--origin", "x"], "--origin wants LAT,LON in degrees, not 'x'"),
    (["id", "--data", "{tmp}", "--origin", "91,0"], "--origin 91,0: out of range"),
    (["synth", "--model", "{tmp}/none.json"], "herd synth: error: {tmp}/none.json: No such "
     "file"),
    (["synth", "--model", "{key_short}"], "key_short: not JSON"),
    (["sim", "--agents", "1"], "herd sim: error: need AGENTS >= 2 and SAMPLES >= 3"),
    (["sim", "--samples", "x"], "argument --samples: invalid int value: 'x'"),
    (["sim", "--preset", "nope"], "argument --preset: invalid choice: 'nope'"),
    (["bogus"], "argument cmd: invalid choice: 'bogus'"),
]


GROUND_STATION: list[Case] = [
    (["--key", "{tmp}/absent"], "--key {tmp}/absent: no such file"),
    (["--key", "{key0640}"], "key0640: mode 0640 lets others read it"),
    (["--key", "{key0604}"], "key0604: mode 0604 lets others read it"),
    (["--key", "{key_not_hex}"], "key_not_hex: expected 64 hex digits"),
    (["--replay", "{tmp}/none.tlog"], "none.tlog: no such file (expected a .tlog)"),
    (["--replay", "{key_short}"], "key_short: not a tlog"),
    (["--replay", "{tmp}/none.tlog", "--speed", "-1"], "--speed -1.0: expected >= 0"),
    (["--speed", "nan"], "--speed nan: expected >= 0"),
    (["--speed", "x"], "argument --speed: invalid float value: 'x'"),
    (["bogus:1:2"], "'bogus:1:2': not a connection string"),
    (["udpin:host"], "'udpin:host': expected udpin:HOST:PORT"),
    (["--connect", "tcp:host:port"], "tcp:host:port"),
    (["--redraw-hz", "0"], "--redraw-hz: expected > 0"),
    (["--ack-timeout", "0"], "--ack-timeout 0.0: expected > 0 s"),
    (["--retries", "-1"], "--retries -1: expected >= 0"),
    (["--screenshot-after", "-1"], "--screenshot-after -1.0: expected >= 0 s"),
    (["--run-dir", "{tmp}/no-run"], "no-run: no such file (expected a run directory"),
    (["--baud", "x"], "argument --baud: invalid int value: 'x'"),
]

# program: (module, arguments before the case's, after, the cases)
PROGRAMS: dict[str, tuple[str, list[str], list[str], list[Case]]] = {
    "hil_run": ("hil.hil_run", ["--scenario", "swarmbot-sim16", "--steps", "1", "--out",
                                "{tmp}/out", "--udp", "", "--no-progress"], [], HIL_RUN),
    "hil_quad": ("hil.hil_quad", ["--scenario", "quad3-failures", "--steps", "1", "--out",
                                  "{tmp}/out", "--udp", "", "--no-progress"], [], HIL_QUAD),
    "demo": ("hil.demo", ["--scenario", "swarmbot-sim16", "--steps", "1", "--out",
                          "{tmp}/out"], [], DEMO),
    "campaign": ("hil.campaign", ["--out", "{tmp}/out"], [], CAMPAIGN),
    "herd": ("herd.cli", [], ["--out", "{tmp}/out"], HERD),
    "ground_station": ("ground_station.__main__", [], [], GROUND_STATION),
}


@pytest.mark.parametrize(("program", "args", "expected"), [
    (name, args, expected) for name, (*_, cases) in PROGRAMS.items() for args, expected in cases
], ids=[f"{name}: {' '.join(args)}" for name, (*_, cases) in PROGRAMS.items()
        for args, _ in cases])
def test_bad_argument_exits_2_naming_it(program: str, args: list[str], expected: str,
                                        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    module, before, after, _ = PROGRAMS[program]
    _check(module, [*before, *args, *after], expected.replace("{tmp}", str(tmp_path)),
           tmp_path, monkeypatch, capsys)
