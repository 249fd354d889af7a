"""The Sec. 4.8 figures of continuous-time runs on a logarithmic time axis, as
the thesis draws them: Fig. 4-5 (estimated and true position error), Fig. 4-6
(integrated sensory function error (4.21), disagreement) and Fig. 4-7 (the
Lyapunov function V (4.16), mean |a~_i|).  One curve per run: the consensus
and basic runs side by side when both are given (``make ch4``)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import numpy.typing as npt

from hil.analysis.ch4_metrics import Ch4Series

FArray = npt.NDArray[np.float64]


def _panel(ax: plt.Axes, runs: Mapping[str, tuple[FArray, FArray]], title: str, ylabel: str,
           log_y: bool) -> None:
    for label, (t, y) in runs.items():
        keep = t > 0  # log time axis: state 0 is off it
        ax.plot(t[keep], y[keep], label=label, lw=1.2)
    ax.set_xscale("log")
    if log_y:
        ax.set_yscale("log")
    ax.set_title(title, fontsize=10)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(ylabel)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)


def figures(runs: Mapping[str, Ch4Series], out: Path) -> list[Path]:
    """fig4-5.png, fig4-6.png, fig4-7.png in ``out``; ``runs``: label -> series."""
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    specs = [
        ("fig4-5.png", [
            ("(a) estimated position error", "mean |C_hat_i - p_i| (m)",
             {k: (s.t_s[:-1], s.est_error) for k, s in runs.items()}, True),
            ("(b) true position error", "mean |C_i - p_i| (m)",
             {k: (s.true_t_s, s.true_error) for k, s in runs.items()}, True)]),
        ("fig4-6.png", [
            ("(a) integrated phi error (4.21)", "mean int omega (K^T a~_i)^2 dtau",
             {k: (s.t_s, s.phi_error) for k, s in runs.items()}, False),
            ("(b) disagreement", "sum_i a_i^T sum_j (a_i - a_j)",
             {k: (s.t_s, s.disagreement) for k, s in runs.items()}, False)]),
        ("fig4-7.png", [
            ("(a) Lyapunov function V (4.16)", "V", {k: (s.t_s, s.lyapunov)
                                                     for k, s in runs.items()}, True),
            ("(b) mean parameter error", "mean |a~_i|",
             {k: (s.t_s, np.maximum(s.param_error, 1e-12)) for k, s in runs.items()}, True)]),
    ]
    for name, panels in specs:
        fig, axes = plt.subplots(1, 2, figsize=(11, 4))
        for ax, (title, ylabel, data, log_y) in zip(axes, panels, strict=True):
            _panel(ax, data, title, ylabel, log_y)
        fig.tight_layout()
        path = out / name
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def read_series(path: Path) -> Ch4Series:
    """A run's ch4.csv (hil/analysis/ch4_metrics.series_columns) back as series."""
    d = np.genfromtxt(path, delimiter=",", names=True)
    t = np.asarray(d["t_s"], dtype=np.float64)
    true = np.asarray(d["true_error_m"], dtype=np.float64)
    have = np.isfinite(true)
    return Ch4Series(t_s=t, param_error=np.asarray(d["param_error"]),
                     phi_error=np.asarray(d["phi_error"]),
                     disagreement=np.asarray(d["disagreement"]),
                     lyapunov=np.asarray(d["lyapunov"]), cost=np.asarray(d["cost"]),
                     est_error=np.asarray(d["est_error_m"])[:-1], true_t_s=t[have],
                     true_error=true[have])


def main(argv: list[str] | None = None) -> int:
    import argparse
    import sys

    ap = argparse.ArgumentParser(prog="python -m hil.analysis.ch4_figures",
                                 description="Figs. 4-5 to 4-7 of several Sec. 4.8 runs "
                                 "(make demo run directories) on common axes")
    ap.add_argument("runs", nargs="+", type=Path, help="run directories holding ch4.csv")
    ap.add_argument("--out", type=Path, required=True, help="where the figures go")
    args = ap.parse_args(argv)
    series = {}
    for d in args.runs:
        f = d / "ch4.csv"
        if not f.is_file():
            print(f"error: {f}: no such file (run make demo SCENARIO=... --out {d} first)",
                  file=sys.stderr)
            return 2
        series[d.name] = read_series(f)
    for p in figures(series, args.out):
        print(p)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
