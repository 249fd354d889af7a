"""Whether the data determine the model, and which parts of it.

The whole deterministic force along the track (what (7.13) adds to a_i v_i)
is a fitted value of the least squares: the data always determine it to
about s sqrt(p / N).  Its split into the social term (7.3) and the
environment field (7.6) is determined only when the social regressors are
not (nearly) functions of the animal's own position: a herd that keeps one
formation along a path lets the field mimic the social force, and only the
difference of the two is known.  Measured here, per agent:

* ``cond_raw``, ``cond_scaled``: cond(Phi^T Phi) for Phi as (7.15) builds it
  and with its columns scaled to unit length;
* ``canonical_corr``: cosine of the smallest principal angle between the
  social columns and the others (1: some social force is exactly a field);
* ``split_cond``: (1 + c) / (1 - c) for that correlation c, the condition
  number of the two blocks' Gram matrix along their closest directions;
* ``split_se``: the standard error of the social part of the force along the
  track (from s^2 (Phi^T Phi)^{-1}), RMS over the track, relative to the RMS
  of the whole fitted force; the environment part's is the same to first
  order (the two trade against each other);
* ``curve_se``: per neighbour, the largest standard error of the pair force
  curve theta1 - theta2 / d over the middle 90 % of the distances observed
  (the range it is drawn solid over), divided by (m - 1) and relative to the
  RMS of the whole fitted force: what an error in that curve does to the
  animal.

The verdict: the split is identifiable when ``split_se`` <= SPLIT_SE, the
social columns are no closer to the others than CANON_MAX (a correlation
of 0.99, 8.1 deg: nearer than that, the standard error's premise that the
model is exact matters, since a small misfit of the field or a bias of a_i
is magnified 1 / sin(angle) times into the split) and the scaled condition
<= COND_MAX; a pair curve when the split is and its ``curve_se`` <= SPLIT_SE.
Measured on the synthetic herds (tests/herd, seed 1): the tight herd of 3
has c of 0.9968-0.9990 and a split off by 6-34 % of the force against a
standard error of 8-15 %; the loose herd c of 0.857-0.974 and a split off by
at most 6 % against 2-4 %.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from herd.identify_batch import Fit
from herd.model import Array

SPLIT_SE = 0.10
CANON_MAX = 0.99
COND_MAX = 1e10
CURVE_QUANTILES = (0.05, 0.95)


@dataclass(frozen=True)
class PairCurve:
    other: str
    d_lo: float
    d_hi: float
    se_rel: float
    identifiable: bool


@dataclass(frozen=True)
class Identifiability:
    cond_raw: float
    cond_scaled: float
    canonical_corr: float
    split_cond: float
    split_se: float
    env_se: float
    force_se: float
    force_rms: float
    split_identifiable: bool
    curves: tuple[PairCurve, ...]
    verdict: str

    def as_json(self) -> dict[str, object]:
        return {
            "cond_PhiTPhi": self.cond_raw,
            "cond_PhiTPhi_scaled_columns": self.cond_scaled,
            "social_vs_rest_canonical_correlation": self.canonical_corr,
            "split_cond": self.split_cond,
            "social_part_se_relative": self.split_se,
            "env_part_se_relative": self.env_se,
            "whole_force_se_relative": self.force_se,
            "whole_force_rms": self.force_rms,
            "split_identifiable": self.split_identifiable,
            "pair_curves": {c.other: {"d_range_m": [c.d_lo, c.d_hi], "se_relative": c.se_rel,
                                      "identifiable": c.identifiable} for c in self.curves},
            "verdict": self.verdict,
        }


def canonical_correlation(gram: Array, block: slice) -> float:
    """Largest canonical correlation between the columns in ``block`` and the
    rest, from the Gram matrix of the (scaled) columns: the largest singular
    value of L_A^-1 G_AB L_B^-T (L the Cholesky factors of the blocks)."""
    idx = np.arange(gram.shape[0])
    a = idx[block]
    b = np.setdiff1d(idx, a)
    la = np.linalg.cholesky(gram[np.ix_(a, a)])
    lb = np.linalg.cholesky(gram[np.ix_(b, b)])
    m = np.linalg.solve(la, gram[np.ix_(a, b)])
    m = np.linalg.solve(lb, m.T).T
    return float(min(1.0, np.linalg.svd(m, compute_uv=False)[0]))


def _rows_se(phi: Array, cov: Array, n: int) -> Array:
    """Per step, sqrt of the summed variance of the East and North rows."""
    v = ((phi @ cov) * phi).sum(axis=1)
    out: Array = np.sqrt(np.maximum(v[:n] + v[n:], 0.0))
    return out


def assess(fit: Fit, split_se: float = SPLIT_SE, canon_max: float = CANON_MAX,
           cond_max: float = COND_MAX) -> Identifiability:
    reg = fit.reg
    b = reg.blocks()
    n = reg.n_steps
    force = fit.force()
    f_rms = float(np.sqrt((force ** 2).sum(axis=1).mean()))
    fs = slice(b["social"].start, b["env"].stop)
    whole_se = float(np.sqrt(np.mean(_rows_se(reg.phi[:, fs], fit.cov_theta[fs, fs], n) ** 2)))
    if reg.social and reg.others:
        s = b["social"]
        e = b["env"]
        soc_se = float(np.sqrt(np.mean(_rows_se(reg.phi[:, s], fit.cov_theta[s, s], n) ** 2)))
        env_se = float(np.sqrt(np.mean(_rows_se(reg.phi[:, e], fit.cov_theta[e, e], n) ** 2)))
        canon = canonical_correlation(fit.gram, s)
    else:
        soc_se, env_se, canon = 0.0, 0.0, 0.0
    rel = soc_se / f_rms if f_rms > 0 else float("inf")
    cond_ok = fit.cond_scaled <= cond_max
    split_ok = bool(cond_ok and rel <= split_se and canon <= canon_max)
    curves = []
    k = len(reg.others)
    for c, other in enumerate(reg.others):
        d = reg.dist[:, c]
        lo, hi = (float(np.quantile(d, q)) for q in CURVE_QUANTILES)
        grid = np.linspace(lo, hi, 50)
        idx = [b["theta1"].start + c, b["theta2"].start + c]
        cov = fit.cov_theta[np.ix_(idx, idx)]
        g = np.stack([np.ones_like(grid), -1.0 / grid], axis=1)
        se = np.sqrt(((g @ cov) * g).sum(axis=1)).max() / k
        se_rel = float(se / f_rms) if f_rms > 0 else float("inf")
        curves.append(PairCurve(other, lo, hi, se_rel, bool(split_ok and se_rel <= split_se)))
    whole_rel = whole_se / f_rms if f_rms > 0 else float("inf")
    if not cond_ok:
        verdict = (f"not identifiable: Phi^T Phi is ill-conditioned (scaled condition"
                   f" {fit.cond_scaled:.3g} > {cond_max:.3g})")
    elif not reg.social or not reg.others:
        verdict = "no social term: the whole force is the environment field"
    elif split_ok:
        verdict = (f"identifiable: whole force to {100 * whole_rel:.1f} %, the social /"
                   f" environment split to {100 * rel:.1f} % of the force (<="
                   f" {100 * split_se:.0f} %), social columns"
                   f" {np.degrees(np.arccos(min(1.0, canon))):.1f} deg from the others")
    else:
        verdict = (f"split not identifiable: the whole force is determined to"
                   f" {100 * whole_rel:.1f} %, its social and environment parts to"
                   f" {100 * rel:.0f} % of the force (limit {100 * split_se:.0f} %), and the"
                   f" social columns are {np.degrees(np.arccos(min(1.0, canon))):.1f} deg from"
                   f" the others (canonical correlation {canon:.4f}, limit {canon_max}): the"
                   f" field can stand in for the social force")
    split_cond = (1 + canon) / (1 - canon) if canon < 1 else float("inf")
    return Identifiability(cond_raw=fit.cond_raw, cond_scaled=fit.cond_scaled,
                           canonical_corr=canon, split_cond=split_cond, split_se=rel,
                           env_se=env_se / f_rms if f_rms > 0 else float("inf"),
                           force_se=whole_rel, force_rms=f_rms, split_identifiable=split_ok,
                           curves=tuple(curves), verdict=verdict)
