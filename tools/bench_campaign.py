"""Campaign throughput (hil/campaign.py on a local Dask cluster): tasks per
minute of short `make demo` tasks on 1 and 2 workers, and the scheduler's
own cost per task (no-op tasks through the same submit/as_completed path).
Wall clock on this machine: compare the rows of one run."""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from hil import campaign
from hil.campaigns import campaign_file
from tools.bench import table

CAMPAIGN = """
name = "bench"
mode = "demo"
scenarios = ["swarmbot-sim16"]
seeds = {{first = 1, count = {n}}}
steps = {steps}
"""


def _noop(k: int) -> int:
    return k


def scheduler_overhead(workers: int, n: int) -> float:
    """Seconds per no-op task, submitted and collected as campaigns do."""
    from distributed import Client, LocalCluster, as_completed

    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      dashboard_address=":0", silence_logs=40) as cluster, \
            Client(cluster) as client:
        client.submit(_noop, -1).result()  # workers warm
        t0 = time.monotonic()
        futs = [client.submit(_noop, k, pure=False) for k in range(n)]
        for f in as_completed(futs):
            f.result()
        return (time.monotonic() - t0) / n


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("--tasks", type=int, default=8)
    ap.add_argument("--steps", type=int, default=5, help="demo steps per task")
    args = ap.parse_args(argv)
    rows = []
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as tmp:
            f = Path(tmp) / "bench.toml"
            f.write_text(CAMPAIGN.format(n=args.tasks, steps=args.steps))
            camp = campaign_file.load(f)
            t0 = time.monotonic()
            recs = campaign.run_on_dask(list(camp.tasks), Path(tmp) / "out", 600.0, None,
                                        workers)
            wall = time.monotonic() - t0
        ok = sum(1 for r in recs if r["status"] == "ok")
        task_s = sum(r["wall_s"] for r in recs) / max(1, len(recs))
        over = scheduler_overhead(workers, 200)
        rows.append([str(workers), f"{ok}/{len(recs)}", f"{wall:.1f}",
                     f"{60.0 * len(recs) / wall:.1f}", f"{task_s:.1f}",
                     f"{1e3 * over:.2f}"])
        print(f"  {workers} worker(s) done", file=sys.stderr)
    print(f"Campaign throughput ({args.tasks} demo tasks of {args.steps} steps, local cluster)")
    print(table(["workers", "ok", "wall s (incl. cluster start)", "tasks/min",
                 "mean task s", "scheduler ms/task"], rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
