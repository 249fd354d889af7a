"""``make demo``: the fixed-point Algorithm 1 core in closed loop beside the
float64 reference, on a thesis set-up (default ``swarmbot-sim16``, Sec. 5.3.1).

Two runs share the scenario and seed: the firmware swarm (every step also
shadow-checked by the reference on exactly the firmware's inputs) and an
independent reference swarm.  The run directory gets summary.json (the
run-record contract), time series as CSV and NPZ, and thesis-style figures.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from hil.analysis import ch4_figures, ch4_metrics
from hil.analysis.coverage_figures import metric_figures, trajectories
from hil.analysis.coverage_loop import SwarmRun, SwarmSetup, run_firmware, run_reference
from hil.analysis.coverage_metrics import CoverageMetrics, compute, peak_grouping, summary_block
from hil.analysis.run_record import write_csv, write_summary
from hil.lockstep.progress import Progress
from hil.problem.coverage_params import Mode
from hil.scenarios import scenario as scen
from hil.sensors.sensor_light import TrueField

TRAJECTORY_TOL_M = 5e-3  # firmware vs reference closed-loop trajectories
# When the whole-run trajectories part by more than TRAJECTORY_TOL_M, the
# reference swarm is run again, restarted from the firmware's positions and
# learning states every RESYNC_STEPS steps, and the check is passed if every
# such stretch stays within the tolerance.  A loop whose trajectories two
# correct implementations cannot follow for the whole run (the Sec. 4.8
# controller on its 7 x 7 cell grids: membership jumps give it no isolated
# equilibrium, and Q16.16 rounding is enough to send the swarm down another
# path; measured for ch4-consensus seed 2: 0.9 mm at 5 s, 7.5 mm at 8 s,
# 64 mm at 25 s) is still checked over RESYNC_STEPS steps of its own loop,
# where a wrong step, integration rule or motion would show (tests).
RESYNC_STEPS = 50


def _setup(sc: scen.CoverageScenario, seed: int, steps: int) -> SwarmSetup:
    if sc.a_true is None:
        raise SystemExit(f"{sc.path}: the demo needs a known true phi (sensory.a)")
    return SwarmSetup(
        params=sc.params.quantised(),
        a_true=sc.a_true,
        start=sc.start_positions(seed),
        steps=steps,
        k_p=sc.k_p,
        max_step=sc.max_step,
        sensing_range=sc.sensing_range,
        motion=sc.motion,
        dt=sc.dt,
    )


def max_deviation(a: SwarmRun, b: SwarmRun) -> float:
    """The largest distance between the two runs' positions of one robot."""
    return float(np.hypot(*(a.positions - b.positions).transpose(2, 0, 1)).max())


def build_summary(sc: scen.CoverageScenario, setup: SwarmSetup, seed: int, fw: SwarmRun,
                  rf: SwarmRun | None, m_fw: CoverageMetrics, m_rf: CoverageMetrics | None,
                  wall_s: float, rw: SwarmRun | None = None) -> dict[str, Any]:
    """``rw``: the reference restarted from the firmware every RESYNC_STEPS
    steps (run when the whole-run trajectories part by more than the
    tolerance)."""
    p = setup.params
    T = setup.steps
    dev = None if rf is None else max_deviation(fw, rf)
    dev_w = None if rw is None else max_deviation(fw, rw)
    shadow = fw.shadow.as_dict() if fw.shadow is not None else {"passed": True}
    traj_ok = dev is None or dev <= TRAJECTORY_TOL_M or (
        dev_w is not None and dev_w <= TRAJECTORY_TOL_M)
    field = TrueField(sc.params, a=sc.a_true, lights=sc.lights)
    return {
        "scenario": sc.name,
        "algorithm": "coverage",
        "thesis_section": sc.thesis_section,
        "seed": seed,
        "steps": T,
        "sim_time_s": T * sc.dt,
        "environment": {"polygons": [p.env.tolist()]},
        "sensory": {"centers": p.mu.tolist(), "sigma": p.sigma.tolist(),
                    "a": setup.a_true.tolist()},
        "basis": {"centers": p.mu.tolist(), "sigma": p.sigma.tolist()},
        "controller": {"gamma": p.gamma, "zeta": p.zeta, "a_min": p.a_min, "pitch": p.pitch,
                       "weighting": p.weighting.name.lower(),
                       "integration": p.integration.name.lower(),
                       "forget_shift": p.forget_shift, "law": p.law.name.lower(),
                       "data_weight": p.data_weight.name.lower(), "mode": p.mode.name.lower(),
                       **({"k_gain": p.k_gain, "cell_grid": p.cell_grid, "dt": p.dt}
                          if p.mode == Mode.CONTINUOUS else {})},
        "robots": [
            {"id": i, "alive": True, "final_pose": fw.positions[-1, i].tolist(),
             "final_a_hat": fw.a_hat[-1, i].tolist(),
             "saturations": int(fw.saturations[i])}
            for i in range(setup.n)
        ],
        "metrics": {
            "firmware": {**summary_block(m_fw), **peak_grouping(field, fw.positions[-1])},
            **({"reference": {**summary_block(m_rf), **peak_grouping(field, rf.positions[-1])}}
               if m_rf is not None and rf is not None else {}),
            "saturations_total": int(fw.saturations.sum()),
            "wall_time_s": wall_s,
        },
        "reference_check": {
            "shadow": shadow,
            "trajectory_max_dev_m": dev,
            "trajectory_tol_m": TRAJECTORY_TOL_M,
            "trajectory_resync_steps": RESYNC_STEPS,
            "trajectory_resync_max_dev_m": dev_w,
            "passed": bool(shadow["passed"]) and traj_ok,
        },
        "links": {"mode": "in-process (no links; `make hil` runs the nodes over serial and CAN)"},
    }


