"""The shadow check of a HIL run: for every control step of every node, the
float64 reference (hil/reference/coverage.py) re-runs the step on exactly
the inputs that node decoded, as its telemetry reports them (COVCTL_STEP:
position, phi; COVCTL_STEP_NB: the neighbour positions as it computed them
from range and bearing; COVCTL_NB_AHAT: the neighbour a-hats it used), from
the node's own prior a-hat (COVCTL_AHAT), with the coverage parameters the
node reported (PARAM_VALUE).  Per-step deviations are recorded; the run
fails when one exceeds 1 mm (centroid), 0.1 % (a-hat, with a 1e-3 absolute
floor) or 0.1 % (cell area).

The steps of one control tick go to the reference together: the nodes
that stepped at that tick, each with its own decoded inputs, in one
``step_swarm`` call per set of parameters in force (nodes whose parameters
differ, after an operator's PARAM_SET, are their own group; a group of one
is ``step``).  A node's second step in one hand-over waits for its first.
Every record is the one robot-by-robot steps give, to rounding
(tests/hil/shadow/test_shadow_batch.py).

The reference steps are the harness's largest cost, and nothing in the run
depends on their outcome until the run record is written, so by default
they run in a worker process (``python -m hil.shadow.shadow --worker``, started
with no inherited descriptors) fed one batch per tick over a pipe
(``flush``, which the harness calls at the end of each tick): the worker
runs exactly the in-process code on the same decoded fields in the same
batches, so the results are identical (tests/hil/test_hil_speed.py).
``COVCTL_SHADOW_INLINE=1`` or ``ShadowCheck(background=False)`` keeps it
in-process."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np
import numpy.typing as npt

from hil.problem.coverage_params import (
    EDGE_EPS_M,
    CoverageParams,
    DataWeight,
    Integration,
    Law,
    Weighting,
)
from hil.problem.qformat import FX_ONE
from hil.reference import coverage as ref
from hil.scenarios import node_params as npar

FArray = npt.NDArray[np.float64]

CENTROID_TOL_M = 1e-3
A_HAT_REL_TOL = 1e-3
A_HAT_ABS_TOL = 1e-3
AREA_REL_TOL = 1e-3
NB_VORONOI = 2
NB_AHAT_USED = 1


def _fx(v: float) -> float:
    """A PARAM_VALUE of a Q16.16 quantity back to its exact value."""
    return round(float(v) * FX_ONE) / FX_ONE


def params_from_node(values: dict[str, float]) -> CoverageParams:
    """The coverage parameters in force on a node, from its PARAM_VALUEs
    (REAL32 holds every Q16.16 value of these ranges exactly)."""
    n_env = int(values[npar.ENV_N])
    m = int(values[npar.BAS_M])
    env = np.array([[_fx(values[npar.ENV_X[k]]), _fx(values[npar.ENV_Y[k]])]
                    for k in range(n_env)])
    mu = np.array([[_fx(values[npar.BAS_X[k]]), _fx(values[npar.BAS_Y[k]])] for k in range(m)])
    sigma = np.array([_fx(values[npar.BAS_S[k]]) for k in range(m)])
    return CoverageParams(
        env=env, mu=mu, sigma=sigma, gamma=_fx(values[npar.COVERAGE["gamma"]]),
        zeta=_fx(values[npar.COVERAGE["zeta"]]), a_min=_fx(values[npar.COVERAGE["a_min"]]),
        pitch=_fx(values[npar.COVERAGE["pitch"]]),
        weighting=Weighting(int(values[npar.COV_WEIGHTING])),
        forget_shift=int(values[npar.COV_FORGET]),
        integration=Integration(int(values[npar.COV_INTEGRATION])),
        law=Law(int(values[npar.COV_LAW])),
        data_weight=DataWeight(int(values[npar.COV_DATA_WEIGHT])),
    )


#: PARAM_VALUE names whose change changes what the shadow check computes
SHADOW_PARAM_PREFIXES = ("COV_", "ENV_", "BAS_")
SHADOW_PARAMS = frozenset(n for n in npar.SPEC.names if n.startswith(SHADOW_PARAM_PREFIXES))


def same_params(p: CoverageParams, q: CoverageParams) -> bool:
    """Field-wise equality (the arrays exactly)."""
    return (p.env.shape == q.env.shape and bool(np.array_equal(p.env, q.env))
            and p.mu.shape == q.mu.shape and bool(np.array_equal(p.mu, q.mu))
            and bool(np.array_equal(p.sigma, q.sigma)) and p.gamma == q.gamma
            and p.zeta == q.zeta and p.a_min == q.a_min and p.pitch == q.pitch
            and p.weighting == q.weighting and p.forget_shift == q.forget_shift
            and p.integration == q.integration and p.law == q.law
            and p.data_weight == q.data_weight and p.mode == q.mode and p.dt == q.dt
            and p.k_gain == q.k_gain and p.cell_grid == q.cell_grid)


@dataclass
class Deviation:
    robot: int
    step: int
    t_s: float
    centroid_m: float
    a_hat_rel: float
    a_hat_abs: float
    area_rel: float
    n_nb: int
    passed: bool


@dataclass
class StepRecord:
    """What one node step reported, for the run's time series."""

    robot: int
    step: int
    t_s: float
    pos: FArray
    waypoint: FArray
    centroid: FArray
    a_hat: FArray
    voronoi_ids: list[int]
    n_nb: int
    flags: int
    sat_total: int


