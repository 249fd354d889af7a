"""Algorithm 1's implementations side by side in one run: one step of all the
robots of swarmbot-sim16 (16 robots, every other robot a neighbour, the
scenario's pitch) by the fixed-point core through its ctypes binding
(hil/bindings/coverage_core.py), by the first float64 reference
(hil/reference/coverage_slow.py, shapely per point and per row) and by the
vectorised one (hil/reference/coverage.py), robot by robot (``step``, as
the HIL's shadow check calls it) and all robots in one call (``step_swarm``),
on identical inputs: the
scenario's seeded start positions, phi from its true a, the neighbours'
a-hat the truth.  Prints milliseconds of one whole-swarm step (the best of
--repeat runs of --number steps each, in CPU time of this process, with
OpenBLAS held to one thread: one core; compare rows of one run) and the
ratios, and the largest difference of the references' waypoints and
a-hat."""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # one core (before numpy loads)

import argparse
import sys
import time
from collections.abc import Callable, Sequence

import numpy as np
import numpy.typing as npt

from hil.bindings.coverage_core import CoverageRobot
from hil.problem.qformat import FX_ONE, quantise, to_fx
from hil.reference import coverage as fast
from hil.reference import coverage_slow as slow
from hil.scenarios.scenario import load_coverage
from tools.bench import table

FArray = npt.NDArray[np.float64]


def _best_ms(run: Callable[[], object], number: int, repeat: int) -> float:
    """Best over repeat of the mean CPU time of number calls, in ms."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.process_time()
        for _ in range(number):
            run()
        best = min(best, (time.process_time() - t0) / number)
    return 1e3 * best


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("--scenario", default="swarmbot-sim16")
    ap.add_argument("--number", type=int, default=10, help="swarm steps per timing")
    ap.add_argument("--repeat", type=int, default=7, help="timings (the best is kept)")
    args = ap.parse_args(argv)
    sc = load_coverage(args.scenario)
    if sc.a_true is None:
        raise SystemExit(f"{args.scenario}: no true a to measure phi from")
    p = sc.params.quantised()
    pos = quantise(sc.start_positions())
    n = pos.shape[0]
    a_true = sc.a_true
    phi = [to_fx(float(fast.phi_hat(p, a_true, pos[i])[0])) / FX_ONE for i in range(n)]
    a_fx = [to_fx(max(p.a_min, a)) for a in a_true]
    nb_ahat: list[FArray | None] = [np.array(a_fx, dtype=np.float64) / FX_ONE] * (n - 1)
    others = [np.delete(pos, i, axis=0) for i in range(n)]
    cores = [CoverageRobot(p) for _ in range(n)]
    start = fast.RobotState.initial(p)

    def core_step() -> None:
        for i, c in enumerate(cores):
            c.step(pos[i], phi[i], others[i], [a_fx] * (n - 1))

    def ref_step(mod: object) -> Callable[[], list[fast.StepResult]]:
        step = mod.step  # type: ignore[attr-defined]

        def run() -> list[fast.StepResult]:
            return [step(p, start.copy(), pos[i], phi[i], others[i], nb_ahat) for i in range(n)]

        return run

    def swarm_step() -> list[fast.StepResult]:
        return fast.step_swarm(p, [start.copy() for _ in range(n)], pos, phi, others,
                               [nb_ahat] * n)

    rows = [("fixed-point core (ctypes)", core_step),
            ("float64 reference, first (shapely)", ref_step(slow)),
            ("float64 reference, vectorised, robot by robot", ref_step(fast)),
            ("float64 reference, vectorised, whole swarm", swarm_step)]
    times = {name: _best_ms(run, args.number, args.repeat) for name, run in rows}
    core_ms = times[rows[0][0]]
    slow_ms = times[rows[1][0]]
    print(f"Algorithm 1, one step of all {n} robots of {args.scenario} "
          f"({n - 1} neighbours each, pitch {p.pitch:.4f} m, m = {p.m}); "
          f"best of {args.repeat} x {args.number} steps")
    print(table(["implementation", "ms / swarm step", "us / robot", "x core", "x first ref"],
                [[name, f"{ms:.3f}", f"{1e3 * ms / n:.0f}", f"{ms / core_ms:.1f}",
                  f"{ms / slow_ms:.3f}"] for name, ms in times.items()]))
    rs = ref_step(slow)()
    for label, rf in (("robot by robot", ref_step(fast)()), ("whole swarm", swarm_step())):
        dw = max(float(np.abs(a.waypoint - b.waypoint).max()) for a, b in zip(rs, rf, strict=True))
        da = max(float((np.abs(a.a_hat - b.a_hat) / np.abs(a.a_hat)).max())
                 for a, b in zip(rs, rf, strict=True))
        print(f"vectorised ({label}) vs first reference: waypoints within {dw:.2e} m, "
              f"a-hat within {da:.2e} relative")
    return 0


if __name__ == "__main__":
    sys.exit(main())
