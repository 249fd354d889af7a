/* Algorithm 1 core: the learning laws (covctl/coverage.h, cov_law): data
 * weighting, Lambda and lambda, the gains bounded by the data and by the
 * graph, the least-squares solve, the a-hat update with the consensus term
 * and the projection onto a_min; and the initial state.
 * The rest of the core calls it through cov_learn and cov_state_init only
 * (coverage_internal.h). */
#include "coverage_internal.h"

#include "int_util.h"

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

int64_t cov_norm_recip(int64_t v, unsigned *sh, uint32_t *sat)
{
    int n = int_bit_length((uint64_t)v);
    *sh = n > 31 ? (unsigned)(n - 31) : 0U;
    return fx_div64((int64_t)1 << 62, (*sh > 0U) ? cov_shr_round_pos(v, *sh) : v, sat);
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
    st->prev_pos.x = 0;
    st->prev_pos.y = 0;
    st->magic = COV_MAGIC;
    return COV_OK;
}

#if COV_WITH_LEAST_SQUARES
/* x / D for D > 0 in Q(q) and x in any format (the result in x's), through
 * D's normalised reciprocal inv = cov_norm_recip(D, &sh). */
static int64_t div_by(int64_t x, int64_t inv, unsigned sh, unsigned q, uint32_t *sat)
{
    return fx_mul64_shift(x, inv, 62U - q + sh, sat);
}

/* d = (Lambda + omega g g^T / 2 + eps I)^-1 e in g units (Lambda packed in
 * Q30, e and d in Q24), by an LDL^T factorisation of the matrix scaled so
 * that its largest diagonal entry is in [2^39, 2^40) (Q40 about 1/2).  The
 * matrix is symmetric positive definite with every pivot >= eps in exact
 * arithmetic; a pivot that rounding pushed below half its floor is raised
 * to it, so no division is by less than eps / 2. */
static void ls_solve(unsigned m, const int64_t *Lambda, const fx30_t *g, fx_t half,
                     int64_t *e, uint32_t *sat)
{
    int64_t L[COV_LAMBDA_LEN]; /* A, then L strictly below the diagonal and D on it, Q40 */
    int64_t v[COV_MAX_BASIS];
    int64_t inv[COV_MAX_BASIS];
    unsigned ish[COV_MAX_BASIS];
    int64_t dmax = 0;
    int64_t floor_;
    int S;
    unsigned i;
    unsigned j;
    unsigned k;
    const int64_t eps = (int64_t)1 << (30 - COV_LS_EPS_SHIFT);

    for (j = 0; j < m; j++) {
        for (k = j; k < m; k++) {
            int64_t a = Lambda[cov_lam_index(m, j, k)];
            if (half > 0) {
                a += cov_shr_round_pos(cov_weighted((int64_t)g[j] * g[k], half, sat), 31U);
            }
            if (j == k) {
                a += eps;
                if (a > dmax) {
                    dmax = a;
                }
            }
            L[cov_lam_index(m, j, k)] = a;
        }
    }
    S = int_bit_length((uint64_t)dmax); /* >= 31 - COV_LS_EPS_SHIFT */
    for (k = 0; k < (m * (m + 1U)) / 2U; k++) {
        L[k] = (S > 40) ? fx_rshift_round(L[k], (unsigned)(S - 40))
                        : L[k] * ((int64_t)1 << (40 - S));
    }
    floor_ = (S > 40) ? fx_rshift_round(eps, (unsigned)(S - 40) + 1U)
                      : (eps * ((int64_t)1 << (40 - S))) / 2;
    /* LDL^T, column by column; L[cov_lam_index(m, k, j)] (k <= j) holds L_jk */
    for (j = 0; j < m; j++) {
        int64_t d = L[cov_lam_index(m, j, j)];
        for (k = 0; k < j; k++) {
            v[k] = fx_mul64_shift(L[cov_lam_index(m, k, j)], L[cov_lam_index(m, k, k)], 40U, sat);
            d -= fx_mul64_shift(L[cov_lam_index(m, k, j)], v[k], 40U, sat);
        }
        if (d < floor_) {
            d = floor_;
        }
        L[cov_lam_index(m, j, j)] = d;
        inv[j] = cov_norm_recip(d, &ish[j], sat);
        for (i = j + 1U; i < m; i++) {
            int64_t a = L[cov_lam_index(m, j, i)];
            for (k = 0; k < j; k++) {
                a -= fx_mul64_shift(L[cov_lam_index(m, k, i)], v[k], 40U, sat);
            }
            L[cov_lam_index(m, j, i)] = div_by(a, inv[j], ish[j], 40U, sat);
        }
    }
    /* L y = e, D z = y, L^T d = z (in place in e) */
    for (i = 0; i < m; i++) {
        for (k = 0; k < i; k++) {
            e[i] -= fx_mul64_shift(L[cov_lam_index(m, k, i)], e[k], 40U, sat);
        }
    }
    for (i = 0; i < m; i++) {
        e[i] = div_by(e[i], inv[i], ish[i], 40U, sat);
    }
    for (i = m; i-- > 0U;) {
        for (k = i + 1U; k < m; k++) {
            e[i] -= fx_mul64_shift(L[cov_lam_index(m, i, k)], e[k], 40U, sat);
        }
    }
    /* the matrix was scaled by 2^(30 - S) (Q40 about 1 against Q30) */
    for (i = 0; i < m; i++) {
        e[i] = (S > 30) ? fx_rshift_round(e[i], (unsigned)(S - 30))
                        : fx_mul64_shift(e[i], (int64_t)1 << (30 - S), 0U, sat);
    }
}
#endif

