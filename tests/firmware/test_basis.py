"""Direct tests of the core's Gaussian basis (firmware/src/basis.c) against
closed forms: K_j = c_j g_j with c_j = 1 / (2 pi sigma^2) and
g_j(q) = exp(-|q - mu|^2 / (2 sigma^2)) on the quantised inputs, zero from
|q - mu|^2 / (2 sigma^2) >= 22 on (covctl/basis.h).
"""

from __future__ import annotations

import ctypes as C  # noqa: N812
import math

import numpy as np
import pytest

from tests.support.core_geometry import FX_ONE, Q30_ONE, Q32_ONE, Basis, Vec, core, fx

SIGMA_MIN = 131  # BASIS_SIGMA_MIN, Q16.16 m (2 mm)
SIGMA_MAX = 1000 * FX_ONE  # BASIS_SIGMA_MAX
SUPPORT_U = 22  # g is 0 where d^2 / (2 sigma^2) >= 22
SEEDS = range(30)


def basis(mu: tuple[int, int], sigma: int) -> Basis:
    b = Basis()
    assert core().basis_init(C.byref(b), Vec(*mu), sigma) == 0
    return b


def g_exact(d2: int, sigma: int) -> float:
    """exp(-d^2 / (2 sigma^2)) in Q2.30 for d2 = d^2 (Q32) and sigma (Q16.16),
    0 outside the support (decided exactly, in integers)."""
    s2 = sigma * sigma
    if d2 >= 2 * SUPPORT_U * s2:
        return 0.0
    return math.exp(-d2 / (2.0 * s2)) * Q30_ONE


def random_sigma(rng: np.random.Generator) -> int:
    return fx(float(np.exp(rng.uniform(math.log(0.005), math.log(5.0)))))


# ---------------------------------------------------------------- basis_init


@pytest.mark.parametrize("seed", SEEDS)
def test_init_fields(seed: int) -> None:
    rng = np.random.default_rng(seed)
    sigma = random_sigma(rng)
    mu = (fx(rng.uniform(-5.0, 5.0)), fx(rng.uniform(-5.0, 5.0)))
    b = basis(mu, sigma)
    s = sigma / FX_ONE
    assert (b.mu.x, b.mu.y, b.sigma) == (*mu, sigma)
    assert abs(b.inv2s2 - Q32_ONE / (2.0 * s * s)) <= 1.0 + 1e-9 * b.inv2s2
    assert abs(b.c - Q32_ONE / (2.0 * math.pi * s * s)) <= 1.0 + 1e-9 * b.c
    assert abs(b.c2 - b.c * b.c / Q32_ONE) <= 1.0 + 1e-9 * b.c2
    assert b.cut2 == 2 * SUPPORT_U * sigma * sigma  # 22 * 2 sigma^2, exact
    assert b.lim == math.isqrt(b.cut2) + 1
    assert (b.line_h, b.line_c) == (0, 0)


@pytest.mark.parametrize(
    ("sigma", "ok"),
    [(SIGMA_MIN - 1, False), (SIGMA_MIN, True), (SIGMA_MAX, True), (SIGMA_MAX + 1, False),
     (0, False), (-FX_ONE, False)],
)
def test_init_sigma_range(sigma: int, ok: bool) -> None:
    b = Basis()
    assert core().basis_init(C.byref(b), Vec(0, 0), sigma) == (0 if ok else -1)


# ---------------------------------------------------------------- point values