def write_series(out: Path, setup: SwarmSetup, fw: SwarmRun, rf: SwarmRun | None,
                 m_fw: CoverageMetrics, m_rf: CoverageMetrics | None) -> None:
    cols: dict[str, np.ndarray] = {
        "step": m_fw.t,
        "fw_true_centroid_dist_m": m_fw.true_centroid_dist,
        "fw_est_centroid_dist_m": m_fw.est_centroid_dist,
        "fw_param_error": m_fw.param_error,
        "fw_param_error_rel": m_fw.param_error_rel,
        "fw_disagreement": m_fw.disagreement,
    }
    if m_rf is not None:
        cols.update({
            "ref_true_centroid_dist_m": m_rf.true_centroid_dist,
            "ref_est_centroid_dist_m": m_rf.est_centroid_dist,
            "ref_param_error": m_rf.param_error,
            "ref_param_error_rel": m_rf.param_error_rel,
            "ref_disagreement": m_rf.disagreement,
        })
    write_csv(out / "timeseries.csv", cols)
    arrays: dict[str, np.ndarray] = {
        "fw_positions": fw.positions, "fw_waypoints": fw.waypoints, "fw_a_hat": fw.a_hat,
        "fw_mass": fw.mass, "a_true": setup.a_true,
    }
    if rf is not None:
        arrays.update({"ref_positions": rf.positions, "ref_waypoints": rf.waypoints,
                       "ref_a_hat": rf.a_hat})
    np.savez_compressed(out / "timeseries.npz", **arrays)  # type: ignore[arg-type]


