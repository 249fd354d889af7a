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


def frame_id(message: str, database: str | None = None) -> int:
    """The CAN identifier of a message by name, from its DBC file (``database``:
    one file stem of DATABASES, else the one of them that defines it).
    KeyError naming the message if no database (or more than one) has it."""
    names = (database,) if database is not None else DATABASES
    found = {load(n).get_message_by_name(message).frame_id
             for n in names if message in {m.name for m in load(n).messages}}
    if len(found) != 1:
        where = database or "protocol/*.dbc"
        what = "no message" if not found else "more than one message"
        raise KeyError(f"{where}: {what} named {message!r}")
    return found.pop()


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
