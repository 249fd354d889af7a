"""The thesis's Algorithm 2 set-ups: §6.4 experiment and §6.5 simulation.

The thesis gives the parameters but not the vertices of either environment
(only photographs and a plot), so the polygons here are *designed* to match
the text:

* §6.4 (``quad3-failures``): "a skewed rectangle, 3.7 m across at its widest"
  -> a sheared rectangle (parallelogram) with a 3.70 m long diagonal and
  area 3.91 m^2, centred on the origin. Being centrally symmetric, its
  single-camera optimum is over its centre.
* §6.5 (``quad10-nonconvex``): "a non-convex environment ... roughly 3 m"
  wide -> a U shape 3.0 m x 2.4 m with a 1.0 m x 1.4 m notch (area 5.8 m^2).

Common parameters (§6.4, reused in §6.5): ``a = 1e-6``, ``b = 1e-2`` m,
``theta = 35`` deg, ``phi = 1``, ``w = 1e-6`` m^2, thesis gain ``k = 1e-5``
(SI, see :class:`hil.reference.camera.StepRule` for why a different gain is
used), 1 Hz waypoints. §6.5 adds velocity noise with covariance
``I_3 1e-4 m^2/s^2`` and links that fail with a probability growing linearly
to 1 at ``R = 1.5`` m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hil.reference.camera_model import Camera, CircularFov, Environment, FloatArray, Importance

__all__ = [
    "QUAD3_POLYGON",
    "QUAD10_POLYGON",
    "CameraScenario",
    "quad3_failures",
    "quad10_nonconvex",
    "thesis_camera",
]

#: §6.4 skewed rectangle: a parallelogram (sides 2.40 m and 2.00 m at 60 deg,
#: rotated 10 deg, then scaled to a 3.70 m long diagonal), vertices in metres.
QUAD3_POLYGON: tuple[tuple[float, float], ...] = (
    (-1.478, -1.113),
    (0.814, -0.709),
    (1.478, 1.113),
    (-0.814, 0.709),
)

#: §6.5 nonconvex (U-shaped) environment, vertices in metres (3.0 m wide).
QUAD10_POLYGON: tuple[tuple[float, float], ...] = (
    (-1.5, -1.2),
    (1.5, -1.2),
    (1.5, 1.2),
    (0.5, 1.2),
    (0.5, -0.2),
    (-0.5, -0.2),
    (-0.5, 1.2),
    (-1.5, 1.2),
)

#: The thesis gain of §6.4, in SI units (gives steps of ~1e-11 m).
THESIS_GAIN_SI = 1e-5


def thesis_camera() -> Camera:
    """The §6.4 camera in SI units: a = 1e-6, b = 1e-2 m, w = 1e-6 m^2, 35 deg."""
    return Camera(a=1e-6, b=1e-2, w=1e-6, fov=CircularFov(math.radians(35.0)))


@dataclass(frozen=True)
class CameraScenario:
    """One set-up: environment, camera (SI), importance and start states.

    Attributes:
        removals: ``{update index: [robot ids]}`` robot failures.
        velocity_noise_std: m/s, per axis (0 for a noise-free run).
        comm_range: metres, or None for perfect links.
    """

    name: str
    env: Environment
    camera: Camera
    phi: Importance
    initial: FloatArray
    removals: dict[int, list[int]] = field(default_factory=dict)
    velocity_noise_std: float = 0.0
    comm_range: float | None = None


def quad3_failures(stage_updates: int = 150) -> CameraScenario:
    """§6.4: three robots take off near one edge; after ``stage_updates``
    updates robot 0 fails, after twice that robot 1 fails."""
    initial = np.array([[-0.9, -0.75, 0.5], [-0.4, -0.65, 0.5], [0.1, -0.55, 0.5]])
    return CameraScenario(
        name="quad3-failures",
        env=Environment([list(map(list, QUAD3_POLYGON))]),
        camera=thesis_camera(),
        phi=Importance(constant=1.0),
        initial=initial,
        removals={stage_updates: [0], 2 * stage_updates: [1]},
    )


def quad10_nonconvex(noise: bool = True) -> CameraScenario:
    """§6.5: ten robots start low and bunched in the lower-left of the U;
    with ``noise`` the thesis's velocity noise and link failures are on."""
    rng = np.random.default_rng(65)
    xy = np.array([-1.0, -0.8]) + rng.uniform(-0.3, 0.3, size=(10, 2))
    z = rng.uniform(0.35, 0.5, size=(10, 1))
    return CameraScenario(
        name="quad10-nonconvex",
        env=Environment([list(map(list, QUAD10_POLYGON))]),
        camera=thesis_camera(),
        phi=Importance(constant=1.0),
        initial=np.hstack([xy, z]),
        velocity_noise_std=1e-2 if noise else 0.0,
        comm_range=1.5 if noise else None,
    )
