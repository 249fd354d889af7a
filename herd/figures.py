"""Figures in the manner of Figs. 7-6 to 7-12 (PNG).

* ``force_curves``: Figs. 7-6 / 7-8, the pair force theta1 - theta2 / d of
  each neighbour on each animal (m - 1 = 1, > 0 attracts), solid over the
  distances observed, dashed beyond; the mean over neighbours thick.
* ``vector_fields``: Figs. 7-7 / 7-9, g_i over the animal's track with its
  Gaussian centres.
* ``autocovariances``: Fig. 7-10, the velocity's and the residual's auto-
  covariance components with the 90 % whiteness interval.
* ``rls_history``: a_i along the track by Algorithm 4 against Algorithm 3.
* ``synth_tracks``, ``synth_statistics``: Figs. 7-11 / 7-12.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from herd.model import Array, HerdModel
from herd.whiteness import COMPONENTS, AutoCov

DPI = 110


def _grid(n: int) -> tuple[int, int]:
    cols = min(n, 5 if n > 6 else 3)
    return math.ceil(n / cols), cols


def _panels(n: int, size: float = 3.2) -> tuple[plt.Figure, list[plt.Axes]]:
    rows, cols = _grid(n)
    fig, axes = plt.subplots(rows, cols, figsize=(size * cols, size * rows), squeeze=False)
    flat = list(axes.ravel())
    for ax in flat[n:]:
        ax.set_visible(False)
    return fig, flat[:n]


def force_curves(model: HerdModel, ranges: Mapping[str, Mapping[str, tuple[float, float]]],
                 path: Path, title: str = "agent-to-agent force") -> None:
    """ranges[i][j]: (d_lo, d_hi) observed for the pair, drawn solid."""
    fig, axes = _panels(len(model.agents))
    for ax, ag in zip(axes, model.agents, strict=True):
        if not ag.neighbours:
            ax.set_title(f"{ag.id}: no social term")
            continue
        obs = ranges.get(ag.id, {})
        d_max = max([hi for _, hi in obs.values()] + [50.0]) * 1.3
        d = np.linspace(1.0, d_max, 300)
        curves = []
        for j in ag.neighbours:
            f = ag.pair_force(j, d)
            curves.append(f)
            lo, hi = obs.get(j, (d[0], d[-1]))
            inside = (d >= lo) & (d <= hi)
            line, = ax.plot(np.where(inside, d, np.nan), np.where(inside, f, np.nan), lw=1.2,
                            label=f"from {j}")
            ax.plot(d, f, lw=0.8, ls="--", color=line.get_color())
        if len(curves) > 2:
            ax.plot(d, np.mean(curves, axis=0), lw=3, color="k", label="mean")
        ax.axhline(0.0, color="0.6", lw=0.8)
        lo_all = min([lo for lo, _ in obs.values()] + [d_max])
        span = np.concatenate([c[d >= lo_all] for c in curves])
        lim = float(np.quantile(np.abs(span), 0.98)) * 1.2 if span.size else 1.0
        ax.set_ylim(-lim, lim)
        ax.set_title(f"on {ag.id}")
        ax.set_xlabel("distance (m)")
        ax.set_ylabel("force (m/s per step)")
        if len(ag.neighbours) <= 4:
            ax.legend(fontsize=7)
    fig.suptitle(f"{title} (> 0 attracts; solid: distances observed)")
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def vector_fields(model: HerdModel, tracks: Array, path: Path,
                  title: str = "environment-to-agent force") -> None:
    """tracks (T, m, 2) in the model's ids order."""
    fig, axes = _panels(len(model.agents), 3.6)
    for i, (ax, ag) in enumerate(zip(axes, model.agents, strict=True)):
        tr = tracks[:, i, :]
        lo = tr.min(axis=0)
        hi = tr.max(axis=0)
        pad = 0.1 * float(max(hi - lo)) + 1.0
        ex = np.linspace(lo[0] - pad, hi[0] + pad, 22)
        nx = np.linspace(lo[1] - pad, hi[1] + pad, 22)
        E, N = np.meshgrid(ex, nx)
        g = ag.env_force(np.stack([E.ravel(), N.ravel()], axis=1))
        ax.plot(tr[:, 0], tr[:, 1], color="0.55", lw=0.6)
        ax.quiver(E.ravel(), N.ravel(), g[:, 0], g[:, 1], color="tab:blue", angles="xy",
                  width=0.004)
        if ag.centers.size:
            ax.plot(ag.centers[:, 0], ag.centers[:, 1], "k.", ms=7)
        ax.set_aspect("equal")
        ax.set_xlim(ex[0], ex[-1])
        ax.set_ylim(nx[0], nx[-1])
        ax.set_title(f"{ag.id}")
        ax.set_xlabel("East (m)")
        ax.set_ylabel("North (m)")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def autocovariances(agent: str, velocity: AutoCov, residual: AutoCov,
                    scores: Mapping[str, Mapping[str, float]], path: Path) -> None:
    fig, axes = plt.subplots(2, 4, figsize=(14, 5.6), squeeze=False)
    idx = ((0, 0), (0, 1), (1, 0), (1, 1))
    for row, (name, ac) in enumerate((("velocity", velocity), ("residual", residual))):
        for col, (c, (a, b)) in enumerate(zip(COMPONENTS, idx, strict=True)):
            ax = axes[row][col]
            ax.plot(ac.lags, ac.k[:, a, b], ".-", ms=2, lw=0.8)
            ax.plot(ac.lags, ac.band[:, a, b], "k:", lw=1)
            ax.plot(ac.lags, -ac.band[:, a, b], "k:", lw=1)
            ax.axhline(0.0, color="0.7", lw=0.6)
            ax.set_title(f"{name} {c}: {scores[name][c]:.0f} % inside")
            ax.set_xlabel("lag (s)")
    axes[0][0].set_ylabel("K (m^2/s^2)")
    axes[1][0].set_ylabel("K (m^2/s^2)")
    fig.suptitle(f"agent {agent}: empirical auto-covariance and 90 % whiteness interval")
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def rls_history(ids: Sequence[str], t: Sequence[Array], a_rls: Sequence[Array],
                a_batch: Sequence[float], lam: float, path: Path) -> None:
    fig, ax = plt.subplots(figsize=(8, 4))
    for k, a in enumerate(ids):
        line, = ax.plot(t[k], a_rls[k], lw=1, label=f"{a}")
        ax.axhline(a_batch[k], color=line.get_color(), ls=":", lw=1)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("a_i")
    ax.set_title(f"Algorithm 4 (lambda = {lam:g}); dotted: Algorithm 3")
    if len(ids) <= 10:
        ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def synth_tracks(ids: Sequence[str], real: Array, synthetic: Array, path: Path) -> None:
    """Fig. 7-11: the synthetic herd (left) and the real one (right), (T, m, 2)."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 5.6), sharex=True, sharey=True)
    for ax, data, name in ((axes[0], synthetic, "synthetic herd (Algorithm 5)"),
                           (axes[1], real, "tracks")):
        for i, a in enumerate(ids):
            ax.plot(data[:, i, 0], data[:, i, 1], lw=0.7, label=a)
            ax.plot(data[0, i, 0], data[0, i, 1], "ko", ms=3)
        ax.set_aspect("equal")
        ax.set_title(name)
        ax.set_xlabel("East (m)")
    axes[0].set_ylabel("North (m)")
    if len(ids) <= 10:
        axes[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def synth_statistics(ids: Sequence[str], stats: Mapping[str, Mapping[str, Array]],
                     path: Path) -> None:
    """Fig. 7-12: mean and standard deviation of each animal's distance to the
    others and of its speed, real against synthetic."""
    fig, axes = plt.subplots(2, 2, figsize=(12, 6.5))
    x = np.arange(len(ids))
    w = 0.38
    for row, key, unit in ((0, "distance", "m"), (1, "speed", "m/s")):
        for col, stat in enumerate(("mean", "std")):
            ax = axes[row][col]
            ax.bar(x - w / 2, stats["real"][f"{key}_{stat}"], w, label="tracks")
            ax.bar(x + w / 2, stats["synthetic"][f"{key}_{stat}"], w, label="synthetic")
            ax.set_xticks(x, list(ids))
            ax.set_title(f"{key} to the others, {stat}" if key == "distance"
                         else f"speed, {stat}")
            ax.set_ylabel(unit)
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
