/* Algorithm 1 core: the continuous-time controller of thesis Sec. 4.8 as a
 * mode of the step (covctl/coverage.h, COV_MODE_CONTINUOUS): its
 * configuration, the F term (4.12), the implicit a-hat step of (4.13)/(4.22)
 * (one m x m LDL^T solve) with the projection (4.14), and the waypoint of
 * (4.10) integrated exactly over dt.  firmware/docs/learning.md
 * ("Continuous time") has the argument and the fixed-point scaling. */
#include "coverage_internal.h"

#include "int_util.h"

#if COV_WITH_CONTINUOUS

/* The range check's bound: 2^24 in thesis units for each of the three terms
 * of the step's matrix (so that every entry and every partial sum of the
 * factorisation stays below 2^59 in Q32). */
#define CONT_TERM_LIMIT_LOG2 24

/* Upper bound of the F term's trace (dt k_gain diam(Q)^2 max_j c_j box /
 * a_min, box = 9 W H, which bounds the area the cell sums cover) and of the
 * consensus term's diagonal (dt zeta max sum_j w_ij): 1 when both are
 * within 2^CONT_TERM_LIMIT_LOG2.  Saturation counts as out of range. */
static int f_and_consensus_in_range(const cov_config_t *cfg, int64_t dt_k, int64_t dt_zeta,
                                    fx_t width, fx_t height)
{
    uint32_t sat = 0U;
    int64_t w = width;
    int64_t h = height;
    int64_t diam2 = w * w + h * h; /* Q32 m^2 (<= 2^49) */
    int64_t box = 9 * w * h;       /* Q32 m^2 */
    int64_t cmax = 0;
    int64_t dmax;
    int64_t t;
    unsigned j;
    for (j = 0; j < cfg->m; j++) {
        cmax = (cfg->basis[j].c > cmax) ? cfg->basis[j].c : cmax;
    }
    t = fx_mul64_shift(dt_k, diam2, 32U, &sat);  /* Q32 */
    t = fx_mul64_shift(t, cmax, 32U, &sat);
    t = fx_mul64_shift(t, box, 32U, &sat);
    t = fx_div64(t, cfg->a_min, &sat);            /* Q32 / Q16 -> Q16 */
    if (sat != 0U || t > ((int64_t)1 << (CONT_TERM_LIMIT_LOG2 + 16))) {
        return 0;
    }
    /* sum_j w_ij: at most the cell's perimeter (<= Q's bounding box's) for
     * edge-length weights, the number of neighbours for binary ones */
    dmax = (cfg->weighting == COV_WEIGHT_EDGE_LENGTH) ? 2 * (w + h)
                                                      : (int64_t)COV_MAX_NEIGHBOURS * FX_ONE;
    t = fx_mul64_shift(dt_zeta, dmax, 16U, &sat); /* Q32 */
    return sat == 0U && t <= ((int64_t)1 << (CONT_TERM_LIMIT_LOG2 + 32));
}

int cov_continuous_config(cov_config_t *cfg, fx_t width, fx_t height)
{
    int wide = width > COV_CONT_ENV_MAX || height > COV_CONT_ENV_MAX;
    uint32_t sat = 0U;
    int64_t xmax = 0;
    int64_t t;
    int64_t dt_k;
    int64_t dt_zeta;
    int64_t gamma_dt2;
    unsigned j;
    cfg->dt_k = 0;
    cfg->dt_zeta = 0;
    cfg->gamma_dt2 = 0;
    cfg->exp_kdt = FX30_ONE;
    if (cfg->cell_grid == 1U || cfg->cell_grid > COV_CELL_GRID_MAX) {
        return COV_ERR_CELL_GRID;
    }
    if (cfg->mode != COV_MODE_CONTINUOUS) {
        return (cfg->cell_grid != 0U && wide) ? COV_ERR_CONT_RANGE : COV_OK;
    }
    if (cfg->dt <= 0 || cfg->dt > COV_CONT_DT_MAX) {
        return COV_ERR_DT;
    }
    if (cfg->k_gain <= 0 || cfg->k_gain > COV_CONT_K_MAX) {
        return COV_ERR_K_GAIN;
    }
    if (wide) {
        return COV_ERR_CONT_RANGE;
    }
    /* exact: Q16 x Q16 (x Q16), all operands >= 0 and bounded */
    dt_k = (int64_t)cfg->dt * cfg->k_gain;
    dt_zeta = (int64_t)cfg->dt * cfg->zeta;
    gamma_dt2 = (int64_t)cfg->gamma * cfg->dt * cfg->dt;
    /* the data term: gamma dt^2 N_w max_j max(c_j, c_j^2) <= 2^24 bounds
     * gamma dt^2 Lambda and the intermediate products of its entries */
    for (j = 0; j < cfg->m; j++) {
        int64_t cj = cfg->basis[j].c;
        int64_t c2 = cfg->basis[j].c2;
        int64_t x = (c2 > cj) ? c2 : cj;
        xmax = (x > xmax) ? x : xmax;
    }
    t = fx_mul64_shift(gamma_dt2, xmax, 48U, &sat); /* Q32 */
    if (sat != 0U ||
        t > ((int64_t)1 << (CONT_TERM_LIMIT_LOG2 + 32 - (int)cfg->forget_shift)) ||
        !f_and_consensus_in_range(cfg, dt_k, dt_zeta, width, height)) {
        return COV_ERR_CONT_RANGE;
    }
    cfg->dt_k = dt_k;
    cfg->dt_zeta = dt_zeta;
    cfg->gamma_dt2 = gamma_dt2;
    cfg->exp_kdt = fx_exp_neg_q32(dt_k, &sat);
    return COV_OK;
}
#else
int cov_continuous_config(cov_config_t *cfg, fx_t width, fx_t height)
{
    /* the continuous mode is refused before (COV_ERR_MODE) */
    (void)width;
    (void)height;
    return (cfg->cell_grid != 0U) ? COV_ERR_CELL_GRID : COV_OK;
}
#endif