/* The speed weighting's omega = min(1, |pos - prev|^2 / s^2) in Q16.16
 * (COV_DATA_SPEED): s the pitch, or dt (1 m/s x dt) in continuous mode.
 * |d|^2 < 2 s^2 < 2^63 once each component is below s; both are shifted
 * so that s^2 < 2^46 before the division (exact for s below 128 m). */
static fx_t speed_omega(const cov_config_t *cfg, const cov_state_t *st, cov_vec_t pos,
                        uint32_t *sat)
{
    int64_t s = cfg->pitch;
    int64_t dx = (int64_t)pos.x - st->prev_pos.x;
    int64_t dy = (int64_t)pos.y - st->prev_pos.y;
    uint64_t d2;
    uint64_t s2;
    int n;
#if COV_WITH_CONTINUOUS
    if (cfg->mode == COV_MODE_CONTINUOUS) {
        s = cfg->dt;
    }
#endif
    if (dx < 0) {
        dx = -dx;
    }
    if (dy < 0) {
        dy = -dy;
    }
    if (dx >= s || dy >= s) {
        return FX_ONE;
    }
    d2 = (uint64_t)(dx * dx) + (uint64_t)(dy * dy);
    s2 = (uint64_t)(s * s);
    if (d2 >= s2) {
        return FX_ONE;
    }
    n = int_bit_length(s2) - 46;
    if (n > 0) {
        d2 >>= (unsigned)n;
        s2 >>= (unsigned)n;
    }
    return (fx_t)fx_div64((int64_t)(d2 << 16), (int64_t)s2, sat);
}

/* This step's data weight omega (Q16.16) under cfg->data_weight. */
static fx_t data_omega(const cov_config_t *cfg, const cov_state_t *st, cov_vec_t pos,
                       uint32_t *sat)
{
    int in_window = st->steps < ((uint32_t)1 << cfg->forget_shift);
    switch (cfg->data_weight) {
    case COV_DATA_WINDOW:
        return in_window ? FX_ONE : 0;
    case COV_DATA_SPEED:
        return (in_window && st->steps > 0U) ? speed_omega(cfg, st, pos, sat) : 0;
    default:
        return FX_ONE;
    }
}

/* Data weighting (cov_data_weight) and the sums: forget (uniform-then-forget:
 * once N_w = 2^forget_shift steps are in; exponential: from the start), then
 * add this sample with its weight omega.  Returns omega (Q16.16).  External
 * for the continuous mode (coverage_continuous.c); in a build without it,
 * static, so that cov_learn inlines it as before. */
#if COV_WITH_CONTINUOUS
fx_t cov_learn_data(const cov_config_t *cfg, cov_state_t *st, cov_vec_t pos, const fx30_t *g,
                    fx_t phi, uint32_t *sat)
#else
static fx_t cov_learn_data(const cov_config_t *cfg, cov_state_t *st, cov_vec_t pos,
                           const fx30_t *g, fx_t phi, uint32_t *sat)