@dataclass
class _Job:
    """One node step ready for the reference: what the node decoded."""

    robot: int
    t_s: float
    st: Any  # its COVCTL_STEP
    params: CoverageParams
    state: ref.RobotState
    pos: FArray
    phi: float
    nb_pos: FArray
    nb_ah: list[FArray | None]
    ids: list[int]
    vor: list[bool]
    fw_a: FArray


STEP_TYPES = frozenset({"COVCTL_STEP", "COVCTL_STEP_NB", "COVCTL_NB_AHAT", "COVCTL_AHAT"})
INLINE_ENV = "COVCTL_SHADOW_INLINE"
REPO = Path(__file__).resolve().parents[2]


class Fields:
    """A decoded message's type and fields, without pymavlink's object (what
    the shadow check reads of a message; picklable, for the worker)."""

    def __init__(self, mtype: str, fields: dict[str, Any]) -> None:
        self.mtype = mtype
        self.__dict__.update(fields)

    def get_type(self) -> str:
        return self.mtype

    @classmethod
    def of(cls, m: Any) -> Fields:
        if isinstance(m, Fields):
            return m
        return cls(m.get_type(), {k: getattr(m, k) for k in m.get_fieldnames()})


class ShadowError(RuntimeError):
    """The shadow check's worker process failed."""


_RESULT_FIELDS = ("states", "last_step", "deviations", "records", "skipped_rc", "ambiguous",
                  "incomplete", "restarts", "failures")
_STATE_FIELDS = ("states", "last_step", "robot_params", "batched")


