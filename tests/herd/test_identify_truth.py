"""Algorithm 3 against a known truth: synthetic herds of 3 and 10 animals,
4000 samples at 1 Hz, seed 1 (tests/herd/conftest.py).

Numbers measured with these seeds (the comments of each test give them);
over seeds 1-6 (test_identify_seeds, slow) |a error| stayed below 0.0125 (3
animals) and 0.0194 (10), the whole-force error below 10.2 % and 14.6 %.
"""

from __future__ import annotations

import numpy as np
import pytest

from herd.identifiability import CANON_MAX, SPLIT_SE
from tests.herd.conftest import Case

HERDS = ("herd3", "herd10")
FORCE_TOL = {"herd3": 0.15, "herd10": 0.30}


def _case(request: pytest.FixtureRequest, name: str) -> Case:
    case: Case = request.getfixturevalue(name)
    return case


def test_frame_and_clock_reproduce_the_simulated_positions(herd3: Case) -> None:
    # CSV at 1e-9 deg and the ENU round trip: measured 5.5e-5 m.
    assert np.abs(herd3.res.sync.pos - herd3.run.pos).max() < 2e-4
    assert herd3.res.summary["samples_used"] == 3998
    assert herd3.res.summary["bad_rows"]["total"] == 0


@pytest.mark.parametrize("name", HERDS)
def test_damping_within_0_02(request: pytest.FixtureRequest, name: str) -> None:
    # Measured: herd3 -0.0013, -0.0009, -0.0039 (se 0.006); herd10 max 0.0163
    # (agent 7; mean -0.006: least squares with p ~ 40 regressors that are
    # functions of the past state is biased by about -p/N).
    case = _case(request, name)
    err = [m.a - t.a for m, t in zip(case.res.model.agents, case.truth.agents, strict=True)]
    assert max(abs(e) for e in err) < 0.02, err


@pytest.mark.parametrize("name", HERDS)
def test_whole_deterministic_force_along_the_track(request: pytest.FixtureRequest,
                                                   name: str) -> None:
    # The force (7.13) adds to a_i v_i, social + environment, at every step.
    # Measured RMS error / RMS truth: herd3 4.9, 4.2, 4.3 %; herd10 5.3-14.4 %.
    case = _case(request, name)
    for k, r in enumerate(case.res.agents):
        soc, env = case.truth_parts(k)
        truth = soc + env
        rel = case.rms(r.fit.force() - truth) / case.rms(truth)
        assert rel < FORCE_TOL[name], (r.fit.reg.agent, rel)


@pytest.mark.parametrize("name", HERDS)
def test_residuals_white_velocities_not(request: pytest.FixtureRequest, name: str) -> None:
    # Percent of lags 1..100 inside the 90 % interval.  Measured: residual
    # components 80-94 % (herd3; 80 for agent 2, as for the noise the run
    # drew) and 84-96 % (herd10); velocity components <= 15 % (both).
    case = _case(request, name)
    for a, e in case.res.summary["agents"].items():
        assert min(e["whiteness"]["residual"].values()) >= 80.0, (a, e["whiteness"])
        assert max(e["whiteness"]["velocity"].values()) < 80.0, (a, e["whiteness"])
        assert e["residual_white"] and not e["velocity_white"]


@pytest.mark.parametrize("name", HERDS)
def test_true_noise_is_white_by_the_same_test(request: pytest.FixtureRequest,
                                              name: str) -> None:
    # The test itself on the noise the simulation drew (truth.json's whiteness).
    case = _case(request, name)
    from herd.model import load
    truth = load(case.out / "truth.json")
    for ag in truth.agents:
        assert ag.whiteness is not None
        # measured: noise 80-89 %, velocity <= 15 %
        assert min(ag.whiteness["residual"].values()) >= 80.0
        assert max(ag.whiteness["velocity"].values()) < 80.0


