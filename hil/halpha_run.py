"""Chapter 3's controllers run on the float64 reference (§3.5):
``python -m hil.halpha_run --scenario halpha10-minvar [--seed N] [--out DIR]``
(``make halpha SCENARIO=...``), or every ``halpha10-*`` scenario side by
side with ``--chapter`` (``make ch3``: Fig. 3-6's panels for all of them).

A run directory holds summary.json (the run-record contract with
``algorithm = "halpha"``: ``controller: {law, alpha, gain, pitch}``, the
initial and final cost, the largest rise of the cost over a step, the
nearest-neighbour distances and the spread of the final configuration),
timeseries.csv (the cost per step), positions.npz, and the figures. The
SwarmBot node does not run this family yet: nothing here is firmware, and
``reference_check.passed`` is null.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

from hil.analysis import halpha_figures
from hil.analysis.run_record import write_csv, write_summary
from hil.reference import halpha_flow
from hil.reference.halpha_flow import Flow
from hil.scenarios.scenario_halpha import HalphaScenario, load_halpha
from hil.scenarios.scenario_reader import SCENARIO_DIR, ScenarioError

CHAPTER = ("halpha10-voronoi", "halpha10-minvar", "halpha10-minvar-var02",
           "halpha10-potential", "halpha10-consensus")


def run(sc: HalphaScenario, seed: int | None = None, steps: int | None = None) -> Flow:
    """The scenario's flow from its seeded start."""
    return halpha_flow.run(sc.flow_setup(), sc.start_positions(seed), steps or sc.steps)


def metrics(flow: Flow) -> dict[str, Any]:
    final = flow.P[-1]
    nn = halpha_flow.nearest_neighbour_distances(final)
    rise = np.diff(flow.cost)
    return {
        "cost_initial": float(flow.cost[0]), "cost_final": float(flow.cost[-1]),
        "cost_max_rise": float(rise.max()) if rise.size else 0.0,
        "cost_max_rise_rel": float(rise.max() / abs(flow.cost[0])) if rise.size else 0.0,
        "nn_distance_mean": float(nn.mean()),
        "nn_distance_cv": float(nn.std() / nn.mean()) if nn.mean() > 0 else None,
        "spread_m": halpha_flow.spread(final),
        "last_step_m": float(np.sqrt(((flow.P[-1] - flow.P[-2]) ** 2).sum(axis=1)).max())
        if flow.P.shape[0] > 1 else 0.0,
    }


def write_run(sc: HalphaScenario, flow: Flow, seed: int, out: Path) -> dict[str, Any]:
    out.mkdir(parents=True, exist_ok=True)
    summary: dict[str, Any] = {
        "scenario": sc.name, "algorithm": "halpha", "seed": seed,
        "steps": flow.P.shape[0] - 1, "sim_time_s": None,
        "environment": {"polygons": [sc.env.tolist()]},
        "controller": {"law": sc.law, "alpha": sc.alpha, "gain": sc.gain, "pitch": sc.pitch},
        "sensory": None if sc.centres is None else {
            "centers": sc.centres, "sigma": sc.sigma, "weights": sc.weights},
        "robots": [{"id": i + 1, "alive": True, "start": flow.P[0, i],
                    "final_pose": flow.P[-1, i]} for i in range(flow.P.shape[1])],
        "metrics": metrics(flow),
        "reference_check": {"passed": None, "what": "no firmware in this run: the float64 "
                            "reference's own flow (hil/reference/halpha_flow.py)"},
        "links": {},
    }
    write_summary(out, summary)
    write_csv(out / "timeseries.csv", {"step": np.arange(flow.cost.size, dtype=np.float64),
                                       "cost": flow.cost})
    np.savez_compressed(out / "positions.npz", P=flow.P)
    halpha_figures.run_figure(sc, flow, out / "trajectories.png")
    return summary


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m hil.halpha_run", description=__doc__.split(
        "\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    what = ap.add_mutually_exclusive_group(required=True)
    what.add_argument("--scenario", help="a Chapter 3 scenario: " + ", ".join(CHAPTER))
    what.add_argument("--chapter", action="store_true", help="every scenario of CHAPTER")
    ap.add_argument("--seed", type=int, default=None, help="start positions (default: the file's)")
    ap.add_argument("--steps", type=int, default=None, help="steps (default: the file's)")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    if args.steps is not None and args.steps < 1:
        ap.error(f"--steps {args.steps}: expected >= 1")
    if args.seed is not None and args.seed < 0:
        ap.error(f"--seed {args.seed}: expected >= 0")
    names = CHAPTER if args.chapter else (args.scenario,)
    try:
        scenarios = [load_halpha(n) for n in names]
    except ScenarioError as e:
        print(f"error: {e}", file=sys.stderr)
        known = sorted(p.stem for p in SCENARIO_DIR.glob("halpha*.toml"))
        print(f"  Chapter 3 scenarios: {', '.join(known)}", file=sys.stderr)
        return 2
    base = args.out or Path("runs") / ("ch3" if args.chapter else f"halpha-{names[0]}")
    runs = []
    for sc in scenarios:
        seed = sc.seed if args.seed is None else args.seed
        flow = run(sc, seed, args.steps)
        out = base / sc.name if args.chapter else base
        m = write_run(sc, flow, seed, out)["metrics"]
        runs.append((sc, flow))
        print(f"{sc.name:24s} {halpha_figures.law_title(sc):16s} H {m['cost_initial']:.5g} -> "
              f"{m['cost_final']:.5g} (largest rise {m['cost_max_rise_rel']:.1e} of H0); "
              f"nearest neighbour {m['nn_distance_mean']:.3f} m (cv {m['nn_distance_cv'] or 0:.3f})"
              f"; spread {m['spread_m']:.3g} m -> {out}")
    if args.chapter:
        halpha_figures.chapter_figure(runs, base / "ch3.png")
        halpha_figures.cost_figure(runs, base / "cost.png")
        print(f"figures: {base / 'ch3.png'}, {base / 'cost.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
