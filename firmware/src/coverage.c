/* Algorithm 1: consensus-based adaptive coverage, one robot, one step. */
#include "covctl/coverage.h"

#define COV_MAGIC 0x434F5631U /* "COV1" */
#define COORD_LIMIT FX_FROM_INT(16384)

/* ---------------------------------------------------------------- helpers */

static int64_t floor_div(int64_t a, int64_t b)
{
    int64_t q = a / b;
    if ((a % b != 0) && ((a < 0) != (b < 0))) {
        q--;
    }
    return q;
}

static int64_t ceil_div(int64_t a, int64_t b)
{
    return -floor_div(-a, b);
}

static int bits64(uint64_t v)
{
    int b = 0;
    while (v != 0U) {
        v >>= 1;
        b++;
    }
    return b;
}

static unsigned lam_index(unsigned m, unsigned j, unsigned k)
{
    /* packed upper triangle, j <= k */
    return j * (2U * m - j + 1U) / 2U + (k - j);
}

/* b_j = c_j a_j in Q24 phi units (the peak height of basis j).  Q24, not
 * Q16: with a small a_min and a wide basis, b_j is ~0.01 and Q16 would cost
 * 1e-3 relative. */
static int64_t peak(const cov_config_t *cfg, const fx_t *a_hat, unsigned j, uint32_t *sat)
{
    return fx_mul64_shift(cfg->basis[j].c, a_hat[j], 24U, sat);
}

/* ---------------------------------------------------------------- config */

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

static int64_t abs64(int64_t v)
{
    return (v < 0) ? -v : v;
}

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