@pytest.mark.parametrize("seed", SEEDS)
def test_shape_matches_closed_form(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    sigma = random_sigma(rng)
    mu = (fx(rng.uniform(-2.0, 2.0)), fx(rng.uniform(-2.0, 2.0)))
    b = basis(mu, sigma)
    s = sigma / FX_ONE
    sat = C.c_uint32(0)
    worst = 0.0
    for _ in range(300):
        r = abs(rng.normal(0.0, 3.0)) * s  # mostly inside, some beyond the support
        a = rng.uniform(0.0, 2.0 * math.pi)
        q = (mu[0] + fx(r * math.cos(a)), mu[1] + fx(r * math.sin(a)))
        d2 = (q[0] - mu[0]) ** 2 + (q[1] - mu[1]) ** 2
        got = core().basis_shape(C.byref(b), Vec(*q), C.byref(sat))
        want = g_exact(d2, sigma)
        if want == 0.0:
            assert got == 0
        worst = max(worst, abs(got - want))
    assert sat.value == 0
    assert worst <= 2.0  # 1 LSB of Q2.30, plus the error of u (basis.h)


@pytest.mark.parametrize("seed", SEEDS)
def test_shape_d2_and_separability(seed: int) -> None:
    rng = np.random.default_rng(200 + seed)
    sigma = random_sigma(rng)
    b = basis((0, 0), sigma)
    s = sigma / FX_ONE
    for _ in range(100):
        dx = fx(rng.normal(0.0, 2.0 * s))
        dy = fx(rng.normal(0.0, 2.0 * s))
        gx = core().basis_shape_d2(C.byref(b), dx * dx, None)
        gy = core().basis_shape_d2(C.byref(b), dy * dy, None)
        assert abs(gx - g_exact(dx * dx, sigma)) <= 2.0
        g = core().basis_shape(C.byref(b), Vec(dx, dy), None)
        assert abs(g - g_exact(dx * dx + dy * dy, sigma)) <= 2.0
        # g(x, y) = gx(x) gy(y), to the rounding of the three values
        if g_exact(dx * dx + dy * dy, sigma) > 0.0:
            assert abs(g - gx * gy / Q30_ONE) <= 4.0


def test_shape_at_the_centre_and_the_support_edge() -> None:
    sigma = fx(0.37)
    b = basis((fx(1.0), fx(-2.0)), sigma)
    assert core().basis_shape(C.byref(b), Vec(fx(1.0), fx(-2.0)), None) == Q30_ONE
    cut2 = b.cut2
    assert core().basis_shape_d2(C.byref(b), cut2, None) == 0
    assert core().basis_shape_d2(C.byref(b), cut2 - 1, None) == round(g_exact(cut2 - 1, sigma))


def test_peak_times_shape_is_the_thesis_basis() -> None:
    """K(q) = 1 / (2 pi sigma^2) exp(-|q - mu|^2 / (2 sigma^2)) (eq. 4.57)."""
    sigma = fx(0.25)
    mu = (fx(0.5), fx(0.75))
    b = basis(mu, sigma)
    s = sigma / FX_ONE
    for q in [(0.5, 0.75), (0.6, 0.7), (0.9, 1.2), (0.0, 0.0)]:
        qq = (fx(q[0]), fx(q[1]))
        k = b.c / Q32_ONE * core().basis_shape(C.byref(b), Vec(*qq), None) / Q30_ONE
        d2 = ((qq[0] - mu[0]) ** 2 + (qq[1] - mu[1]) ** 2) / FX_ONE**2
        want = math.exp(-d2 / (2 * s * s)) / (2 * math.pi * s * s)
        assert k == pytest.approx(want, rel=1e-6, abs=1e-8)


# ---------------------------------------------------------------- lines


def line(b: Basis, axis: int, x0: int, h: int, n: int) -> np.ndarray:
    out = (C.c_int32 * n)()
    sat = C.c_uint32(0)
    core().basis_line(C.byref(b), axis, x0, h, n, out, C.byref(sat))
    assert sat.value == 0
    return np.array(out[:], dtype=np.int64)


def line_exact(b: Basis, axis: int, x0: int, h: int, n: int) -> np.ndarray:
    m = b.mu.x if axis == 0 else b.mu.y
    return np.array([g_exact((x0 + k * h - m) ** 2, b.sigma) for k in range(n)])


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("axis", [0, 1])
def test_line_recurrence_matches_closed_form(seed: int, axis: int) -> None:
    rng = np.random.default_rng(300 + seed)
    sigma = random_sigma(rng)
    s = sigma / FX_ONE
    mu = (fx(rng.uniform(-1.0, 1.0)), fx(rng.uniform(-1.0, 1.0)))
    b = basis(mu, sigma)
    h = 2 * max(1, fx(s * rng.uniform(0.02, 0.5)) // 2)
    n = int(rng.integers(1, 300))
    m = mu[axis]
    x0 = m + int(rng.integers(-n * h, h))  # the centre inside the line or beyond it
    got = line(b, axis, x0, h, n)
    want = line_exact(b, axis, x0, h, n)
    err = np.abs(got - want)
    # the recurrence's documented accuracy: ~100 LSB of Q2.30 at most
    assert err.max() <= 128.0, (err.max(), sigma, h)
    assert err.mean() <= 8.0
    assert (got >= 0).all() and (got <= Q30_ONE).all()
    # far outside the support (|d| >= lim) exactly 0
    d = x0 + h * np.arange(n) - m
    assert (got[np.abs(d) >= b.lim] == 0).all()


@pytest.mark.parametrize("seed", range(10))
def test_line_without_step_is_direct(seed: int) -> None:
    """h <= 0: every value directly (basis_shape_d2's accuracy)."""
    rng = np.random.default_rng(400 + seed)
    sigma = random_sigma(rng)
    b = basis((fx(0.3), fx(-0.2)), sigma)
    h = -fx(sigma / FX_ONE * rng.uniform(0.05, 0.5))
    x0 = b.mu.x + int(4 * sigma)
    got = line(b, 0, x0, h, 64)
    assert np.abs(got - line_exact(b, 0, x0, h, 64)).max() <= 2.0
    flat = line(b, 1, x0, 0, 5)  # h == 0: one point, five times
    assert (flat == flat[0]).all()
    assert abs(flat[0] - g_exact((x0 - b.mu.y) ** 2, sigma)) <= 2.0


def test_line_cache_gives_the_same_values() -> None:
    """line_h / line_c (filled by cov_config_init) only save a computation."""
    sigma = fx(0.37)
    b = basis((fx(1.22), fx(0.61)), sigma)
    h = fx(0.02)
    x0 = fx(0.01)
    plain = line(b, 0, x0, h, 122)
    b.line_h = h
    b.line_c = core().basis_shape_d2(C.byref(b), 2 * h * h, None)
    assert (line(b, 0, x0, h, 122) == plain).all()
    assert abs(b.line_c - math.exp(-((h / FX_ONE) ** 2) / (sigma / FX_ONE) ** 2) * Q30_ONE) <= 2.0
