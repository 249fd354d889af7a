"""64 robots' telemetry at the HIL's rate over UDP into the console: the
worker keeps up and the UI's frames and update latency stay bounded."""

from __future__ import annotations

import asyncio
import json
import multiprocessing
import socket
import statistics
import time
from pathlib import Path

from ground_station import connection, mapview
from ground_station.app import Console
from ground_station.link import Link
from ground_station.model import SwarmModel
from ground_station.widgets import RowsView
from tests.ground_station import synthetic
from tests.ground_station.conftest import free_udp_port

REPORT = Path(__file__).resolve().parents[2] / "build" / "reports" / "gcs_load.json"
N = 64
SECONDS = 8.0



def test_64_robots_frame_time_and_latency_bounded() -> None:
    port = free_udp_port()
    conn = connection.open_endpoint(connection.parse(f"udpin:127.0.0.1:{port}"))
    conn.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    model = SwarmModel()
    link = Link(conn, model)
    app = Console(model, link, redraw_hz=5.0)
    ctx = multiprocessing.get_context("fork")
    stop = ctx.Event()
    shared = ctx.Manager().dict()
    counts: dict[str, int] = {}

    async def drive() -> None:
        async with app.run_test(size=(200, 60)) as pilot:
            # the traffic comes from another process, as from the HIL
            feeder = ctx.Process(target=synthetic.stream,
                                 args=(("127.0.0.1", port), N, SECONDS, stop, shared))
            t0 = time.monotonic()
            feeder.start()
            while feeder.is_alive():
                await pilot.pause(0.2)
            feeder.join()
            counts.update(shared)
            await pilot.pause(1.0)
            counts["wall_ms"] = int(1000 * (time.monotonic() - t0))
            app.redraw(force=True)
            await pilot.pause(0.1)
            counts["handled"] = link.handled
            counts["rows"] = len([r for r in model.robots.values() if r.pos is not None])
            plain = app.query_one("#map", RowsView).plain
            counts["glyphs_on_map"] = sum(1 for g in mapview.GLYPHS[:N] if g in plain)

    asyncio.run(drive())
    stop.set()
    frames = sorted(app.stats.frame_s)
    lat = sorted(app.stats.latency_s)
    maps = sorted(app.stats.map_frame_s)
    map95 = maps[int(0.95 * (len(maps) - 1))]
    p95 = frames[int(0.95 * (len(frames) - 1))]
    lat95 = lat[int(0.95 * (len(lat) - 1))]
    rec = {"robots": N, "seconds": SECONDS, "messages_sent": counts["sent"],
           "messages_handled": counts["handled"],
           "messages_per_s": counts["sent"] / SECONDS, "frames": len(frames),
           "frame_ms_median": 1e3 * statistics.median(frames), "frame_ms_p95": 1e3 * p95,
           "frame_ms_max": 1e3 * frames[-1], "map_frames": len(maps),
           "map_frame_ms_median": 1e3 * statistics.median(maps),
           "map_frame_ms_p95": 1e3 * map95, "latency_ms_median": 1e3 * statistics.median(lat),
           "latency_ms_p95": 1e3 * lat95, "latency_ms_max": 1e3 * lat[-1],
           "feeder_late_ms": counts.get("late_s", 0)}
    REPORT.parent.mkdir(parents=True, exist_ok=True)
    REPORT.write_text(json.dumps(rec, indent=2) + "\n")
    print(json.dumps(rec))
    assert counts["rows"] == N
    assert counts["glyphs_on_map"] == N
    # the worker kept up: (almost) every datagram was parsed (UDP on loopback
    # may drop under load: at most 1 %)
    assert counts["handled"] >= 0.99 * counts["sent"], rec
    # at 5 Hz the console redrew throughout: >= 3 frames per second of traffic
    assert len(frames) >= 3 * SECONDS, rec
    # a frame (64 robots' map, cells and table built, laid out and rendered)
    # fits the 5 Hz redraw period at p95, and what arrives is on screen
    # within half a second
    assert p95 < 0.200, rec
    # the map (cells, shading, glyphs) is redrawn at GEO_HZ = 2 Hz while the
    # swarm moves, each such frame within the 5 Hz period at p95
    assert len(maps) >= 1.5 * SECONDS and map95 < 0.200, rec
    assert lat95 < 0.5, rec