#endif
{
    unsigned m = cfg->m;
    unsigned j;
    unsigned k;
    fx_t omega = data_omega(cfg, st, pos, sat);
    int forget = cov_data_forgets(cfg, st);

    st->prev_pos = pos;
    if (forget) {
        for (k = 0; k < (m * (m + 1U)) / 2U; k++) {
            st->Lambda[k] -= fx_rshift_round(st->Lambda[k], cfg->forget_shift);
        }
        for (j = 0; j < m; j++) {
            st->lambda[j] -= fx_rshift_round(st->lambda[j], cfg->forget_shift);
        }
    }
    if (omega > 0) {
        for (j = 0; j < m; j++) {
            for (k = j; k < m; k++) {
                st->Lambda[cov_lam_index(m, j, k)] +=
                    cov_shr_round_pos(cov_weighted((int64_t)g[j] * g[k], omega, sat), 30U);
            }
            st->lambda[j] += fx_rshift_round(cov_weighted((int64_t)g[j] * phi, omega, sat), 22U);
        }
    }
    return omega;
}

/* den = c0 + tr in thesis units, Q32, with c0 = max_j c_j^2 / 2^10 and tr
 * the trace of the data matrix the law weighs: Lambda, plus omega K K^T for
 * the gradient law, omega K K^T alone for the instantaneous one (tr and c0
 * span many decades with sigma, hence Q32 and a normalised reciprocal).
 * Returns tr; *den_out is den (>= 1). */
static int64_t learn_trace(const cov_config_t *cfg, const cov_state_t *st, const fx30_t *g,
                           fx_t instant, int64_t *den_out, uint32_t *sat)
{
    unsigned m = cfg->m;
    unsigned j;
    int64_t tr = 0;
    int64_t c2max = 0;
    int with_lambda = cfg->law != COV_LAW_INSTANT;
    int with_sample = instant > 0 && cfg->law != COV_LAW_LEAST_SQUARES;

    for (j = 0; j < m; j++) {
        int64_t c2 = cfg->basis[j].c2; /* c^2, Q32 */
        if (with_lambda) {
            tr += mul_pos_shr30(c2, st->Lambda[cov_lam_index(m, j, j)], sat); /* Q32 * Q30 -> Q32 */
        }
        if (with_sample) {
            tr += cov_weighted(mul_pos_shr30(c2, cov_shr_round_pos((int64_t)g[j] * g[j], 30U),
                                             sat), instant, sat);
        }
        if (c2 > c2max) {
            c2max = c2;
        }
    }
    *den_out = tr + cov_shr_round_pos(c2max, 10U);
    if (*den_out < 1) {
        *den_out = 1;
    }
    return tr;
}

/* The consensus gain zeta_i in Q30: zeta, capped so that
 * zeta_i sum_j w_ij <= 1/2 (flag COV_FLAG_NORMALISED). */
static int64_t consensus_gain(const cov_config_t *cfg, const cov_neighbour_t *nb, unsigned n_nb,
                              cov_output_t *out, uint32_t *sat)
{
    unsigned k;
    int64_t wsum = 0;
    for (k = 0; k < n_nb; k++) {
        if (out->voronoi[k] && nb[k].has_ahat) {
            wsum += out->weight[k];
        }
    }
    if (fx_mul64_shift(cfg->zeta, wsum, 16U, sat) > FX_ONE / 2) {
        out->flags |= COV_FLAG_NORMALISED;
        return fx_div64((int64_t)1 << 45, wsum, sat); /* Q30: 1 / (2 wsum) */
    }
    return (int64_t)cfg->zeta << 14; /* Q30 */
}

/* e = lambda - Lambda b in g units, Q24 (b = C a the peak heights; none for
 * the instantaneous law), plus omega g r (r = phi - g^T b) for the gradient
 * laws, half of it for least squares. */
static void learn_error(const cov_config_t *cfg, const cov_state_t *st, const fx30_t *g,
                        const int64_t *b, fx_t phi, fx_t instant, int64_t *e, uint32_t *sat)
{
    unsigned m = cfg->m;
    unsigned j;
    unsigned k;
    for (j = 0; j < m; j++) {
        e[j] = 0;
        if (cfg->law == COV_LAW_INSTANT) {
            continue;
        }
        e[j] = st->lambda[j]; /* Q24 */
        for (k = 0; k < m; k++) {
            unsigned idx = (j <= k) ? cov_lam_index(m, j, k) : cov_lam_index(m, k, j);
            /* Q30 * Q24 -> Q24; Lambda >= 0 (sums of g g >= 0) and b > 0
             * (c > 0, a-hat >= a_min > 0) unless the state was corrupted */
            if (st->Lambda[idx] >= 0 && b[k] >= 0) {
                e[j] -= mul_pos_shr30(st->Lambda[idx], b[k], sat);
            } else {
                e[j] -= fx_mul64_shift(st->Lambda[idx], b[k], 30U, sat);
            }
        }
    }
    if (instant > 0) {
        int64_t r = (int64_t)phi * 256; /* Q24 */
        unsigned half = (cfg->law == COV_LAW_LEAST_SQUARES) ? 31U : 30U;
        for (k = 0; k < m; k++) {
            r -= fx_mul64_shift(g[k], b[k], 30U, sat);
        }
        for (j = 0; j < m; j++) {
            e[j] += cov_weighted(fx_mul64_shift(g[j], r, half, sat), instant, sat);
        }
    }
}