static unsigned local_shift(const cov_config_t *cfg, cov_vec_t pos)
{
    int64_t r = 1;
    unsigned k;
    unsigned s = 0U;
    for (k = 0; k < cfg->q.n; k++) {
        int64_t dx = abs64((int64_t)cfg->q.v[k].x - pos.x);
        int64_t dy = abs64((int64_t)cfg->q.v[k].y - pos.y);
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
            dist2[j] = (abs64(dx) > LOCAL_NEIGH_LIMIT || abs64(dy) > LOCAL_NEIGH_LIMIT)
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
    *klo = ceil_div(2 * ((int64_t)lo - corner) - h, h2);
    *khi = floor_div(2 * ((int64_t)hi - corner) - h, h2);
}

/* Index of the lattice square [corner + k h, corner + (k + 1) h) holding x. */
static int64_t square_of(fx_t corner, fx_t h, fx_t x)
{
    return floor_div((int64_t)x - corner, h);
}

static fx_t lattice_centre(fx_t corner, fx_t h, int64_t k, uint32_t *sat)
{
    return fx_sat32((int64_t)corner + k * h + h / 2, sat);
}

/* Fraction (Q30) of length len of the pitch h, clamped to [0, 1]. */
static fx30_t fraction(int64_t len, fx_t h, uint32_t *sat)
{
    if (len <= 0) {
        return 0;
    }
    if (len >= h) {
        return FX30_ONE;
    }
    return (fx30_t)fx_div64(len * ((int64_t)1 << 30), h, sat);
}

/* Per grid row r: the squares col_lo..col_hi carry weight 1, except the end
 * squares, which carry frac_lo / frac_hi (Q30) of a square.  Fills the row
 * tables for the cell's rows rlo..rlo+nr-1 and returns the number of squares
 * with non-zero weight; *kmin, *kmax get the column range. */
static uint32_t row_spans(const cov_config_t *cfg, cov_work_t *w, cov_vec_t corner, fx_t h,
                          int64_t rlo, unsigned nr, fx_t ymin, fx_t ymax, int64_t *kmin,
                          int64_t *kmax, uint32_t *sat)
{
    const geo_poly_t *c = &w->local;
    uint32_t squares = 0U;
    unsigned r;

    *kmin = INT64_MAX;
    *kmax = INT64_MIN;
    for (r = 0; r < nr; r++) {
        fx_t y = lattice_centre(corner.y, h, rlo + (int64_t)r, sat);
        fx_t xl;
        fx_t xr;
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
            w->frac_y[r] = fraction(hi - lo, h, sat);
            if (w->frac_y[r] == 0) {
                continue;
            }
            y = (y < ymin) ? ymin : ((y > ymax) ? ymax : y);
        }
        if (!geo_row_span(c, y, &xl, &xr, sat)) {
            continue;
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
                w->frac_lo[r] = fraction((int64_t)xr - xl, h, sat);
                w->frac_hi[r] = w->frac_lo[r];
            } else {
                w->frac_lo[r] = fraction(left_end - xl, h, sat);
                w->frac_hi[r] = fraction((int64_t)xr - right_start, h, sat);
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
    int64_t glo = fx_rshift_round((int64_t)w->frac_lo[r] * w->gx[lo], 30U);
    if (lo == hi) {
        *S = glo;
        *SX = lo * glo;
        return;
    }
    {
        int64_t ghi = fx_rshift_round((int64_t)w->frac_hi[r] * w->gx[hi], 30U);
        *S = glo + ghi + (w->pre[hi] - w->pre[lo + 1]);
        *SX = lo * glo + hi * ghi + (w->prex[hi] - w->prex[lo + 1]);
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
    unsigned j;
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
    for (j = 0; j < cfg->m; j++) {
        const cov_basis_t *bj = &cfg->basis[j];
        int64_t S = 0;
        int64_t SX = 0;
        int64_t SY = 0;
        int64_t bpk;
        basis_line(bj, 0, lattice_centre(cfg->origin.x, h, kmin, sat), h, nc, w->gx, sat);
        w->pre[0] = 0;
        w->prex[0] = 0;
        for (k = 0; k < nc; k++) {
            w->pre[k + 1U] = w->pre[k] + w->gx[k];
            w->prex[k + 1U] = w->prex[k] + (int64_t)k * w->gx[k];
        }
        basis_line(bj, 1, lattice_centre(cfg->origin.y, h, rlo, sat), h, nr, w->gy, sat);
        for (r = 0; r < nr; r++) {
            int64_t rs;
            int64_t rsx;
            int64_t t;
            int64_t gyf;
            if (w->col_lo[r] > w->col_hi[r] || w->gy[r] == 0) {
                continue;
            }
            row_sums(w, r, kmin, &rs, &rsx);
            /* the strip's basis value times its covered fraction (Q30) */
            gyf = w->gy[r];
            if (w->frac_y[r] != FX30_ONE) {
                gyf = fx_rshift_round(gyf * w->frac_y[r], 30U);
            }
            /* rs <= 2^38 (Q30) and rsx <= 2^46 (Q30 x index): shifted to at
             * most 2^30 so that the products with gyf fit in 64 bits. */
            t = fx_rshift_round(gyf * fx_rshift_round(rs, 8U), 28U);    /* Q24 */
            S += t;
            SY += (int64_t)r * t;
            SX += fx_rshift_round(gyf * fx_rshift_round(rsx, 16U), 20U); /* Q24 */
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
        int sh = bits64((uint64_t)M) - 38;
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
            st->Lambda[lam_index(m, j, k)] += fx_rshift_round((int64_t)g[j] * g[k], 30U);
        }
        st->lambda[j] += fx_rshift_round((int64_t)g[j] * phi, 30U);
    }
    /* s = gamma tr(Lambda) + zeta sum w, Q16 */
    for (j = 0; j < m; j++) {
        int64_t c2 = fx_mul64_shift(cfg->basis[j].c, cfg->basis[j].c, 32U, sat); /* Q32 */
        tr += fx_mul64_shift(c2, st->Lambda[lam_index(m, j, j)], 46U, sat);      /* Q16 */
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
            e -= fx_mul64_shift(st->Lambda[idx], b[k], 30U, sat); /* Q30 * Q24 -> Q24 */
        }
        /* gamma c_j in Q32 (Q16 would cost up to 1e-3 relative for small gains) */
        learn_j = fx_mul64_shift(fx_mul64_shift(cfg->gamma, cfg->basis[j].c, 16U, sat), e, 40U,
                                 sat); /* Q32 * Q24 -> Q16 */
        for (k = 0; k < n_nb; k++) {
            if (out->voronoi[k] && nb[k].has_ahat) {
                cons += fx_mul64_shift(out->weight[k],
                                       (int64_t)nb[k].a_hat[j] - st->a_hat[j], 16U, sat);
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
