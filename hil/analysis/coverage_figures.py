"""Thesis-style figures of an Algorithm 1 run (cf. Figs. 4-4 to 4-7 and 5-1, 5-2)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import numpy.typing as npt

from hil.analysis.coverage_loop import SwarmRun, SwarmSetup
from hil.analysis.coverage_metrics import CoverageMetrics
from hil.reference import coverage as ref
from hil.sensors.sensor_light import TrueField

FArray = npt.NDArray[np.float64]


def _peaks(setup: SwarmSetup) -> FArray:
    """Centres of the basis functions that carry the true phi (a > 10 a_min)."""
    big = setup.a_true > 10.0 * setup.params.a_min
    return setup.params.mu[big]


def trajectories(setup: SwarmSetup, run: SwarmRun, path: Path, title: str,
                 field: TrueField | None = None) -> Path:
    """Robot paths over the final Voronoi cells and the true phi (Fig. 5-1);
    ``field``: the true phi when it is not ``setup.a_true`` (a light field,
    Fig. 5-3: the lights are marked)."""
    p = setup.params
    env = np.vstack([p.env, p.env[:1]])
    x0, y0 = p.env.min(axis=0)
    x1, y1 = p.env.max(axis=0)
    gx, gy = np.meshgrid(np.linspace(x0, x1, 120), np.linspace(y0, y1, 120))
    grid = np.column_stack([gx.ravel(), gy.ravel()])
    phi = field.phi(grid) if field is not None else ref.phi_hat(p, setup.a_true, grid)
    fig, ax = plt.subplots(figsize=(6.2, 6.0))
    ax.contourf(gx, gy, phi.reshape(gx.shape), levels=14, cmap="Greys", alpha=0.45)
    ax.plot(env[:, 0], env[:, 1], "k-", lw=1.5)
    for cell in run.cells[-1] if run.cells else []:
        if cell.shape[0] >= 3:
            c = np.vstack([cell, cell[:1]])
            ax.plot(c[:, 0], c[:, 1], "-", color="tab:blue", lw=0.8)
    for i in range(run.positions.shape[1]):
        tr = run.positions[:, i]
        ax.plot(tr[:, 0], tr[:, 1], "-", color="tab:orange", lw=0.7, alpha=0.8)
        ax.plot(tr[0, 0], tr[0, 1], "o", ms=3, mfc="none", mec="tab:orange")
        ax.plot(tr[-1, 0], tr[-1, 1], "o", ms=5, color="tab:red")
    if field is not None and field.lights:
        lx = np.array([[lt.x, lt.y] for lt in field.lights])
        ax.plot(lx[:, 0], lx[:, 1], "r*", ms=12, label="light sources")
    else:
        pk = _peaks(setup)
        ax.plot(pk[:, 0], pk[:, 1], "rx", ms=10, mew=2, label="Gaussian centres of phi")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _series(ax: plt.Axes, t: FArray, ys: list[tuple[FArray, str]], ylabel: str) -> None:
    for y, label in ys:
        # the reference dashed over the firmware: where they agree both show
        style = "--" if "reference" in label else "-"
        ax.plot(t, y, style, label=label)
    ax.set_xlabel("step")
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)


def metric_figures(
    metrics: dict[str, CoverageMetrics], outdir: Path, prefix: str = ""
) -> list[Path]:
    """Distance to centroids (Fig. 5-2a), parameter error (5-2b) and
    disagreement (5-2c), one curve per run label (e.g. firmware, reference)."""
    paths = []
    spec = [
        ("centroid_distance.png", "mean distance to centroid (m)",
         lambda m: [(m.true_centroid_dist, "true centroid"),
                    (m.est_centroid_dist, "estimated centroid")]),
        ("parameter_error.png", "mean |a_hat - a|", lambda m: [(m.param_error, "")]),
        ("disagreement.png", "sum_i a_i^T sum_j (a_i - a_j)", lambda m: [(m.disagreement, "")]),
    ]
    for name, ylabel, pick in spec:
        fig, ax = plt.subplots(figsize=(6.4, 3.6))
        curves: list[tuple[FArray, str]] = []
        t: FArray = np.zeros(0)
        for label, m in metrics.items():
            t = m.t.astype(np.float64)
            for y, what in pick(m):
                curves.append((y, f"{what} ({label})".replace(" ()", "").strip()))
        _series(ax, t, curves, ylabel)
        fig.tight_layout()
        path = outdir / f"{prefix}{name}"
        fig.savefig(path, dpi=120)
        plt.close(fig)
        paths.append(path)
    return paths


def cost_figure(t_s: FArray, cost: FArray, events: Sequence[dict[str, Any]], path: Path,
                title: str) -> Path:
    """The coverage cost H over time with node kills, crashes and revivals
    marked (cf. Figs. 6-6, 6-7)."""
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    ax.plot(t_s, cost, "-", color="tab:blue", label="H (true positions, true phi)")
    marks = {"kill": ("tab:red", "kill"), "crash": ("tab:purple", "crash"),
             "revive": ("tab:green", "revive")}
    seen: set[str] = set()
    for ev in events:
        kind = str(ev.get("event", "")).removeprefix("request_")
        if kind not in marks or ev.get("ignored"):
            continue
        color, label = marks[kind]
        ax.axvline(float(ev["t_s"]), color=color, ls="--", lw=1.0,
                   label=None if label in seen else f"robot {label}")
        ax.annotate(str(ev.get("robot", "")), (float(ev["t_s"]), float(np.nanmax(cost))),
                    fontsize=7, color=color)
        seen.add(label)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("coverage cost H")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
