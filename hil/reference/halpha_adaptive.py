"""Float64 reference of the adaptive gradient controller of thesis §4.5
(4.29)-(4.34) on Chapter 3's H_alpha: the robots learn phi(q) = K(q)^T a
while they descend H_alpha.

With f = 1/2 |q - p|^2 (3.5) the gradient (3.4) is linear in a,

    dH_alpha/dp_i = int w_i(q) (p_i - q) phi(q) dq = kappa_i(P)^T a,     (4.29)
    kappa_i(P)    = int w_i(q) K(q) (p_i - q)^T dq          (m x 2),
    w_i           = (f_i / g_alpha)^(alpha - 1)

(the Voronoi controller's (4.30) with the cell's indicator replaced by
w_i), summed over the grid of halpha.grid with halpha.weights.  The
controller and the adaptation, with K = k I, Gamma = g I (a scalar: the
implicit step below stays symmetric), binary consensus weights w_ij over
the robots within ``range_m`` (Remark 4.4, as Algorithm 1's "binary"):

    dp_i/dt  = -k kappa_i^T a_i                                          (4.31)
    da_i/dt  = -g (k kappa_i kappa_i^T a_i + gamma (Lambda_i a_i - lambda_i)
                   + zeta sum_j w_ij (a_i - a_j)),  projected onto a >= a_min
    Lambda_i = int omega kappa_i kappa_i^T dt,                           (4.33)
    lambda_i = int omega kappa_i (dH/dp_i measured) dt.                  (4.34)

The printed (4.32) reads gamma (Lambda_i a_i + lambda_i) and (4.34) makes
lambda_i the integral of the measured gradient itself, a 2-vector added to
the m-vector Lambda_i a_i: dimensionally inconsistent.  Here, as (4.35) and
the Voronoi version (4.11)/(4.13) have it, lambda_i = int omega kappa_i
(dH/dp_i) and the term is gamma (Lambda_i a_i - lambda_i) = gamma Lambda_i
(a_i - a) with noise-free measurements: the integrated gradient error.
The measured dH/dp_i|_P is the sensor; in these runs it is kappa_i^T a with
the true a.  omega = 1 for the first ``window`` steps (all of them when
None), then 0 (the square wave of §4.7.3, omega in L^1 as the proof wants).

The discrete step of length dt (documented choice, stable for the thesis's
§4.8 gains K = 3, gamma = 100, zeta = 50 at dt = 0.01 s: gamma dt
lambda_max(Lambda) passes 2 early, so an explicit step would diverge):
with kappa_i at the start of the step, Lambda_i and lambda_i take this
step's sample first (explicit Euler in the integrals), then backward Euler
in the robot's own linear terms, the neighbours' a_j as at the start:

    (I + dt g (k kappa kappa^T + gamma Lambda_i + zeta d_i I)) a_i+
        = a_i + dt g (gamma lambda_i + zeta sum_j w_ij a_j),   d_i = sum_j w_ij
    a_i+ = max(a_i+, a_min)
    p_i+ = p_i - dt k kappa_i^T a_i                     (explicit, a_i of the start)

The matrix is >= I: the step contracts for any gains.  V = H_alpha(P; a) +
sum_i 1/2 |a_i - a|^2 / g (the Lyapunov-like function of Theorem 4.2's
proof) has, in continuous time,

    dV/dt = -sum_i [k |kappa_i^T a_i|^2 + gamma (a_i - a)^T Lambda_i (a_i - a)]
            - zeta sum_j alpha_j^T L alpha_j - (projection) <= 0

(``v_dot``; L the graph Laplacian of w_ij, alpha_j robot by robot
parameter j), which needs H_alpha's exact gradient: kappa over every robot.
``range_m`` limits only the consensus graph here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from hil.reference import halpha

FArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class AdaptiveSetup:
    q: FArray  # grid points of Q (halpha.grid)
    pitch: float
    alpha: float  # the mixing parameter of H_alpha (3.2)
    basis: FArray  # K(q) at the grid points (n_grid x m)
    a_true: FArray  # the ideal parameters of phi = K^T a (Assumption 4.1)
    k: float = 3.0  # K = k I (4.31)
    gain: float = 1.0  # Gamma = gain I
    gamma: float = 100.0
    zeta: float = 50.0
    a_min: float = 0.1
    dt: float = 0.01
    range_m: float = np.inf  # consensus graph: binary w_ij within this range
    window: int | None = None  # omega = 1 for the first ``window`` steps, then 0

    def __post_init__(self) -> None:
        if self.alpha == 0.0:
            raise ValueError("alpha = 0 is not a mixing function (3.2)")
        if self.basis.shape != (self.q.shape[0], self.a_true.shape[0]):
            raise ValueError(f"basis {self.basis.shape}: expected (grid points, m)")
        if min(self.k, self.gain, self.gamma, self.zeta) < 0.0:
            raise ValueError("k, gain, gamma and zeta must be >= 0")
        if self.a_min <= 0.0 or self.dt <= 0.0 or self.range_m <= 0.0:
            raise ValueError("a_min, dt and range_m must be > 0")

    @property
    def m(self) -> int:
        return int(self.a_true.shape[0])


@dataclass
class AdaptiveState:
    P: FArray  # n x 2 positions
    a_hat: FArray  # n x m
    Lam: FArray  # n x m x m, Lambda_i (4.33)
    lam: FArray  # n x m, lambda_i (4.34)
    steps: int = 0

    @classmethod
    def initial(cls, setup: AdaptiveSetup, start: npt.ArrayLike) -> AdaptiveState:
        P = np.asarray(start, dtype=np.float64).reshape(-1, 2).copy()
        n, m = P.shape[0], setup.m
        return cls(P, np.full((n, m), setup.a_min), np.zeros((n, m, m)), np.zeros((n, m)))


def kappa(setup: AdaptiveSetup, P: npt.ArrayLike) -> FArray:
    """kappa_i(P) = int w_i(q) K(q) (p_i - q)^T dq for every robot (n x m x
    2), w_i over all the robots of ``P``."""
    p = np.asarray(P, dtype=np.float64).reshape(-1, 2)
    w = halpha.weights(p, setup.q, np.ones(setup.q.shape[0]), setup.alpha)
    d = p[:, None, :] - setup.q[None, :, :]
    return np.asarray(np.einsum("nk,km,nkd->nmd", w, setup.basis, d) * setup.pitch**2)


def kappa_one(setup: AdaptiveSetup, pos: npt.ArrayLike, nb_pos: npt.ArrayLike) -> FArray:
    """kappa_i (m x 2) of the robot at ``pos`` over itself and the robots
    ``nb_pos`` (the neighbours it hears)."""
    P = np.vstack([np.asarray(pos, dtype=np.float64).reshape(1, 2),
                   np.asarray(nb_pos, dtype=np.float64).reshape(-1, 2)])
    return kappa(setup, P)[0]


def consensus_graph(setup: AdaptiveSetup, P: FArray) -> FArray:
    """Binary w_ij: 1 for j != i within range_m of i."""
    d = np.sqrt(((P[:, None, :] - P[None, :, :]) ** 2).sum(axis=2))
    W = (d <= setup.range_m).astype(np.float64)
    np.fill_diagonal(W, 0.0)
    return W


def robot_update(setup: AdaptiveSetup, kap: FArray, a_hat: FArray, Lam: FArray, lam: FArray,
                 grad_meas: FArray, omega: float, nb_ahat: FArray) -> tuple[FArray, FArray, FArray]:
    """One robot's adaptation step (the module docstring): kappa_i ``kap``
    (m x 2), its a_hat, Lambda, lambda, the measured gradient (2,), the data
    weight and the a_hat of its consensus neighbours (rows; binary weights).
    Returns a_hat+, Lambda+, lambda+."""
    dt, g = setup.dt, setup.gain
    Lam = Lam + dt * omega * (kap @ kap.T)
    lam = lam + dt * omega * (kap @ grad_meas)
    nb = np.asarray(nb_ahat, dtype=np.float64).reshape(-1, setup.m)
    A = np.eye(setup.m) * (1.0 + dt * g * setup.zeta * nb.shape[0]) \
        + dt * g * (setup.k * (kap @ kap.T) + setup.gamma * Lam)
    x = a_hat + dt * g * (setup.gamma * lam + setup.zeta * nb.sum(axis=0))
    return np.maximum(np.linalg.solve(A, x), setup.a_min), Lam, lam


def waypoint(setup: AdaptiveSetup, pos: FArray, kap: FArray, a_hat: FArray) -> FArray:
    """p_i - dt k kappa_i^T a_i: one explicit step of (4.31)."""
    return np.asarray(pos - setup.dt * setup.k * (kap.T @ a_hat))


def step(setup: AdaptiveSetup, st: AdaptiveState) -> AdaptiveState:
    """One step of every robot (the consensus with the a_hat of the start)."""
    kap = kappa(setup, st.P)
    grad = np.einsum("nmd,m->nd", kap, setup.a_true)  # the sensor: kappa_i^T a
    omega = 1.0 if setup.window is None or st.steps < setup.window else 0.0
    W = consensus_graph(setup, st.P)
    n = st.P.shape[0]
    a_new, Lam_new, lam_new = np.empty_like(st.a_hat), np.empty_like(st.Lam), np.empty_like(st.lam)
    P_new = np.empty_like(st.P)
    for i in range(n):
        a_new[i], Lam_new[i], lam_new[i] = robot_update(
            setup, kap[i], st.a_hat[i], st.Lam[i], st.lam[i], grad[i], omega,
            st.a_hat[W[i] > 0])
        P_new[i] = waypoint(setup, st.P[i], kap[i], st.a_hat[i])
    return AdaptiveState(P_new, a_new, Lam_new, lam_new, st.steps + 1)


def lyapunov(setup: AdaptiveSetup, st: AdaptiveState) -> float:
    """V = H_alpha(P; phi = K^T a) + sum_i 1/2 |a_i - a|^2 / gain."""
    phi = setup.basis @ setup.a_true
    h = halpha.cost(st.P, setup.q, phi, setup.pitch, setup.alpha)
    return float(h + 0.5 * ((st.a_hat - setup.a_true) ** 2).sum() / setup.gain)


def v_dot(setup: AdaptiveSetup, st: AdaptiveState) -> float:
    """dV/dt of the continuous-time system at this state, without the
    projection's term (<= 0 where no a_hat sits at a_min): -sum k |kappa^T
    a_hat|^2 - gamma sum a_tilde^T Lambda a_tilde - zeta sum alpha^T L alpha."""
    kap = kappa(setup, st.P)
    est = np.einsum("nmd,nm->nd", kap, st.a_hat)
    at = st.a_hat - setup.a_true
    W = consensus_graph(setup, st.P)
    L = np.diag(W.sum(axis=1)) - W
    return float(-setup.k * (est**2).sum()
                 - setup.gamma * np.einsum("nm,nmk,nk->", at, st.Lam, at)
                 - setup.zeta * np.einsum("nm,nk,km->", st.a_hat, L, st.a_hat))


@dataclass(frozen=True)
class AdaptiveRun:
    P: FArray  # (steps + 1) x n x 2
    a_hat: FArray  # (steps + 1) x n x m
    V: FArray  # the Lyapunov-like function at each state
    param_error: FArray  # mean_i |a_i - a| at each state
    grad_error: FArray  # mean_i |kappa_i^T (a_i - a)| at each state: estimated vs true gradient


def run(setup: AdaptiveSetup, start: npt.ArrayLike, steps: int) -> AdaptiveRun:
    """``steps`` steps of every robot from ``start`` (n x 2), a_hat = a_min."""
    if steps < 0:
        raise ValueError(f"steps {steps}: expected >= 0")
    st = AdaptiveState.initial(setup, start)
    Ps, As, Vs, pe, ge = [], [], [], [], []
    for t in range(steps + 1):
        at = st.a_hat - setup.a_true
        kap = kappa(setup, st.P)
        Ps.append(st.P)
        As.append(st.a_hat)
        Vs.append(lyapunov(setup, st))
        pe.append(float(np.linalg.norm(at, axis=1).mean()))
        ge.append(float(np.linalg.norm(np.einsum("nmd,nm->nd", kap, at), axis=1).mean()))
        if t < steps:
            st = step(setup, st)
    return AdaptiveRun(np.asarray(Ps), np.asarray(As), np.asarray(Vs), np.asarray(pe),
                       np.asarray(ge))
