"""A campaign's results: one row per task (its coordinates and every number
of its summary.json's metrics and reference check) in campaign.parquet and
campaign.csv, and the aggregates: a time series' mean +- sigma over seeds
(cf. Fig. 6-7), two scenarios paired over the same seeds (mean difference
and its 95 % confidence interval), and metrics per variant (a fault sweep:
where the runs start to fail)."""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import numpy.typing as npt
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
from scipy import stats

from hil.campaigns.campaign_file import Campaign

FArray = npt.NDArray[np.float64]
COORDS = ("scenario", "seed", "variant", "inject", "faults", "overrides", "mode", "target",
          "steps", "status", "error", "wall_s", "run_name")


def _flatten(prefix: str, v: Any, out: dict[str, Any]) -> None:
    if isinstance(v, Mapping):
        for k, x in v.items():
            _flatten(f"{prefix}.{k}" if prefix else str(k), x, out)
    elif isinstance(v, list | tuple):
        for k, x in enumerate(v):
            _flatten(f"{prefix}.{k}", x, out)
    elif isinstance(v, bool) or (isinstance(v, int | float) and not isinstance(v, bool)):
        out[prefix] = float(v)


def row(rec: Mapping[str, Any]) -> dict[str, Any]:
    """A task record as a flat row: coordinates, then metrics.* and
    reference_check.* numbers (booleans as 0/1), then the record's own
    sim_time_s."""
    out: dict[str, Any] = {
        "scenario": rec["scenario"], "seed": int(rec["seed"]), "variant": rec["variant"],
        "inject": " ".join(rec.get("inject", [])), "faults": " ".join(rec.get("faults", [])),
        "overrides": json.dumps(rec.get("overrides", {}), sort_keys=True),
        "mode": rec["mode"], "target": rec["target"],
        "steps": float(rec["steps"]) if rec.get("steps") is not None else math.nan,
        "status": rec["status"], "error": rec.get("error", ""),
        "wall_s": float(rec.get("wall_s", math.nan)), "run_name": rec["run_name"],
    }
    s = rec.get("summary") or {}
    nums: dict[str, Any] = {}
    _flatten("metrics", s.get("metrics", {}), nums)
    rc = s.get("reference_check", {})
    if isinstance(rc, Mapping) and "passed" in rc:
        nums["reference_check.passed"] = float(bool(rc["passed"]))
    if "sim_time_s" in s:
        nums["sim_time_s"] = float(s["sim_time_s"])
    stages = s.get("metrics", {}).get("stages") if isinstance(s.get("metrics"), Mapping) else None
    if isinstance(stages, list) and len(stages) > 1:
        nums["metrics.reconverged"] = float(reconverged(stages))
    out.update(nums)
    return out


def reconverged(stages: Sequence[Mapping[str, Any]]) -> bool:
    """Whether the cost came back down after every removal (Sec. 6.4): each
    stage after a removal ends below the cost just after that removal."""
    for prev, nxt in itertools.pairwise(stages):
        after = prev.get("h_after_removal")
        if after is None or not nxt.get("h_end", math.inf) < after:
            return False
    return True


def table(rows: Sequence[Mapping[str, Any]]) -> pa.Table:
    """Rows as one table: every column of any row, missing values null;
    coordinates first, the metric columns sorted."""
    keys = sorted({k for r in rows for k in r} - set(COORDS))
    cols: dict[str, list[Any]] = {k: [r.get(k) for r in rows] for k in (*COORDS, *keys)}
    arrays = {}
    for k, v in cols.items():
        if k in ("seed",):
            arrays[k] = pa.array(v, type=pa.int64())
        elif k in COORDS and k not in ("steps", "wall_s"):
            arrays[k] = pa.array(["" if x is None else str(x) for x in v], type=pa.string())
        else:
            arrays[k] = pa.array([math.nan if x is None else float(x) for x in v],
                                 type=pa.float64())
    return pa.table(arrays)


def write_tables(out: Path, rows: Sequence[Mapping[str, Any]]) -> pa.Table:
    t = table(rows)
    pq.write_table(t, out / "campaign.parquet")
    pacsv.write_csv(t, out / "campaign.csv")
    return t