class ShadowCheck:
    """The shadow check of every node of a run."""

    def __init__(self, params: CoverageParams | None = None,
                 background: bool | None = None, batched: bool = True) -> None:
        self._params = params
        # False: every step by ref.step on its own (the robot-by-robot check
        # the batched one is tested against)
        self.batched = batched
        # a node whose parameters differ from the run's (an operator's
        # PARAM_SET of a gain, say): the ones that node echoed
        self.robot_params: dict[int, CoverageParams] = {}
        self.param_changes = 0  # times a node's parameters in force changed mid-run
        self.states: dict[int, ref.RobotState] = {}
        self.last_step: dict[int, int] = {}
        self._deviations: list[Deviation] = []
        self._records: list[StepRecord] = []
        self.skipped_rc = 0  # steps the node reported as failed (rc != 0)
        self.ambiguous = 0  # a ~EDGE_EPS edge decided differently: not compared
        self.incomplete = 0  # telemetry of a step missing a part
        self.restarts = 0
        self.failures = 0
        self.background = (os.environ.get(INLINE_ENV, "") in ("", "0")
                           if background is None else background)
        self._worker: subprocess.Popen[bytes] | None = None
        self._batch: list[tuple[int, list[Any], float]] = []

    # ------------------------------------------------------------ state
    @property
    def params(self) -> CoverageParams | None:
        return self._params

    @params.setter
    def params(self, p: CoverageParams | None) -> None:
        self._sync()
        self._params = p

    def node_params(self, robot: int, p: CoverageParams) -> None:
        """The parameters now in force on one node (from its PARAM_VALUE
        echoes): its later steps are checked with them.  Takes effect in
        order with the steps fed so far."""
        now = self.robot_params.get(robot, self._params)
        if now is not None and same_params(now, p):
            return
        self.param_changes += 1
        self.flush()  # the steps fed so far with the parameters they had
        if self._params is not None and same_params(self._params, p):
            self.robot_params.pop(robot, None)
        else:
            self.robot_params[robot] = p
        if self._worker is not None:
            self._send(("params", robot, self.robot_params.get(robot)))

    @property
    def deviations(self) -> list[Deviation]:
        self._sync()
        return self._deviations

    @property
    def records(self) -> list[StepRecord]:
        self._sync()
        return self._records

    def state(self, robot: int) -> ref.RobotState:
        p = self.robot_params.get(robot, self._params)
        assert p is not None
        if robot not in self.states:
            self.states[robot] = ref.RobotState.initial(p)
        return self.states[robot]

    # ------------------------------------------------------------ input
    def feed(self, robot: int, msgs: list[Any], t_s: float) -> None:
        """One tick's messages from one node (checked at the next ``flush``)."""
        if not any(m.get_type() == "COVCTL_STEP" for m in msgs):
            return
        if self._params is None:
            raise RuntimeError("shadow check: the node's parameters are not known")
        self._batch.append((robot, [m for m in msgs if m.get_type() in STEP_TYPES], t_s))

    # ------------------------------------------------------------ worker
    def flush(self) -> None:
        """Hands the steps fed so far (a tick's, called at its end) to the
        reference: to the worker (started on first use), or in-process now."""
        if not self._batch:
            return
        if not self.background:
            batch, self._batch = self._batch, []
            self._check(batch)
            return
        if self._worker is None:
            self._worker = subprocess.Popen(
                [sys.executable, "-m", "hil.shadow.shadow", "--worker"], stdin=subprocess.PIPE,
                stdout=subprocess.PIPE, close_fds=True, cwd=REPO)
            self._send(("start", self._params, {k: getattr(self, k) for k in _STATE_FIELDS}))
        self._send(("feed", [(robot, [Fields.of(m) for m in msgs], t_s)
                             for robot, msgs, t_s in self._batch]))
        self._batch = []

    def _send(self, obj: object) -> None:
        assert self._worker is not None and self._worker.stdin is not None
        try:
            pickle.dump(obj, self._worker.stdin, protocol=pickle.HIGHEST_PROTOCOL)
            self._worker.stdin.flush()
        except BrokenPipeError as e:
            raise ShadowError(f"shadow check worker (pid {self._worker.pid}) "
                              f"exited early with status {self._worker.wait()}") from e

    def _sync(self) -> None:
        """Waits for the worker's results and takes them over (the check then
        goes on in-process until the next batch starts a new worker)."""
        self.flush()
        w = self._worker
        if w is None:
            return
        self._worker = None
        assert w.stdout is not None
        self._send_to(w, ("done",))
        try:
            kind, res = pickle.load(w.stdout)
        except EOFError as e:
            raise ShadowError(f"shadow check worker (pid {w.pid}) exited with status "
                              f"{w.wait()} without its results") from e
        w.wait()
        if kind != "ok":
            raise ShadowError(f"shadow check worker failed:\n{res}")
        self.states, self.last_step = res["states"], res["last_step"]
        self._deviations += res["deviations"]
        self._records += res["records"]
        for k in ("skipped_rc", "ambiguous", "incomplete", "restarts", "failures"):
            setattr(self, k, getattr(self, k) + res[k])

    @staticmethod
    def _send_to(w: subprocess.Popen[bytes], obj: object) -> None:
        assert w.stdin is not None
        try:
            pickle.dump(obj, w.stdin, protocol=pickle.HIGHEST_PROTOCOL)
            w.stdin.close()
        except BrokenPipeError:
            pass  # reported by the missing results

    def close(self) -> None:
        """Ends a worker whose results are no longer wanted."""
        w, self._worker = self._worker, None
        if w is not None:
            w.kill()
            w.wait()

    def _check(self, batch: list[tuple[int, list[Any], float]]) -> None:
        """A batch's steps in order, those of one tick (each node once) to the
        reference together."""
        pending: list[_Job] = []
        for robot, msgs, t_s in batch:
            for st in msgs:
                if st.get_type() != "COVCTL_STEP":
                    continue
                if pending and (pending[-1].t_s != t_s or any(j.robot == robot for j in pending)):
                    self._run(pending)
                    pending = []
                job = self._prepare(robot, st, msgs, t_s)
                if job is not None:
                    pending.append(job)
        self._run(pending)

    def _prepare(self, robot: int, st: Any, msgs: list[Any], t_s: float) -> _Job | None:
        """One node step's inputs as the node decoded them, or None for a
        step not compared (failed on the node, or its telemetry incomplete)."""
        p = self.robot_params.get(robot, self._params)
        assert p is not None
        k = int(st.step)
        if k <= self.last_step.get(robot, 0):
            # the node restarted: its learning state began again
            self.states[robot] = ref.RobotState.initial(p)
            self.restarts += 1
        self.last_step[robot] = k
        if st.rc != 0:
            self.skipped_rc += 1
            return None
        nbs = sorted((m for m in msgs if m.get_type() == "COVCTL_STEP_NB" and m.step == k),
                     key=lambda m: m.first)
        ahs = {m.id: m for m in msgs if m.get_type() == "COVCTL_NB_AHAT" and m.step == k}
        own = [m for m in msgs if m.get_type() == "COVCTL_AHAT" and m.step == k]
        ids: list[int] = []
        nb_pos: list[list[float]] = []
        nb_ah: list[FArray | None] = []
        vor: list[bool] = []
        missing = 0
        for msg in nbs:
            for i in range(msg.count):
                ids.append(int(msg.id[i]))
                nb_pos.append([msg.x[i] / FX_ONE, msg.y[i] / FX_ONE])
                vor.append(bool(msg.flags[i] & NB_VORONOI))
                a = ahs.get(msg.id[i]) if msg.flags[i] & NB_AHAT_USED else None
                missing += int(bool(msg.flags[i] & NB_AHAT_USED) and a is None)
                nb_ah.append(None if a is None else np.array(a.a_hat[: p.m]) / FX_ONE)
        if len(ids) != st.n_nb or not own or missing:
            self.incomplete += 1
            return None
        return _Job(robot, t_s, st, p, self.state(robot), np.array([st.pos_x, st.pos_y]) / FX_ONE,
                    st.phi / FX_ONE, np.array(nb_pos).reshape(-1, 2), nb_ah, ids, vor,
                    np.array(own[0].a_hat[: p.m]) / FX_ONE)

    def _run(self, jobs: list[_Job]) -> None:
        """The reference steps of ``jobs`` (each node once): one ``step_swarm``
        per set of parameters (``step`` for a set of one), then each compared
        in order."""
        groups: list[tuple[CoverageParams, list[int]]] = []
        for i, j in enumerate(jobs):
            g = next((g for g in groups if g[0] is j.params or same_params(g[0], j.params)),
                     None) if self.batched else None
            if g is None:
                groups.append((j.params, [i]))
            else:
                g[1].append(i)
        results: dict[int, ref.StepResult] = {}
        for p, idx in groups:
            if len(idx) == 1:
                j = jobs[idx[0]]
                results[idx[0]] = ref.step(p, j.state, j.pos, j.phi, j.nb_pos, j.nb_ah)
                continue
            got = ref.step_swarm(p, [jobs[i].state for i in idx],
                                 np.array([jobs[i].pos for i in idx]),
                                 [jobs[i].phi for i in idx], [jobs[i].nb_pos for i in idx],
                                 [jobs[i].nb_ah for i in idx])
            results.update(zip(idx, got, strict=True))
        for i, j in enumerate(jobs):
            self._compare(j, results[i])

    def _compare(self, j: _Job, r: ref.StepResult) -> None:
        """A node step's record, and its deviations from the reference step."""
        st, k, t_s = j.st, int(j.st.step), j.t_s
        centroid = np.array([st.centroid_x, st.centroid_y]) / FX_ONE
        self._records.append(StepRecord(
            j.robot, k, t_s, j.pos, np.array([st.waypoint_x, st.waypoint_y]) / FX_ONE, centroid,
            j.fw_a.copy(), [i for i, v in zip(j.ids, j.vor, strict=True) if v], len(j.ids),
            int(st.cov_flags), int(st.sat_total)))
        j.state.a_hat = j.fw_a.copy()  # continue from the node's own state
        fw_a = j.fw_a
        if not np.array_equal(np.array(j.vor, dtype=bool), r.cell.voronoi):
            amb = np.abs(r.cell.edge_len - EDGE_EPS_M) < 1e-4
            if np.any((np.array(j.vor, dtype=bool) != r.cell.voronoi) & ~amb):
                self.failures += 1
                self._deviations.append(Deviation(j.robot, k, t_s, float("nan"), float("nan"),
                                                 float("nan"), float("nan"), len(j.ids), False))
            else:
                self.ambiguous += 1
            return
        dc = float(np.hypot(*(centroid - r.sums.centroid)))
        err = np.abs(fw_a - r.a_hat)
        rel = err / np.maximum(np.abs(r.a_hat), 1e-300)
        area = st.cell_area / 2.0**32
        da = abs(area - r.area) / r.area if r.area > 0 else 0.0
        a_bad = bool(np.any((rel > A_HAT_REL_TOL) & (err > A_HAT_ABS_TOL)))
        ok = dc <= CENTROID_TOL_M and not a_bad and da <= AREA_REL_TOL
        if not ok:
            self.failures += 1
        self._deviations.append(Deviation(j.robot, k, t_s, dc, float(rel.max()), float(err.max()),
                                         da, len(j.ids), ok))

    @property
    def steps_compared(self) -> int:
        return sum(1 for d in self.deviations if np.isfinite(d.centroid_m))

    @property
    def passed(self) -> bool:
        self._sync()
        return self.failures == 0 and self.incomplete == 0 and self.steps_compared > 0

    def summary(self) -> dict[str, Any]:
        self._sync()
        ok = [d for d in self.deviations if np.isfinite(d.centroid_m)]

        def worst(attr: str) -> dict[str, Any]:
            if not ok:
                return {"value": None}
            d = max(ok, key=lambda x: getattr(x, attr))
            return {"value": getattr(d, attr), "robot": d.robot, "step": d.step}

        return {
            "steps_compared": self.steps_compared,
            "nodes_compared": len({d.robot for d in ok}),
            "max_centroid_dev_m": worst("centroid_m"),
            "max_a_hat_rel": worst("a_hat_rel"),
            "max_a_hat_abs": worst("a_hat_abs"),
            "max_area_rel": worst("area_rel"),
            "failures": self.failures,
            "ambiguous_voronoi_steps": self.ambiguous,
            "incomplete_telemetry_steps": self.incomplete,
            "failed_steps_rc": self.skipped_rc,
            "restarts_seen": self.restarts,
            "node_param_changes": self.param_changes,
            "tolerances": {"centroid_m": CENTROID_TOL_M, "a_hat_rel": A_HAT_REL_TOL,
                           "a_hat_abs": A_HAT_ABS_TOL, "area_rel": AREA_REL_TOL},
            "passed": self.passed,
        }


