"""The herd box's fixed-point Algorithm 4 (covctl/herd_rls.h, through
hil/bindings/herd_rls.py) against the float recursive least squares of
herd/identify_rls.py over whole 4,000-sample synthetic tracks (herd/sim.py,
seed 1, the tight herds of 3 and 10 animals, written as tracks.csv and read
back as `make herd-id` reads them).

Both sides see the same data: the East-North positions on the Q16.16 grid
(hil.problem.qformat.quantise), the basis laid out by herd/basis.py with
its centres and widths on that grid, lambda as its Q30 value, the same
prior (theta = 0, P = delta I).  The float side builds its regressor with
herd/regressors.py; the firmware builds its own from the positions.  The
check (the issue's target): every parameter within 0.1 % of the float's,
relative to its own magnitude.
"""

from __future__ import annotations

import ctypes
import functools
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pytest

from herd import identify, sim
from herd.basis import Basis, grid_basis
from herd.geodesy import Frame
from herd.identify_rls import RlsResult, column_units, rls
from herd.model import Array
from herd.regressors import Regression, build, usable_steps
from herd.resample import MAX_GAP, Synced, synchronise
from hil.bindings import herd_rls as hb
from hil.problem.qformat import quantise
from tests.firmware.build_helpers import build_host

SAMPLES = 4000
SEED = 1
DELTA = 1e4
TARGET = 1e-3  # 0.1 % relative, every parameter


@dataclass(frozen=True)
class Herd:
    sync: Synced
    bases: tuple[Basis, ...]
    regs: tuple[Regression, ...]


@functools.cache
def herd(agents: int, tmp: Path) -> Herd:
    truth, _ = sim.herd_run(agents, SAMPLES, SEED, "tight")
    out = tmp / f"herd{agents}"
    out.mkdir(parents=True, exist_ok=True)
    sim.write_run(out, truth, _)
    read = identify.read_tracks(out / "tracks.csv")
    sync = synchronise(read.tracks, Frame(truth.lat0, truth.lon0), 1.0, MAX_GAP)
    sync = replace(sync, pos=quantise(sync.pos))
    steps = usable_steps(sync)
    bases = []
    regs = []
    for i, a in enumerate(sync.ids):
        b = grid_basis(sync.pos[sync.all_valid, i, :])
        b = replace(b, centers=quantise(b.centers), sigma=quantise(b.sigma))
        bases.append(b)
        regs.append(build(sync, a, b, steps=steps))
    return Herd(sync, tuple(bases), tuple(regs))


@pytest.fixture(scope="module")
def tmp(tmp_path_factory: pytest.TempPathFactory) -> Path:
    build_host()
    return tmp_path_factory.mktemp("herd_rls")


@dataclass(frozen=True)
class Run:
    theta: Array          # scaled units
    P: Array
    innov: Array          # (N, 2) a-priori
    row_err: float        # largest |firmware row - float row|
    counts: dict[str, int]


def run_firmware(h: Herd, i: int, lam: float, lam_raw: int | None = None,
                 drop_gaussian: bool = False) -> Run:
    reg = h.regs[i]
    b = h.bases[i]
    centers, sigma = (b.centers[:-1], b.sigma[:-1]) if drop_gaussian else (b.centers, b.sigma)
    est = hb.HerdRls(centers, sigma, len(reg.others), lam, DELTA, lam_raw=lam_raw)
    col = {x: k for k, x in enumerate(h.sync.ids)}
    nb = [col[o] for o in reg.others]
    n = reg.n_steps
    rows = reg.phi * column_units(reg)
    innov = np.zeros((n, 2))
    err = 0.0
    for s, tau in enumerate(reg.steps):
        out = est.update(h.sync.pos[tau:tau + 3, i], h.sync.pos[tau, nb])
        innov[s] = np.asarray(out.innov[:], dtype=float) / float(1 << hb.Q_THETA)
        if not drop_gaussian:
            got = est.rows()
            err = max(err, float(np.abs(got[0] - rows[s]).max()),
                      float(np.abs(got[1] - rows[n + s]).max()))
    return Run(est.theta, est.P, innov, err, est.counts)


def run_float(h: Herd, i: int, lam: float) -> RlsResult:
    lam_q = hb.lambda_q(lam) / float(1 << hb.Q_LAMBDA)
    return rls(h.regs[i], lam_q, "prior", delta=DELTA)


def agreement(fw: Array, ref: Array) -> float:
    """The check: the largest relative difference of any parameter."""
    return float((np.abs(fw - ref) / np.abs(ref)).max())


def _check_herd(h: Herd, lam: float) -> list[float]:
    worst = []
    for i, reg in enumerate(h.regs):
        fw = run_firmware(h, i, lam)
        ref = run_float(h, i, lam)
        beta = ref.theta / column_units(reg)
        assert fw.counts == {"updates": reg.n_steps, "rejected": 0, "sat": 0}, fw.counts
        # rows: the Gaussians are fx_exp_neg_q32's Q2.30 (0.65 LSB, 6e-10),
        # the rest to Q40
        assert fw.row_err < 1e-9, (i, fw.row_err)
        a = agreement(fw.theta, beta)
        assert a < TARGET, (i, a)
        assert np.abs(fw.P - ref.P).max() / np.abs(ref.P).max() < 1e-5
        # every step's prediction error, against the innovations' RMS
        rms = float(np.sqrt((ref.innovations ** 2).mean()))
        assert np.abs(fw.innov - ref.innovations).max() < 1e-5 * rms
        worst.append(a)
    return worst


