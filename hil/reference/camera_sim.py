"""Closed-loop float reference runs of Algorithm 2 (thesis §6.4-§6.5).

Hovering robots with integrator dynamics (thesis (2.5)) sampled at the
waypoint rate: at every update each live robot computes its Algorithm 2
waypoint from the states it has heard (synchronously, from the same snapshot)
and is assumed to reach it before the next update, as the 1 Hz waypoint /
33 Hz PID time-scale separation of §6.4 intends. Options model the §6.5
simulation: white velocity noise and distance-dependent random link
failures (probability of hearing a robot falls linearly from 1 at distance 0
to 0 at ``comm_range``). Robot failures are removals at given updates.
Deterministic: all randomness comes from ``numpy.random.default_rng(seed)``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from hil.reference.camera import Discretisation, GainState, StepRule, update
from hil.reference.camera_cost import cost_exact
from hil.reference.camera_model import BoolArray, Camera, Environment, FloatArray, Importance

__all__ = ["SimulationResult", "simulate"]


@dataclass(frozen=True)
class SimulationResult:
    """Time series of a run; index ``t`` is the state before update ``t``.

    Attributes:
        states: ``(T + 1, N, d)`` robot states (failed robots frozen).
        alive: ``(T + 1, N)`` which robots take part at each index.
        cost: ``(T + 1,)`` H of eq. (6.6) over the live robots, in the
            camera's units, by :func:`cost_exact`.
    """

    states: FloatArray
    alive: BoolArray
    cost: FloatArray


def simulate(
    initial: npt.ArrayLike,
    env: Environment,
    camera: Camera,
    phi: Importance,
    disc: Discretisation,
    rule: StepRule,
    steps: int,
    *,
    removals: Mapping[int, Sequence[int]] | None = None,
    velocity_noise_std: float = 0.0,
    dt: float = 1.0,
    comm_range: float | None = None,
    seed: int = 0,
    cost_n_arc: int = 256,
) -> SimulationResult:
    """Run ``steps`` Algorithm 2 updates.

    Args:
        initial: ``(N, d)`` initial states.
        removals: ``{t: [robot ids]}``: robots that fail just before index
            ``t`` (so ``cost[t]`` already lacks them).
        velocity_noise_std: standard deviation (m/s) of the white velocity
            noise on x, y, z; the position noise per update is
            ``velocity_noise_std * sqrt(dt)`` (§6.5: 1e-2 m/s, from the
            covariance ``I_3 1e-4 m^2/s^2``).
        dt: waypoint period in seconds (1 s in §6.4).
        comm_range: if given, robot ``i`` hears robot ``j`` at an update
            with probability ``max(0, 1 - |p_i - p_j| / comm_range)``
            (§6.5: 1.5 m), drawn independently per ordered pair.
        seed: seed of the noise and link-failure generator.
        cost_n_arc: polygon resolution of the recorded cost.
    """
    st = np.asarray(initial, dtype=np.float64).reshape(-1, camera.state_dim).copy()
    n = st.shape[0]
    rng = np.random.default_rng(seed)
    rem = {} if removals is None else removals
    alive = np.ones(n, dtype=np.bool_)
    memory: list[GainState | None] = [None] * n
    hist_s = [st.copy()]
    hist_a = [alive.copy()]
    hist_c = [cost_exact(st[alive], env, camera, phi, cost_n_arc)]
    sd = velocity_noise_std * float(np.sqrt(dt))
    for t in range(1, steps + 1):
        nxt = st.copy()
        for i in np.flatnonzero(alive):
            others = [j for j in np.flatnonzero(alive) if j != i]
            if comm_range is not None and others:
                d = np.linalg.norm(st[others, :3] - st[i, :3], axis=1)
                heard = rng.random(len(others)) < np.clip(1.0 - d / comm_range, 0.0, 1.0)
                others = [j for j, h in zip(others, heard, strict=True) if h]
            nxt[i], memory[i] = update(st[i], st[others], env, camera, phi, disc, rule, memory[i])
            if sd > 0.0:
                nxt[i, :3] += rng.normal(0.0, sd, 3)
                nxt[i, 2] = float(np.clip(nxt[i, 2], rule.z_min, rule.z_max))
        st = nxt
        for j in rem.get(t, ()):
            alive[j] = False
        hist_s.append(st.copy())
        hist_a.append(alive.copy())
        hist_c.append(cost_exact(st[alive], env, camera, phi, cost_n_arc))
    return SimulationResult(
        states=np.stack(hist_s), alive=np.stack(hist_a), cost=np.asarray(hist_c)
    )
