"""The CAN databases of protocol/ (cantools)."""

from __future__ import annotations

from functools import cache
from pathlib import Path
from typing import Any

import cantools
from cantools.database.can import Database

PROTOCOL = Path(__file__).resolve().parents[1] / "protocol"
DATABASES = ("swarmbot_motor", "swarmbot_ir", "swarmbot_light", "quadrotor_fc")


@cache
def load(name: str) -> Database:
    """One database by name (file stem in protocol/)."""
    db = cantools.database.load_file(str(PROTOCOL / f"{name}.dbc"))
    assert isinstance(db, Database)
    return db


def decode(db: Database, frame_id: int, data: bytes, scaling: bool = True) -> dict[str, Any]:
    """A frame's signals as a plain dict."""
    out = db.decode_message(frame_id, data, scaling=scaling)
    assert isinstance(out, dict)
    return dict(out)


def swarmbot() -> Database:
    """The SwarmBot on-board bus: motor board, IR ring and light sensor."""
    db = Database()
    for name in ("swarmbot_motor", "swarmbot_ir", "swarmbot_light"):
        for m in load(name).messages:
            db.messages.append(m)
    db.refresh()
    return db
