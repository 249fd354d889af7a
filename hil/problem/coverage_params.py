"""Parameters of Algorithm 1 shared by the firmware binding and the reference."""

from __future__ import annotations

from dataclasses import dataclass, replace
from enum import IntEnum

import numpy as np
import numpy.typing as npt

from hil.problem.qformat import FX_ONE, quantise, to_fx

# Limits compiled into the firmware (firmware/include/covctl/coverage.h).
MAX_BASIS = 16
MAX_NEIGHBOURS = 32
MAX_ENV_VERTS = 16
GRID_MAX = 256
EDGE_EPS_M = 66 / FX_ONE
SUPPORT_U = 22.0  # basis shape is 0 where |q - mu|^2 / (2 sigma^2) >= 22


class Integration(IntEnum):
    """How cell sums treat the squares on the cell's boundary (coverage.h)."""

    STRIPS = 0  # row strips with fractional end squares: continuous in positions
    CENTRES = 1  # whole squares whose centres lie in the cell (thesis Algorithm 1)


class Weighting(IntEnum):
    """Consensus weighting over Voronoi neighbours."""

    BINARY = 0  # w_ij = 1 (thesis Remark 4.4, used in Sec. 5.2)
    EDGE_LENGTH = 1  # w_ij = shared edge length (thesis eq. 4.23)


class Law(IntEnum):
    """The learning law (coverage.h enum cov_law; firmware/docs/learning.md)."""

    LMS = 0  # (4.13)/(4.22): a += gamma (lambda - Lambda a) / (c0 + tr Lambda)
    GRADIENT = 1  # (4.46): integral and instantaneous gradient combined
    LEAST_SQUARES = 2  # (4.55) with P = (Lambda + K K^T / 2 + eps C^2)^-1
    INSTANT = 3  # (4.45): the instantaneous gradient alone


class DataWeight(IntEnum):
    """Data weighting omega of Sec. 4.7.3 (coverage.h enum cov_data_weight)."""

    UNIFORM_FORGET = 0  # omega = 1 for N_w steps, then forgetting 1 - 1/N_w
    WINDOW = 1  # omega = 1 for N_w steps, then 0
    EXPONENTIAL = 2  # forgetting 1 - 1/N_w from the first step
    SPEED = 3  # min(1, |p - p_prev|^2 / s^2) for steps 1 .. N_w - 1, then 0


class Mode(IntEnum):
    """The step (coverage.h enum cov_mode)."""

    DISCRETE = 0  # Algorithm 1 (Sec. 5.2)
    CONTINUOUS = 1  # the controller of Sec. 4.8, one implicit step of dt seconds


LAW_NAMES = {"lms": Law.LMS, "gradient": Law.GRADIENT, "least_squares": Law.LEAST_SQUARES,
             "instant": Law.INSTANT}
MODE_NAMES = {"discrete": Mode.DISCRETE, "continuous": Mode.CONTINUOUS}
INTEGRATION_NAMES = {"strips": Integration.STRIPS, "centres": Integration.CENTRES}
DATA_WEIGHT_NAMES = {"uniform_forget": DataWeight.UNIFORM_FORGET, "window": DataWeight.WINDOW,
                     "exponential": DataWeight.EXPONENTIAL, "speed": DataWeight.SPEED}
LS_EPS = 2.0**-4  # COV_LS_EPS_SHIFT: regularisation, in samples at a basis peak
CELL_GRID_MAX = 16  # COV_CELL_GRID_MAX: largest n of the n x n cell grid
CONT_GAMMA_MAX = 4096.0  # COV_CONT_GAMMA_MAX: largest gamma in continuous mode
CONT_DT_MAX = 1.0  # COV_CONT_DT_MAX, s
CONT_K_MAX = 256.0  # COV_CONT_K_MAX, 1/s
CONT_ENV_MAX = 256.0  # COV_CONT_ENV_MAX: Q's extent (m) in continuous mode or with a cell grid


@dataclass(frozen=True)
class CoverageParams:
    """Everything robots share in Algorithm 1 (thesis Sec. 5.2).

    ``env`` is a convex polygon (n x 2, metres, either orientation); the basis
    is ``K_j(q) = exp(-|q - mu_j|^2 / (2 sigma_j^2)) / (2 pi sigma_j^2)``.
    """

    env: npt.NDArray[np.float64]
    mu: npt.NDArray[np.float64]
    sigma: npt.NDArray[np.float64]
    gamma: float
    zeta: float
    a_min: float
    pitch: float
    weighting: Weighting = Weighting.BINARY
    forget_shift: int = 12
    integration: Integration = Integration.STRIPS
    law: Law = Law.LMS
    data_weight: DataWeight = DataWeight.UNIFORM_FORGET
    #: the step: discrete Algorithm 1, or the continuous controller of Sec. 4.8
    mode: Mode = Mode.DISCRETE
    #: continuous mode: step length (s) and the gain k of K = k I in (4.10) (1/s)
    dt: float = 0.0
    k_gain: float = 0.0
    #: 0: cells summed on the pitch lattice; n in 2..16: at the n x n midpoints
    #: of each cell's bounding box that lie in the cell (Sec. 4.8 uses 7)
    cell_grid: int = 0

    @property
    def m(self) -> int:
        return int(self.mu.shape[0])

    def quantised(self) -> CoverageParams:
        """The parameters exactly as the firmware represents them.

        Every real number goes through Q16.16, and the pitch is rounded down to
        an even number of LSBs (as ``cov_config_init`` does), so the reference
        fed these values sees the same grid as the firmware.
        """
        pitch_fx = to_fx(self.pitch) & ~1
        return replace(
            self,
            env=quantise(self.env),
            mu=quantise(self.mu),
            sigma=quantise(self.sigma),
            gamma=float(quantise(self.gamma)),
            zeta=float(quantise(self.zeta)),
            a_min=float(quantise(self.a_min)),
            pitch=pitch_fx / FX_ONE,
            dt=float(quantise(self.dt)),
            k_gain=float(quantise(self.k_gain)),
        )


def grid_basis(env_size: float, per_side: int, sigma: float) -> tuple[
    npt.NDArray[np.float64], npt.NDArray[np.float64]
]:
    """Centres of a ``per_side`` x ``per_side`` basis grid over a square of side
    ``env_size`` with its corner at the origin: one Gaussian at the middle of each
    grid square (thesis Secs. 4.8 and 5.3.1).  Ordered row by row from the bottom
    left, so index 0 is lower left and index ``per_side**2 - 1`` upper right."""
    step = env_size / per_side
    c = (np.arange(per_side) + 0.5) * step
    xx, yy = np.meshgrid(c, c)
    mu = np.column_stack([xx.ravel(), yy.ravel()])
    return mu, np.full(per_side * per_side, sigma)


def square(size: float) -> npt.NDArray[np.float64]:
    """Counter-clockwise square [0, size]^2."""
    return np.array([[0.0, 0.0], [size, 0.0], [size, size], [0.0, size]])
