"""Brute-force minimiser of H (eq. (6.6)) for one camera, independent of
Algorithm 2: a grid search over the state followed by Nelder-Mead, both on
the exact polygonal cost :func:`hil.reference.camera_cost.cost_exact` (no
gradient formula is used). Intended for behaviour tests of the controller.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from hil.reference.camera_cost import cost_exact
from hil.reference.camera_model import Camera, Environment, FloatArray, Importance

__all__ = ["SingleCameraOptimum", "minimise_single_camera"]


@dataclass(frozen=True)
class SingleCameraOptimum:
    """Result: the minimising state and H there (in the camera's units)."""

    state: FloatArray
    cost: float


def minimise_single_camera(
    env: Environment,
    camera: Camera,
    phi: Importance,
    z_bounds: tuple[float, float],
    n_xy: int = 9,
    n_z: int = 9,
    n_yaw: int = 4,
    n_arc: int = 1024,
    n_starts: int = 3,
) -> SingleCameraOptimum:
    """Minimise H over one camera's ``(c, z)`` (and ``psi`` if rectangular).

    Grid search on ``n_xy x n_xy`` centres spanning Q's bounding box, ``n_z``
    heights in ``z_bounds`` (and ``n_yaw`` yaws in ``[0, pi)``), with a
    coarse 128-gon cost; then Nelder-Mead from the ``n_starts`` best grid
    points on the ``n_arc``-gon cost in prior units (so the tolerances are
    meaningful), with ``z`` kept in ``z_bounds`` by clipping.
    """
    cam = camera.scaled()
    x0, y0, x1, y1 = env.bounds
    xs = np.linspace(x0, x1, n_xy)
    ys = np.linspace(y0, y1, n_xy)
    zs = np.linspace(z_bounds[0], z_bounds[1], n_z)
    yaws = np.arange(n_yaw) * (math.pi / n_yaw) if cam.state_dim == 4 else np.zeros(1)
    cand: list[tuple[float, FloatArray]] = []
    for x in xs:
        for y in ys:
            for z in zs:
                for yaw in yaws:
                    p = np.array([x, y, z, yaw])[: cam.state_dim]
                    cand.append((cost_exact(p, env, cam, phi, 128), p))
    cand.sort(key=lambda t: t[0])

    def clip(p: FloatArray) -> FloatArray:
        q = np.asarray(p, dtype=np.float64).copy()
        q[2] = float(np.clip(q[2], z_bounds[0], z_bounds[1]))
        return q

    def fun(p: FloatArray) -> float:
        return cost_exact(clip(p), env, cam, phi, n_arc)

    best: tuple[float, FloatArray] | None = None
    span = max(x1 - x0, y1 - y0)
    for _, p in cand[:n_starts]:
        simplex = [p]
        for k in range(cam.state_dim):
            step = np.zeros(cam.state_dim)
            step[k] = 0.1 * span if k < 3 else 0.2
            simplex.append(p + step)
        res = minimize(
            fun,
            p,
            method="Nelder-Mead",
            options={
                "initial_simplex": np.array(simplex),
                "xatol": 1e-5,
                "fatol": 1e-12,
                "maxiter": 4000,
                "maxfev": 8000,
            },
        )
        val = float(res.fun)
        if best is None or val < best[0]:
            best = (val, clip(res.x))
    assert best is not None
    return SingleCameraOptimum(state=best[1], cost=best[0] * camera.w)