@pytest.mark.parametrize("lam", [1.0, 0.999])
def test_three_animals_agree_with_the_float_rls(tmp: Path, lam: float) -> None:
    # measured: largest relative parameter difference 3.8e-6 (lambda 1) and
    # 4.9e-6 (0.999); innovations within 6.6e-7 of their RMS, P within
    # 2.8e-9 of its largest entry, rows within 6.6e-10
    worst = _check_herd(herd(3, tmp), lam)
    assert len(worst) == 3


@pytest.mark.parametrize("lam", [1.0, 0.999])
def test_ten_animals_agree_with_the_float_rls(tmp: Path, lam: float) -> None:
    # measured: 1.1e-4 (lambda 1; animal 10, the others <= 2.3e-5) and
    # 1.3e-5 (0.999).  The firmware's arithmetic on the firmware's own rows
    # agrees with the float to ~5e-6; what remains is the Gaussians'
    # Q2.30 (6e-10) moving parameters that the tight herd barely determines
    # (P's largest diagonal 5.5e3 against a prior of 1e4)
    worst = _check_herd(herd(10, tmp), lam)
    assert len(worst) == 10


def test_the_check_fails_on_injected_errors(tmp: Path) -> None:
    h = herd(3, tmp)
    lam = 0.999
    for i, reg in enumerate(h.regs):
        beta = run_float(h, i, lam).theta / column_units(reg)
        assert agreement(run_firmware(h, i, lam).theta, beta) < TARGET
        # lambda off by 2^-20 (1,024 LSB of its Q30, one LSB of a Q20):
        # measured 5.1e-3, 5.9e-2, 2.3e-3 for the three animals (64 LSB,
        # 6e-8, is still caught for one of them: 3.7e-3)
        off = run_firmware(h, i, lam, lam_raw=hb.lambda_q(lam) - (1 << 10))
        assert agreement(off.theta, beta) > TARGET, i
        # the last Gaussian's two columns left out of the firmware's rows:
        # measured 16, 50, 7
        drop = run_firmware(h, i, lam, drop_gaussian=True)
        n = reg.basis.size
        keep = np.r_[np.arange(reg.n_params - 2 * n), reg.n_params - 2 * n + np.arange(n - 1),
                     reg.n_params - n + np.arange(n - 1)]
        assert agreement(drop.theta, beta[keep]) > TARGET, i


def _est(n_nb: int = 1) -> hb.HerdRls:
    return hb.HerdRls([[0.0, 0.0], [50.0, 0.0]], [30.0, 30.0], n_nb, 1.0, DELTA)


def test_bad_inputs_are_refused_and_counted() -> None:
    build_host()
    est = _est()
    own = np.array([[0.0, 0.0], [0.3, 0.1], [0.6, 0.1]])
    est.update(own, [[10.0, 0.0]])
    theta = est.theta.copy()
    cases = [
        (7, own, [[0.1, 0.0]]),                              # neighbour within 1/8 m
        (6, own + np.array([9000.0, 0.0]), [[10.0, 0.0]]),   # outside +-8192 m
        (6, own, [[10.0, -8200.0]]),
        (8, [[0.0, 0.0], [16.0, 0.0], [16.1, 0.0]], [[10.0, 0.0]]),  # 16 m/s
        (8, [[0.0, 0.0], [0.1, 0.0], [20.0, 0.0]], [[10.0, 0.0]]),   # y of 20 m/s
    ]
    for k, (code, o, nb) in enumerate(cases, start=1):
        with pytest.raises(hb.HerdRlsError) as e:
            est.update(o, nb)
        assert e.value.code == code
        assert est.counts == {"updates": 1, "rejected": k, "sat": 0}
        assert np.array_equal(est.theta, theta)
    est.update(own, [[0.2, 0.0]])  # 0.2 m is accepted
    assert est.counts["updates"] == 2


@pytest.mark.parametrize(("kwargs", "code"), [
    ({"lam": 0.49}, 3), ({"lam": 1.0 + 2 ** -29}, 3), ({"delta": 0.0}, 4), ({"dt": 0.0}, 4),
    ({"sigma": [30.0, 0.01]}, 4), ({"centers": [[0.0, 0.0], [9000.0, 0.0]]}, 4),
    ({"n_nb": hb.MAX_AGENTS}, 2)])
def test_bad_configurations_are_refused(kwargs: dict[str, object], code: int) -> None:
    build_host()
    args: dict[str, object] = {"centers": [[0.0, 0.0], [50.0, 0.0]], "sigma": [30.0, 30.0],
                               "n_nb": 1, "lam": 1.0, "delta": DELTA, "dt": 1.0}
    args.update(kwargs)
    with pytest.raises(hb.HerdRlsError) as e:
        hb.HerdRls(**args)  # type: ignore[arg-type]
    assert e.value.code == code


def test_state_memory_for_ten_animals() -> None:
    # p = 1 + 2 (m - 1) + 2 n; P packed p (p + 1) / 2 int64, theta, two
    # scratch vectors and two rows of p int64, four counters
    p = hb.MAX_PARAMS
    assert hb.MAX_AGENTS == 10
    assert ctypes.sizeof(hb.State) == 8 * (p * (p + 1) // 2 + 5 * p) + 16
    assert ctypes.sizeof(hb.State) < 40 * 1024 // 3
