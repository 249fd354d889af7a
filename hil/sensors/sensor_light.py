"""The SwarmBot light sensor: the true sensory function phi at a robot's
position, with optional Gaussian noise; seeded.

The truth is either phi = K(q)^T a in the scenario's Gaussian basis (thesis
Sec. 5.3.1, a simulated phi) or a field of point light sources (Sec. 5.3.2):
each light ``k`` at (x_k, y_k), ``h_k`` above the floor, contributes
``I_k / (|q - (x_k, y_k)|^2 + h_k^2)`` (inverse-square fall-off from the
lamp to a sensor on the floor), which no weighting of the Gaussian basis
represents exactly.  Noise never takes a reading below zero (a light
sensor reads no negative intensity).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from hil.problem.coverage_params import CoverageParams
from hil.reference import coverage as ref

FArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Light:
    """One point light source of a measured sensory function (thesis Sec.
    5.3.2): at (x, y), ``height`` m above the floor; the light sensor reads
    ``intensity / (d^2 + height^2)`` from it at floor distance d."""

    x: float
    y: float
    height: float
    intensity: float


def light_field(lights: Sequence[Light], q: npt.ArrayLike) -> FArray:
    """phi of the lights at points ``q`` ((n, 2) or (2,)): one value per point."""
    pts = np.atleast_2d(np.asarray(q, dtype=np.float64))
    out = np.zeros(pts.shape[0])
    for lt in lights:
        d2 = (pts[:, 0] - lt.x) ** 2 + (pts[:, 1] - lt.y) ** 2
        out += lt.intensity / (d2 + lt.height**2)
    return out


@dataclass
class TrueField:
    """The true phi of a run: Gaussian weights ``a`` or ``lights``."""

    params: CoverageParams
    a: FArray | None = None
    lights: tuple[Light, ...] = ()

    def __post_init__(self) -> None:
        if (self.a is None) == (not self.lights):
            raise ValueError("a true field is either basis weights a or lights, exactly one")

    def phi(self, q: npt.ArrayLike) -> FArray:
        if self.a is not None:
            return np.atleast_1d(ref.phi_hat(self.params, self.a, np.atleast_2d(q)))
        return light_field(self.lights, q)


@dataclass
class LightSensor:
    """Readings of the true field at the robots' positions."""

    truth: TrueField
    noise: float = 0.0  # phi units, standard deviation
    seed: int = 0
    readings: int = 0
    rng: np.random.Generator = field(init=False)

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng([self.seed, 0x11])

    def read(self, q: npt.ArrayLike) -> float:
        phi = float(self.truth.phi(q)[0])
        if self.noise > 0.0:
            phi += self.noise * float(self.rng.standard_normal())
        self.readings += 1
        return max(phi, 0.0)
