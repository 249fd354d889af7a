/* Algorithm 1: consensus-based adaptive coverage, one robot, one step. */
#include "covctl/coverage.h"

#include "int_util.h"

#define COV_MAGIC 0x434F5631U /* "COV1" */
#define COORD_LIMIT FX_FROM_INT(8192)

/* ---------------------------------------------------------------- helpers */

static unsigned lam_index(unsigned m, unsigned j, unsigned k)
{
    /* packed upper triangle, j <= k */
    return j * (2U * m - j + 1U) / 2U + (k - j);
}

/* round(v / 2^s) for v >= 0 (fx_rshift_round's result, without the sign
 * branch), 1 <= s <= 62. */
static int64_t shr_round_pos(int64_t v, unsigned s)
{
    return (int64_t)(((uint64_t)v + ((uint64_t)1 << (s - 1U))) >> s);
}

/* fx_mul64_shift with the 32 x 32-bit case inline (the common one in the
 * consensus sums). */
static int64_t mul_shift(int64_t a, int64_t b, unsigned shift, uint32_t *sat)
{
    if (int_fits32(a) && int_fits32(b) && shift <= 62U) {
        return fx_rshift_round(a * b, shift);
    }
    return fx_mul64_shift(a, b, shift, sat);
}

/* round(a b / 2^30) for 0 <= a < 2^63, 0 <= b < 2^63 (fx_mul64_shift's
 * result for non-negative operands, saturating at INT64_MAX): the product
 * in 128 bits (int_mul_u64). */
static int64_t mul_pos_shr30(int64_t a, int64_t b, uint32_t *sat)
{
    int_u128_t p = int_mul_u64((uint64_t)a, (uint64_t)b);
    /* floor(p / 2^30) plus bit 29 of p: round half up */
    uint64_t r = (p.lo >> 30) | (p.hi << 34);
    r += (p.lo >> 29) & 1U;
    if ((p.hi >> 30) != 0U || r > (uint64_t)INT64_MAX) {
        if (sat != 0) {
            (*sat)++;
        }
        return INT64_MAX;
    }
    return (int64_t)r;
}

/* b_j = c_j a_j in Q24 phi units (the peak height of basis j).  Q24, not
 * Q16: with a small a_min and a wide basis, b_j is ~0.01 and Q16 would cost
 * 1e-3 relative. */
static int64_t peak(const cov_config_t *cfg, const fx_t *a_hat, unsigned j, uint32_t *sat)
{
    return fx_mul64_shift(cfg->basis[j].c, a_hat[j], 24U, sat);
}

