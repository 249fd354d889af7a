"""The continuous mode's parameter dynamics for the whole swarm, in float64:
the exact integral of their linear part over a step, the thesis-literal
explicit Euler step, and a closed-loop run of the swarm with either, or with
the per-robot implicit step the firmware takes (``coverage.step_continuous``).

Over one step the cells, F_i, the data and the graph are frozen (the data
with this step's sample in).  Stacking the robots' a-hat into one vector,
(4.13)/(4.22) with the F term read

    a' = -M a + b,   M = blkdiag(F_i + gamma Lambda_i^dt) + zeta L (x) I_m,
                     b = gamma lambda^dt,

where Lambda^dt = dt Lambda and lambda^dt = dt lambda are the thesis's
time-weighted sums (the firmware and the reference keep Lambda, lambda in
count units, one sample per step) and L = diag(W 1) - W is the Laplacian of
the consensus weights.  M is symmetric positive semi-definite, so with one
eigendecomposition M = U diag(mu) U^T

    a+ = U (e^(-mu dt) U^T a + phi1(mu) U^T b),  phi1(mu) = (1 - e^(-mu dt)) / mu

(phi1 -> dt as mu -> 0), exactly the flow a* + e^(-M dt) (a - a*) where M is
invertible; then a+ = max(a+, a_min) (the projection (4.14) applied once per
step, as in the other integrators).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

import numpy as np
import numpy.typing as npt
from scipy.spatial import Delaunay

from hil.problem.coverage_params import CoverageParams, Mode, Weighting, grid_basis, square
from hil.reference import coverage as ref

FArray = npt.NDArray[np.float64]


class Integrator(Enum):
    """How a swarm run advances the parameters over a step."""

    JACOBI = "jacobi"  # per robot backward Euler, neighbours explicit (the firmware's step)
    EXACT = "exact"  # the exact flow of the stacked linear system
    EULER = "euler"  # explicit Euler of (4.13)/(4.22), as the thesis's fixed-step solver


@dataclass
class SwarmLinear:
    """The frozen linear part of one step: per robot F_i (n x m x m), Lambda_i
    (n x m x m) and lambda_i (n x m) in count units after this step's sample,
    and the symmetric consensus weights W (n x n, zero diagonal)."""

    F: FArray
    Lam: FArray
    lam: FArray
    W: FArray


def phi1(mu: FArray, dt: float) -> FArray:
    """(1 - exp(-mu dt)) / mu, with its limit dt where mu dt is negligible."""
    small = np.abs(mu * dt) < 1e-12
    safe = np.where(small, 1.0, mu)
    return np.where(small, dt, -np.expm1(-mu * dt) / safe)


def stacked_system(params: CoverageParams, lin: SwarmLinear) -> tuple[FArray, FArray]:
    """(M, b) of a' = -M a + b for the stacked a-hat (robot-major)."""
    n, m = lin.lam.shape
    dt = params.dt
    M = np.zeros((n * m, n * m))
    for i in range(n):
        M[i * m:(i + 1) * m, i * m:(i + 1) * m] = lin.F[i] + params.gamma * dt * lin.Lam[i]
    lap = np.diag(lin.W.sum(axis=1)) - lin.W
    M += params.zeta * np.kron(lap, np.eye(m))
    return 0.5 * (M + M.T), (params.gamma * dt * lin.lam).ravel()


def exact_step(params: CoverageParams, a_hat: FArray, lin: SwarmLinear) -> FArray:
    """a-hat (n x m) after one step of the exact flow, then the projection."""
    M, b = stacked_system(params, lin)
    mu, U = np.linalg.eigh(M)
    x = U.T @ a_hat.ravel()
    new = U @ (np.exp(-mu * params.dt) * x + phi1(mu, params.dt) * (U.T @ b))
    return np.maximum(new.reshape(a_hat.shape), params.a_min)


def euler_step(params: CoverageParams, a_hat: FArray, lin: SwarmLinear) -> FArray:
    """a-hat (n x m) after one explicit Euler step of a' = -M a + b, then the
    projection."""
    M, b = stacked_system(params, lin)
    new = a_hat.ravel() + params.dt * (b - M @ a_hat.ravel())
    return np.maximum(new.reshape(a_hat.shape), params.a_min)


def delaunay_neighbours(pos: FArray) -> list[list[int]]:
    """Each robot's Delaunay neighbours: the only robots whose bisectors can
    bound its Voronoi cell (and so the only ones with a consensus weight)."""
    n = pos.shape[0]
    nbrs: list[set[int]] = [set() for _ in range(n)]
    for simplex in Delaunay(pos).simplices:
        for a in simplex:
            nbrs[int(a)].update(int(b) for b in simplex if b != a)
    return [sorted(s) for s in nbrs]


@dataclass
class SwarmTrace:
    """A closed-loop run: positions (T + 1, n, 2), a-hat (T + 1, n, m) and the
    mean parameter error mean_i |a_i - a| (T + 1), from the start."""

    positions: FArray
    a_hat: FArray
    a_err: FArray


