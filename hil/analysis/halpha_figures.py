"""Thesis-style figures of a Chapter 3 run: trajectories and the final
configuration over the Voronoi tessellation (Fig. 3-6), and for an H_alpha
law the half-level contours of (f_i / g_alpha)^(alpha - 1), the mixing
function's approximation of each robot's Voronoi cell (Fig. 3-3)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import numpy.typing as npt
import shapely
from shapely.geometry import MultiPoint, Polygon

from hil.reference import halpha, halpha_flow
from hil.reference.halpha_flow import Flow
from hil.scenarios.scenario_halpha import HalphaScenario

FArray = npt.NDArray[np.float64]

_LAW_TITLE = {"voronoi": "Voronoi", "potential": "potential field"}


def law_title(sc: HalphaScenario) -> str:
    if sc.law == "halpha":
        return f"alpha = {sc.alpha:g}"
    return _LAW_TITLE[sc.law]


def _frame(ax: plt.Axes, sc: HalphaScenario) -> None:
    env = np.vstack([sc.env, sc.env[:1]])
    if sc.centres is not None and sc.sigma is not None:
        x0, y0 = sc.env.min(axis=0)
        x1, y1 = sc.env.max(axis=0)
        gx, gy = np.meshgrid(np.linspace(x0, x1, 100), np.linspace(y0, y1, 100))
        phi = halpha.gaussian_phi(sc.centres, sc.sigma, sc.weights)(
            np.column_stack([gx.ravel(), gy.ravel()]))
        ax.contourf(gx, gy, phi.reshape(gx.shape), levels=12, cmap="Greys", alpha=0.4)
    ax.plot(env[:, 0], env[:, 1], "k-", lw=1.2)
    ax.set_aspect("equal")


def _voronoi(ax: plt.Axes, sc: HalphaScenario, P: FArray) -> None:
    """The robots' Voronoi tessellation of Q (drawn for every law, as Fig.
    3-6 does, though only the Voronoi law uses it)."""
    env = Polygon(sc.env)
    if len({(round(x, 9), round(y, 9)) for x, y in P}) < 3:
        return  # consensus: no tessellation to draw
    cells = shapely.get_parts(shapely.voronoi_polygons(MultiPoint(P), extend_to=env.buffer(1.0)))
    for cell in cells:
        part = cell.intersection(env)
        if isinstance(part, Polygon) and not part.is_empty:
            x, y = part.exterior.xy
            ax.plot(x, y, "-", color="tab:blue", lw=0.7)


def _indicator_contours(ax: plt.Axes, sc: HalphaScenario, P: FArray) -> None:
    """Fig. 3-3: each robot's (f_i / g_alpha)^(alpha - 1) at level 1/2."""
    if sc.law != "halpha" or sc.alpha is None or sc.alpha > 1:
        return
    x0, y0 = sc.env.min(axis=0)
    x1, y1 = sc.env.max(axis=0)
    gx, gy = np.meshgrid(np.linspace(x0, x1, 160), np.linspace(y0, y1, 160))
    w = halpha_flow.voronoi_indicator(P, np.column_stack([gx.ravel(), gy.ravel()]), sc.alpha)
    for i in range(P.shape[0]):
        ax.contour(gx, gy, w[i].reshape(gx.shape), levels=[0.5], colors="tab:green",
                   linewidths=0.8, linestyles="--")


def draw(ax_path: plt.Axes, ax_final: plt.Axes, sc: HalphaScenario, flow: Flow) -> None:
    """Trajectories (left) and the final configuration (right) of one run."""
    for ax in (ax_path, ax_final):
        _frame(ax, sc)
    for i in range(flow.P.shape[1]):
        tr = flow.P[:, i]
        ax_path.plot(tr[:, 0], tr[:, 1], "-", color="tab:orange", lw=0.8)
        ax_path.plot(tr[0, 0], tr[0, 1], "o", ms=3, mfc="none", mec="tab:orange")
        ax_path.plot(tr[-1, 0], tr[-1, 1], "o", ms=4, color="tab:red")
    final = flow.P[-1]
    _voronoi(ax_final, sc, final)
    _indicator_contours(ax_final, sc, final)
    ax_final.plot(final[:, 0], final[:, 1], "o", ms=5, color="tab:red")
    ax_path.set_title(f"trajectories, {law_title(sc)}", fontsize=9)
    ax_final.set_title(f"final configuration, {law_title(sc)}", fontsize=9)


def run_figure(sc: HalphaScenario, flow: Flow, path: Path) -> Path:
    fig, (a, b) = plt.subplots(1, 2, figsize=(9.0, 4.6))
    draw(a, b, sc, flow)
    fig.suptitle(f"{sc.name} (thesis Sec. 3.5): {flow.P.shape[1]} robots, "
                 f"{flow.P.shape[0] - 1} steps", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def chapter_figure(runs: Sequence[tuple[HalphaScenario, Flow]], path: Path) -> Path:
    """Fig. 3-6 for several runs side by side: a column each, trajectories
    above the final configuration."""
    fig, axes = plt.subplots(2, len(runs), figsize=(3.1 * len(runs), 6.4), squeeze=False)
    for k, (sc, flow) in enumerate(runs):
        draw(axes[0, k], axes[1, k], sc, flow)
        axes[0, k].set_title(f"{sc.name}\ntrajectories, {law_title(sc)}", fontsize=8)
        axes[1, k].set_title(f"final, {law_title(sc)}", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def cost_figure(runs: Sequence[tuple[HalphaScenario, Flow]], path: Path) -> Path:
    """Each run's own cost over its steps, relative to its start (the
    descent Theorem 3.1 promises)."""
    fig, ax = plt.subplots(figsize=(6.0, 3.6))
    for sc, flow in runs:
        c = flow.cost
        ax.plot(np.arange(c.size), (c - c[-1]) / max(abs(c[0] - c[-1]), 1e-300),
                label=f"{sc.name} ({law_title(sc)})")
    ax.set_yscale("log")
    ax.set_xlabel("step")
    ax.set_ylabel("(H - H_final) / (H_0 - H_final)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