/* The learning term of a-hat_j in Q16.16 from e_j (Q24): gamma c_j e_j / den
 * (1 / den = inv 2^-(30 + sh) in Q32 terms), or, for least squares (e_j
 * already solved for the peak-height step), gamma e_j / c_j. */
static int64_t learn_term(const cov_config_t *cfg, unsigned j, int64_t e_j, int64_t inv,
                          unsigned sh, uint32_t *sat)
{
    int64_t t;
    if (cfg->law == COV_LAW_LEAST_SQUARES) {
        unsigned shc;
        int64_t invc = cov_norm_recip(cfg->basis[j].c, &shc, sat);
        t = fx_mul64_shift(e_j, cfg->gamma, 16U, sat);    /* Q24 */
        return fx_mul64_shift(t, invc, 38U + shc, sat);   /* / c (Q32), Q16 */
    }
    t = fx_mul64_shift(cfg->basis[j].c, e_j, 24U, sat);   /* Q32 * Q24 -> Q32 */
    t = fx_mul64_shift(t, inv, 30U + sh, sat);            /* / den, Q32 */
    return fx_mul64_shift(t, cfg->gamma, 32U, sat);       /* gamma, Q16 */
}

void cov_learn(const cov_config_t *cfg, cov_state_t *st, cov_vec_t pos, fx_t phi,
               const cov_neighbour_t *nb, unsigned n_nb, cov_output_t *out, uint32_t *sat)
{
    unsigned m = cfg->m;
    unsigned j;
    unsigned k;
    fx30_t g[COV_MAX_BASIS];
    int64_t b[COV_MAX_BASIS];
    int64_t e[COV_MAX_BASIS];
    int64_t tr;
    int64_t den;
    int64_t inv;
    unsigned sh;
    int64_t zeta_i;
    fx_t instant;

    for (j = 0; j < m; j++) {
        g[j] = basis_shape(&cfg->basis[j], pos, sat);
    }
    /* the gradient laws use this sample's own error, weighted by omega */
    instant = cov_learn_data(cfg, st, pos, g, phi, sat);
    if (cfg->law == COV_LAW_LMS) {
        instant = 0;
    }
    tr = learn_trace(cfg, st, g, instant, &den, sat);
    inv = cov_norm_recip(den, &sh, sat);
    out->nu = (fx_t)fx_mul64_shift(tr, inv, 46U + sh, sat); /* tr / den, Q16 */
    zeta_i = consensus_gain(cfg, nb, n_nb, out, sat);
    for (j = 0; j < m; j++) {
        b[j] = cov_peak(cfg, st->a_hat, j, sat);
    }
    learn_error(cfg, st, g, b, phi, instant, e, sat);
#if COV_WITH_LEAST_SQUARES
    if (cfg->law == COV_LAW_LEAST_SQUARES) {
        ls_solve(m, st->Lambda, g, instant, e, sat);
    }
#endif
    for (j = 0; j < m; j++) {
        int64_t cons = 0;
        int64_t delta;
        for (k = 0; k < n_nb; k++) {
            if (out->voronoi[k] && nb[k].has_ahat) {
                cons += mul_shift(out->weight[k], (int64_t)nb[k].a_hat[j] - st->a_hat[j], 16U,
                                  sat);
            }
        }
        delta = learn_term(cfg, j, e[j], inv, sh, sat) + fx_mul64_shift(zeta_i, cons, 30U, sat);
        st->a_hat[j] = fx_sat32((int64_t)st->a_hat[j] + delta, sat);
        if (st->a_hat[j] < cfg->a_min) {
            st->a_hat[j] = cfg->a_min;
        }
    }
    if (st->steps < UINT32_MAX) {
        st->steps++;
    }
}
