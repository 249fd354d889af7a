"""The MAVLink side of the console: a reader thread that feeds the model
(off the UI thread), and signed sending."""

from __future__ import annotations

import contextlib
import threading
import time
from typing import Any

from covwire import signing
from ground_station.connection import Replay
from ground_station.model import SwarmModel


class ReadOnlyLinkError(RuntimeError):
    """A replay cannot send."""


class Link:
    def __init__(self, conn: Any, model: SwarmModel, *, replay_speed: float | None = None,
                 key: bytes | None = None) -> None:
        self.conn = conn
        self.model = model
        self.replay = Replay(conn, replay_speed) if replay_speed is not None else None
        self.send_lock = threading.Lock()
        self.stop_event = threading.Event()
        self.thread = threading.Thread(target=self._run, name="mavlink-reader", daemon=True)
        self.handled = 0
        self.started_at = 0.0
        self.finished = False
        self.signed = key is not None
        if key is not None and self.replay is None:
            signing.enable(conn.mav, key)
            # telemetry is unsigned: accept it, sign what we send
            conn.mav.signing.allow_unsigned_callback = lambda _mav, _msgid: True

    def start(self) -> None:
        self.started_at = time.monotonic()
        self.thread.start()

    def stop(self) -> None:
        self.stop_event.set()
        if self.thread.is_alive():
            self.thread.join(timeout=2.0)
        with contextlib.suppress(OSError):
            self.conn.close()

    def rate(self) -> float:
        dt = time.monotonic() - self.started_at
        return self.handled / dt if dt > 0 else 0.0

    def send(self, msg: Any) -> None:
        if self.replay is not None:
            raise ReadOnlyLinkError("a replay cannot send commands")
        with self.send_lock:
            self.conn.mav.send(msg)

    def _run(self) -> None:
        while not self.stop_event.is_set():
            if self.replay is not None:
                got = self.replay.next()
                if got is None:
                    self.model.flush_cost()
                    self.finished = True
                    self.model.note("replay finished")
                    return
                msg, t = got
            else:
                try:
                    msg = self.conn.recv_match(blocking=True, timeout=0.1)
                except OSError as e:
                    self.model.note(f"link error: {e}")
                    time.sleep(0.2)
                    continue
                t = time.time()
                if msg is None:
                    self.model.tick(t)
                    continue
            self.model.handle(msg, t)
            self.handled += 1
