"""Signing key files are owner-only on every side: the console's --key, the
harness's --gcs-key and the nodes all refuse a key that group or others can
read (covwire.signing.read_private_key_file)."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import pytest

from covwire import signing
from ground_station.__main__ import KeyFileError, read_key
from hil.lockstep.lockstep import add_run_arguments, run_options

KEY = "ab" * 32


def key_file(tmp_path: Path, mode: int, text: str = KEY) -> Path:
    p = tmp_path / f"key-{mode:o}"
    p.write_text(text + "\n")
    os.chmod(p, mode)
    return p


def test_owner_only_key_is_read(tmp_path: Path) -> None:
    assert signing.read_private_key_file(key_file(tmp_path, 0o600)) == bytes.fromhex(KEY)


@pytest.mark.parametrize("mode", [0o640, 0o604, 0o660, 0o644])
def test_key_others_can_read_is_refused(tmp_path: Path, mode: int) -> None:
    with pytest.raises(ValueError, match=f"mode {mode:04o} lets others read it"):
        signing.read_private_key_file(key_file(tmp_path, mode))


def test_bad_and_missing_key_files_say_what_is_wrong(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="expected 64 hex digits"):
        signing.read_private_key_file(key_file(tmp_path, 0o600, "abcd"))
    with pytest.raises(ValueError, match="no such file"):
        signing.read_private_key_file(tmp_path / "absent")


def _harness_options(key: Path) -> None:
    ap = argparse.ArgumentParser()
    add_run_arguments(ap, scenario="swarmbot-sim16", binary=Path("node"), steps_help="steps",
                      inject_example="radio_loss=0.05")
    args = ap.parse_args(["--gcs-key", str(key)])
    run_options(args, "swarmbot-sim16", 16, 1, 10)


def test_harness_gcs_key_must_be_private(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"--gcs-key .*: mode 0640 lets others read it"):
        _harness_options(key_file(tmp_path, 0o640))
    _harness_options(key_file(tmp_path, 0o600))  # accepted


def test_console_key_must_be_private(tmp_path: Path) -> None:
    with pytest.raises(KeyFileError, match=r"--key .*: mode 0644 lets others read it"):
        read_key(key_file(tmp_path, 0o644))
    assert read_key(key_file(tmp_path, 0o600)) == bytes.fromhex(KEY)

