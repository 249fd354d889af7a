/* Algorithm 1 core: the basis values along the lattice lines at the
 * configured pitch, from seeds computed once by cov_config_init. */
#include "coverage_internal.h"

#include "int_util.h"

/* The basis values along a grid line come from basis_line's recurrence
 * (basis.c): g and the ratio r to the next value are computed exactly at a
 * seed point every SEED_EVERY values going outward from the lattice index
 * kc nearest the centre, and carried by g <- g r, r <- r c in between.  At
 * the configured pitch the seed points are fixed lattice indices, so
 * cov_config_init computes their (g, r) once (cov_line_seeds_t) and a step
 * only runs the recurrence.  A line that contains kc gets exactly
 * basis_line's values; one that does not starts at the seed before its
 * first value instead of at its own end (a rounding difference). */
#define SEED_EVERY 16 /* basis.c's RESEED_EVERY */

/* basis_line's seed at offset d (Q16.16 m, |d| < lim) going outward by step. */
static void seed_at(const cov_basis_t *b, int64_t d, int64_t step, fx30_t *g, fx30_t *r,
                    uint32_t *sat)
{
    int64_t arg = 2 * d * step + step * step;
    *g = basis_shape_d2(b, d * d, sat);
    *r = fx_exp_neg_q32(fx_mul64_shift(arg < 0 ? 0 : arg, b->inv2s2, 32U, sat), sat);
}

/* Offset of lattice index k from the centre m: c0 + k h - m. */
static int64_t seed_offset(fx_t c0, fx_t h, fx_t m, int64_t k)
{
    return (int64_t)c0 + k * h - m;
}

/* Seed i going up (p = kc + 16 i) or down (p = kc - 1 - 16 i): from the
 * table when it is there. */
static void line_seed(const cov_line_seeds_t *ls, const cov_basis_t *b, fx_t c0, fx_t h, fx_t m,
                      int up, int32_t i, fx30_t *g, fx30_t *r, uint32_t *sat)
{
    int32_t t = up ? i - ls->up0 : i - ls->down0;
    int32_t n = up ? ls->n_up : ls->n_down;
    if (t >= 0 && t < n) {
        int32_t at = up ? t : ls->n_up + t;
        *g = ls->g[at];
        *r = ls->r[at];
        return;
    }
    if (up) {
        seed_at(b, seed_offset(c0, h, m, (int64_t)ls->kc + (int64_t)SEED_EVERY * i), h, g, r, sat);
    } else {
        seed_at(b, seed_offset(c0, h, m, (int64_t)ls->kc - 1 - (int64_t)SEED_EVERY * i), -(int64_t)h,
                g, r, sat);
    }
}

static void seeds_init_axis(cov_line_seeds_t *ls, const cov_basis_t *b, fx_t c0, fx_t h, fx_t m,
                            int64_t n_lat)
{
    int64_t kc = fx_div64((int64_t)m - c0, h, 0); /* as basis_line rounds */
    /* support: |c0 + k h - m| < lim */
    int64_t lo = int_floor_div((int64_t)m - b->lim - c0, h) + 1;
    int64_t hi = -int_floor_div(-((int64_t)m + b->lim - c0), h) - 1;
    int64_t n_up = 0;
    int64_t n_down = 0;
    int64_t t;

    ls->n_lat = (int32_t)n_lat;
    lo = (lo < 0) ? 0 : lo;
    hi = (hi > n_lat - 1) ? n_lat - 1 : hi;
    ls->up0 = 0;
    ls->down0 = 0;
    if (lo > hi) {
        /* no lattice point of Q inside the support */
        ls->kc = 0;
        ls->k_lo = 1;
        ls->k_hi = 0;
        ls->n_up = 0U;
        ls->n_down = 0U;
        return;
    }
    /* kc lies within the support (it is the point nearest the centre), so
     * within lim / h < 2^28 of [0, n_lat) */
    ls->kc = (int32_t)kc;
    ls->k_lo = (int32_t)lo;
    ls->k_hi = (int32_t)hi;
    if (hi >= kc) {
        int64_t a = (lo > kc) ? lo : kc;
        ls->up0 = (int32_t)((a - kc) / SEED_EVERY);
        n_up = (hi - kc) / SEED_EVERY - ls->up0 + 1;
    }
    if (lo <= kc - 1) {
        int64_t a = (hi < kc - 1) ? hi : kc - 1;
        ls->down0 = (int32_t)((kc - 1 - a) / SEED_EVERY);
        n_down = (kc - 1 - lo) / SEED_EVERY - ls->down0 + 1;
    }
    /* share the table, the nearer seeds first */
    t = (n_down < COV_LINE_SEEDS / 2) ? n_down : COV_LINE_SEEDS / 2;
    n_up = (n_up < COV_LINE_SEEDS - t) ? n_up : COV_LINE_SEEDS - t;
    n_down = (n_down < COV_LINE_SEEDS - n_up) ? n_down : COV_LINE_SEEDS - n_up;
    ls->n_up = (uint8_t)n_up;
    ls->n_down = (uint8_t)n_down;
    for (t = 0; t < n_up; t++) {
        int64_t p = kc + SEED_EVERY * (ls->up0 + t);
        seed_at(b, seed_offset(c0, h, m, p), h, &ls->g[t], &ls->r[t], 0);
    }
    for (t = 0; t < n_down; t++) {
        int64_t p = kc - 1 - SEED_EVERY * (ls->down0 + t);
        seed_at(b, seed_offset(c0, h, m, p), -(int64_t)h, &ls->g[n_up + t], &ls->r[n_up + t], 0);
    }
}