def print_summary(s: dict[str, Any], out: Path) -> None:
    fw = s["metrics"]["firmware"]
    rc = s["reference_check"]
    sh = rc["shadow"]
    where = f" (thesis {s['thesis_section']})" if s["thesis_section"] else ""
    print(f"scenario {s['scenario']}{where}, seed {s['seed']}, "
          f"{s['steps']} steps, {len(s['robots'])} robots")
    print(f"  distance to true centroid   {fw['true_centroid_dist_initial_m']:.4f} -> "
          f"{fw['true_centroid_dist_final_m']:.4f} m")
    print(f"  distance to est. centroid   {fw['est_centroid_dist_initial_m']:.4f} -> "
          f"{fw['est_centroid_dist_final_m']:.4f} m")
    print(f"  near the peaks              {fw['peak_fraction']:.2f} of the robots within 0.6 m "
          f"(uniform spread: {fw['peak_fraction_uniform']:.2f})")
    print(f"  parameter error             {fw['param_error_initial']:.2f} -> "
          f"{fw['param_error_final']:.2f} (relative {fw['param_error_rel_initial']:.4f} -> "
          f"{fw['param_error_rel_final']:.4f})")
    print(f"  disagreement                {fw['disagreement_initial']:.1f} -> max "
          f"{fw['disagreement_max']:.1f} (step {fw['disagreement_max_step']}) -> "
          f"{fw['disagreement_final']:.1f}")
    if "ch4" in fw:
        c = fw["ch4"]
        print(f"  Sec. 4.8 over {c['duration_s']:.1f} s        mean |a~| "
              f"{c['param_error_initial']:.4g} -> {c['param_error_final']:.3g} "
              f"(/{c['param_error_fall']:.3g}); true position error "
              f"{c['true_error_initial_m'] * 1e3:.2f} -> {c['true_error_final_m'] * 1e3:.3f} mm "
              f"(last {c['tail_s']:g} s mean {c['true_error_tail_mean_m'] * 1e3:.3f} mm, "
              f"/{c['true_error_tail_fall']:.3g})")
        inc = ("never increased" if c["lyapunov_increases"] == 0 else
               f"{c['lyapunov_increases']} increases, largest {c['lyapunov_max_increase']:.3g} "
               f"({c['lyapunov_max_increase_rel']:.2e} of V(0)), first at "
               f"{c['lyapunov_first_increase_s']:.2f} s with mean |a~| "
               f"{c['param_error_at_first_increase']:.3g}")
        print(f"  Lyapunov V                  {c['lyapunov_initial']:.6g} -> "
              f"{c['lyapunov_final']:.6g}: {inc}")
    print(f"  saturation events           {s['metrics']['saturations_total']}")
    if sh.get("steps_compared"):
        print(f"  shadow check                {sh['steps_compared']} steps, max centroid dev "
              f"{sh['max_centroid_dev_m'] * 1e3:.4f} mm, max a_hat rel "
              f"{sh['max_a_hat_rel']:.2e}, max area rel {sh['max_area_rel']:.2e}")
    if rc["trajectory_max_dev_m"] is not None:
        print(f"  closed loop vs reference    max trajectory deviation "
              f"{rc['trajectory_max_dev_m'] * 1e3:.3f} mm (limit {TRAJECTORY_TOL_M * 1e3:.0f} mm)")
    if rc.get("trajectory_resync_max_dev_m") is not None:
        print(f"  ... restarted every {rc['trajectory_resync_steps']} steps "
              f"from the firmware: {rc['trajectory_resync_max_dev_m'] * 1e3:.3f} mm")
    print(f"  reference check             {'PASSED' if rc['passed'] else 'FAILED'}")
    print(f"  run directory               {out}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m hil.demo", description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", default="swarmbot-sim16",
                    help="scenario name in hil/scenarios or a path (default swarmbot-sim16)")
    ap.add_argument("--out", type=Path, default=None, help="run directory (default runs/NAME)")
    ap.add_argument("--seed", type=int, default=None, help="start-position seed")
    ap.add_argument("--steps", type=int, default=None, help="steps (default: the scenario's)")
    ap.add_argument("--no-reference", action="store_true",
                    help="skip the independent reference swarm (the shadow check still runs)")
    ap.add_argument("--metric-stride", type=int, default=5,
                    help="compute true-centroid metrics every N steps (default 5)")
    args = ap.parse_args(argv)
    try:
        sc = scen.load_coverage(args.scenario)
    except scen.ScenarioError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    seed = sc.seed if args.seed is None else args.seed
    steps = sc.steps if args.steps is None else args.steps
    if steps < 1:
        print("error: --steps must be >= 1", file=sys.stderr)
        return 2
    if args.metric_stride < 1:
        print(f"error: --metric-stride: expected >= 1, got {args.metric_stride}", file=sys.stderr)
        return 2
    out = args.out or Path("runs") / sc.name
    out.mkdir(parents=True, exist_ok=True)
    setup = _setup(sc, seed, steps)
    t0 = time.monotonic()
    fw = run_firmware(setup, Progress("firmware", steps), shadow=True,
                      snapshot_every=RESYNC_STEPS)
    rf = None if args.no_reference else run_reference(setup, Progress("reference", steps))
    rw = None
    if rf is not None and max_deviation(fw, rf) > TRAJECTORY_TOL_M:
        rw = run_reference(setup, Progress(f"reference, restarted every {RESYNC_STEPS} steps",
                                           steps), restart=fw)
    stride = args.metric_stride
    m_fw = compute(setup, fw, stride)
    m_rf = compute(setup, rf, stride) if rf is not None else None
    wall = time.monotonic() - t0
    summary = build_summary(sc, setup, seed, fw, rf, m_fw, m_rf, wall, rw)
    write_summary(out, summary)
    write_series(out, setup, fw, rf, m_fw, m_rf)
    trajectories(setup, fw, out / "trajectories.png",
                 f"{sc.name}: firmware, {steps} steps, seed {seed}")
    metric_figures({"firmware": m_fw, **({"reference": m_rf} if m_rf is not None else {})}, out)
    if setup.params.mode == Mode.CONTINUOUS:
        ch4_outputs(summary, setup, fw, rf, out, stride)
        write_summary(out, summary)
    print_summary(summary, out)
    return 0 if summary["reference_check"]["passed"] else 1


def ch4_outputs(summary: dict[str, Any], setup: SwarmSetup, fw: SwarmRun, rf: SwarmRun | None,
                out: Path, stride: int) -> None:
    """The Sec. 4.8 quantities of a continuous-time run: the summary's
    metrics.*.ch4 blocks, ch4.csv (firmware; ch4_reference.csv) and the
    figures of Figs. 4-5 to 4-7 (both swarms' curves)."""
    runs = {"firmware": fw, **({"reference": rf} if rf is not None else {})}
    series = {k: ch4_metrics.compute(setup, r, stride) for k, r in runs.items()}
    for k, s_k in series.items():
        summary["metrics"][k]["ch4"] = ch4_metrics.summary(s_k)
        name = "ch4.csv" if k == "firmware" else f"ch4_{k}.csv"
        write_csv(out / name, ch4_metrics.series_columns(s_k))
    ch4_figures.figures(series, out)


if __name__ == "__main__":
    sys.exit(main())