def _worker(inp: IO[bytes], out: IO[bytes]) -> int:
    """The worker's loop: ("start", params, state), ("feed", batch)...,
    ("done",); answers ("ok", results) or ("error", traceback)."""
    import traceback

    sc = ShadowCheck(background=False)
    try:
        while True:
            try:
                msg = pickle.load(inp)
            except EOFError:
                return 1  # the harness went away without asking for the results
            if msg[0] == "start":
                sc._params = msg[1]
                for k in _STATE_FIELDS:
                    setattr(sc, k, msg[2][k])
            elif msg[0] == "params":
                if msg[2] is None:
                    sc.robot_params.pop(msg[1], None)
                else:
                    sc.robot_params[msg[1]] = msg[2]
            elif msg[0] == "feed":
                sc._check(msg[1])
            else:
                res = {k: getattr(sc, "_" + k if k in ("deviations", "records") else k)
                       for k in _RESULT_FIELDS}
                pickle.dump(("ok", res), out, protocol=pickle.HIGHEST_PROTOCOL)
                out.flush()
                return 0
    except Exception:
        pickle.dump(("error", traceback.format_exc()), out)
        out.flush()
        return 1


if __name__ == "__main__":
    if sys.argv[1:] != ["--worker"]:
        sys.exit("usage: python -m hil.shadow.shadow --worker (started by the HIL harness)")
    # the classes of the results must be hil.shadow.shadow's, not __main__'s
    from hil.shadow import shadow

    sys.exit(shadow._worker(sys.stdin.buffer, sys.stdout.buffer))
