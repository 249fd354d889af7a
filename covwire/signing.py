"""MAVLink 2 signing keys: the key file the node reads (64 hex digits, mode
0600, outside the repository) and the pymavlink side of signing."""

from __future__ import annotations

import hashlib
import os
import secrets
import stat
from pathlib import Path
from typing import Any

KEY_ENV = "COVCTL_SIGNING_KEY_FILE"


def key_from_passphrase(passphrase: str) -> bytes:
    """The 32-byte key MAVProxy's `signing setup` derives from a passphrase."""
    return hashlib.sha256(passphrase.encode()).digest()


def write_key_file(path: Path, key: bytes | None = None) -> bytes:
    """Writes a key file (a random key unless given) readable by the owner only."""
    key = secrets.token_bytes(32) if key is None else key
    if len(key) != 32:
        raise ValueError("a MAVLink signing key is 32 bytes")
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as fh:
        fh.write(key.hex() + "\n")
    os.chmod(path, 0o600)
    return key


def read_key_file(path: Path) -> bytes:
    key = bytes.fromhex("".join(Path(path).read_text().split()))
    if len(key) != 32:
        raise ValueError(f"{path}: expected 64 hex digits")
    return key


def read_private_key_file(path: Path) -> bytes:
    """The key of a file only its owner may read (mode 0600, as the nodes
    demand of theirs): a file that does not exist, that group or others can
    read or write, or that does not hold 64 hex digits is a ValueError saying
    which."""
    p = Path(path)
    if not p.is_file():
        raise ValueError("no such file (expected 64 hex digits, mode 0600)")
    mode = stat.S_IMODE(p.stat().st_mode)
    if mode & 0o077:
        raise ValueError(f"mode {mode:04o} lets others read it (expected 0600: chmod 600)")
    try:
        return read_key_file(p)
    except ValueError as e:
        raise ValueError(f"expected 64 hex digits ({e})") from e


def enable(mav: Any, key: bytes, link_id: int = 0, timestamp: int | None = None) -> None:
    """Signs everything ``mav`` (a pymavlink MAVLink object) sends from now on.
    ``timestamp``: units of 10 us since 2015-01-01 (default: now)."""
    mav.signing.secret_key = key
    mav.signing.link_id = link_id
    mav.signing.sign_outgoing = True
    if timestamp is not None:
        mav.signing.timestamp = timestamp
    else:
        import time

        mav.signing.timestamp = int((time.time() - 1420070400) * 100000)
