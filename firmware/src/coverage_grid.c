/* Algorithm 1 core: the phi_hat-weighted sums over the lattice squares of
 * the cell (mass M and moments L), from the row tables (coverage_rows.c)
 * and the basis values along the lines (coverage_lines.c). */
#include "coverage_internal.h"

/* g-weighted sums of one row: S = sum f_k g_k, SX = sum f_k k g_k over the
 * row's squares (k relative to the cell's first column), Q30. */
static void row_sums(const cov_work_t *w, unsigned r, int64_t kmin, int64_t *S, int64_t *SX)
{
    int64_t lo = (int64_t)w->col_lo[r] - kmin;
    int64_t hi = (int64_t)w->col_hi[r] - kmin;
    int64_t glo = cov_shr_round_pos((int64_t)w->frac_lo[r] * w->gx[lo], 30U);
    if (lo == hi) {
        *S = glo;
        *SX = lo * glo;
        return;
    }
    {
        int64_t ghi = cov_shr_round_pos((int64_t)w->frac_hi[r] * w->gx[hi], 30U);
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
    cov_grid_line(cfg, j, 0, h, kmin, nc, w->gx, sat);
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
        w->rs[r] = (int32_t)cov_shr_round_pos(rs, 8U);
        w->rsx[r] = (int32_t)cov_shr_round_pos(rsx, 16U);
    }
}

#if COV_WITH_CONTINUOUS
/* The moments of basis j (coverage_internal.h) from its lattice sums S, SX,
 * SY (Q24 per square; SX, SY in column and row offsets from the square
 * (kmin, rlo)), the local pitch hl, the centre (x0, y0) of that square
 * relative to the robot (local frame, Q(16+s)) and h^2 (Q32 m^2). */
static void lattice_moments(cov_moments_t *mom, unsigned j, int64_t S, int64_t SX, int64_t SY,
                            int64_t hl, int64_t x0, int64_t y0, unsigned s, int64_t h2,
                            uint32_t *sat)
{
    /* sum f g (q - p) in Q32 m per square: SX hl + S x0, Q(40 + s) -> Q32 */
    int64_t tx = fx_mul64_shift(SX, hl, 8U + s, sat) + fx_mul64_shift(S, x0, 8U + s, sat);
    int64_t ty = fx_mul64_shift(SY, hl, 8U + s, sat) + fx_mul64_shift(S, y0, 8U + s, sat);
    mom->s[j] = fx_mul64_shift(S, h2, 24U, sat);
    mom->gx[j] = fx_mul64_shift(tx, h2, 32U, sat);
    mom->gy[j] = fx_mul64_shift(ty, h2, 32U, sat);
}
#endif

/* Fills out->mass, centroid, waypoint, grid_squares, pitch_used from the
 * cell in w->local (frame shift w->shift) and a_hat.  The lattice geometry
 * (which squares, what fractions) is worked out in the local frame; the
 * basis values at the square centres in absolute Q16.16. */
void cov_cell_sums(const cov_config_t *cfg, cov_work_t *w, cov_vec_t pos, const fx_t *a_hat,
                   cov_output_t *out, cov_moments_t *mom, uint32_t *sat)
{
    const geo_poly_t *c = &w->local;
    unsigned s = w->shift;
    fx_t h = cfg->pitch;
    fx_t hl;
    cov_vec_t corner;
    cov_vec_t lo;
    cov_vec_t hi;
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
    unsigned i;
    int64_t M = 0;
    int64_t LX = 0;
    int64_t LY = 0;
    uint32_t squares;

    out->mass = 0;
    out->grid_squares = 0U;
#if COV_WITH_CONTINUOUS
    out->pitch_used = (cfg->cell_grid != 0U) ? 0 : h;
    if (mom != 0) {
        for (i = 0; i < COV_MAX_BASIS; i++) {
            mom->s[i] = 0;
            mom->gx[i] = 0;
            mom->gy[i] = 0;
        }
    }
#else
    out->pitch_used = h;
    (void)mom; /* only the continuous mode asks for moments */
#endif
    if (c->n == 0U) {
        cov_waypoint_empty(cfg, pos, out, sat);
        return;
    }
#if COV_WITH_CONTINUOUS
    if (cfg->cell_grid != 0U) {
        cov_cell_grid_sums(cfg, w, pos, a_hat, out, mom, sat);
        return;
    }
#endif
    cov_bounds(c, &lo, &hi);
    xmin = lo.x;
    xmax = hi.x;
    ymin = lo.y;
    ymax = hi.y;
    /* the lattice corner in the local frame (exact: within 2^28) */
    corner.x = (fx_t)(((int64_t)cfg->origin.x - pos.x) * ((int64_t)1 << s));
    corner.y = (fx_t)(((int64_t)cfg->origin.y - pos.y) * ((int64_t)1 << s));
    /* A cell spanning more than COV_GRID_MAX squares is summed on the coarser
     * lattice of pitch 2h, 4h, ... anchored at the same corner. */
    for (;;) {
        int64_t ncols;
        hl = (fx_t)((int64_t)h * ((int64_t)1 << s));
        ncols = cov_square_of(corner.x, hl, xmax) - cov_square_of(corner.x, hl, xmin) + 1;
        if (cfg->integration == COV_INTEGRATE_STRIPS) {
            /* every strip that overlaps the cell's y-extent */
            rlo = cov_square_of(corner.y, hl, ymin);
            rhi = cov_square_of(corner.y, hl, ymax);
        } else {
            cov_lattice_range(corner.y, hl, ymin, ymax, &rlo, &rhi);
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
    squares = cov_row_spans(cfg, w, corner, hl, rlo, nr, ymin, ymax, &kmin, &kmax, sat);
    out->grid_squares = squares;
    if (squares == 0U || kmax - kmin + 1 > COV_GRID_MAX) {
        cov_waypoint_zero_mass(w, out, sat);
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
        cov_grid_line(cfg, j, 1, h, rlo, nr, w->gy, sat);
        for (r = 0; r < nr; r++) {
            int64_t t;
            int64_t gyf = w->gy[r];
            /* the strip's basis value times its covered fraction (Q30) */
            if (w->frac_y[r] != FX30_ONE) {
                gyf = cov_shr_round_pos(gyf * w->frac_y[r], 30U);
            }
            /* rs, rsx <= 2^30: the products with gyf fit in 64 bits; rows
             * outside the cell have rs = rsx = 0 */
            t = cov_shr_round_pos(gyf * w->rs[r], 28U); /* Q24 */
            S += t;
            SY += (int64_t)r * t;
            SX += cov_shr_round_pos(gyf * w->rsx[r], 20U); /* Q24 */
        }
#if COV_WITH_CONTINUOUS
        if (mom != 0) {
            lattice_moments(mom, j, S, SX, SY, hl, corner.x + kmin * hl + hl / 2,
                            corner.y + rlo * hl + hl / 2, s, (int64_t)h * h, sat);
        }
#endif
        bpk = cov_peak(cfg, a_hat, j, sat);
        M += fx_mul64_shift(bpk, S, 24U, sat); /* Q24 * Q24 -> Q24 */
        LX += fx_mul64_shift(bpk, SX, 24U, sat);
        LY += fx_mul64_shift(bpk, SY, 24U, sat);
    }
    if (M <= 0) {
        cov_waypoint_zero_mass(w, out, sat);
        return;
    }
    /* mass = M (Q24 phi per square) * h^2 (Q32) -> Q32 */
    out->mass = fx_mul64_shift(M, (int64_t)h * h, 24U, sat);
    cov_waypoint_centroid(cfg, h, kmin, rlo, M, LX, LY, out, sat);
}