#if COV_WITH_CONTINUOUS

/* a b (a, b >= 0) rounded to its 62 leading bits: returns round(a b / 2^e)
 * (<= 2^62) and *e (0 when a b < 2^62, which is then exact). */
static int64_t norm_mul(int64_t a, int64_t b, unsigned *e)
{
    int_u128_t p = int_mul_u64((uint64_t)a, (uint64_t)b);
    int bl = (p.hi != 0U) ? 64 + int_bit_length(p.hi) : int_bit_length(p.lo);
    unsigned sh = (bl > 62) ? (unsigned)(bl - 62) : 0U;
    uint64_t v;
    uint64_t half;
    *e = sh;
    if (sh == 0U) {
        return (int64_t)p.lo;
    }
    /* sh <= 66 */
    if (sh >= 64U) {
        v = p.hi >> (sh - 64U);
    } else {
        v = (p.lo >> sh) | (p.hi << (64U - sh));
    }
    half = (sh - 1U >= 64U) ? (p.hi >> (sh - 65U)) & 1U : (p.lo >> (sh - 1U)) & 1U;
    return (int64_t)(v + half);
}

/* The F term dt F = dt k_gain G G^T / M into the packed matrix A (Q32):
 * G_j = c_j (gx_j, gy_j) in Q32, y_j = G_j dt k_gain / M in Q32 (bounded by
 * diam(Q) dt k_gain / a_min), dt F_jk = y_j . G_k over the upper triangle.
 * Nothing when the cell has no mass. */
static void add_f_term(const cov_config_t *cfg, const cov_moments_t *mom, int64_t mass,
                       int64_t *A, uint32_t *sat)
{
    unsigned m = cfg->m;
    int64_t Gx[COV_MAX_BASIS];
    int64_t Gy[COV_MAX_BASIS];
    int64_t yx[COV_MAX_BASIS];
    int64_t yy[COV_MAX_BASIS];
    unsigned sh;
    unsigned ze;
    int64_t inv;
    int64_t zm;
    unsigned j;
    unsigned k;
    if (mass <= 0) {
        return;
    }
    /* 1 / M = inv 2^-(62 + sh) in Q32 units; dt k inv = zm 2^ze */
    inv = cov_norm_recip(mass, &sh, sat);
    zm = norm_mul(cfg->dt_k, inv, &ze);
    for (j = 0; j < m; j++) {
        Gx[j] = fx_mul64_shift(cfg->basis[j].c, mom->gx[j], 32U, sat);
        Gy[j] = fx_mul64_shift(cfg->basis[j].c, mom->gy[j], 32U, sat);
        /* G (Q32) dt k (Q32) / M (Q32) -> Q32: G zm 2^(ze - 62 - sh) */
        yx[j] = fx_mul64_shift(Gx[j], zm, 62U + sh - ze, sat);
        yy[j] = fx_mul64_shift(Gy[j], zm, 62U + sh - ze, sat);
    }
    for (j = 0; j < m; j++) {
        for (k = j; k < m; k++) {
            A[cov_lam_index(m, j, k)] += fx_mul64_shift(yx[j], Gx[k], 32U, sat) +
                                         fx_mul64_shift(yy[j], Gy[k], 32U, sat);
        }
    }
}