def ok(r: Mapping[str, Any]) -> bool:
    """A task that ran to the end and passed its reference check."""
    return r.get("status") == "ok" and r.get("reference_check.passed", 1.0) == 1.0


# ---------------------------------------------------------------- aggregates
def _series_of(run_dir: Path, column: str) -> tuple[str, FArray, FArray] | None:
    f = run_dir / "timeseries.csv"
    if not f.is_file():
        return None
    d = np.genfromtxt(f, delimiter=",", names=True)
    names = d.dtype.names or ()
    if column not in names:
        return None
    x = "t_s" if "t_s" in names else "step"
    return x, np.atleast_1d(np.asarray(d[x], dtype=np.float64)), \
        np.atleast_1d(np.asarray(d[column], dtype=np.float64))


def series_figures(camp: Campaign, out: Path, rows: Sequence[Mapping[str, Any]]) -> list[Path]:
    """For each ``series.columns`` entry: mean +- sigma over the seeds of each
    (scenario, variant) against time, on the first run's time grid."""
    paths = []
    groups: dict[tuple[str, str], list[str]] = {}
    for r in rows:
        if r["status"] == "ok":
            groups.setdefault((r["scenario"], r["variant"]), []).append(r["run_name"])
    stats_out: dict[str, Any] = {}
    for col in camp.series:
        fig, ax = plt.subplots(figsize=(7, 4))
        xname = "step"
        for (scen_name, var), names in sorted(groups.items()):
            got = [s for n in names if (s := _series_of(out / "runs" / n, col)) is not None]
            if not got:
                continue
            xname, x0 = got[0][0], got[0][1]
            ys = np.array([np.interp(x0, x, y) for _, x, y in got])
            mean, sd = ys.mean(axis=0), ys.std(axis=0, ddof=1) if len(ys) > 1 else 0 * ys[0]
            label = scen_name if var == "plain" else f"{scen_name} / {var}"
            ax.plot(x0, mean, label=f"{label} (n = {len(ys)})")
            ax.fill_between(x0, mean - sd, mean + sd, alpha=0.25)
            stats_out.setdefault(col, {})[label] = {
                "n": len(ys), "final_mean": float(mean[-1]), "final_sd": float(sd[-1])}
        marks = sorted({float(r[k]) for r in rows for k in r
                        if k.startswith("metrics.stages.") and k.endswith(".removed_at_s")
                        and r[k] is not None and math.isfinite(float(r[k]))})
        for t_rm in marks:  # robot removals (Fig. 6-7)
            ax.axvline(t_rm, color="k", ls=":", lw=1)
        ax.set_xlabel("time (s)" if xname == "t_s" else "step")
        ax.set_ylabel(col)
        ax.set_title(f"{camp.name}: {col}, mean +- sigma over seeds")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        p = out / f"series_{col}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    if stats_out:
        (out / "series.json").write_text(json.dumps(stats_out, indent=2) + "\n")
    return paths


def paired(a: Iterable[float], b: Iterable[float]) -> dict[str, float]:
    """Mean of the paired differences a - b, its standard deviation and the
    95 % confidence interval of the mean (Student t, n - 1 degrees)."""
    d = np.asarray(list(a), dtype=np.float64) - np.asarray(list(b), dtype=np.float64)
    n = d.size
    if n == 0:
        return {"n": 0}
    mean = float(d.mean())
    sd = float(d.std(ddof=1)) if n > 1 else math.nan
    half = float(stats.t.ppf(0.975, n - 1) * sd / math.sqrt(n)) if n > 1 else math.nan
    return {"n": n, "mean_diff": mean, "sd_diff": sd, "ci95_low": mean - half,
            "ci95_high": mean + half}


