"""Closed-loop Algorithm 1 swarm runs with integrator dynamics.

Runs either the firmware core (through ctypes) or the float64 reference for N
robots.  Each step is synchronous: every robot reads the positions and a-hat
vectors of the others as they were at the start of the step (neighbours within
sensing range), computes its step, then all robots move with
``p <- p + k_p (w - p)``, limited to ``max_step`` metres per step; with
``motion = "exact"`` (the continuous-time controller of Sec. 4.8, whose
waypoint is already (4.10) integrated over the step) they move to the waypoint.

The sensory function is phi(q) = K(q)^T a_true (the matching condition of
Assumption 4.1), so the true centroid, the parameter error and the position
error to the true centroid are all known.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from shapely.geometry import Polygon

from hil.bindings.coverage_core import CoreStep, CoverageRobot
from hil.problem.coverage_params import EDGE_EPS_M, CoverageParams
from hil.problem.qformat import FX_ONE, quantise, to_fx
from hil.reference import coverage as ref

FArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class SwarmSetup:
    """A closed-loop coverage experiment."""

    params: CoverageParams
    a_true: FArray
    start: FArray  # n x 2 initial positions
    steps: int
    k_p: float = 0.5
    max_step: float = 0.05
    sensing_range: float = float("inf")
    motion: str = "integrator"  # or "exact": p <- waypoint
    dt: float = 1.0  # seconds per step (time axes, time-weighted integrals)

    @property
    def n(self) -> int:
        return int(self.start.shape[0])


@dataclass
class ShadowStats:
    """Per-step comparison of firmware steps with the reference run on exactly
    the inputs the firmware received (and the firmware's own prior state)."""

    steps_compared: int = 0
    max_centroid_dev_m: float = 0.0
    max_a_hat_abs: float = 0.0
    max_a_hat_rel: float = 0.0
    max_area_rel: float = 0.0
    failures: int = 0  # steps beyond the tolerances below
    neighbour_mismatches: int = 0  # steps where a ~1 mm edge decided differently

    CENTROID_TOL_M = 1e-3
    A_HAT_REL_TOL = 1e-3
    A_HAT_ABS_TOL = 1e-3
    AREA_REL_TOL = 1e-3

    @property
    def passed(self) -> bool:
        return self.failures == 0

    def as_dict(self) -> dict[str, float | int | bool | dict[str, float]]:
        return {
            "steps_compared": self.steps_compared,
            "max_centroid_dev_m": self.max_centroid_dev_m,
            "max_a_hat_abs": self.max_a_hat_abs,
            "max_a_hat_rel": self.max_a_hat_rel,
            "max_area_rel": self.max_area_rel,
            "failures": self.failures,
            "neighbour_mismatches": self.neighbour_mismatches,
            "tolerances": {
                "centroid_m": self.CENTROID_TOL_M,
                "a_hat_rel": self.A_HAT_REL_TOL,
                "a_hat_abs": self.A_HAT_ABS_TOL,
                "area_rel": self.AREA_REL_TOL,
            },
            "passed": self.passed,
        }


def shadow_step(
    stats: ShadowStats,
    robot: CoverageRobot,
    prior: ref.RobotState,
    res: CoreStep,
    pos: FArray,
    phi: float,
    nb_pos: FArray,
    nb_ahat_fx: list[list[int]],
) -> None:
    """Run the reference from the firmware's prior state on the same inputs and
    record how far the firmware's step was from it."""
    p = robot.params
    nb_ref: list[FArray | None] = [np.asarray(a, dtype=np.float64) / FX_ONE for a in nb_ahat_fx]
    r = ref.step(p, prior, pos, phi, nb_pos, nb_ref)
    n = nb_pos.shape[0]
    stats.steps_compared += 1
    if not np.array_equal(res.voronoi[:n], r.cell.voronoi):
        stats.neighbour_mismatches += 1
        ambiguous = np.abs(r.cell.edge_len - EDGE_EPS_M) < 1e-4
        if np.any((res.voronoi[:n] != r.cell.voronoi) & ~ambiguous):
            stats.failures += 1
        return
    dc = float(np.hypot(*(res.waypoint - r.waypoint)))
    err = np.abs(res.a_hat - r.a_hat)
    rel = err / np.maximum(np.abs(r.a_hat), 1e-300)
    da = abs(res.cell_area - r.area) / r.area if r.area > 0 else 0.0
    stats.max_centroid_dev_m = max(stats.max_centroid_dev_m, dc)
    stats.max_a_hat_abs = max(stats.max_a_hat_abs, float(err.max()))
    stats.max_a_hat_rel = max(stats.max_a_hat_rel, float(rel.max()))
    stats.max_area_rel = max(stats.max_area_rel, da)
    a_bad = np.any((rel > stats.A_HAT_REL_TOL) & (err > stats.A_HAT_ABS_TOL))
    if dc > stats.CENTROID_TOL_M or a_bad or da > stats.AREA_REL_TOL:
        stats.failures += 1


def mirrored_state(robot: CoverageRobot) -> ref.RobotState:
    """The firmware robot's learning state as a reference state."""
    a, Lam, lam, steps = robot.learning_state()
    return ref.RobotState(a_hat=a.copy(), Lambda=Lam, lam=lam, steps=steps,
                          prev_pos=robot.prev_pos)


@dataclass
class SwarmRun:
    """Time series of one run (T steps, N robots, m basis functions)."""

    positions: FArray  # (T + 1, N, 2)
    waypoints: FArray  # (T, N, 2)
    a_hat: FArray  # (T, N, m), after each step
    mass: FArray  # (T, N)
    centroids: FArray  # (T, N, 2): the estimated centroids C_hat of the step
    # (T, N): a~^T Lambda a~ after each step (Lambda in samples: times dt it is
    # the integrated phi error (4.21) of Fig. 4-6(a))
    phi_error: FArray
    cells: list[list[FArray]]  # final cells per robot (last step)
    neighbours: list[list[list[int]]]  # per step, per robot: Voronoi neighbour ids
    saturations: npt.NDArray[np.int64]  # (N,) total saturation events (firmware)
    flags: list[set[str]]  # union of flags per step
    shadow: ShadowStats | None = None
    # step -> every robot's learning state before that step (run_firmware's
    # snapshot_every), for a reference run restarted from them
    snapshots: dict[int, list[ref.RobotState]] = field(default_factory=dict)


def phi_true(params: CoverageParams, a_true: FArray, q: FArray) -> float:
    """The simulated sensory function at q (Sec. 5.3.1: noiseless)."""
    return float(ref.phi_hat(params, a_true, q)[0])


def in_range(pos: FArray, i: int, sensing_range: float) -> list[int]:
    """Indices of the robots other than i within sensing range of robot i."""
    d = np.hypot(*(pos - pos[i]).T)
    return [j for j in range(pos.shape[0]) if j != i and d[j] <= sensing_range]


def _move(p: FArray, w: FArray, setup: SwarmSetup) -> FArray:
    if setup.motion == "exact":
        return w.copy()
    k_p, max_step = setup.k_p, setup.max_step
    d = k_p * (w - p)
    n = float(np.hypot(d[0], d[1]))
    if n > max_step:
        d *= max_step / n
    return p + d


ProgressFn = Callable[[int, int], None]


def run_firmware(
    setup: SwarmSetup, progress: ProgressFn | None = None, shadow: bool = False,
    snapshot_every: int = 0,
) -> SwarmRun:
    """Closed loop with the fixed-point core for every robot.  With ``shadow``,
    every step is also run by the reference on the firmware's inputs and prior
    state, and the deviations are collected in ``run.shadow``.  With
    ``snapshot_every = W > 0`` the robots' learning states before every W-th
    step are kept in ``run.snapshots`` (for ``run_reference(restart=...)``)."""
    params = setup.params
    robots = [CoverageRobot(params) for _ in range(setup.n)]
    pos = setup.start.astype(np.float64).copy()
    T, N, m = setup.steps, setup.n, params.m
    out = _empty_run(T, N, m, pos)
    stats = ShadowStats() if shadow else None
    for t in range(T):
        if snapshot_every > 0 and t % snapshot_every == 0:
            out.snapshots[t] = [mirrored_state(r) for r in robots]
        shared = [r.a_hat_fx for r in robots]
        qpos = quantise(pos)
        results = []
        for i, r in enumerate(robots):
            ids = in_range(qpos, i, setup.sensing_range)
            phi = to_fx(phi_true(params, setup.a_true, qpos[i])) / FX_ONE
            nb_ah = [shared[j] for j in ids]
            prior = mirrored_state(r) if stats is not None else None
            res = r.step(qpos[i], phi, qpos[ids], nb_ah)
            if stats is not None and prior is not None:
                shadow_step(stats, r, prior, res, qpos[i], phi, qpos[ids], nb_ah)
            results.append(res)
            out.waypoints[t, i] = res.waypoint
            out.a_hat[t, i] = res.a_hat
            out.mass[t, i] = res.mass
            out.centroids[t, i] = res.centroid
            _, lam_i, _, _ = r.learning_state()
            at = res.a_hat - setup.a_true
            out.phi_error[t, i] = float(at @ lam_i @ at)
            out.neighbours[t].append([ids[k] for k in range(len(ids)) if res.voronoi[k]])
            out.flags[t] |= res.flags
        for i in range(N):
            pos[i] = _move(pos[i], out.waypoints[t, i], setup)
        out.positions[t + 1] = pos
        if t == T - 1:
            out.cells = [[res.cell for res in results]]
        if progress is not None:
            progress(t + 1, T)
    out.saturations = np.array([r.saturations for r in robots], dtype=np.int64)
    out.shadow = stats
    return out


def run_reference(setup: SwarmSetup, progress: ProgressFn | None = None,
                  restart: SwarmRun | None = None) -> SwarmRun:
    """The same closed loop with the float64 reference for every robot.  With
    ``restart`` (a firmware run with snapshots), the swarm is put back on the
    firmware's positions and learning states at every snapshot's step, so
    each stretch between snapshots is the reference's own closed loop from
    where the firmware was (``positions[t]`` at a snapshot's step is where
    the stretch before it ended, before the restart)."""
    params = setup.params
    states = [ref.RobotState.initial(params) for _ in range(setup.n)]
    pos = setup.start.astype(np.float64).copy()
    T, N, m = setup.steps, setup.n, params.m
    out = _empty_run(T, N, m, pos)
    for t in range(T):
        if restart is not None and t > 0 and t in restart.snapshots:
            pos = restart.positions[t].copy()
            states = [s.copy() for s in restart.snapshots[t]]
        shared = [s.a_hat.copy() for s in states]
        results = []
        for i, s in enumerate(states):
            ids = in_range(pos, i, setup.sensing_range)
            phi = phi_true(params, setup.a_true, pos[i])
            nb_ah: list[FArray | None] = [shared[j] for j in ids]
            res = ref.step(params, s, pos[i], phi, pos[ids], nb_ah)
            results.append(res)
            out.waypoints[t, i] = res.waypoint
            out.a_hat[t, i] = res.a_hat
            out.mass[t, i] = res.sums.mass
            out.centroids[t, i] = res.sums.centroid
            at = res.a_hat - setup.a_true
            out.phi_error[t, i] = float(at @ s.Lambda @ at)
            out.neighbours[t].append([ids[k] for k in range(len(ids)) if res.cell.voronoi[k]])
            out.flags[t] |= res.flags
        for i in range(N):
            pos[i] = _move(pos[i], out.waypoints[t, i], setup)
        out.positions[t + 1] = pos
        if t == T - 1:
            out.cells = [[_poly_xy(res.cell.polygon) for res in results]]
        if progress is not None:
            progress(t + 1, T)
    return out


def _poly_xy(p: Polygon) -> FArray:
    if p.is_empty:
        return np.zeros((0, 2))
    return np.asarray(p.exterior.coords)[:-1]


def _empty_run(T: int, N: int, m: int, pos: FArray) -> SwarmRun:
    positions = np.zeros((T + 1, N, 2))
    positions[0] = pos
    return SwarmRun(
        positions=positions,
        waypoints=np.zeros((T, N, 2)),
        a_hat=np.zeros((T, N, m)),
        mass=np.zeros((T, N)),
        centroids=np.zeros((T, N, 2)),
        phi_error=np.zeros((T, N)),
        cells=[],
        neighbours=[[] for _ in range(T)],
        saturations=np.zeros(N, dtype=np.int64),
        flags=[set() for _ in range(T)],
    )
