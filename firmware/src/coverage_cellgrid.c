/* Algorithm 1 core: the cell grid rule (cfg->cell_grid = n >= 2, thesis
 * Sec. 4.8): the cell's sums at the n x n midpoints of its axis-aligned
 * bounding box that lie in the cell (boundary included), each with the area
 * element dq = bbox area / n^2.
 *
 * Everything is worked out in the local frame of the step (coordinates
 * relative to the robot in Q(16+s), coverage_internal.h): the bounding box,
 * the midpoints (rounded to the frame's LSB, 2^-(16+s) m), which of them lie
 * in the cell (decided exactly for the exact midpoints, in 128 bits), and
 * the offsets q - mu_j at which the basis shapes are taken (their squares
 * formed in 128 bits, then Q32).  The shapes are separable, g_j(q) =
 * gx_j(x) gy_j(y), so each basis needs 2n exponentials per cell, not n^2. */
#include "coverage_internal.h"

#include "int_util.h"

#if COV_WITH_CONTINUOUS

/* The n midpoints lo + (a + 1/2) (hi - lo) / n, a = 0..n-1: exactly, times
 * 2n, in out2n (2n lo + (2a + 1)(hi - lo), < 2^35), and rounded to the
 * frame's LSB in out (hi >= lo, hi - lo < 2^30). */
static void midpoints(int64_t lo, int64_t hi, unsigned n, int64_t *out2n, int64_t *out)
{
    unsigned a;
    int64_t span = hi - lo;
    for (a = 0; a < n; a++) {
        /* round((2a + 1) span / 2n), all terms >= 0 */
        out2n[a] = 2 * (int64_t)n * lo + (int64_t)(2U * a + 1U) * span;
        out[a] = lo + ((int64_t)(2U * a + 1U) * span + (int64_t)n) / (2 * (int64_t)n);
    }
}

/* a b in 128 bits, two's complement (hi signed). */
static int_u128_t mul_s128(int64_t a, int64_t b)
{
    int neg = (a < 0) != (b < 0);
    int_u128_t p = int_mul_u64((uint64_t)int_abs64(a), (uint64_t)int_abs64(b));
    if (neg) {
        uint64_t carry = (p.lo == 0U) ? 1U : 0U; /* -lo carries into hi only for lo = 0 */
        p.lo = ~p.lo + 1U;
        p.hi = ~p.hi + carry;
    }
    return p;
}

/* 1 when a b >= c d (exact; |a|, |b|, |c|, |d| < 2^62). */
static int product_ge(int64_t a, int64_t b, int64_t c, int64_t d)
{
    int_u128_t l = mul_s128(a, b);
    int_u128_t r = mul_s128(c, d);
    if (l.hi != r.hi) {
        return (int64_t)l.hi > (int64_t)r.hi;
    }
    return l.lo >= r.lo;
}

/* 1 when the point (x, y) / 2n lies in the convex CCW polygon c (boundary
 * included), decided exactly: the midpoints on an edge through two corners
 * of the cell's box (its diagonal, for a triangle spanning the box) are in
 * the cell, whatever rounding would say. */
static int in_cell(const geo_poly_t *c, int64_t x2n, int64_t y2n, unsigned n)
{
    unsigned k;
    int64_t two_n = 2 * (int64_t)n;
    if (c->n < 3U) {
        return 0;
    }
    for (k = 0; k < c->n; k++) {
        cov_vec_t v0 = c->v[k];
        cov_vec_t v1 = c->v[(k + 1U == c->n) ? 0U : k + 1U];
        /* (v1 - v0) x (q 2n - v0 2n) >= 0 */
        if (!product_ge((int64_t)v1.x - v0.x, y2n - two_n * v0.y, (int64_t)v1.y - v0.y,
                        x2n - two_n * v0.x)) {
            return 0;
        }
    }
    return 1;
}

/* g_j along one axis at the n local coordinates t (Q(16+s)): exp(-(t - m)^2
 * / 2 sigma^2), m the centre's offset from the robot in the local frame; 0
 * outside the support (|t - m| >= lim), as basis_line does. */
static void axis_shapes(const cov_basis_t *b, const int64_t *t, unsigned n, int64_t m,
                        unsigned s, fx30_t *out, uint32_t *sat)
{
    unsigned a;
    int64_t lim = (int64_t)b->lim * ((int64_t)1 << s);
    for (a = 0; a < n; a++) {
        int64_t d = t[a] - m;
        out[a] = (d >= lim || -d >= lim) ? 0
                                          : basis_shape_d2(b, fx_mul64_shift(d, d, 2U * s, sat), sat);
    }
}

/* The moments of one basis from its shapes along the axes and the points in
 * the cell (bit a of in[r]: point (xs[a], ys[r])): s (Q32 m^2), gx, gy
 * (Q32 m^3), with dq in Q32 m^2. */
