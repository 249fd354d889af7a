"""Thesis-style figures of an Algorithm 2 run (cf. Figs. 6-6 to 6-8): the
fields of view over the environment at the start and at the end with the
trajectories, and the cost H over time with the robot removals marked."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import numpy.typing as npt

from hil.reference.camera_fov import fov_polygon
from hil.reference.camera_model import Camera, Environment

FArray = npt.NDArray[np.float64]


def _env(ax: plt.Axes, env: Environment) -> None:
    for p in env.polygons:
        v = np.asarray(p, dtype=np.float64)
        v = np.vstack([v, v[:1]])
        ax.plot(v[:, 0], v[:, 1], "k-", lw=1.5)


def fields_of_view(env: Environment, camera: Camera, tracks: FArray,
                   present: npt.NDArray[np.bool_], path: Path, title: str) -> Path:
    """Two panels, start and end: each present robot's field of view over Q
    (the reference's B_i, hil/reference/camera_fov.fov_polygon: a circle of
    radius z tan theta, or a rectangle of half sizes z tan theta1 x z tan
    theta2 turned by the robot's yaw, a tick on its first axis), with the
    x, y tracks (tracks (T, N, 4): x, y, z, yaw; present (N,) at the end)."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 5), sharex=True, sharey=True)
    colours = plt.get_cmap("tab10")
    rect = camera.state_dim == 4
    for ax, k, label in ((axes[0], 0, "start"), (axes[1], -1, "end")):
        _env(ax, env)
        for i in range(tracks.shape[1]):
            if k == -1 and not present[i]:
                ax.plot(tracks[:, i, 0], tracks[:, i, 1], "-", color=colours(i % 10), lw=0.6,
                        alpha=0.4)
                ax.plot(*tracks[-1, i, :2], "x", color="grey", ms=6)
                continue
            state = tracks[k, i, :camera.state_dim].copy()
            state[2] = max(0.0, float(state[2]))
            x, y = float(state[0]), float(state[1])
            if state[2] > 0.0:
                fx, fy = fov_polygon(state, camera, n_arc=128).exterior.xy
                ax.fill(fx, fy, alpha=0.12, color=colours(i % 10))
                ax.plot(fx, fy, "-", color=colours(i % 10), lw=1.0)
            if rect:  # the first axis, half its half size long
                half = 0.5 * float(camera.half_widths(float(state[2]))[0])
                yaw = float(state[3])
                ax.plot([x, x + half * math.cos(yaw)], [y, y + half * math.sin(yaw)], "-",
                        color=colours(i % 10), lw=1.0)
            ax.plot(x, y, "x", color=colours(i % 10), ms=7)
            if k == -1:
                ax.plot(tracks[:, i, 0], tracks[:, i, 1], "-", color=colours(i % 10), lw=0.8)
            ax.annotate(str(i + 1), (x, y), textcoords="offset points", xytext=(4, 4),
                        fontsize=8)
        ax.set_aspect("equal")
        ax.set_title(f"{label}: fields of view" + (" and tracks" if k == -1 else ""))
        ax.set_xlabel("x East (m)")
    axes[0].set_ylabel("y North (m)")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def cost_over_time(t_s: FArray, h: FArray, removals: Sequence[tuple[float, int]], path: Path,
                   title: str) -> Path:
    """H~ (prior units, H / w) against time with each removal marked (Fig. 6-7)."""
    fig, ax = plt.subplots(figsize=(8, 4.2))
    ax.plot(t_s, h, "b-", lw=1.2, label="H (float reference, true poses)")
    for k, (t, robot) in enumerate(removals):
        ax.axvline(t, color="r", ls="--", lw=1, label="robot removed" if k == 0 else None)
        ax.annotate(f"robot {robot}", (t, float(np.nanmax(h))), textcoords="offset points",
                    xytext=(3, -12), fontsize=8, color="r")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("H / w  (m^2 per pixel units)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
