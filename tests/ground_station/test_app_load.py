"""64 robots' telemetry at the HIL's rate over UDP into the console: every
robot reaches the model and the map, nothing is parsed twice or invented, and
the console redrew the map while the swarm moved.  How fast it did so depends
on the machine: frame times and latency are measured by ``make bench``
(tools/bench_console.py), not asserted here."""

from __future__ import annotations

import json
from pathlib import Path

from tools import console_load

REPORT = Path(__file__).resolve().parents[2] / "build" / "reports" / "gcs_load.json"
N = 64
SECONDS = 4.0


def test_64_robots_reach_the_model_and_the_map() -> None:
    res = console_load.run(N, SECONDS)
    rec = res.record()
    REPORT.parent.mkdir(parents=True, exist_ok=True)
    REPORT.write_text(json.dumps(rec, indent=2) + "\n")
    assert res.sent > 80 * N * SECONDS, rec  # ~83 messages per robot per second
    # every datagram handled is one that was sent (UDP on loopback may drop
    # under load, it never duplicates)
    assert 0 < res.handled <= res.sent, rec
    assert res.rows == N and res.glyphs_on_map == N, rec
    # the console redrew while traffic came in, and the map among those frames
    assert len(res.frames) >= 2 and len(res.map_frames) >= 1, rec
    assert len(res.latency) > 0, rec
