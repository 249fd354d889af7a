"""The console under a swarm's telemetry: N robots' traffic at the HIL's rate
(tools/console_traffic.py, from another process, as from the HIL) over UDP
into a headless console, and what it did with it: messages sent and handled,
rows and glyphs on screen, frame and map-frame times, update latency.

Used by the console's test (what must hold on any machine: every robot on the
map) and by ``make bench`` (the times, which depend on the machine)."""

from __future__ import annotations

import asyncio
import multiprocessing
import socket
import statistics
import time
from dataclasses import dataclass
from typing import Any

from ground_station import connection, mapview
from ground_station.app import Console
from ground_station.link import Link
from ground_station.model import SwarmModel
from ground_station.widgets import RowsView
from tools import console_traffic


@dataclass
class LoadResult:
    robots: int
    seconds: float
    sent: int
    handled: int
    rows: int                 # robots with a position in the model
    glyphs_on_map: int        # robots' glyphs in the rendered map
    frames: list[float]       # seconds per redraw
    map_frames: list[float]   # seconds per redraw that rebuilt the map
    latency: list[float]      # arrival to screen, seconds
    feeder_late_ms: int       # how far the traffic fell behind real time
    wall_ms: int

    def record(self) -> dict[str, Any]:
        """A JSON-able summary (medians, p95 and maxima in milliseconds)."""
        def ms(xs: list[float], q: float) -> float | None:
            if not xs:
                return None
            s = sorted(xs)
            return 1e3 * (s[-1] if q >= 1.0 else s[int(q * (len(s) - 1))])

        return {"robots": self.robots, "seconds": self.seconds,
                "messages_sent": self.sent, "messages_handled": self.handled,
                "messages_per_s": self.sent / self.seconds, "frames": len(self.frames),
                "frame_ms_median": 1e3 * statistics.median(self.frames) if self.frames else None,
                "frame_ms_p95": ms(self.frames, 0.95), "frame_ms_max": ms(self.frames, 1.0),
                "map_frames": len(self.map_frames),
                "map_frame_ms_median":
                    1e3 * statistics.median(self.map_frames) if self.map_frames else None,
                "map_frame_ms_p95": ms(self.map_frames, 0.95),
                "latency_ms_median": 1e3 * statistics.median(self.latency) if self.latency
                else None,
                "latency_ms_p95": ms(self.latency, 0.95), "latency_ms_max": ms(self.latency, 1.0),
                "feeder_late_ms": self.feeder_late_ms, "wall_ms": self.wall_ms}


def run(robots: int = 64, seconds: float = 8.0, redraw_hz: float = 5.0) -> LoadResult:
    """``robots`` robots' traffic for ``seconds`` into a console redrawing at
    ``redraw_hz``; the console binds its UDP port (port 0) and the traffic is
    sent to the port it got."""
    # port 0: the console binds a free port and it is read back (no free-port guess)
    conn = connection.open_endpoint(connection.Endpoint("udpin", "udpin:127.0.0.1:0"))
    conn.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    port = int(conn.port.getsockname()[1])
    model = SwarmModel()
    link = Link(conn, model)
    app = Console(model, link, redraw_hz=redraw_hz)
    ctx = multiprocessing.get_context("fork")
    stop = ctx.Event()
    shared = ctx.Manager().dict()
    counts: dict[str, int] = {}

    async def drive() -> None:
        async with app.run_test(size=(200, 60)) as pilot:
            feeder = ctx.Process(target=console_traffic.stream,
                                 args=(("127.0.0.1", port), robots, seconds, stop, shared))
            t0 = time.monotonic()
            feeder.start()
            while feeder.is_alive():
                await pilot.pause(0.2)
            feeder.join()
            counts.update(shared)
            # what is still queued is worked through: wait until the handled
            # count stops moving (at most 30 s)
            last, deadline = -1, time.monotonic() + 30.0
            while link.handled != last and time.monotonic() < deadline:
                last = link.handled
                await pilot.pause(0.5)
            counts["wall_ms"] = int(1000 * (time.monotonic() - t0))
            app.redraw(force=True)
            await pilot.pause(0.1)
            counts["handled"] = link.handled
            counts["rows"] = len([r for r in model.robots.values() if r.pos is not None])
            plain = app.query_one("#map", RowsView).plain
            counts["glyphs_on_map"] = sum(1 for g in mapview.GLYPHS[:robots] if g in plain)

    try:
        asyncio.run(drive())
    finally:
        stop.set()
        conn.close()
    return LoadResult(robots=robots, seconds=seconds, sent=counts.get("sent", 0),
                      handled=counts["handled"], rows=counts["rows"],
                      glyphs_on_map=counts["glyphs_on_map"], frames=list(app.stats.frame_s),
                      map_frames=list(app.stats.map_frame_s),
                      latency=list(app.stats.latency_s),
                      feeder_late_ms=counts.get("late_s", 0), wall_ms=counts["wall_ms"])
