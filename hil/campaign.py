"""``make campaign CAMPAIGN=file.toml OUT=dir``: seeds x scenarios x variants
as one job on Dask distributed (hil/campaigns/campaign_file.py has the file
format).

By default an embedded LocalCluster (one single-threaded worker process per
core: each task is one run, itself a process); ``--scheduler tcp://HOST:8786``
runs the same tasks on an existing cluster whose workers have this checkout,
its venv and its build at the same path.  Tasks already complete in OUT (same
key: same scenario text, seed, steps, injections, faults and target) are
skipped; a task that fails (crash, shadow-check failure, timeout) is recorded
with its error and the rest go on; a task whose worker dies is rerun on
another (Dask's rescheduling; the run's process dies with its worker).

OUT gets runs/<task>/ (each a run directory as `make hil` / `make demo`
writes), campaign.parquet and campaign.csv (a row per task), campaign.json
(the campaign, counts, failures) and the aggregate figures the file asks
for (series, compare, sweep).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

from hil.campaigns import campaign_results as results
from hil.campaigns import campaign_task
from hil.campaigns.campaign_file import Campaign, CampaignError, Task, load
from hil.lockstep.progress import Progress


def pending(camp: Campaign, out: Path) -> tuple[list[Task], list[dict[str, Any]]]:
    """The tasks still to run, and the records of those already complete."""
    todo, done = [], []
    for t in camp.tasks:
        rec = campaign_task.done_record(out / "runs" / t.run_name, t.key)
        if rec is None:
            todo.append(t)
        else:
            done.append(rec)
    return todo, done


def run_on_dask(tasks: list[Task], out: Path, timeout_s: float, scheduler: str | None,
                workers: int, progress: Progress | None = None,
                on_client: Any = None) -> list[dict[str, Any]]:
    """Runs ``tasks`` on a cluster and returns their records (in completion
    order).  ``on_client(client)`` is called once the tasks are submitted
    (tests use it to kill a worker)."""
    from distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=":0", silence_logs=40)
        client = Client(cluster)
    else:
        client = Client(scheduler)
    recs: list[dict[str, Any]] = []
    try:
        print(f"campaign: {len(tasks)} tasks on {len(client.scheduler_info()['workers'])} "
              f"workers; dashboard {client.dashboard_link}", file=sys.stderr)
        futures = [client.submit(campaign_task.run, t, str(out),
                                 t.variant.timeout_s or timeout_s,
                                 key=f"{t.run_name}-{t.key}", pure=False, retries=2)
                   for t in tasks]
        if on_client is not None:
            on_client(client)
        for fut in as_completed(futures):
            try:
                recs.append(fut.result())
            except Exception as e:  # the task itself could not run (not a failed run)
                t = tasks[futures.index(fut)]
                recs.append({"key": t.key, "run_name": t.run_name, "scenario": t.scenario,
                             "seed": t.seed, "variant": t.variant.name,
                             "inject": list(t.variant.inject), "faults": list(t.variant.faults),
                             "overrides": dict(t.variant.overrides), "mode": t.mode,
                             "target": t.target, "steps": t.steps, "status": "error",
                             "error": f"{type(e).__name__}: {e}", "wall_s": float("nan"),
                             "summary": None})
            if progress is not None:
                progress(len(recs))
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return recs


def finish(camp: Campaign, out: Path, recs: list[dict[str, Any]], skipped: int,
           wall_s: float) -> dict[str, Any]:
    """Tables, aggregates and campaign.json from every task's record."""
    order = {t.run_name: k for k, t in enumerate(camp.tasks)}
    recs = sorted(recs, key=lambda r: order.get(r["run_name"], 0))
    rows = [results.row(r) for r in recs]
    results.write_tables(out, rows)
    results.series_figures(camp, out, rows)
    cmp = results.compare(camp, out, rows)
    sw = results.sweep(camp, out, rows, camp.sweep) if camp.sweep else {}
    failed = [{"run": r["run_name"], "status": r["status"], "error": r["error"]}
              for r in recs if r["status"] != "ok"]
    summary = {"campaign": camp.name, "file": str(camp.path), "description": camp.description,
               "tasks": len(camp.tasks), "skipped_complete": skipped,
               "ok": sum(1 for r in recs if r["status"] == "ok"),
               "reference_check_failed": sum(1 for r in rows if r["status"] == "ok"
                                             and not results.ok(r)),
               "failed": failed, "wall_s": wall_s, "compare": cmp, "sweep": sw}
    recon = [r["metrics.reconverged"] for r in rows if "metrics.reconverged" in r]
    if recon:
        summary["reconverged"] = {"runs": len(recon), "reconverged": int(sum(recon))}
    (out / "campaign.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    return summary


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m hil.campaign",
                                 description=__doc__.split("\n")[0] if __doc__ else None)
    ap.add_argument("--campaign", required=True, help="a file of hil/campaigns (name) or a path")
    ap.add_argument("--out", type=Path, default=None, help="default runs/campaign-NAME")
    ap.add_argument("--scheduler", default=None, metavar="tcp://HOST:8786",
                    help="an existing Dask scheduler (default: a local cluster)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                    help="local cluster workers (default: the cores)")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    try:
        camp = load(args.campaign)
    except CampaignError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if args.workers < 1:
        print("error: --workers must be >= 1", file=sys.stderr)
        return 2
    out = args.out or Path("runs") / f"campaign-{camp.name}"
    out.mkdir(parents=True, exist_ok=True)
    todo, done = pending(camp, out)
    print(f"campaign {camp.name}: {len(camp.tasks)} tasks, {len(done)} already complete, "
          f"{len(todo)} to run", file=sys.stderr)
    t0 = time.monotonic()
    recs = list(done)
    if todo:
        prog = None if args.no_progress else Progress("tasks", len(todo), unit="tasks")
        recs += run_on_dask(todo, out, camp.timeout_s, args.scheduler, args.workers, prog)
    s = finish(camp, out, recs, len(done), time.monotonic() - t0)
    print(f"campaign {camp.name}: {s['ok']} of {s['tasks']} runs completed "
          f"({s['skipped_complete']} from before), {s['reference_check_failed']} failed the "
          f"reference check, {len(s['failed'])} did not complete; {out / 'campaign.parquet'}")
    for f in s["failed"]:
        first = f["error"].splitlines()[0] if f["error"] else ""
        print(f"  {f['run']}: {f['status']}: {first}")
    return 0 if not s["failed"] and not s["reference_check_failed"] else 1


if __name__ == "__main__":
    sys.exit(main())