def test_model_without_social_term_fits_worse(herd3: Case) -> None:
    # Measured, herd3: RSS ratio without / with 1.0080, 1.0112, 1.0067, F-test
    # p-values 6e-13, 2e-18, 9e-11; whole-force error 6.8, 7.4, 4.6 % against
    # 4.9, 4.2, 4.3 % with it.
    errs_with, errs_without = [], []
    for k, r in enumerate(herd3.res.agents):
        e = herd3.res.summary["agents"][r.fit.reg.agent]["without_social_term"]
        assert e["rss_ratio"] > 1.005 and e["p_value"] < 1e-6, e
        soc, env = herd3.truth_parts(k)
        assert r.no_social is not None
        errs_with.append(herd3.rms(r.fit.force() - soc - env))
        errs_without.append(herd3.rms(r.no_social.force() - soc - env))
    assert np.mean(errs_without) > 1.2 * np.mean(errs_with), (errs_with, errs_without)


def test_model_without_social_term_fits_worse_for_ten(herd10: Case) -> None:
    # Measured, herd10: RSS ratio 1.011-1.015, every p-value <= 2e-10.  (The
    # whole force along the track without the term: 9.1 % against 8.8 % on
    # average, better for 4 of the 10: their field absorbs what the data
    # cannot tell from it, see the split tests.)
    for a, e in herd10.res.summary["agents"].items():
        assert e["without_social_term"]["p_value"] < 1e-6, (a, e["without_social_term"])


@pytest.mark.parametrize("name", HERDS)
def test_conditioning_reported(request: pytest.FixtureRequest, name: str) -> None:
    # Measured: cond(Phi^T Phi) 2e13-3e13 as (7.15) builds it (the Gaussian
    # columns are ~1e-5), 4e4-5e4 with unit-length columns (herd3), 1e4-9e4
    # (herd10).
    case = _case(request, name)
    for e in case.res.summary["agents"].values():
        assert e["cond_PhiTPhi"] > e["cond_PhiTPhi_scaled_columns"] > 1.0
        assert e["cond_PhiTPhi_scaled_columns"] < 1e6


@pytest.mark.parametrize("name", HERDS)
def test_tight_herd_split_reported_not_identifiable(request: pytest.FixtureRequest,
                                                    name: str) -> None:
    # A tight herd keeps one formation round its loop: the field can stand in
    # for the social force.  Measured canonical correlation of the social
    # columns with the rest 0.9968-0.9990 (herd3), 0.9976-0.9995 (herd10),
    # and the split really is off: social part error up to 34 % (herd3) and
    # 66 % (herd10) of the whole force, while the whole force is within 15 %.
    case = _case(request, name)
    worst = 0.0
    for k, r in enumerate(case.res.agents):
        e = case.res.summary["agents"][r.fit.reg.agent]
        assert not e["split_identifiable"], e["verdict"]
        assert "not identifiable" in e["verdict"]
        assert e["social_vs_rest_canonical_correlation"] > CANON_MAX
        soc, _ = case.truth_parts(k)
        worst = max(worst, case.rms(r.fit.part("social") - soc) / case.rms(r.fit.force()))
    assert worst > 2 * SPLIT_SE
    assert "not identifiable for any agent" in case.res.summary["identifiability"]["verdict"]


def test_loose_herd_split_identifiable_and_right(loose3: Case) -> None:
    # The loose herd strings out and overtakes along its loop, so the others'
    # directions at a place change from lap to lap.  Measured: canonical
    # correlation 0.857, 0.965, 0.974; predicted split error 1.7, 3.2, 4.2 %
    # of the whole force; actual social part error 1.1, 6.2, 2.1 %, field
    # error 4.3, 6.2, 4.9 %, pair curves (over the distances observed, per
    # neighbour / (m - 1)) within 2.1, 6.5, 3.1 %.
    case = loose3
    m = len(case.truth.agents)
    for k, r in enumerate(case.res.agents):
        agent = r.fit.reg.agent
        e = case.res.summary["agents"][agent]
        assert e["split_identifiable"], e["verdict"]
        soc, env = case.truth_parts(k)
        scale = case.rms(soc + env)
        assert case.rms(r.fit.part("social") - soc) / scale < 0.10
        assert case.rms(r.fit.part("env") - env) / scale < 0.10
        truth_ag = case.truth.agent(agent)
        model_ag = case.res.model.agent(agent)
        for c in r.ident.curves:
            assert c.identifiable
            d = np.linspace(c.d_lo, c.d_hi, 50)
            err = np.abs(model_ag.pair_force(c.other, d) - truth_ag.pair_force(c.other, d))
            assert err.max() / (m - 1) / scale < 0.10, (agent, c.other)
