"""The SwarmBot node's input freshness (firmware/node/swarmbot.c,
protocol/params/swarmbot.toml): NODE_PHI_TO_MS and NODE_NB_TO_MS, on the
host node in lockstep (tests/node/harness.py).

An input is stamped with the node's time when it arrives (the lockstep
tick before it); at a control step (every NODE_PERIOD_MS, 500 ms) it is
fresh while its age is at most the timeout.  A phi older than
NODE_PHI_TO_MS: no step at all (the node flags PHI_STALE and neither
learns nor moves its waypoint; no COVCTL_STEP, no a-hat); a neighbour's
range and bearing older than NODE_NB_TO_MS: the neighbour is dropped from
the step; its a-hat older than that: the neighbour is used without it.
The timeouts are set to values other than their defaults (700 ms and
1200 ms) so that the parameters are what is tested, and each is probed at
exactly its age (still fresh) and 1 ms past it (stale).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest

from hil.problem.qformat import FX_ONE
from tests.node.harness import Node, Tick

PHI_TO_MS = 700
NB_TO_MS = 1200
AHAT = [int(FX_ONE * (1.0 + 0.05 * k)) for k in range(9)]


def _set(node: Node, name: str, value: int) -> None:
    node.send(node.mod.MAVLink_param_set_message(1, 1, name.encode(), float(value), 6))
    echo = node.wait_for("PARAM_VALUE").of("PARAM_VALUE")[-1]
    assert echo.param_id == name and round(echo.param_value) == value


def _timeline(actions: dict[int, Callable[[Node], None]], end_ms: int,
              every: Callable[[Node], None]) -> dict[int, Tick]:
    """Ticks every 100 ms (and at each action's time) up to end_ms, a fresh
    pose before each; after the tick at t, ``every`` and then the action
    of t run (so their inputs are stamped t).  Returns the ticks at the
    control steps (multiples of 500 ms)."""
    times = sorted({*range(0, end_ms + 1, 100), *actions})
    steps: dict[int, Tick] = {}
    with Node(1, insecure=True) as node:
        node.wait_for("STATUSTEXT")
        _set(node, "NODE_PHI_TO_MS", PHI_TO_MS)
        _set(node, "NODE_NB_TO_MS", NB_TO_MS)
        for t in times:
            node.pose(0.8, 1.1, 0.3, t_us=t * 1000)
            tick = node.tick(t)
            if t % 500 == 0:
                steps[t] = tick
            every(node)
            if t in actions:
                actions[t](node)
    return steps


def _step(tick: Tick) -> Any:
    st = tick.of("COVCTL_STEP")
    assert len(st) <= 1
    return st[0] if st else None


def test_phi_older_than_its_timeout_is_not_used() -> None:
    """phi sent at 0, 1300 and 2299 ms (values 0.5, 0.7, 0.9); steps at
    500 (age 500), 1000 (1000: stale), 1500 (200), 2000 (700: exactly
    the timeout, used), 2500 (201), 3000 (701: stale)."""
    def phi(v: float) -> Callable[[Node], None]:
        return lambda n: n.phi(v)

    steps = _timeline({0: phi(0.5), 1300: phi(0.7), 2299: phi(0.9)}, 3000, lambda n: None)
    used = {t: _step(k) for t, k in steps.items()}
    assert used[0] is None  # no phi yet
    expect = {500: 0.5, 1500: 0.7, 2000: 0.7, 2500: 0.9}
    for t, v in expect.items():
        st = used[t]
        assert st is not None, f"no step at {t} ms"
        assert st.phi / FX_ONE == pytest.approx(v, abs=1e-4)
        assert st.rc == 0
        assert steps[t].of("COVCTL_AHAT"), f"no a-hat at {t} ms"
    for t in (1000, 3000):
        assert used[t] is None, f"a step at {t} ms on a phi {t - (0 if t == 1000 else 2299)} ms old"
        assert not steps[t].of("COVCTL_AHAT")
    # the steps that ran are consecutive: the stale ticks did not count one
    assert [used[t].step for t in sorted(expect)] == [1, 2, 3, 4]


def test_neighbour_older_than_its_timeout_is_dropped() -> None:
    """Range and bearing of robot 2 at 300 ms, of robot 3 at 299 ms; robot 4
    (and phi) at every tick.  Step 1000: all three; step 1500: 2 (1200 ms
    old, exactly the timeout) and 4, not 3 (1201 ms); step 2000: only 4.
    A-hats: robot 5's at 300 ms and robot 6's at 299 ms, their ranges
    fresh every tick: at 1500 ms 5's a-hat is used, 6's is not."""
    def every(n: Node) -> None:
        n.phi(0.6)
        n.neighbour(4, 0.5, 1.0)
        n.neighbour(5, 0.55, 2.0)
        n.neighbour(6, 0.6, -2.0)

    def at299(n: Node) -> None:
        n.neighbour(3, 0.45, -1.0)
        n.neighbour_ahat(6, 1, AHAT)

    def at300(n: Node) -> None:
        n.neighbour(2, 0.4, 0.5)
        n.neighbour_ahat(5, 1, AHAT)

    steps = _timeline({299: at299, 300: at300}, 2000, every)

    def seen(t: int) -> dict[int, bool]:
        """Neighbour id -> its a-hat used, in the step at t."""
        st = _step(steps[t])
        assert st is not None and st.rc == 0, t
        out: dict[int, bool] = {}
        for m in steps[t].of("COVCTL_STEP_NB"):
            for i in range(m.count):
                out[m.id[i]] = bool(m.flags[i] & 1)
        assert len(out) == st.n_nb
        return out

    assert set(seen(1000)) == {2, 3, 4, 5, 6}
    at1500 = seen(1500)
    assert set(at1500) == {2, 4, 5, 6}  # 3 dropped 1 ms past the timeout
    assert at1500[5] and not at1500[6]  # a-hat 1200 ms old used, 1201 ms not
    assert set(seen(2000)) == {4, 5, 6}
    assert not seen(2000)[5]