/* ---------------------------------------------------------------- line seeds */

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
static void seeds_init(cov_config_t *cfg, fx_t xmin, fx_t xmax, fx_t ymin, fx_t ymax)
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
static void grid_line(const cov_config_t *cfg, unsigned j, int axis, fx_t h, int64_t k0,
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

/* ---------------------------------------------------------------- config */

static int same_x_line(const cov_basis_t *a, const cov_basis_t *b)
{
    return a->mu.x == b->mu.x && a->sigma == b->sigma;
}

/* cfg->sum_order: the bases grouped by (sigma, mu.x), stable (insertion
 * sort, m <= 16); new_x marks the first basis of each group. */
static void sum_order_init(cov_config_t *cfg)
{
    unsigned i;
    for (i = 0; i < cfg->m; i++) {
        const cov_basis_t *bi = &cfg->basis[i];
        unsigned k = i;
        while (k > 0U) {
            const cov_basis_t *bk = &cfg->basis[cfg->sum_order[k - 1U]];
            if (bk->sigma < bi->sigma || (bk->sigma == bi->sigma && bk->mu.x <= bi->mu.x)) {
                break;
            }
            cfg->sum_order[k] = cfg->sum_order[k - 1U];
            k--;
        }
        cfg->sum_order[k] = (uint8_t)i;
    }
    for (i = 0; i < COV_MAX_BASIS; i++) {
        cfg->new_x[i] = 0U;
        if (i >= cfg->m) {
            cfg->sum_order[i] = 0U;
        } else if (i == 0U || !same_x_line(&cfg->basis[cfg->sum_order[i]],
                                           &cfg->basis[cfg->sum_order[i - 1U]])) {
            cfg->new_x[i] = 1U;
        }
    }
}

int cov_config_init(cov_config_t *cfg)
{
    unsigned k;
    int orient;
    fx_t xmin;
    fx_t ymin;
    fx_t xmax;
    fx_t ymax;

    if (cfg == 0) {
        return COV_ERR_NULL;
    }
    cfg->magic = 0U;
    if (cfg->n_env < 3U || cfg->n_env > COV_MAX_ENV_VERTS) {
        return COV_ERR_ENV_VERTS;
    }
    for (k = 0; k < cfg->n_env; k++) {
        fx_t x = cfg->env[k].x;
        fx_t y = cfg->env[k].y;
        if (x > COORD_LIMIT || x < -COORD_LIMIT || y > COORD_LIMIT || y < -COORD_LIMIT) {
            return COV_ERR_ENV_RANGE;
        }
    }
    orient = geo_convexity(cfg->env, cfg->n_env);
    if (orient == 0) {
        return COV_ERR_ENV_NOT_CONVEX;
    }
    cfg->q.n = cfg->n_env;
    for (k = 0; k < cfg->n_env; k++) {
        unsigned src = (orient > 0) ? k : (cfg->n_env - 1U - k);
        cfg->q.v[k] = cfg->env[src];
        cfg->q.label[k] = GEO_LABEL_ENV;
    }
    xmin = xmax = cfg->q.v[0].x;
    ymin = ymax = cfg->q.v[0].y;
    for (k = 1; k < cfg->n_env; k++) {
        cov_vec_t v = cfg->q.v[k];
        xmin = (v.x < xmin) ? v.x : xmin;
        xmax = (v.x > xmax) ? v.x : xmax;
        ymin = (v.y < ymin) ? v.y : ymin;
        ymax = (v.y > ymax) ? v.y : ymax;
    }
    cfg->origin.x = xmin;
    cfg->origin.y = ymin;
    if (cfg->m < 1U || cfg->m > COV_MAX_BASIS) {
        return COV_ERR_BASIS_COUNT;
    }
    for (k = 0; k < cfg->m; k++) {
        if (basis_init(&cfg->basis[k], cfg->mu[k], cfg->sigma[k]) != 0) {
            return COV_ERR_SIGMA;
        }
    }
    /* The pitch is kept a multiple of 2 LSB so that grid centres
     * (corner + (k + 1/2) h) are exact in Q16.16. */
    if (cfg->pitch < 2 || cfg->pitch > xmax - xmin || cfg->pitch > ymax - ymin) {
        return COV_ERR_PITCH;
    }
    cfg->pitch &= ~(fx_t)1;
    sum_order_init(cfg);
    for (k = 0; k < cfg->m; k++) {
        /* basis_line's ratio at the configured pitch (see basis.h) */
        cov_basis_t *b = &cfg->basis[k];
        b->line_c = basis_shape_d2(b, 2 * (int64_t)cfg->pitch * cfg->pitch, 0);
        b->line_h = cfg->pitch;
    }
    seeds_init(cfg, xmin, xmax, ymin, ymax);
    if (cfg->gamma < 0 || cfg->zeta < 0) {
        return COV_ERR_GAIN;
    }
    if (cfg->a_min <= 0) {
        return COV_ERR_AMIN;
    }
    if (cfg->forget_shift < 1U || cfg->forget_shift > 20U) {
        return COV_ERR_FORGET;
    }
    if (cfg->weighting != COV_WEIGHT_BINARY && cfg->weighting != COV_WEIGHT_EDGE_LENGTH) {
        return COV_ERR_WEIGHTING;
    }
    if (cfg->integration != COV_INTEGRATE_STRIPS && cfg->integration != COV_INTEGRATE_CENTRES) {
        return COV_ERR_INTEGRATION;
    }
    cfg->magic = COV_MAGIC;
    return COV_OK;
}

int cov_state_init(cov_state_t *st, const cov_config_t *cfg)
{
    unsigned k;
    if (st == 0 || cfg == 0) {
        return COV_ERR_NULL;
    }
    if (cfg->magic != COV_MAGIC) {
        return COV_ERR_STATE;
    }
    for (k = 0; k < COV_MAX_BASIS; k++) {
        st->a_hat[k] = (k < cfg->m) ? cfg->a_min : 0;
        st->lambda[k] = 0;
    }
    for (k = 0; k < COV_LAMBDA_LEN; k++) {
        st->Lambda[k] = 0;
    }
    st->steps = 0U;
    st->sat = 0U;
    st->magic = COV_MAGIC;
    return COV_OK;
}

/* ---------------------------------------------------------------- phi_hat */

fx_t cov_phi_hat(const cov_config_t *cfg, const fx_t *a_hat, cov_vec_t q, uint32_t *sat)
{
    unsigned j;
    int64_t s = 0;
    for (j = 0; j < cfg->m; j++) {
        fx30_t g = basis_shape(&cfg->basis[j], q, sat);
        s += fx_mul64_shift(peak(cfg, a_hat, j, sat), g, 38U, sat); /* Q24 * Q30 -> Q16 */
    }
    return fx_sat32(s, sat);
}

/* ---------------------------------------------------------------- cell */

/* The cell is computed in a local frame: coordinates relative to the robot,
 * scaled up by 2^shift (Q(16+shift) metres), with shift chosen per step as
 * large as possible (at most LOCAL_SHIFT_MAX) while every environment vertex
 * stays within 2^28.  This keeps every product exact in int64 and gives
 * vertices a resolution of 2^-(16+shift) m (1.5e-8 m in a 2.44 m arena)
 * instead of Q16.16's 1.5e-5 m, so cell areas and strip ends are accurate
 * even for small cells. */
#define LOCAL_SHIFT_MAX 12
#define LOCAL_ENV_LIMIT ((int64_t)1 << 28)
#define LOCAL_NEIGH_LIMIT ((int64_t)1 << 30)

/* Largest squared distance of a vertex of p from the origin (the robot). */
static int64_t max_radius2(const geo_poly_t *p)
{
    unsigned k;
    int64_t r2 = 0;
    for (k = 0; k < p->n; k++) {
        int64_t d2 = (int64_t)p->v[k].x * p->v[k].x + (int64_t)p->v[k].y * p->v[k].y;
        r2 = (d2 > r2) ? d2 : r2;
    }
    return r2;
}

/* 1 when pos lies within 2^28 LSB (4096 m) of every vertex of Q in x and y,
 * so that the local frame holds it (the step's documented input range). */
static int position_in_range(const cov_config_t *cfg, cov_vec_t pos)
{
    unsigned k;
    for (k = 0; k < cfg->q.n; k++) {
        if (int_abs64((int64_t)cfg->q.v[k].x - pos.x) > LOCAL_ENV_LIMIT ||
            int_abs64((int64_t)cfg->q.v[k].y - pos.y) > LOCAL_ENV_LIMIT) {
            return 0;
        }
    }
    return 1;
}

static unsigned local_shift(const cov_config_t *cfg, cov_vec_t pos)
{
    int64_t r = 1;
    unsigned k;
    unsigned s = 0U;
    for (k = 0; k < cfg->q.n; k++) {
        int64_t dx = int_abs64((int64_t)cfg->q.v[k].x - pos.x);
        int64_t dy = int_abs64((int64_t)cfg->q.v[k].y - pos.y);
        r = (dx > r) ? dx : r;
        r = (dy > r) ? dy : r;
    }
    while (s < LOCAL_SHIFT_MAX && (r << (s + 1U)) <= LOCAL_ENV_LIMIT) {
        s++;
    }
    return s;
}

/* V_i: Q clipped by the bisector of every neighbour, in the local frame
 * (w->local), and in absolute Q16.16 (w->cell).  Fills the flags, edge
 * lengths, Voronoi neighbours, weights and the cell area in out. */
static void cell_geometry(const cov_config_t *cfg, cov_work_t *w, cov_vec_t pos,
                          const cov_neighbour_t *nb, unsigned n_nb, cov_output_t *out,
                          uint32_t *sat)
{
    geo_poly_t *cur = &w->local;
    geo_poly_t *nxt = &w->tmp;
    unsigned k;
    unsigned j;
    unsigned s = local_shift(cfg, pos);

    w->shift = s;
    cur->n = cfg->q.n;
    for (k = 0; k < cfg->q.n; k++) {
        /* within 2^28 by the choice of s: exact */
        cur->v[k].x = (fx_t)(((int64_t)cfg->q.v[k].x - pos.x) * ((int64_t)1 << s));
        cur->v[k].y = (fx_t)(((int64_t)cfg->q.v[k].y - pos.y) * ((int64_t)1 << s));
        cur->label[k] = GEO_LABEL_ENV;
    }
    if (n_nb == 0U) {
        out->flags |= COV_FLAG_NO_NEIGHBOURS;
    }
    if (!geo_contains(&cfg->q, pos)) {
        out->flags |= COV_FLAG_OUTSIDE_ENV;
    }
    /* Nearest neighbours first: the cell shrinks fast, and a neighbour whose
     * bisector lies beyond every vertex of the current cell (|d| > 2 R) cannot
     * cut it and is skipped without clipping.  The result does not depend on
     * the order (an intersection of half-planes). */
    {
        uint8_t order[COV_MAX_NEIGHBOURS];
        int64_t dist2[COV_MAX_NEIGHBOURS];
        int64_t r2 = max_radius2(cur);
        for (j = 0; j < n_nb; j++) {
            int64_t dx = ((int64_t)nb[j].pos.x - pos.x) * ((int64_t)1 << s);
            int64_t dy = ((int64_t)nb[j].pos.y - pos.y) * ((int64_t)1 << s);
            unsigned i = j;
            if (!geo_contains(&cfg->q, nb[j].pos)) {
                out->flags |= COV_FLAG_NEIGH_OUTSIDE;
            }
            if (dx == 0 && dy == 0) {
                out->flags |= COV_FLAG_NEIGH_COINCIDENT;
            }
            dist2[j] = (int_abs64(dx) > LOCAL_NEIGH_LIMIT || int_abs64(dy) > LOCAL_NEIGH_LIMIT)
                           ? INT64_MAX
                           : dx * dx + dy * dy;
            while (i > 0U && dist2[order[i - 1U]] > dist2[j]) {
                order[i] = order[i - 1U];
                i--;
            }
            order[i] = (uint8_t)j;
        }
        for (k = 0; k < n_nb; k++) {
            unsigned jj = order[k];
            cov_vec_t d;
            if (dist2[jj] == 0 || cur->n == 0U) {
                continue; /* coincident (flagged above), or nothing left */
            }
            if (dist2[jj] == INT64_MAX || dist2[jj] > 4 * r2) {
                continue; /* its bisector lies beyond the cell: it cannot cut */
            }
            d.x = (fx_t)(((int64_t)nb[jj].pos.x - pos.x) * ((int64_t)1 << s));
            d.y = (fx_t)(((int64_t)nb[jj].pos.y - pos.y) * ((int64_t)1 << s));
            /* keep r with d.r <= |d|^2 / 2 */
            if (geo_clip(cur, nxt, d, dist2[jj] / 2, (int16_t)jj, sat) != GEO_OK) {
                out->flags |= COV_FLAG_POLY_OVERFLOW;
            }
            {
                geo_poly_t *t = cur;
                cur = nxt;
                nxt = t;
            }
            r2 = max_radius2(cur);
        }
    }
    if (cur != &w->local) {
        w->local = *cur;
    }
    w->cell.n = w->local.n;
    for (k = 0; k < w->local.n; k++) {
        w->cell.v[k].x = fx_sat32((int64_t)pos.x + fx_rshift_round(w->local.v[k].x, s), sat);
        w->cell.v[k].y = fx_sat32((int64_t)pos.y + fx_rshift_round(w->local.v[k].y, s), sat);
        w->cell.label[k] = w->local.label[k];
    }
    for (j = 0; j < COV_MAX_NEIGHBOURS; j++) {
        out->edge_len[j] = 0;
        out->voronoi[j] = 0U;
        out->weight[j] = 0;
    }
    for (k = 0; k < w->local.n; k++) {
        int16_t lab = w->local.label[k];
        if (lab >= 0 && (unsigned)lab < n_nb) {
            fx_t len = (fx_t)fx_rshift_round(geo_edge_length(&w->local, k), s);
            out->edge_len[lab] = fx_add(out->edge_len[lab], len, sat);
        }
    }
    out->n_voronoi = 0U;
    for (j = 0; j < n_nb; j++) {
        if (out->edge_len[j] > COV_EDGE_EPS) {
            out->voronoi[j] = 1U;
            out->n_voronoi++;
            out->weight[j] = (cfg->weighting == COV_WEIGHT_EDGE_LENGTH) ? out->edge_len[j] : FX_ONE;
        }
    }
    {
        /* twice the area in Q(32 + 2s) -> area in Q32 */
        int64_t a2 = geo_area2(&w->local);
        out->cell_area = fx_rshift_round(a2, 1U + 2U * s);
    }
}

/* Index range of lattice centres corner + (k + 1/2) h inside [lo, hi]. */
static void lattice_range(fx_t corner, fx_t h, fx_t lo, fx_t hi, int64_t *klo, int64_t *khi)
{
    int64_t h2 = 2 * (int64_t)h;
    *klo = int_ceil_div(2 * ((int64_t)lo - corner) - h, h2);
    *khi = int_floor_div(2 * ((int64_t)hi - corner) - h, h2);
}

/* Index of the lattice square [corner + k h, corner + (k + 1) h) holding x. */
static int64_t square_of(fx_t corner, fx_t h, fx_t x)
{
    return int_floor_div((int64_t)x - corner, h);
}

static fx_t lattice_centre(fx_t corner, fx_t h, int64_t k, uint32_t *sat)
{
    return fx_sat32((int64_t)corner + k * h + h / 2, sat);
}

/* Division by the local pitch without a division per use: h (0 < h <
 * 2^31) with its bit length t and inv = floor((2^(31+t) - 1) / h), which lies
 * in [2^31, 2^32). */
typedef struct {
    int64_t h;
    uint64_t inv;
    unsigned t;
} pitch_recip_t;

static pitch_recip_t pitch_recip(fx_t h)
{
    pitch_recip_t p;
    p.h = h;
    p.t = (unsigned)int_bit_length((uint64_t)h);
    p.inv = ((((uint64_t)1) << (31U + p.t)) - 1U) / (uint64_t)h;
    return p;
}

/* Fraction (Q30) of length len of the pitch h, clamped to [0, 1]: for
 * 0 < len < h, round(len 2^30 / h) with ties away from zero, exactly as
 * fx_div64 rounds.  The quotient estimate (len inv) >> (t + 1) is at most
 * 1 below floor(len 2^30 / h) (len < h < 2^t); the remainder corrects it. */
static fx30_t fraction(int64_t len, const pitch_recip_t *p)
{
    uint64_t q;
    uint64_t rem;
    uint64_t num;
    if (len <= 0) {
        return 0;
    }
    if (len >= p->h) {
        return FX30_ONE;
    }
    num = (uint64_t)len << 30;
    q = ((uint64_t)len * p->inv) >> (p->t + 1U);
    rem = num - q * (uint64_t)p->h;
    while (rem >= (uint64_t)p->h) {
        rem -= (uint64_t)p->h;
        q++;
    }
    if (rem >= (uint64_t)p->h - rem) {
        q++;
    }
    return (fx30_t)q;
}

/* The sample lines of the cell's rows: row r is read at y0 + r h, clamped
 * into [ymin, ymax] when clamp is set (the strip rule). */
typedef struct {
    int64_t y0;
    int64_t h;
    int64_t ymin;
    int64_t ymax;
    unsigned nr;
    int clamp;
} row_lines_t;

static int64_t row_line_y(const row_lines_t *g, int64_t r)
{
    int64_t y = g->y0 + r * g->h;
    if (g->clamp) {
        y = (y < g->ymin) ? g->ymin : ((y > g->ymax) ? g->ymax : y);
    }
    return y;
}

/* Rows [*r0, *r1] whose line lies in [ylo, yhi] (the lines' y never
 * decreases with r); empty when *r0 > *r1. */
static void rows_between(const row_lines_t *g, int64_t ylo, int64_t yhi, int64_t *r0,
                         int64_t *r1)
{
    int64_t n = (int64_t)g->nr;
    int64_t a = -int_floor_div(g->y0 - ylo, g->h); /* ceil((ylo - y0) / h) */
    int64_t b = int_floor_div(yhi - g->y0, g->h);
    a = (a < 0) ? 0 : ((a > n) ? n : a);
    b = (b < -1) ? -1 : ((b > n - 1) ? n - 1 : b);
    /* the clamped end rows may sit off the progression */
    while (a > 0 && row_line_y(g, a - 1) >= ylo) {
        a--;
    }
    while (a < n && row_line_y(g, a) < ylo) {
        a++;
    }
    while (b + 1 < n && row_line_y(g, b + 1) <= yhi) {
        b++;
    }
    while (b >= 0 && row_line_y(g, b) > yhi) {
        b--;
    }
    *r0 = a;
    *r1 = b;
}

static void widen(int32_t *xl, int32_t *xr, int64_t r, fx_t x)
{
    xl[r] = (x < xl[r]) ? x : xl[r];
    xr[r] = (x > xr[r]) ? x : xr[r];
}

/* The x where edge a-b meets the line of every row it reaches, merged into
 * the rows' extents [xl, xr] (geo_row_span's rule, per edge instead of per
 * row).  x = a.x + round(dx (y - a.y) / dy) as geo_row_span computes it;
 * along the rows the quotient is carried as floor and remainder, so an edge
 * costs two divisions instead of one per row. */
static void edge_rows(cov_vec_t a, cov_vec_t b, const row_lines_t *g, int32_t *xl, int32_t *xr,
                      uint32_t *sat)
{
    int64_t ylo = (a.y < b.y) ? a.y : b.y;
    int64_t yhi = (a.y < b.y) ? b.y : a.y;
    int64_t r0;
    int64_t r1;
    int64_t r;
    int64_t den;
    int64_t sdx;
    int64_t num = 0;
    int64_t fq = 0;
    int64_t rem = 0;
    int64_t step_q = 0;
    int64_t step_r = 0;
    int64_t yprev = 0;
    int have = 0;
    int have_step = 0;

    rows_between(g, ylo, yhi, &r0, &r1);
    if (a.y == b.y) {
        /* horizontal edge on the line: both ends count */
        for (r = r0; r <= r1; r++) {
            widen(xl, xr, r, a.x);
            widen(xl, xr, r, b.x);
        }
        return;
    }
    den = (b.y > a.y) ? (int64_t)b.y - a.y : (int64_t)a.y - b.y;
    sdx = (b.y > a.y) ? (int64_t)b.x - a.x : (int64_t)a.x - b.x;
    for (r = r0; r <= r1; r++) {
        int64_t y = row_line_y(g, r);
        int64_t q;
        if (have && y - yprev == g->h) {
            if (!have_step) {
                int64_t step = sdx * g->h;
                step_q = int_floor_div(step, den);
                step_r = step - step_q * den;
                have_step = 1;
            }
            num += sdx * g->h;
            fq += step_q;
            rem += step_r;
            if (rem >= den) {
                rem -= den;
                fq++;
            }
        } else {
            num = sdx * (y - a.y);
            fq = int_floor_div(num, den);
            rem = num - fq * den;
            have = 1;
        }
        yprev = y;
        /* round half away from zero (fx_div64) from floor and remainder */
        q = fq + ((num >= 0) ? (rem >= den - rem) : (rem > den - rem));
        widen(xl, xr, r, fx_sat32((int64_t)a.x + q, sat));
    }
}

/* Per grid row r: the squares col_lo..col_hi carry weight 1, except the end
 * squares, which carry frac_lo / frac_hi (Q30) of a square.  Fills the row
 * tables for the cell's rows rlo..rlo+nr-1 and returns the number of squares
 * with non-zero weight; *kmin, *kmax get the column range.  Each row's
 * extent is where its line (the strip's centre line, clamped into the
 * cell, or the row of centres) meets the cell, exactly as geo_row_span
 * finds it; the extents are gathered edge by edge into col_lo / col_hi
 * first, then turned into columns. */
static uint32_t row_spans(const cov_config_t *cfg, cov_work_t *w, cov_vec_t corner, fx_t h,
                          int64_t rlo, unsigned nr, fx_t ymin, fx_t ymax, int64_t *kmin,
                          int64_t *kmax, uint32_t *sat)
{
    const geo_poly_t *c = &w->local;
    uint32_t squares = 0U;
    unsigned r;
    unsigned k;
    row_lines_t lines;
    pitch_recip_t rc = pitch_recip(h);

    *kmin = INT64_MAX;
    *kmax = INT64_MIN;
    lines.y0 = lattice_centre(corner.y, h, rlo, sat);
    lines.h = h;
    lines.ymin = ymin;
    lines.ymax = ymax;
    lines.nr = nr;
    lines.clamp = (cfg->integration == COV_INTEGRATE_STRIPS);
    for (r = 0; r < nr; r++) {
        w->col_lo[r] = FX_MAX;
        w->col_hi[r] = FX_MIN;
    }
    for (k = 0; k < c->n; k++) {
        edge_rows(c->v[k], c->v[(k + 1U) % c->n], &lines, w->col_lo, w->col_hi, sat);
    }
    for (r = 0; r < nr; r++) {
        fx_t y = lattice_centre(corner.y, h, rlo + (int64_t)r, sat);
        fx_t xl = w->col_lo[r];
        fx_t xr = w->col_hi[r];
        int64_t a;
        int64_t b;
        w->col_lo[r] = 1;
        w->col_hi[r] = 0;
        w->frac_lo[r] = 0;
        w->frac_hi[r] = 0;
        w->frac_y[r] = FX30_ONE;
        if (cfg->integration == COV_INTEGRATE_STRIPS) {
            /* the strip [y - h/2, y + h/2] counts with the fraction of it
             * inside [ymin, ymax]; its span is read on the centre line,
             * clamped into the cell */
            int64_t lo = (int64_t)y - h / 2;
            int64_t hi = (int64_t)y + h / 2;
            lo = (lo < ymin) ? ymin : lo;
            hi = (hi > ymax) ? ymax : hi;
            w->frac_y[r] = fraction(hi - lo, &rc);
            if (w->frac_y[r] == 0) {
                continue;
            }
        }
        if (xl > xr) {
            continue; /* the line misses the cell */
        }
        if (cfg->integration == COV_INTEGRATE_CENTRES) {
            lattice_range(corner.x, h, xl, xr, &a, &b);
            if (a > b) {
                continue;
            }
            w->frac_lo[r] = FX30_ONE;
            w->frac_hi[r] = FX30_ONE;
        } else {
            int64_t left_end;
            int64_t right_start;
            if (xr <= xl) {
                continue;
            }
            a = square_of(corner.x, h, xl);
            b = square_of(corner.x, h, xr);
            left_end = (int64_t)corner.x + (a + 1) * h;
            right_start = (int64_t)corner.x + b * h;
            if (a == b) {
                w->frac_lo[r] = fraction((int64_t)xr - xl, &rc);
                w->frac_hi[r] = w->frac_lo[r];
            } else {
                w->frac_lo[r] = fraction(left_end - xl, &rc);
                w->frac_hi[r] = fraction((int64_t)xr - right_start, &rc);
            }
        }
        w->col_lo[r] = (int32_t)a;
        w->col_hi[r] = (int32_t)b;
        *kmin = (a < *kmin) ? a : *kmin;
        *kmax = (b > *kmax) ? b : *kmax;
        squares += (uint32_t)(b - a + 1);
    }
    return squares;
}

/* g-weighted sums of one row: S = sum f_k g_k, SX = sum f_k k g_k over the
 * row's squares (k relative to the cell's first column), Q30. */
static void row_sums(const cov_work_t *w, unsigned r, int64_t kmin, int64_t *S, int64_t *SX)
{
    int64_t lo = (int64_t)w->col_lo[r] - kmin;
    int64_t hi = (int64_t)w->col_hi[r] - kmin;
    int64_t glo = shr_round_pos((int64_t)w->frac_lo[r] * w->gx[lo], 30U);
    if (lo == hi) {
        *S = glo;
        *SX = lo * glo;
        return;
    }
    {
        int64_t ghi = shr_round_pos((int64_t)w->frac_hi[r] * w->gx[hi], 30U);
        *S = glo + ghi + (w->pre[hi] - w->pre[lo + 1]);
        *SX = lo * glo + hi * ghi + (w->prex[hi] - w->prex[lo + 1]);
    }
}

/* The column work of one basis, shared by every basis with the same mu.x
 * and sigma: gx along the cell's nc columns from x0, its prefix sums, and
 * each row's S and SX (row_sums) in w->rs (Q30 >> 8, <= 2^30: a row has at
 * most 2^8 squares of g <= 1) and w->rsx (Q30 >> 16, <= 2^30); 0 for rows
 * outside the cell. */
static void column_sums(const cov_config_t *cfg, cov_work_t *w, unsigned j, fx_t h, unsigned nc,
                        unsigned nr, int64_t kmin, uint32_t *sat)
{
    unsigned k;
    unsigned r;
    grid_line(cfg, j, 0, h, kmin, nc, w->gx, sat);
    w->pre[0] = 0;
    w->prex[0] = 0;
    for (k = 0; k < nc; k++) {
        w->pre[k + 1U] = w->pre[k] + w->gx[k];
        w->prex[k + 1U] = w->prex[k] + (int64_t)k * w->gx[k];
    }
    for (r = 0; r < nr; r++) {
        int64_t rs;
        int64_t rsx;
        if (w->col_lo[r] > w->col_hi[r]) {
            w->rs[r] = 0;
            w->rsx[r] = 0;
            continue;
        }
        row_sums(w, r, kmin, &rs, &rsx);
        w->rs[r] = (int32_t)shr_round_pos(rs, 8U);
        w->rsx[r] = (int32_t)shr_round_pos(rsx, 16U);
    }
}

/* Fills out->mass, centroid, waypoint, grid_squares, pitch_used from the
 * cell in w->local (frame shift w->shift) and a_hat.  The lattice geometry
 * (which squares, what fractions) is worked out in the local frame; the
 * basis values at the square centres in absolute Q16.16. */
static void cell_sums(const cov_config_t *cfg, cov_work_t *w, cov_vec_t pos, const fx_t *a_hat,
                      cov_output_t *out, uint32_t *sat)
{
    const geo_poly_t *c = &w->local;
    unsigned s = w->shift;
    fx_t h = cfg->pitch;
    fx_t hl;
    cov_vec_t corner;
    fx_t xmin;
    fx_t xmax;
    fx_t ymin;
    fx_t ymax;
    int64_t rlo;
    int64_t rhi;
    int64_t kmin;
    int64_t kmax;
    unsigned nr;
    unsigned nc;
    unsigned r;
    unsigned k;
    unsigned i;
    int64_t M = 0;
    int64_t LX = 0;
    int64_t LY = 0;
    uint32_t squares;

    out->mass = 0;
    out->grid_squares = 0U;
    out->pitch_used = h;
    if (c->n == 0U) {
        out->flags |= COV_FLAG_EMPTY_CELL;
        out->centroid = geo_closest_point(&cfg->q, pos, sat);
        out->waypoint = out->centroid;
        return;
    }
    xmin = xmax = c->v[0].x;
    ymin = ymax = c->v[0].y;
    for (k = 1; k < c->n; k++) {
        xmin = (c->v[k].x < xmin) ? c->v[k].x : xmin;
        xmax = (c->v[k].x > xmax) ? c->v[k].x : xmax;
        ymin = (c->v[k].y < ymin) ? c->v[k].y : ymin;
        ymax = (c->v[k].y > ymax) ? c->v[k].y : ymax;
    }
    /* the lattice corner in the local frame (exact: within 2^28) */
    corner.x = (fx_t)(((int64_t)cfg->origin.x - pos.x) * ((int64_t)1 << s));
    corner.y = (fx_t)(((int64_t)cfg->origin.y - pos.y) * ((int64_t)1 << s));
    /* A cell spanning more than COV_GRID_MAX squares is summed on the coarser
     * lattice of pitch 2h, 4h, ... anchored at the same corner. */
    for (;;) {
        int64_t ncols;
        hl = (fx_t)((int64_t)h * ((int64_t)1 << s));
        ncols = square_of(corner.x, hl, xmax) - square_of(corner.x, hl, xmin) + 1;
        if (cfg->integration == COV_INTEGRATE_STRIPS) {
            /* every strip that overlaps the cell's y-extent */
            rlo = square_of(corner.y, hl, ymin);
            rhi = square_of(corner.y, hl, ymax);
        } else {
            lattice_range(corner.y, hl, ymin, ymax, &rlo, &rhi);
        }
        if ((ncols <= COV_GRID_MAX && rhi - rlo + 1 <= COV_GRID_MAX) ||
            (int64_t)h * 2 * ((int64_t)1 << s) > LOCAL_ENV_LIMIT) {
            break;
        }
        h *= 2;
        out->flags |= COV_FLAG_GRID_COARSENED;
    }
    out->pitch_used = h;
    nr = (rhi >= rlo) ? (unsigned)(rhi - rlo + 1) : 0U;
    if (nr > COV_GRID_MAX) {
        nr = 0U; /* unreachable with the coarsening above */
    }
    squares = row_spans(cfg, w, corner, hl, rlo, nr, ymin, ymax, &kmin, &kmax, sat);
    out->grid_squares = squares;
    if (squares == 0U || kmax - kmin + 1 > COV_GRID_MAX) {
        out->flags |= COV_FLAG_ZERO_MASS;
        out->centroid = geo_centroid(&w->cell, sat);
        out->waypoint = out->centroid;
        return;
    }
    nc = (unsigned)(kmax - kmin + 1);
    for (i = 0; i < cfg->m; i++) {
        unsigned j = cfg->sum_order[i];
        int64_t S = 0;
        int64_t SX = 0;
        int64_t SY = 0;
        int64_t bpk;
        if (cfg->new_x[i]) {
            column_sums(cfg, w, j, h, nc, nr, kmin, sat);
        }
        grid_line(cfg, j, 1, h, rlo, nr, w->gy, sat);
        for (r = 0; r < nr; r++) {
            int64_t t;
            int64_t gyf = w->gy[r];
            /* the strip's basis value times its covered fraction (Q30) */
            if (w->frac_y[r] != FX30_ONE) {
                gyf = shr_round_pos(gyf * w->frac_y[r], 30U);
            }
            /* rs, rsx <= 2^30: the products with gyf fit in 64 bits; rows
             * outside the cell have rs = rsx = 0 */
            t = shr_round_pos(gyf * w->rs[r], 28U); /* Q24 */
            S += t;
            SY += (int64_t)r * t;
            SX += shr_round_pos(gyf * w->rsx[r], 20U); /* Q24 */
        }
        bpk = peak(cfg, a_hat, j, sat);
        M += fx_mul64_shift(bpk, S, 24U, sat); /* Q24 * Q24 -> Q24 */
        LX += fx_mul64_shift(bpk, SX, 24U, sat);
        LY += fx_mul64_shift(bpk, SY, 24U, sat);
    }
    if (M <= 0) {
        out->flags |= COV_FLAG_ZERO_MASS;
        out->centroid = geo_centroid(&w->cell, sat);
        out->waypoint = out->centroid;
        return;
    }
    /* mass = M (Q24 phi per square) * h^2 (Q32) -> Q32 */
    out->mass = fx_mul64_shift(M, (int64_t)h * h, 24U, sat);
    {
        /* mean column and row offsets, Q16, in [0, nc) and [0, nr) */
        int sh = int_bit_length((uint64_t)M) - 38;
        int64_t den = M;
        int64_t nx = LX;
        int64_t ny = LY;
        int64_t mx;
        int64_t my;
        if (sh > 0) {
            den = fx_rshift_round(den, (unsigned)sh);
            nx = fx_rshift_round(nx, (unsigned)sh);
            ny = fx_rshift_round(ny, (unsigned)sh);
        }
        mx = fx_div64(nx * 65536, den, sat);
        my = fx_div64(ny * 65536, den, sat);
        out->centroid.x = fx_sat32((int64_t)lattice_centre(cfg->origin.x, h, kmin, sat) +
                                       fx_mul64_shift(mx, h, 16U, sat),
                                   sat);
        out->centroid.y = fx_sat32((int64_t)lattice_centre(cfg->origin.y, h, rlo, sat) +
                                       fx_mul64_shift(my, h, 16U, sat),
                                   sat);
        out->waypoint = out->centroid;
    }
}

int cov_cell(const cov_config_t *cfg, cov_work_t *work, cov_vec_t pos, const fx_t *a_hat,
             const cov_neighbour_t *nb, unsigned n_nb, cov_output_t *out, uint32_t *sat)
{
    if (cfg == 0 || work == 0 || a_hat == 0 || out == 0 || (nb == 0 && n_nb > 0U)) {
        return COV_ERR_NULL;
    }
    if (cfg->magic != COV_MAGIC) {
        return COV_ERR_STATE;
    }
    if (n_nb > COV_MAX_NEIGHBOURS) {
        return COV_ERR_NEIGHBOURS;
    }
    if (!position_in_range(cfg, pos)) {
        return COV_ERR_POSITION;
    }
    out->flags = 0U;
    cell_geometry(cfg, work, pos, nb, n_nb, out, sat);
    cell_sums(cfg, work, pos, a_hat, out, sat);
    return COV_OK;
}

/* ---------------------------------------------------------------- learning */

static void learn(const cov_config_t *cfg, cov_state_t *st, cov_vec_t pos, fx_t phi,
                  const cov_neighbour_t *nb, unsigned n_nb, cov_output_t *out, uint32_t *sat)
{
    unsigned m = cfg->m;
    unsigned j;
    unsigned k;
    fx30_t g[COV_MAX_BASIS];
    int64_t b[COV_MAX_BASIS];
    int64_t tr = 0;
    int64_t wsum = 0;
    int64_t s;
    int64_t nu;

    for (j = 0; j < m; j++) {
        g[j] = basis_shape(&cfg->basis[j], pos, sat);
    }
    /* data weighting: forget once N_w = 2^forget_shift steps are in */
    if (st->steps >= ((uint32_t)1 << cfg->forget_shift)) {
        for (k = 0; k < (m * (m + 1U)) / 2U; k++) {
            st->Lambda[k] -= fx_rshift_round(st->Lambda[k], cfg->forget_shift);
        }
        for (j = 0; j < m; j++) {
            st->lambda[j] -= fx_rshift_round(st->lambda[j], cfg->forget_shift);
        }
    }
    for (j = 0; j < m; j++) {
        for (k = j; k < m; k++) {
            st->Lambda[lam_index(m, j, k)] += shr_round_pos((int64_t)g[j] * g[k], 30U);
        }
        st->lambda[j] += fx_rshift_round((int64_t)g[j] * phi, 30U);
    }
    /* s = gamma tr(Lambda) + zeta sum w, Q16 */
    for (j = 0; j < m; j++) {
        int64_t c2 = cfg->basis[j].c2; /* c^2, Q32 */
        tr += fx_mul64_shift(c2, st->Lambda[lam_index(m, j, j)], 46U, sat); /* Q16 */
    }
    for (k = 0; k < n_nb; k++) {
        if (out->voronoi[k] && nb[k].has_ahat) {
            wsum += out->weight[k];
        }
    }
    s = fx_mul64_shift(cfg->gamma, tr, 16U, sat) + fx_mul64_shift(cfg->zeta, wsum, 16U, sat);
    if (s > FX_ONE) {
        nu = fx_div64((int64_t)1 << 46, s, sat); /* Q30 */
        out->flags |= COV_FLAG_NORMALISED;
    } else {
        nu = (int64_t)1 << 30;
    }
    out->nu = (fx_t)fx_rshift_round(nu, 14U);
    for (j = 0; j < m; j++) {
        b[j] = peak(cfg, st->a_hat, j, sat);
    }
    for (j = 0; j < m; j++) {
        int64_t e = st->lambda[j] * 256; /* Q16 -> Q24 */
        int64_t cons = 0;
        int64_t learn_j;
        int64_t delta;
        for (k = 0; k < m; k++) {
            unsigned idx = (j <= k) ? lam_index(m, j, k) : lam_index(m, k, j);
            /* Q30 * Q24 -> Q24; Lambda >= 0 (sums of g g >= 0) and b > 0
             * (c > 0, a-hat >= a_min > 0) unless the state was corrupted */
            if (st->Lambda[idx] >= 0 && b[k] >= 0) {
                e -= mul_pos_shr30(st->Lambda[idx], b[k], sat);
            } else {
                e -= fx_mul64_shift(st->Lambda[idx], b[k], 30U, sat);
            }
        }
        /* gamma c_j in Q32 (Q16 would cost up to 1e-3 relative for small gains) */
        learn_j = fx_mul64_shift(fx_mul64_shift(cfg->gamma, cfg->basis[j].c, 16U, sat), e, 40U,
                                 sat); /* Q32 * Q24 -> Q16 */
        for (k = 0; k < n_nb; k++) {
            if (out->voronoi[k] && nb[k].has_ahat) {
                cons += mul_shift(out->weight[k], (int64_t)nb[k].a_hat[j] - st->a_hat[j], 16U,
                                  sat);
            }
        }
        delta = fx_mul64_shift(nu, learn_j + fx_mul64_shift(cfg->zeta, cons, 16U, sat), 30U,
                               sat);
        st->a_hat[j] = fx_sat32((int64_t)st->a_hat[j] + delta, sat);
        if (st->a_hat[j] < cfg->a_min) {
            st->a_hat[j] = cfg->a_min;
        }
    }
    if (st->steps < UINT32_MAX) {
        st->steps++;
    }
}

int cov_step(const cov_config_t *cfg, cov_state_t *st, cov_work_t *work, cov_vec_t pos,
             fx_t phi, const cov_neighbour_t *nb, unsigned n_nb, cov_output_t *out)
{
    uint32_t sat = 0U;

    if (cfg == 0 || st == 0 || work == 0 || out == 0 || (nb == 0 && n_nb > 0U)) {
        return COV_ERR_NULL;
    }
    if (cfg->magic != COV_MAGIC || st->magic != COV_MAGIC) {
        return COV_ERR_STATE;
    }
    if (n_nb > COV_MAX_NEIGHBOURS) {
        return COV_ERR_NEIGHBOURS;
    }
    if (!position_in_range(cfg, pos)) {
        return COV_ERR_POSITION;
    }
    out->flags = 0U;
    cell_geometry(cfg, work, pos, nb, n_nb, out, &sat);
    learn(cfg, st, pos, phi, nb, n_nb, out, &sat);
    cell_sums(cfg, work, pos, st->a_hat, out, &sat);
    if (sat != 0U) {
        out->flags |= COV_FLAG_SATURATED;
    }
    out->sat_step = sat;
    st->sat = (st->sat > UINT32_MAX - sat) ? UINT32_MAX : st->sat + sat;
    return COV_OK;
}