/* Seeds of every basis on both axes of the lattice at cfg->pitch (the
 * pitch already validated, the bounding box of Q in xmin..ymax). */
void cov_seeds_init(cov_config_t *cfg, fx_t xmin, fx_t xmax, fx_t ymin, fx_t ymax)
{
    unsigned j;
    fx_t h = cfg->pitch;
    int64_t nx = int_floor_div((int64_t)xmax - xmin, h) + 1;
    int64_t ny = int_floor_div((int64_t)ymax - ymin, h) + 1;
    for (j = 0; j < cfg->m; j++) {
        const cov_basis_t *b = &cfg->basis[j];
        seeds_init_axis(&cfg->seeds[j][0], b, (fx_t)(xmin + h / 2), h, b->mu.x, nx);
        seeds_init_axis(&cfg->seeds[j][1], b, (fx_t)(ymin + h / 2), h, b->mu.y, ny);
    }
}

/* round(a b / 2^30) for Q2.30 values in [0, 1]: one step of the
 * recurrence (basis.c computes the same). */
static fx30_t q30_step(fx30_t a, fx30_t b)
{
    return (fx30_t)(((uint64_t)(uint32_t)a * (uint32_t)b + ((uint64_t)1 << 29)) >> 30);
}

/* Carries (g, r) `steps` values outward from a seed without storing. */
static void line_skip(fx30_t *g, fx30_t *r, fx30_t c, int32_t steps)
{
    int32_t k;
    for (k = 0; k < steps; k++) {
        *g = q30_step(*g, *r);
        *r = q30_step(*r, c);
    }
}

/* g_j at lattice indices k0 .. k0 + n - 1 of axis a at the configured
 * pitch, from the seeds (0 < n, 0 <= k0, k0 + n <= n_lat). */
static void seeded_line(const cov_config_t *cfg, unsigned j, int axis, int32_t k0, int32_t n,
                        fx30_t *out, uint32_t *sat)
{
    const cov_line_seeds_t *ls = &cfg->seeds[j][axis];
    const cov_basis_t *b = &cfg->basis[j];
    fx_t h = cfg->pitch;
    fx_t c0 = (fx_t)(((axis == 0) ? cfg->origin.x : cfg->origin.y) + h / 2);
    fx_t m = (axis == 0) ? b->mu.x : b->mu.y;
    fx30_t c = b->line_c;
    int32_t lo = (ls->k_lo > k0) ? ls->k_lo : k0;
    int32_t hi = (ls->k_hi < k0 + n - 1) ? ls->k_hi : k0 + n - 1;
    int32_t k;

    for (k = k0; k < k0 + n && k < lo; k++) {
        out[k - k0] = 0;
    }
    for (k = (hi + 1 > k0) ? hi + 1 : k0; k < k0 + n; k++) {
        out[k - k0] = 0;
    }
    /* going up from kc: segments [kc + 16 i, kc + 16 i + 15] */
    k = (lo > ls->kc) ? lo : ls->kc;
    while (k <= hi) {
        int32_t i = (k - ls->kc) / SEED_EVERY;
        int32_t p = ls->kc + SEED_EVERY * i;
        int32_t end = (p + SEED_EVERY - 1 < hi) ? p + SEED_EVERY - 1 : hi;
        fx30_t g;
        fx30_t r;
        line_seed(ls, b, c0, h, m, 1, i, &g, &r, sat);
        line_skip(&g, &r, c, k - p);
        out[k - k0] = g;
        for (k++; k <= end; k++) {
            g = q30_step(g, r);
            r = q30_step(r, c);
            out[k - k0] = g;
        }
    }
    /* going down from kc - 1: segments [kc - 16 - 16 i, kc - 1 - 16 i] */
    k = (hi < ls->kc - 1) ? hi : ls->kc - 1;
    while (k >= lo) {
        int32_t i = (ls->kc - 1 - k) / SEED_EVERY;
        int32_t p = ls->kc - 1 - SEED_EVERY * i;
        int32_t end = (p - SEED_EVERY + 1 > lo) ? p - SEED_EVERY + 1 : lo;
        fx30_t g;
        fx30_t r;
        line_seed(ls, b, c0, h, m, 0, i, &g, &r, sat);
        line_skip(&g, &r, c, p - k);
        out[k - k0] = g;
        for (k--; k >= end; k--) {
            g = q30_step(g, r);
            r = q30_step(r, c);
            out[k - k0] = g;
        }
    }
}

/* g_j at the centres of lattice squares k0 .. k0 + n - 1 (pitch h) along
 * axis a: from the seeds at the configured pitch, else by basis_line. */
void cov_grid_line(const cov_config_t *cfg, unsigned j, int axis, fx_t h, int64_t k0,
                   unsigned n, fx30_t *out, uint32_t *sat)
{
    const cov_line_seeds_t *ls = &cfg->seeds[j][axis];
    if (h == cfg->pitch && k0 >= 0 && n > 0U && k0 + (int64_t)n <= ls->n_lat) {
        seeded_line(cfg, j, axis, (int32_t)k0, (int32_t)n, out, sat);
        return;
    }
    basis_line(&cfg->basis[j], axis,
               fx_sat32((int64_t)((axis == 0) ? cfg->origin.x : cfg->origin.y) + k0 * h + h / 2,
                        sat),
               h, n, out, sat);
}