def compare(camp: Campaign, out: Path, rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """``compare.a`` against ``compare.b`` on the seeds both completed, per
    variant and metric; compare.json and one figure per metric."""
    if camp.compare is None:
        return {}
    c = camp.compare
    res: dict[str, Any] = {"a": c.a, "b": c.b, "variants": {}}
    by = {(r["scenario"], r["variant"], r["seed"]): r for r in rows if ok(r)}
    for v in camp.variants:
        seeds = sorted(s for s in camp.seeds if (c.a, v.name, s) in by and (c.b, v.name, s) in by)
        per: dict[str, Any] = {}
        for m in c.metrics:
            pairs: list[tuple[float, float]] = []
            for s in seeds:
                x, y = by[(c.a, v.name, s)].get(m), by[(c.b, v.name, s)].get(m)
                if x is not None and y is not None and math.isfinite(x) and math.isfinite(y):
                    pairs.append((float(x), float(y)))
            per[m] = {**paired([x for x, _ in pairs], [y for _, y in pairs]),
                      "a_mean": float(np.mean([x for x, _ in pairs])) if pairs else math.nan,
                      "b_mean": float(np.mean([y for _, y in pairs])) if pairs else math.nan,
                      "a_below_b": sum(1 for x, y in pairs if x < y)}
            fig, ax = plt.subplots(figsize=(6, 4))
            if pairs:
                xs = np.arange(len(pairs))
                ax.plot(xs, [x for x, _ in pairs], "o-", label=c.a)
                ax.plot(xs, [y for _, y in pairs], "s-", label=c.b)
                ax.set_xticks(xs, [str(s) for s in seeds][:len(pairs)], fontsize=7)
            ax.set_xlabel("seed")
            ax.set_ylabel(m)
            ax.set_yscale("log" if pairs and min(min(p) for p in pairs) > 0 else "linear")
            ax.set_title(f"{c.a} vs {c.b} ({v.name}): mean diff {per[m].get('mean_diff', 0):.3g}")
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=8)
            fig.tight_layout()
            fig.savefig(out / f"compare_{v.name}_{m.replace('.', '_')}.png", dpi=110)
            plt.close(fig)
        res["variants"][v.name] = {"seeds": seeds, "metrics": per}
    (out / "compare.json").write_text(json.dumps(res, indent=2) + "\n")
    return res


def sweep(camp: Campaign, out: Path, rows: Sequence[Mapping[str, Any]],
          metrics: Sequence[str]) -> dict[str, Any]:
    """Per scenario and variant (in the file's order): how many runs passed,
    and the mean +- sigma of ``metrics`` over those that did; the first
    variant where a run fails is where the set-up breaks.  sweep.json and
    sweep.png."""
    res: dict[str, Any] = {}
    for sc in camp.scenarios:
        per = []
        for v in camp.variants:
            rs = [r for r in rows if r["scenario"] == sc and r["variant"] == v.name]
            good = [r for r in rs if ok(r)]
            entry: dict[str, Any] = {"variant": v.name, "inject": list(v.inject),
                                     "runs": len(rs), "passed": len(good)}
            for m in metrics:
                vals = [float(r[m]) for r in good if r.get(m) is not None
                        and math.isfinite(float(r[m]))]
                entry[m] = {"mean": float(np.mean(vals)) if vals else math.nan,
                            "sd": float(np.std(vals, ddof=1)) if len(vals) > 1 else math.nan}
            per.append(entry)
        breaks = next((e["variant"] for e in per if e["passed"] < e["runs"]), None)
        res[sc] = {"variants": per, "first_failing_variant": breaks}
    (out / "sweep.json").write_text(json.dumps(res, indent=2) + "\n")
    if metrics:
        fig, axes = plt.subplots(1, len(metrics), figsize=(5 * len(metrics), 4), squeeze=False)
        for ax, m in zip(axes[0], metrics, strict=True):
            for sc, r in res.items():
                xs = np.arange(len(r["variants"]))
                mean = [e[m]["mean"] for e in r["variants"]]
                sd = [e[m]["sd"] for e in r["variants"]]
                ax.errorbar(xs, mean, yerr=np.nan_to_num(sd), fmt="o-", capsize=3, label=sc)
                ax.set_xticks(xs, [e["variant"] for e in r["variants"]], rotation=45,
                              fontsize=7, ha="right")
            ax.set_ylabel(m, fontsize=8)
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7)
        fig.suptitle(f"{camp.name}: per variant, mean +- sigma over passing seeds")
        fig.tight_layout()
        fig.savefig(out / "sweep.png", dpi=110)
        plt.close(fig)
    return res
