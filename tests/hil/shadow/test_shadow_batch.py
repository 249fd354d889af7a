"""The SwarmBot shadow check (hil/shadow/shadow.py) with a tick's steps
batched into ``step_swarm``, on telemetry made from the float reference
robot by robot: the batched check gives the robot-by-robot check's records
and deviations (to 1e-12), groups the steps by the parameters in force on
each node (a node with its own gain checked with it), takes a node's second
step of a tick after its first, counts failed, incomplete and restarted
steps as before, and gives the same results in its worker process."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest

from hil.problem.coverage_params import CoverageParams
from hil.problem.qformat import FX_ONE
from hil.reference import coverage as ref
from hil.scenarios.scenario import load_coverage
from hil.shadow.shadow import NB_AHAT_USED, NB_VORONOI, Fields, ShadowCheck

FArray = npt.NDArray[np.float64]

N = 6
TICKS = 4
PERIOD_S = 0.5
OWN_GAIN_ROBOT = 4  # its gamma set apart from tick 1 on
RC_FAIL = (2, 3)  # (tick, robot): the node reports rc != 0
NO_AHAT = (3, 5)  # (tick, robot): its COVCTL_AHAT is lost
RESTART = (3, 2)  # (tick, robot): the node restarted (its step count begins again)
TWICE = (3, 6)  # (tick, robot): two steps in one tick


def _fx(v: float) -> int:
    return round(float(v) * FX_ONE)


def _q(v: npt.ArrayLike) -> FArray:
    return np.round(np.asarray(v, dtype=np.float64) * FX_ONE) / FX_ONE


@dataclass
class Node:
    """What the emulated node holds: its state, position and step count."""

    rid: int
    params: CoverageParams
    state: ref.RobotState
    pos: FArray
    steps: int = 0


def _node_step(node: Node, nbs: list[Node], a_true: FArray, ahat_lost: set[int],
               rng: np.random.Generator, rc: int = 0, drop_ahat: bool = False) -> list[Fields]:
    """One step of the node, by ref.step on Q16.16 inputs (its centroid off
    by a few 10 um, as the fixed-point core's is), as its telemetry."""
    p = node.params
    phi = float(_q(ref.phi_hat(p, a_true, node.pos)[0]))
    nb_pos = _q(np.array([n.pos for n in nbs]))
    nb_ah: list[FArray | None] = [None if n.rid in ahat_lost else _q(n.state.a_hat)
                                  for n in nbs]
    node.steps += 1
    k = node.steps
    r = ref.step(p, node.state, node.pos, phi, nb_pos, nb_ah)
    fw_a = _q(r.a_hat)
    node.state.a_hat = fw_a.copy()
    centroid = _q(r.sums.centroid + rng.normal(0.0, 3e-5, 2))
    msgs = [Fields("COVCTL_STEP", {
        "step": k, "rc": rc, "pos_x": _fx(node.pos[0]), "pos_y": _fx(node.pos[1]),
        "phi": _fx(phi), "centroid_x": _fx(centroid[0]), "centroid_y": _fx(centroid[1]),
        "waypoint_x": _fx(centroid[0]), "waypoint_y": _fx(centroid[1]), "n_nb": len(nbs),
        "cell_area": round(r.area * 2.0**32), "cov_flags": 0, "sat_total": 0})]
    for first in range(0, len(nbs), 8):
        part = range(first, min(first + 8, len(nbs)))
        msgs.append(Fields("COVCTL_STEP_NB", {
            "step": k, "first": first, "count": len(part), "id": [nbs[i].rid for i in part],
            "x": [_fx(nb_pos[i, 0]) for i in part], "y": [_fx(nb_pos[i, 1]) for i in part],
            "flags": [(NB_VORONOI if r.cell.voronoi[i] else 0)
                      | (NB_AHAT_USED if nb_ah[i] is not None else 0) for i in part]}))
    for n, ah in zip(nbs, nb_ah, strict=True):
        if ah is not None:
            msgs.append(Fields("COVCTL_NB_AHAT", {"step": k, "id": n.rid,
                                                  "a_hat": [_fx(v) for v in ah]}))
    if not drop_ahat:
        msgs.append(Fields("COVCTL_AHAT", {"step": k, "a_hat": [_fx(v) for v in fw_a]}))
    node.pos = _q(centroid)
    return msgs


Event = tuple[str, Any]  # ("params", (robot, params)) or ("feed", (robot, msgs, t_s))


@pytest.fixture(scope="module")
def run() -> tuple[CoverageParams, CoverageParams, list[Event]]:
    """A few ticks of N nodes' telemetry, with the odd cases of the module
    docstring; the events in the order the harness hands them over."""
    sc = load_coverage("swarmbot-sim16")
    assert sc.a_true is not None
    p = sc.params.quantised()
    own = replace(p, gamma=p.gamma * 4.0)
    rng = np.random.default_rng(15)
    start = _q(sc.start_positions(sc.seed)[:N])
    nodes = [Node(i + 1, p, ref.RobotState.initial(p), start[i]) for i in range(N)]
    events: list[Event] = []
    for tick in range(TICKS):
        t_s = PERIOD_S * (tick + 1)
        if tick == 1:
            n4 = nodes[OWN_GAIN_ROBOT - 1]
            n4.params = own
            events.append(("params", (OWN_GAIN_ROBOT, own)))
        lost = {int(i) for i in rng.choice(np.arange(1, N + 1), 2, replace=False)}
        for node in nodes:
            if (tick, node.rid) == RESTART:
                node.state, node.steps = ref.RobotState.initial(node.params), 0
            others = [n for n in nodes if n is not node]
            before = node.state.copy()
            msgs = _node_step(node, others, sc.a_true, lost, rng,
                              rc=int((tick, node.rid) == RC_FAIL),
                              drop_ahat=(tick, node.rid) == NO_AHAT)
            if (tick, node.rid) == RC_FAIL:  # the step failed: the learning state as before
                node.state = before
            if (tick, node.rid) == TWICE:
                msgs += _node_step(node, others, sc.a_true, lost, rng)
            events.append(("feed", (node.rid, msgs, t_s)))
    return p, own, events


def _check(p: CoverageParams, events: list[Event], batched: bool = True,
           background: bool = False) -> ShadowCheck:
    sc = ShadowCheck(params=p, background=background, batched=batched)
    t_now = None
    for kind, ev in events:
        if kind == "params":
            sc.node_params(*ev)
            continue
        if t_now is not None and ev[2] != t_now:
            sc.flush()  # the end of a tick, as the harness flushes
        t_now = ev[2]
        sc.feed(*ev)
    sc.flush()
    return sc


def test_batched_check_equals_robot_by_robot(run: tuple[CoverageParams, CoverageParams,
                                                        list[Event]]) -> None:
    p, _own, events = run
    got, want = _check(p, events), _check(p, events, batched=False)
    n_steps = N * TICKS + 1  # the second step of TWICE
    # one failed on its node, one incomplete: the rest compared
    assert (got.skipped_rc, got.incomplete, got.restarts, got.failures) == (1, 1, 1, 0)
    assert (want.skipped_rc, want.incomplete, want.restarts, want.failures) == (1, 1, 1, 0)
    assert len(got.deviations) == len(want.deviations) == n_steps - 2
    assert all(d.passed for d in got.deviations)
    for a, b in zip(got.deviations, want.deviations, strict=True):
        assert (a.robot, a.step, a.t_s, a.n_nb, a.passed) == (b.robot, b.step, b.t_s, b.n_nb,
                                                              b.passed)
        for f in ("centroid_m", "a_hat_rel", "a_hat_abs", "area_rel"):
            assert abs(getattr(a, f) - getattr(b, f)) <= 1e-12, (a.robot, a.step, f)
    assert [(d.robot, d.step) for d in got.deviations][-2:] == [(TWICE[1], TICKS),
                                                                (TWICE[1], TICKS + 1)]
    assert len(got.records) == len(want.records) == n_steps - 2
    for ra, rb in zip(got.records, want.records, strict=True):
        assert (ra.robot, ra.step, ra.t_s, ra.voronoi_ids, ra.n_nb) == \
            (rb.robot, rb.step, rb.t_s, rb.voronoi_ids, rb.n_nb)
        for f in ("pos", "waypoint", "centroid", "a_hat"):
            assert np.array_equal(getattr(ra, f), getattr(rb, f))
    for r, st in want.states.items():
        assert np.array_equal(got.states[r].Lambda, st.Lambda), r
        assert np.array_equal(got.states[r].a_hat, st.a_hat), r


def test_a_tick_goes_to_step_swarm_per_parameter_set(
        run: tuple[CoverageParams, CoverageParams, list[Event]],
        monkeypatch: pytest.MonkeyPatch) -> None:
    p, own, events = run
    calls: list[tuple[float, int]] = []
    swarm = ref.step_swarm

    def counted(params: CoverageParams, states: Any, *a: Any, **k: Any) -> Any:
        calls.append((params.gamma, len(states)))
        return swarm(params, states, *a, **k)

    monkeypatch.setattr(ref, "step_swarm", counted)
    sc = _check(p, events)
    assert sc.failures == 0
    g, g4 = p.gamma, own.gamma
    assert calls == [
        (g, 6),  # tick 0: every node, one parameter set
        (g, 5), (g4, 1),  # tick 1: node 4 with its own gain apart
        (g, 4), (g4, 1),  # tick 2: node 3's step failed
        (g, 4), (g4, 1), (g, 1),  # tick 3: node 5 incomplete; node 6's second step apart
    ]


def test_a_node_with_its_own_gain_is_checked_with_it(
        run: tuple[CoverageParams, CoverageParams, list[Event]]) -> None:
    """Checked with the run's gain (its PARAM_VALUEs not passed on), node 4's
    a-hat is off: the gain matters to the check."""
    p, _own, events = run
    assert all(d.passed for d in _check(p, events).deviations)
    wrong = _check(p, [e for e in events if e[0] != "params"])
    assert {d.robot for d in wrong.deviations if not d.passed} == {OWN_GAIN_ROBOT}


def test_the_worker_gives_the_in_process_results(
        run: tuple[CoverageParams, CoverageParams, list[Event]]) -> None:
    p, _own, events = run
    inline, worker = _check(p, events), _check(p, events, background=True)
    assert worker.deviations == inline.deviations
    assert inline.summary() == worker.summary()
