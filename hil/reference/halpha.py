"""Float64 reference of Chapter 3's unified coverage cost H_alpha and its
gradient, written from the thesis.

    g_alpha(f_1..f_n) = (sum_i f_i^alpha)^(1/alpha)                      (3.2)
    H_alpha(P)        = int_Q g_alpha(f(p_1, q), ..., f(p_n, q)) phi(q) dq  (3.3)
    dH/dp_i           = int_Q (f_i / g_alpha)^(alpha - 1) df_i/dp_i phi dq  (3.4)
    f(p, q)           = 1/2 |q - p|^2,  df/dp = p - q                      (3.5)

summed over the pitch-h grid squares of the whole environment whose centres
lie in Q (every robot's term at every square: no Voronoi cells). alpha -> -inf
gives the Voronoi cost H_V = sum_i int_{V_i} f_i phi (g -> min_i f_i) and its
gradient M_i (p_i - C_i) (2.19); alpha = -1 minimum variance; alpha = 1 the sum
of every robot's cost. The powers are taken in logarithms (log g =
logsumexp(alpha log f) / alpha, the weights exp((alpha - 1)(log f_i -
log g))), so |alpha| in the thousands is as safe as alpha = -1.

The potential field of §3.3.3: with phi the sum of delta functions at the
robots (3.13) and alpha = 1, H_pot = sum_i sum_{j != i} f(p_j, p_i) (3.14)
with f(d) = d^-2 / 6 - d^-1 (3.15), and the controller (3.16).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt
import shapely
from shapely.geometry import Polygon

FArray = npt.NDArray[np.float64]

#: f below this (a robot exactly on a grid centre) is taken as this: log 0
#: would be -inf; the robot then carries the whole weight of that square.
F_FLOOR = 1e-300


def grid(env: npt.ArrayLike, pitch: float) -> FArray:
    """Centres of the pitch x pitch grid squares (anchored at the lower-left
    corner of Q's bounding box) that lie inside Q."""
    poly = Polygon(np.asarray(env, dtype=np.float64))
    x0, y0, x1, y1 = poly.bounds
    xs = x0 + (np.arange(int(np.floor((x1 - x0) / pitch + 1e-9))) + 0.5) * pitch
    ys = y0 + (np.arange(int(np.floor((y1 - y0) / pitch + 1e-9))) + 0.5) * pitch
    xx, yy = np.meshgrid(xs, ys)
    q = np.column_stack([xx.ravel(), yy.ravel()])
    return np.asarray(q[shapely.contains_xy(poly, q[:, 0], q[:, 1])])


def _log_f(P: FArray, q: FArray) -> FArray:
    """log f(p_i, q_k), robots by rows."""
    d2 = ((P[:, None, :] - q[None, :, :]) ** 2).sum(axis=2)
    return np.asarray(np.log(np.maximum(0.5 * d2, F_FLOOR)))


def _log_g(log_f: FArray, alpha: float) -> FArray:
    """log g_alpha at every grid point (log-sum-exp over the robots)."""
    if alpha == 0.0:
        raise ValueError("alpha = 0 is not a mixing function (3.2): take alpha < 0 or > 0")
    z = alpha * log_f
    zmax = z.max(axis=0)
    return np.asarray((zmax + np.log(np.exp(z - zmax).sum(axis=0))) / alpha)


def cost(P: npt.ArrayLike, q: FArray, phi: FArray, pitch: float, alpha: float) -> float:
    """H_alpha (3.3) of robots at ``P`` (n x 2) on grid points ``q`` with
    importance ``phi`` at them."""
    log_g = _log_g(_log_f(np.asarray(P, dtype=np.float64), q), alpha)
    return float((np.exp(log_g) * phi).sum() * pitch**2)


def weights(P: npt.ArrayLike, q: FArray, phi: FArray, alpha: float) -> FArray:
    """(f_i / g_alpha)^(alpha - 1) phi at every grid point for every robot
    (n x K): the integrand of (3.4) without df_i/dp_i; with phi = 1, Fig.
    3-3's approximation of the Voronoi cells' indicator functions."""
    log_f = _log_f(np.asarray(P, dtype=np.float64), q)
    return np.asarray(np.exp((alpha - 1.0) * (log_f - _log_g(log_f, alpha))) * phi[None, :])


def mass_centroid(P: npt.ArrayLike, q: FArray, phi: FArray, pitch: float,
                  alpha: float) -> tuple[FArray, FArray]:
    """Each robot's mass m_i = int (f_i / g_alpha)^(alpha - 1) phi dq and
    centroid c_i (that weight's mean of q; p_i where the weight underflows
    to 0 at every point), so that (3.4) with (3.5) is
    dH_alpha/dp_i = m_i (p_i - c_i): the weights' generalisation of the
    Voronoi cell's mass and centroid (2.19)."""
    p = np.asarray(P, dtype=np.float64)
    w = weights(p, q, phi, alpha)
    m = w.sum(axis=1) * pitch**2
    c = p.copy()  # where a robot's weight underflows everywhere: its own position
    np.divide((w @ q) * pitch**2, m[:, None], out=c, where=m[:, None] > 0)
    return np.asarray(m), c


def gradient(P: npt.ArrayLike, q: FArray, phi: FArray, pitch: float, alpha: float) -> FArray:
    """dH_alpha/dp_i (3.4) for every robot (n x 2)."""
    m, c = mass_centroid(P, q, phi, pitch, alpha)
    return np.asarray(m[:, None] * (np.asarray(P, dtype=np.float64) - c))


def voronoi_cost(P: npt.ArrayLike, q: FArray, phi: FArray, pitch: float) -> float:
    """H_V: each grid point served by its nearest robot (g = min_i f_i)."""
    p = np.asarray(P, dtype=np.float64)
    d2 = ((p[:, None, :] - q[None, :, :]) ** 2).sum(axis=2)
    return float((0.5 * d2.min(axis=0) * phi).sum() * pitch**2)


def voronoi_mass_centroid(P: npt.ArrayLike, q: FArray, phi: FArray,
                          pitch: float) -> tuple[FArray, FArray]:
    """M_i and C_i of each robot's Voronoi cell over the grid points nearest
    to it (a robot with no point: mass 0, centroid its own position)."""
    p = np.asarray(P, dtype=np.float64)
    d2 = ((p[:, None, :] - q[None, :, :]) ** 2).sum(axis=2)
    owner = d2.argmin(axis=0)
    m = np.zeros(p.shape[0])
    c = p.copy()
    for i in range(p.shape[0]):
        mine = owner == i
        m[i] = phi[mine].sum() * pitch**2
        if m[i] > 0:
            c[i] = (q[mine] * phi[mine, None]).sum(axis=0) * pitch**2 / m[i]
    return m, c


def voronoi_gradient(P: npt.ArrayLike, q: FArray, phi: FArray, pitch: float) -> FArray:
    """dH_V/dp_i = M_i (p_i - C_i) over the grid points nearest to p_i (2.19)."""
    m, c = voronoi_mass_centroid(P, q, phi, pitch)
    return np.asarray(m[:, None] * (np.asarray(P, dtype=np.float64) - c))


def _pair_distances(P: FArray) -> tuple[FArray, FArray]:
    diff = P[None, :, :] - P[:, None, :]  # [i, j] = p_j - p_i
    d = np.sqrt((diff**2).sum(axis=2))
    np.fill_diagonal(d, np.inf)
    return diff, d


def potential_cost(P: npt.ArrayLike) -> float:
    """H_pot (3.14) with the pair cost (3.15)."""
    _, d = _pair_distances(np.asarray(P, dtype=np.float64))
    finite = np.isfinite(d)
    return float((d[finite] ** -2 / 6.0 - d[finite] ** -1).sum())


def potential_law(P: npt.ArrayLike, k: float = 1.0) -> FArray:
    """The potential-field controller (3.16): dp_i/dt for every robot. It is
    -(k/2) dH_pot/dp_i: (3.14) counts every pair twice."""
    diff, d = _pair_distances(np.asarray(P, dtype=np.float64))
    mag = d**-2 - d**-3 / 3.0  # 0 on the diagonal (d = inf)
    return np.asarray(k * ((mag / d)[:, :, None] * diff).sum(axis=1))


def gaussian_phi(centres: npt.ArrayLike, sigma: float,
                 weights: npt.ArrayLike | None = None) -> Callable[[FArray], FArray]:
    """phi(q) = sum_j w_j exp(-|q - mu_j|^2 / (2 sigma^2)) / (2 pi sigma^2)
    (the §3.5 importance: two Gaussians)."""
    mu = np.asarray(centres, dtype=np.float64).reshape(-1, 2)
    wts = np.ones(mu.shape[0]) if weights is None else np.asarray(weights, dtype=np.float64)

    def phi(q: FArray) -> FArray:
        d2 = ((q[:, None, :] - mu[None, :, :]) ** 2).sum(axis=2)
        return np.asarray((np.exp(-d2 / (2 * sigma**2)) * wts).sum(axis=1)
                          / (2 * np.pi * sigma**2))

    return phi