/* This step's data (cov_learn_data) and what rounding lambda_g to its Q24
 * format left out: resid[j] = (exact - stored lambda_g) in Q46, the exact
 * value being beta lambda_old + omega g phi (the forgetting's rounding and
 * the sample's).  The step uses lambda_g + resid, so the stored format's
 * resolution does not enter this step's gamma dt^2 c_j lambda_j (which can
 * exceed 10 for a large gamma dt^2). */
static void step_data(const cov_config_t *cfg, cov_state_t *st, cov_vec_t pos, const fx30_t *g,
                      fx_t phi, int64_t *resid, uint32_t *sat)
{
    unsigned j;
    unsigned fs = cfg->forget_shift;
    int forget = cov_data_forgets(cfg, st);
    int64_t old[COV_MAX_BASIS];
    fx_t omega;
    for (j = 0; j < cfg->m; j++) {
        old[j] = st->lambda[j];
    }
    omega = cov_learn_data(cfg, st, pos, g, phi, sat);
    for (j = 0; j < cfg->m; j++) {
        int64_t r = 0;
        if (forget) {
            /* round(old / 2^fs) 2^fs - old, in Q(24 + fs) -> Q46 (fs <= 20) */
            r = (fx_rshift_round(old[j], fs) * ((int64_t)1 << fs) - old[j]) *
                ((int64_t)1 << (22U - fs));
        }
        if (omega > 0) {
            int64_t p = cov_weighted((int64_t)g[j] * phi, omega, sat); /* Q46 */
            r += p - fx_rshift_round(p, 22U) * ((int64_t)1 << 22);
        }
        resid[j] = r;
    }
}

/* The data terms: gamma dt^2 Lambda into A (Q32) and gamma dt^2 lambda into
 * x (Q16), in thesis units (Lambda = C Lambda_g C, lambda = C lambda_g,
 * C = diag(c_j)), lambda_g with resid (Q46, step_data).  gamma dt^2 c_j and
 * its product with c_k are kept to their 62 leading bits (norm_mul), so each
 * entry is rounded once, to Q32. */
static void add_data_terms(const cov_config_t *cfg, const cov_state_t *st, const int64_t *resid,
                           int64_t *A, int64_t *x, uint32_t *sat)
{
    unsigned m = cfg->m;
    unsigned j;
    unsigned k;
    for (j = 0; j < m; j++) {
        unsigned ue;
        int64_t um = norm_mul(cfg->gamma_dt2, cfg->basis[j].c, &ue); /* Q80 / 2^ue */
        /* Q24 lambda_g: (80 - ue) + 24 -> Q16; Q46 resid: 110 - ue */
        x[j] += fx_mul64_shift(um, st->lambda[j], 88U - ue, sat) +
                fx_mul64_shift(um, resid[j], 110U - ue, sat);
        for (k = j; k < m; k++) {
            unsigned ve;
            int64_t vm = norm_mul(um, cfg->basis[k].c, &ve); /* Q112 / 2^(ue + ve) */
            unsigned idx = cov_lam_index(m, j, k);
            /* Q30 Lambda_g: 112 + 30 - (ue + ve) -> Q32 */
            A[idx] += fx_mul64_shift(vm, st->Lambda[idx], 110U - ue - ve, sat);
        }
    }
}

/* a / D for D > 0 through D's normalised reciprocal inv (cov_norm_recip:
 * 1 / D = inv 2^-(62 + sh)), refined by one correction with the residual
 * a - q D (formed in 128 bits, rounded to a's LSB), so the quotient is good
 * to about a's resolution instead of inv's 31 bits.  shift converts a D^-1
 * to the result's format (62 + sh + its fraction bits - a's + D's) and
 * back = the result's + D's - a's fraction bits. */
static int64_t div_refined(int64_t a, int64_t D, int64_t inv, unsigned shift, unsigned back,
                           uint32_t *sat)
{
    int64_t q = fx_mul64_shift(a, inv, shift, sat);
    int64_t r = a - fx_mul64_shift(q, D, back, sat);
    return q + fx_mul64_shift(r, inv, shift, sat);
}

/* Fraction bits of L in cov_spd_solve: |L_ij| <= sqrt(A_ii / D_j) < 2^13
 * for A's entries below 2^26 (thesis units) and pivots >= 1/2. */
#define SOLVE_LQ 48U

