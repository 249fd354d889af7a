/* Algorithm 1 core: the cell grid rule (cfg->cell_grid = n >= 2, thesis
 * Sec. 4.8): the cell's sums on the n x n grid of its axis-aligned bounding
 * box, each grid rectangle with the area element dq = bbox area / n^2 and
 * phi_hat taken at its midpoint, weighted by cfg->integration:
 *   COV_INTEGRATE_STRIPS   (the default) the fraction of the rectangle's
 *                          width that the cell covers along the row's centre
 *                          line: whole rectangles inside, the two end ones
 *                          of each row in part.  Continuous in the robots'
 *                          positions, so the centroid map has isolated fixed
 *                          points and the robots settle (the pitch
 *                          lattice's strips rule on the cell's own grid).
 *   COV_INTEGRATE_CENTRES  the midpoints that lie in the cell (boundary
 *                          included), weight 1: jumps whenever an edge
 *                          crosses a midpoint, which leaves the swarm a
 *                          floor of jitter (about 0.5 mm in Sec. 4.8).
 * In a convex cell both give each row one run of rectangles, lo..hi, with
 * weights f_lo, 1, ..., 1, f_hi (Q30; 1 throughout for the centres).
 *
 * Everything is worked out in the local frame of the step (coordinates
 * relative to the robot in Q(16+s), coverage_internal.h): the bounding box,
 * the midpoints (rounded to the frame's LSB, 2^-(16+s) m), which of them lie
 * in the cell (decided exactly for the exact midpoints, in 128 bits) or
 * where each row's centre line leaves the cell (to 2^-30 of an edge's
 * height), and the offsets q - mu_j at which the basis shapes are taken
 * (their squares formed in 128 bits, then Q32).  The shapes are separable,
 * g_j(q) = gx_j(x) gy_j(y), so each basis needs 2n exponentials per cell,
 * not n^2. */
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

/* One row's run of rectangles: columns lo..hi (none when lo > hi), the end
 * ones weighted f_lo, f_hi (Q30; f_lo alone when lo == hi). */
typedef struct {
    uint8_t lo;
    uint8_t hi;
    fx30_t f_lo;
    fx30_t f_hi;
} row_run_t;

#define ONE30 ((fx30_t)1 << 30)

/* The centres rule's run of row y (2n units): the midpoints in the cell. */
static row_run_t centres_run(const geo_poly_t *c, const int64_t *xs2n, int64_t y2n, unsigned n)
{
    row_run_t run = {1U, 0U, ONE30, ONE30};
    unsigned a;
    for (a = 0; a < n; a++) {
        if (in_cell(c, xs2n[a], y2n, n)) {
            if (run.lo > run.hi) {
                run.lo = (uint8_t)a;
            }
            run.hi = (uint8_t)a;
        }
    }
    return run;
}

/* (x1 - x0) num / den rounded, 0 <= num <= den, den > 0, |x1 - x0| < 2^40:
 * the ratio to 2^-30 (both kept below 2^31 first), then the product in 128
 * bits. */
static int64_t lerp_offset(int64_t dx, int64_t num, int64_t den, uint32_t *sat)
{
    int sh = int_bit_length((uint64_t)den) - 31;
    int64_t t;
    if (sh > 0) {
        num >>= (unsigned)sh;
        den >>= (unsigned)sh;
    }
    t = fx_div64(num * ONE30, den, sat); /* Q30, 0..1 */
    return fx_mul64_shift(dx, t, 30U, sat);
}

/* The strips rule's run of row y (2n units): where the row's centre line
 * enters and leaves the convex cell c (every edge it crosses, both ends
 * included), against the n columns of width W = 2 (xmax - xmin) from X0 =
 * 2n xmin; each end column weighted by the part of its width inside. */
static row_run_t strips_run(const geo_poly_t *c, int64_t y2n, unsigned n, int64_t X0, int64_t W,
                            uint32_t *sat)
{
    row_run_t run = {1U, 0U, ONE30, ONE30};
    int64_t two_n = 2 * (int64_t)n;
    int64_t xl = 0;
    int64_t xr = 0;
    int64_t end = X0 + (int64_t)n * W;
    int64_t a_lo;
    int64_t a_hi;
    int found = 0;
    unsigned k;
    for (k = 0; k < c->n; k++) {
        cov_vec_t v0 = c->v[k];
        cov_vec_t v1 = c->v[(k + 1U == c->n) ? 0U : k + 1U];
        int64_t y0 = two_n * v0.y;
        int64_t y1 = two_n * v1.y;
        int64_t x;
        if (y0 == y1 || y2n < ((y0 < y1) ? y0 : y1) || y2n > ((y0 < y1) ? y1 : y0)) {
            continue;
        }
        x = (y1 > y0) ? two_n * v0.x + lerp_offset(two_n * ((int64_t)v1.x - v0.x), y2n - y0,
                                                   y1 - y0, sat)
                      : two_n * v1.x + lerp_offset(two_n * ((int64_t)v0.x - v1.x), y2n - y1,
                                                   y0 - y1, sat);
        if (!found || x < xl) {
            xl = x;
        }
        if (!found || x > xr) {
            xr = x;
        }
        found = 1;
    }
    xl = (xl < X0) ? X0 : xl;
    xr = (xr > end) ? end : xr;
    if (!found || xr <= xl || W <= 0) {
        return run;
    }
    a_lo = (xl - X0) / W;
    a_hi = (xr - X0) / W;
    a_lo = (a_lo > (int64_t)n - 1) ? (int64_t)n - 1 : a_lo;
    a_hi = (a_hi > (int64_t)n - 1) ? (int64_t)n - 1 : a_hi;
    if (a_hi > a_lo && xr == X0 + a_hi * W) {
        a_hi--; /* the line ends on a column's left edge: none of it */
    }
    run.lo = (uint8_t)a_lo;
    run.hi = (uint8_t)a_hi;
    if (a_lo == a_hi) {
        run.f_lo = (fx30_t)fx_div64((xr - xl) * ONE30, W, sat);
    } else {
        run.f_lo = (fx30_t)fx_div64((X0 + (a_lo + 1) * W - xl) * ONE30, W, sat);
        run.f_hi = (fx30_t)fx_div64((xr - (X0 + a_hi * W)) * ONE30, W, sat);
    }
    return run;
}

