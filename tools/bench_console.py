"""The console's speed under a swarm's telemetry (tools/console_load.py):
for 16, 64 and 128 robots at the HIL's message rate, messages handled, frames,
frame and map-frame times and update latency, as a table.  Times are wall
clock on this machine: compare rows of one run, not runs on different days."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from tools import console_load
from tools.bench import table


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("--robots", type=int, nargs="+", default=[16, 64, 128])
    ap.add_argument("--seconds", type=float, default=8.0)
    args = ap.parse_args(argv)
    rows = []
    for n in args.robots:
        r = console_load.run(n, args.seconds).record()

        def f(key: str, rec: dict = r) -> str:
            v = rec[key]
            return "-" if v is None else f"{v:.0f}"

        rows.append([str(n), str(r["messages_sent"]),
                     f"{100.0 * r['messages_handled'] / max(1, r['messages_sent']):.1f} %",
                     str(r["frames"]), f("frame_ms_median"), f("frame_ms_p95"),
                     str(r["map_frames"]), f("map_frame_ms_p95"), f("latency_ms_median"),
                     f("latency_ms_p95")])
        print(f"  {n} robots done", file=sys.stderr)
    print(f"Console under load ({args.seconds:g} s of HIL-rate telemetry per row, redraw 5 Hz)")
    print(table(["robots", "sent", "handled", "frames", "frame ms med", "frame ms p95",
                 "map frames", "map ms p95", "latency ms med", "latency ms p95"], rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