static void basis_moments(const fx30_t *gxv, const fx30_t *gyv, const uint16_t *in,
                          const int64_t *xs, const int64_t *ys, unsigned n, unsigned s,
                          int64_t dq, int64_t *ms, int64_t *mx, int64_t *my, uint32_t *sat)
{
    unsigned a;
    unsigned r;
    int64_t S = 0;  /* sum g, Q30 (<= 2^38) */
    int64_t SX = 0; /* sum g (q_x - p_x), Q(38 + s) m */
    int64_t SY = 0;
    for (r = 0; r < n; r++) {
        int64_t R = 0;  /* row sum of gx over the points in the cell, Q30 (<= 2^34) */
        int64_t RX = 0; /* row sum of gx x, Q(38 + s) (terms < 2^51) */
        int64_t t;
        if (in[r] == 0U || gyv[r] == 0) {
            continue;
        }
        for (a = 0; a < n; a++) {
            if ((in[r] >> a) & 1U) {
                R += gxv[a];
                RX += fx_rshift_round((int64_t)gxv[a] * xs[a], 8U);
            }
        }
        t = fx_mul64_shift(gyv[r], R, 30U, sat); /* Q30 */
        S += t;
        SX += fx_mul64_shift(gyv[r], RX, 30U, sat);
        SY += fx_mul64_shift(t, ys[r], 8U, sat);
    }
    *ms = fx_mul64_shift(S, dq, 30U, sat);
    *mx = fx_mul64_shift(SX, dq, 38U + s, sat);
    *my = fx_mul64_shift(SY, dq, 38U + s, sat);
}

void cov_cell_grid_sums(const cov_config_t *cfg, cov_work_t *w, cov_vec_t pos,
                        const fx_t *a_hat, cov_output_t *out, cov_moments_t *mom,
                        uint32_t *sat)
{
    const geo_poly_t *c = &w->local;
    unsigned s = w->shift;
    unsigned n = cfg->cell_grid;
    int64_t xs[COV_CELL_GRID_MAX];
    int64_t ys[COV_CELL_GRID_MAX];
    int64_t xs2n[COV_CELL_GRID_MAX];
    int64_t ys2n[COV_CELL_GRID_MAX];
    uint16_t in[COV_CELL_GRID_MAX];
    fx30_t gxv[COV_CELL_GRID_MAX];
    fx30_t gyv[COV_CELL_GRID_MAX];
    int64_t xmin;
    int64_t xmax;
    int64_t ymin;
    int64_t ymax;
    int64_t dq;
    int64_t M = 0;
    int64_t NX = 0;
    int64_t NY = 0;
    uint32_t count = 0U;
    unsigned a;
    unsigned r;
    unsigned j;
    unsigned k;

    out->pitch_used = 0;
    xmin = xmax = c->v[0].x;
    ymin = ymax = c->v[0].y;
    for (k = 1; k < c->n; k++) {
        xmin = (c->v[k].x < xmin) ? c->v[k].x : xmin;
        xmax = (c->v[k].x > xmax) ? c->v[k].x : xmax;
        ymin = (c->v[k].y < ymin) ? c->v[k].y : ymin;
        ymax = (c->v[k].y > ymax) ? c->v[k].y : ymax;
    }
    midpoints(xmin, xmax, n, xs2n, xs);
    midpoints(ymin, ymax, n, ys2n, ys);
    for (r = 0; r < n; r++) {
        in[r] = 0U;
        for (a = 0; a < n; a++) {
            if (in_cell(c, xs2n[a], ys2n[r], n)) {
                in[r] |= (uint16_t)(1U << a);
                count++;
            }
        }
    }
    out->grid_squares = count;
    /* dq = bbox area / n^2: Q(32 + 2s) -> Q32 m^2 (the box within 256 m) */
    dq = fx_div64((xmax - xmin) * (ymax - ymin), (int64_t)(n * n) << (2U * s), sat);
    if (count == 0U || dq <= 0) {
        cov_waypoint_zero_mass(w, out, sat);
        return;
    }
    for (j = 0; j < cfg->m; j++) {
        const cov_basis_t *b = &cfg->basis[j];
        int64_t ms;
        int64_t mx;
        int64_t my;
        int64_t bpk;
        axis_shapes(b, xs, n, ((int64_t)b->mu.x - pos.x) * ((int64_t)1 << s), s, gxv, sat);
        axis_shapes(b, ys, n, ((int64_t)b->mu.y - pos.y) * ((int64_t)1 << s), s, gyv, sat);
        basis_moments(gxv, gyv, in, xs, ys, n, s, dq, &ms, &mx, &my, sat);
        if (mom != 0) {
            mom->s[j] = ms;
            mom->gx[j] = mx;
            mom->gy[j] = my;
        }
        bpk = cov_peak(cfg, a_hat, j, sat);       /* Q24 phi */
        M += fx_mul64_shift(bpk, ms, 24U, sat);   /* Q32 phi m^2 */
        NX += fx_mul64_shift(bpk, mx, 24U, sat);  /* Q32 phi m^3 */
        NY += fx_mul64_shift(bpk, my, 24U, sat);
    }
    if (M <= 0) {
        if (mom != 0) {
            for (j = 0; j < cfg->m; j++) {
                mom->s[j] = 0;
                mom->gx[j] = 0;
                mom->gy[j] = 0;
            }
        }
        cov_waypoint_zero_mass(w, out, sat);
        return;
    }
    out->mass = M;
    {
        /* C - p = N / M in Q16: M kept to 36 bits so that N 2^16 fits
         * (|C - p| < 2^9 m) */
        int sh = int_bit_length((uint64_t)M) - 36;
        int64_t den = M;
        if (sh > 0) {
            den = fx_rshift_round(den, (unsigned)sh);
            NX = fx_rshift_round(NX, (unsigned)sh);
            NY = fx_rshift_round(NY, (unsigned)sh);
        }
        out->centroid.x = fx_sat32((int64_t)pos.x + fx_div64(NX * 65536, den, sat), sat);
        out->centroid.y = fx_sat32((int64_t)pos.y + fx_div64(NY * 65536, den, sat), sat);
        out->waypoint = out->centroid;
    }
}

#else

/* Built without the cell grid (COV_WITH_CONTINUOUS = 0). */
typedef int cov_cellgrid_not_built;

#endif