/* cov_spd_solve (covctl/coverage.h): A x = b in place by A = L D L^T, L
 * (unit lower, below the diagonal) in Q48 in A's upper triangle (L_ij at
 * cov_lam_index(m, j, i), j < i), D (Q32) on its diagonal.  Every pivot is
 * >= 1 in exact arithmetic (the smallest eigenvalue); one that rounding
 * pushed below 1/2 is raised to it.  Divisions are products with normalised
 * reciprocals refined once (div_refined).  The substitutions run with b
 * scaled up by 2^e (e <= 16, as far as |b| 2^(e + 14) < 2^62 allows: the
 * intermediate L^-1 b is at most sqrt(D) |b|), and x is rounded back to Q16
 * once. */
int cov_spd_solve(unsigned m, int64_t *A, int64_t *x, uint32_t *sat)
{
    int64_t v[COV_MAX_BASIS];
    int64_t inv[COV_MAX_BASIS];
    unsigned ish[COV_MAX_BASIS];
    const int64_t floor_ = (int64_t)1 << 31; /* 1/2 in Q32 */
    int64_t bmax = 0;
    unsigned e;
    unsigned i;
    unsigned j;
    unsigned k;

    if (A == 0 || x == 0) {
        return COV_ERR_NULL;
    }
    if (m < 1U || m > COV_MAX_BASIS) {
        return COV_ERR_BASIS_COUNT;
    }
    for (j = 0; j < m; j++) {
        int64_t d = A[cov_lam_index(m, j, j)];
        for (k = 0; k < j; k++) {
            /* v_k = L_jk D_k (Q48 x Q32 -> Q32) */
            v[k] = fx_mul64_shift(A[cov_lam_index(m, k, j)], A[cov_lam_index(m, k, k)], SOLVE_LQ,
                                  sat);
            d -= fx_mul64_shift(A[cov_lam_index(m, k, j)], v[k], SOLVE_LQ, sat);
        }
        if (d < floor_) {
            d = floor_;
        }
        A[cov_lam_index(m, j, j)] = d;
        inv[j] = cov_norm_recip(d, &ish[j], sat);
        for (i = j + 1U; i < m; i++) {
            int64_t a = A[cov_lam_index(m, j, i)];
            for (k = 0; k < j; k++) {
                a -= fx_mul64_shift(A[cov_lam_index(m, k, i)], v[k], SOLVE_LQ, sat);
            }
            /* L_ij = a / D_j: Q32 / Q32 -> Q48 */
            A[cov_lam_index(m, j, i)] =
                div_refined(a, d, inv[j], 62U + ish[j] - SOLVE_LQ, SOLVE_LQ, sat);
        }
    }
    for (i = 0; i < m; i++) {
        int64_t b = int_abs64(x[i] == INT64_MIN ? INT64_MAX : x[i]);
        bmax = (b > bmax) ? b : bmax;
    }
    {
        int room = 62 - 14 - int_bit_length((uint64_t)bmax);
        e = (room <= 0) ? 0U : ((room > 16) ? 16U : (unsigned)room);
    }
    for (i = 0; i < m; i++) {
        x[i] = fx_mul64_shift(x[i], (int64_t)1 << e, 0U, sat); /* Q(16 + e) */
    }
    /* L y = b, D z = y, L^T x = z (in place) */
    for (i = 0; i < m; i++) {
        for (k = 0; k < i; k++) {
            x[i] -= fx_mul64_shift(A[cov_lam_index(m, k, i)], x[k], SOLVE_LQ, sat);
        }
    }
    for (i = 0; i < m; i++) {
        /* Q(16 + e) / Q32 -> Q(16 + e) */
        x[i] = div_refined(x[i], A[cov_lam_index(m, i, i)], inv[i], 30U + ish[i], 32U, sat);
    }
    for (i = m; i-- > 0U;) {
        for (k = i + 1U; k < m; k++) {
            x[i] -= fx_mul64_shift(A[cov_lam_index(m, i, k)], x[k], SOLVE_LQ, sat);
        }
    }
    for (i = 0; i < m; i++) {
        x[i] = fx_rshift_round(x[i], e);
    }
    return COV_OK;
}

/* The consensus weights of this step at the local frame's resolution, Q32
 * (out->weight holds them rounded to Q16.16): the shared edge length for
 * edge-length weights (from the cell in the local frame, 2^-(16+s) m), 1 for
 * binary ones; 0 for an input that is not a Voronoi neighbour or has no
 * a-hat. */
