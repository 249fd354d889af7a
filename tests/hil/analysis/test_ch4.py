"""Sec. 4.8 as the thesis ran it (ch4-consensus, ch4-basic): the
continuous-time controller (4.10) with (4.13) or (4.22), the F term, K = 3 I,
gamma 300 / 100, zeta 50 on shared edge lengths, dt 0.01 s, 7 x 7 cell sums,
on the fixed-point core in closed loop (`make demo`), every step
shadow-checked by the float reference.

What the thesis shows and these tests hold it to: with consensus the mean
parameter error |a~_i| and the true position error fall by orders of
magnitude (Figs. 4-5(b), 4-7(b)); the basic law's estimated error goes to
zero but its |a~| does not (Theorem 4.1); V (4.16) does not increase
(Fig. 4-7(a)); consensus ends lower in V and in |a~| than basic.  The default
run takes the first 3 s (the fast phase); the slow one the full 30 s.
"""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path
from typing import Any

import pytest

from hil import demo
from tests.support.reports import MaxRecorder

REC = MaxRecorder("ch4")


@cache
def _run(name: str, steps: int, out: str, seed: int | None = None) -> dict[str, Any]:
    rc = demo.main(["--scenario", name, "--steps", str(steps), "--out", out,
                    "--no-reference", "--metric-stride", "25",
                    *([] if seed is None else ["--seed", str(seed)])])
    s = json.loads((Path(out) / "summary.json").read_text())
    assert rc == 0, s["reference_check"]
    s["_out"] = out
    return s


def _ch4(tmp: Path, name: str, steps: int,
         seed: int | None = None) -> tuple[dict[str, Any], dict[str, Any]]:
    s = _run(name, steps, str(tmp / name), seed)
    return s, s["metrics"]["firmware"]["ch4"]


@pytest.fixture(scope="module")
def short(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[dict[str, Any],
                                                                        dict[str, Any]]]:
    tmp = tmp_path_factory.mktemp("ch4")
    return {n: _ch4(tmp, n, 300) for n in ("ch4-consensus", "ch4-basic")}


def test_first_three_seconds(short: dict[str, tuple[dict[str, Any], dict[str, Any]]]) -> None:
    (sc, c), (sb, b) = short["ch4-consensus"], short["ch4-basic"]
    for s in (sc, sb):
        sh = s["reference_check"]["shadow"]
        # every robot's every step compared (20 x 300), none ambiguous
        assert sh["steps_compared"] == 20 * 300 and sh["failures"] == 0, sh
        assert s["metrics"]["saturations_total"] == 0
    REC.record("consensus_3s_param_error_fall", c["param_error_fall"])
    REC.record("basic_3s_param_error_fall", b["param_error_fall"])
    # both start at a_min: mean |a~| = |(a_min, ..., a_min) - a| = 141.3
    assert c["param_error_initial"] == pytest.approx(141.28, abs=0.01)
    # consensus: |a~| 141 -> 7-9 by 3 s with the step's Jacobi integration
    # (the exact integrator of the linear part: 2.4-3.5); basic: 141 -> ~110
    assert c["param_error_fall"] >= 10.0, c
    assert b["param_error_fall"] < 2.0, b
    assert c["param_error_final"] < 0.2 * b["param_error_final"]
    # V decreases at every step while the parameters are far from a (the
    # quadrature's jitter only shows once |a~| < 1e-3, see the slow test)
    assert c["lyapunov_increases"] == 0 and b["lyapunov_increases"] == 0, (c, b)
    assert c["lyapunov_final"] < b["lyapunov_final"]
    # both controllers head for their estimated centroids (Theorem 4.1)
    for x in (c, b):
        assert x["est_error_final_m"] < 0.5 * x["est_error_initial_m"], x


def test_figures_and_series_written(short: dict[str, tuple[dict[str, Any],
                                                            dict[str, Any]]],
                                     tmp_path: Path) -> None:
    for name, (s, _) in short.items():
        out = Path(s["_out"])
        assert {p.name for p in out.glob("fig4-*.png")} == {"fig4-5.png", "fig4-6.png",
                                                            "fig4-7.png"}, name
        rows = (out / "ch4.csv").read_text().splitlines()
        assert rows[0].split(",")[:3] == ["t_s", "param_error", "true_error_m"]
        assert len(rows) == 1 + 301  # header, states 0..300
        assert s["controller"]["mode"] == "continuous" and s["sim_time_s"] == pytest.approx(3.0)
    # both runs on common axes (make ch4)
    from hil.analysis import ch4_figures

    dirs = [str(Path(short[n][0]["_out"])) for n in ("ch4-consensus", "ch4-basic")]
    assert ch4_figures.main([*dirs, "--out", str(tmp_path / "both")]) == 0
    assert len(list((tmp_path / "both").glob("fig4-*.png"))) == 3
    assert ch4_figures.main([str(tmp_path), "--out", str(tmp_path / "x")]) == 2


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2])
def test_thirty_seconds_as_the_thesis(tmp_path: Path, seed: int) -> None:
    """The full 30 s: consensus drives |a~| and the true position error down
    by >= 100x (Figs. 4-5(b), 4-7(b)); basic does not learn a (|a~| stays
    above half its start) while its estimated error still falls (Thm 4.1).
    Measured with the strips cell rule: seed 1 |a~| / 3.6e4, true error
    / 214; seed 2 / 3.5e4, / 174 (the centres rule: / 123 and / 97, which
    is why strips is the scenarios' rule)."""
    _, c = _ch4(tmp_path, "ch4-consensus", 3000, seed)
    REC.record(f"consensus_30s_param_error_fall_seed{seed}", c["param_error_fall"])
    REC.record(f"consensus_30s_true_error_tail_fall_seed{seed}", c["true_error_tail_fall"])
    assert c["param_error_fall"] >= 100.0, c
    assert c["true_error_tail_fall"] >= 100.0, c
    # V: no increase while |a~| > 1e-3; after that the fixed point's floor
    # (measured <= 3.0e-12 of V(0) on both seeds; bound 10x)
    if c["lyapunov_increases"]:
        assert c["param_error_at_first_increase"] < 1e-3, c
        assert c["lyapunov_max_increase_rel"] < 3e-11, c
    if seed == 1:
        _, b = _ch4(tmp_path, "ch4-basic", 3000, seed)
        assert b["param_error_final"] > 0.5 * b["param_error_initial"], b
        assert b["est_error_final_m"] < 0.05 * b["est_error_initial_m"], b
        assert b["lyapunov_increases"] == 0, b