def run_swarm(
    params: CoverageParams, a_true: FArray, start: FArray, steps: int, integrator: Integrator
) -> SwarmTrace:
    """The continuous mode in closed loop for the whole swarm, in float64: phi =
    K^T a_true measured at each robot, every robot stepped from the same start
    of step (cells, F_i and C_i with its own a-hat, neighbours' a-hat as they
    were), the parameters advanced by ``integrator`` and the positions by
    p+ = C + (p - C) exp(-k dt)."""
    n, m = start.shape[0], params.m
    pos = start.astype(np.float64).copy()
    states = [ref.RobotState.initial(params) for _ in range(n)]
    positions = [pos.copy()]
    a_hist = [np.array([s.a_hat for s in states])]
    decay = np.exp(-params.k_gain * params.dt)
    for _ in range(steps):
        a_now = np.array([s.a_hat for s in states])
        nbrs = delaunay_neighbours(pos)
        lin = SwarmLinear(np.zeros((n, m, m)), np.zeros((n, m, m)), np.zeros((n, m)),
                          np.zeros((n, n)))
        systems: list[tuple[FArray, FArray]] = []
        centroids = np.zeros((n, 2))
        for i, st in enumerate(states):
            ids = nbrs[i]
            cell = ref.voronoi_cell(params, pos[i], pos[ids])
            weight = ref.consensus_weights(params, cell)
            sums = ref.cell_sums(params, cell.polygon, pos[i], st.a_hat, with_moments=True)
            lin.F[i] = ref.f_term(params, sums)
            centroids[i] = sums.centroid
            k = ref.basis(params, pos[i])[0]
            ref.learn_data(params, st, k, float(k @ a_true), pos[i])
            st.steps += 1
            lin.Lam[i], lin.lam[i] = st.Lambda, st.lam
            lin.W[i, ids] = weight
            if integrator == Integrator.JACOBI:
                systems.append(ref.implicit_system(params, st, lin.F[i], weight,
                                                   [a_now[j] for j in ids]))
        lin.W = 0.5 * (lin.W + lin.W.T)
        if integrator == Integrator.JACOBI:
            new = np.array([np.maximum(np.linalg.solve(A, b), params.a_min) for A, b in systems])
        elif integrator == Integrator.EXACT:
            new = exact_step(params, a_now, lin)
        else:
            new = euler_step(params, a_now, lin)
        for st, a in zip(states, new, strict=True):
            st.a_hat = a
        pos = centroids + (pos - centroids) * decay
        positions.append(pos.copy())
        a_hist.append(new.copy())
    a_all = np.array(a_hist)
    a_err = np.linalg.norm(a_all - np.asarray(a_true)[None, None, :], axis=2).mean(axis=1)
    return SwarmTrace(np.array(positions), a_all, a_err)


@dataclass(frozen=True)
class Thesis48:
    """The set-up of Sec. 4.8 in the continuous mode: the unit square, nine
    Gaussians (sigma 0.18) at the centres of a 3 x 3 grid (index 0 lower
    left, 8 upper right), a = [100, 0.1 x 7, 100], a_min = 0.1, K = 3 I,
    dt = 0.01 s, each cell summed on a 7 x 7 grid, edge-length weights (4.23);
    the consensus controller (gamma 100, zeta 50) or the basic one (gamma 300,
    zeta 0); 20 robots uniform in [0.02, 0.98]^2 from ``seed``."""

    params: CoverageParams
    a_true: FArray
    start: FArray


def thesis_4_8(consensus: bool, seed: int = 1, n: int = 20) -> Thesis48:
    mu, sigma = grid_basis(1.0, 3, 0.18)
    a_true = np.full(9, 0.1)
    a_true[0] = a_true[8] = 100.0
    gamma, zeta = (100.0, 50.0) if consensus else (300.0, 0.0)
    params = CoverageParams(
        env=square(1.0), mu=mu, sigma=sigma, gamma=gamma, zeta=zeta, a_min=0.1, pitch=0.01,
        weighting=Weighting.EDGE_LENGTH, mode=Mode.CONTINUOUS, dt=0.01, k_gain=3.0, cell_grid=7,
    )
    start = np.random.default_rng(seed).uniform(0.02, 0.98, size=(n, 2))
    return Thesis48(params, a_true, start)


def main(argv: Sequence[str] | None = None) -> int:
    """Runs the Sec. 4.8 set-up with each integrator asked for and prints
    {integrator: [mean |a_i - a| per step]} as JSON."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--controller", choices=("consensus", "basic"), default="consensus")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--run", action="append", default=[], metavar="INTEGRATOR:STEPS",
                    help="an integrator (jacobi, exact, euler) and its number of steps; repeatable")
    args = ap.parse_args(argv)
    setup = thesis_4_8(args.controller == "consensus", args.seed)
    out: dict[str, list[float]] = {}
    for spec in args.run or ["jacobi:300", "exact:300"]:
        name, _, steps = spec.partition(":")
        trace = run_swarm(setup.params, setup.a_true, setup.start, int(steps or 300),
                          Integrator(name))
        out[name] = [float(v) for v in trace.a_err]
    json.dump(out, sys.stdout)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