static void step_weights(const cov_config_t *cfg, const cov_work_t *w, const cov_neighbour_t *nb,
                         unsigned n_nb, const cov_output_t *out, int64_t *wq)
{
    unsigned k;
    for (k = 0; k < n_nb; k++) {
        wq[k] = 0;
    }
    if (cfg->weighting == COV_WEIGHT_EDGE_LENGTH) {
        for (k = 0; k < w->local.n; k++) {
            int16_t lab = w->local.label[k];
            if (lab >= 0 && (unsigned)lab < n_nb) {
                /* Q(16+s) -> Q32, s <= 12: exact */
                wq[lab] += (int64_t)geo_edge_length(&w->local, k) * ((int64_t)1 << (16U - w->shift));
            }
        }
    }
    for (k = 0; k < n_nb; k++) {
        if (!out->voronoi[k] || !nb[k].has_ahat) {
            wq[k] = 0;
        } else if (cfg->weighting != COV_WEIGHT_EDGE_LENGTH) {
            wq[k] = (int64_t)1 << 32;
        }
    }
}

void cov_step_continuous(const cov_config_t *cfg, cov_state_t *st, cov_work_t *work,
                         cov_vec_t pos, fx_t phi, const cov_neighbour_t *nb, unsigned n_nb,
                         cov_output_t *out, uint32_t *sat)
{
    unsigned m = cfg->m;
    cov_moments_t mom;
    int64_t A[COV_LAMBDA_LEN]; /* the step's matrix, Q32, packed upper */
    int64_t x[COV_MAX_BASIS];  /* right-hand side, then a-hat+, Q16 */
    fx30_t g[COV_MAX_BASIS];
    int64_t resid[COV_MAX_BASIS]; /* lambda_g's rounding this step, Q46 */
    int64_t wq[COV_MAX_NEIGHBOURS]; /* w_ij, Q32 */
    int64_t d = 0;             /* sum_j w_ij, Q32 */
    int64_t diag;
    unsigned j;
    unsigned k;

    /* 1, 2: the cell, its weights and sums with the a-hat of the start of
     * the step (C_hat, M, the moments for G) */
    cov_cell_geometry(cfg, work, pos, nb, n_nb, out, sat);
    cov_cell_sums(cfg, work, pos, st->a_hat, out, &mom, sat);
    out->nu = 0;
    for (k = 0; k < COV_LAMBDA_LEN; k++) {
        A[k] = 0;
    }
    if ((out->flags & (COV_FLAG_EMPTY_CELL | COV_FLAG_ZERO_MASS)) == 0U) {
        add_f_term(cfg, &mom, out->mass, A, sat);
    }
    /* consensus with the neighbours' a-hat as broadcast: dt zeta sum_j w_ij
     * a_j (Q16) on the right, dt zeta d on the diagonal */
    step_weights(cfg, work, nb, n_nb, out, wq);
    for (k = 0; k < n_nb; k++) {
        d += wq[k];
    }
    for (j = 0; j < m; j++) {
        int64_t cons = 0; /* sum_k w_k a_kj, Q32 */
        for (k = 0; k < n_nb; k++) {
            if (wq[k] != 0) {
                cons += fx_mul64_shift(wq[k], nb[k].a_hat[j], 16U, sat);
            }
        }
        x[j] = (int64_t)st->a_hat[j] + fx_mul64_shift(cfg->dt_zeta, cons, 48U, sat);
    }
    diag = ((int64_t)1 << 32) + fx_mul64_shift(cfg->dt_zeta, d, 32U, sat);
    for (j = 0; j < m; j++) {
        A[cov_lam_index(m, j, j)] += diag;
    }
    /* 3: this step's sample, weighted by the data weighting's omega */
    for (j = 0; j < m; j++) {
        g[j] = basis_shape(&cfg->basis[j], pos, sat);
    }
    step_data(cfg, st, pos, g, phi, resid, sat);
    /* 4: the implicit step and the projection (4.14) */
    add_data_terms(cfg, st, resid, A, x, sat);
    (void)cov_spd_solve(m, A, x, sat);
    for (j = 0; j < m; j++) {
        fx_t a = fx_sat32(x[j], sat);
        st->a_hat[j] = (a < cfg->a_min) ? cfg->a_min : a;
    }
    if (st->steps < UINT32_MAX) {
        st->steps++;
    }
    /* 5: p+ = C + (p - C) exp(-k dt) */
    {
        int64_t ox = (int64_t)pos.x - out->centroid.x;
        int64_t oy = (int64_t)pos.y - out->centroid.y;
        out->waypoint.x = fx_sat32((int64_t)out->centroid.x +
                                       fx_rshift_round(ox * cfg->exp_kdt, 30U), sat);
        out->waypoint.y = fx_sat32((int64_t)out->centroid.y +
                                       fx_rshift_round(oy * cfg->exp_kdt, 30U), sat);
    }
}

#endif