/* N / den in Q16 (den > 0).  N is a moment about the robot, so it passes
 * 2^47 when the robot is far from its cell (a robot outside Q, say): both
 * are then shifted right until N 2^16 fits, and a den that shifts to 0
 * saturates (counted) as the centroid would. */
static int64_t ratio_q16(int64_t N, int64_t den, uint32_t *sat)
{
    int k = int_bit_length((uint64_t)int_abs64(N)) - 46;
    if (k > 0) {
        N = fx_rshift_round(N, (unsigned)k);
        den = fx_rshift_round(den, (unsigned)k);
    }
    return fx_div64(N * 65536, den, sat);
}

/* f v for a weight f in Q30 (v itself at f = 1). */
static int64_t weigh(int64_t v, fx30_t f, uint32_t *sat)
{
    return (f == ONE30) ? v : fx_mul64_shift(v, f, 30U, sat);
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

/* The moments of one basis from its shapes along the axes and the rows'
 * runs (row r: columns run[r].lo..hi at y = ys[r], weighted): s (Q32 m^2),
 * gx, gy (Q32 m^3), with dq in Q32 m^2. */
static void basis_moments(const fx30_t *gxv, const fx30_t *gyv, const row_run_t *run,
                          const int64_t *xs, const int64_t *ys, unsigned n, unsigned s,
                          int64_t dq, int64_t *ms, int64_t *mx, int64_t *my, uint32_t *sat)
{
    unsigned a;
    unsigned r;
    int64_t S = 0;  /* sum f g, Q30 (<= 2^38) */
    int64_t SX = 0; /* sum f g (q_x - p_x), Q(38 + s) m */
    int64_t SY = 0;
    for (r = 0; r < n; r++) {
        int64_t R = 0;  /* row sum of f gx, Q30 (<= 2^34) */
        int64_t RX = 0; /* row sum of f gx x, Q(38 + s) (terms < 2^51) */
        int64_t t;
        if (run[r].lo > run[r].hi || gyv[r] == 0) {
            continue;
        }
        for (a = run[r].lo; a <= run[r].hi; a++) {
            fx30_t f = (a == run[r].lo) ? run[r].f_lo : (a == run[r].hi) ? run[r].f_hi : ONE30;
            R += weigh(gxv[a], f, sat);
            RX += weigh(fx_rshift_round((int64_t)gxv[a] * xs[a], 8U), f, sat);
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
    row_run_t run[COV_CELL_GRID_MAX];
    fx30_t gxv[COV_CELL_GRID_MAX];
    fx30_t gyv[COV_CELL_GRID_MAX];
    cov_vec_t lo;
    cov_vec_t hi;
    int64_t xmin;
    int64_t xmax;
    int64_t ymin;
    int64_t ymax;
    int64_t dq;
    int64_t M = 0;
    int64_t NX = 0;
    int64_t NY = 0;
    uint32_t count = 0U;
    unsigned r;
    unsigned j;

    out->pitch_used = 0;
    cov_bounds(c, &lo, &hi);
    xmin = lo.x;
    xmax = hi.x;
    ymin = lo.y;
    ymax = hi.y;
    midpoints(xmin, xmax, n, xs2n, xs);
    midpoints(ymin, ymax, n, ys2n, ys);
    for (r = 0; r < n; r++) {
        run[r] = (cfg->integration == COV_INTEGRATE_CENTRES)
                     ? centres_run(c, xs2n, ys2n[r], n)
                     : strips_run(c, ys2n[r], n, 2 * (int64_t)n * xmin, 2 * (xmax - xmin), sat);
        if (run[r].lo <= run[r].hi) {
            count += (uint32_t)(run[r].hi - run[r].lo) + 1U;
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
        basis_moments(gxv, gyv, run, xs, ys, n, s, dq, &ms, &mx, &my, sat);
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
        /* C - p = N / M in Q16: M kept to 36 bits (ratio_q16 for a robot
         * far from its cell) */
        int sh = int_bit_length((uint64_t)M) - 36;
        int64_t den = M;
        if (sh > 0) {
            den = fx_rshift_round(den, (unsigned)sh);
            NX = fx_rshift_round(NX, (unsigned)sh);
            NY = fx_rshift_round(NY, (unsigned)sh);
        }
        out->centroid.x = fx_sat32((int64_t)pos.x + ratio_q16(NX, den, sat), sat);
        out->centroid.y = fx_sat32((int64_t)pos.y + ratio_q16(NY, den, sat), sat);
        out->waypoint = out->centroid;
    }
}

#else

/* Built without the cell grid (COV_WITH_CONTINUOUS = 0). */
typedef int cov_cellgrid_not_built;

#endif
