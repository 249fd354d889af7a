/* H_alpha core: the adaptive gradient controller of Sec. 4.5 on the mixing
 * law (covctl/halpha_adaptive.h): kappa_i from the mixing law's lattice sum
 * (ha_kappa_sum), the estimated gradient and the waypoint, the data sums,
 * the implicit a-hat step with binary consensus, the projection. */
#include "covctl/halpha_adaptive.h"

#include "coverage_internal.h"
#include "halpha_internal.h"

#define HA_ADAPT_MAGIC 0x48414431U /* "HAD1": config and state initialised */
/* The solve's entries (Q32) stay below 2^58 (covctl/coverage.h). */
#define SOLVE_ENTRY_MAX ((int64_t)1 << 58)

#if COV_WITH_CONTINUOUS
/* The derived coefficients: exact Q32 products, then each rounded once to
 * Q32.  HA_OK or HA_ERR_ADAPT. */
static int derive(halpha_adapt_config_t *ac)
{
    uint32_t sat = 0U;
    int64_t dt_g = (int64_t)ac->dt * ac->gain;
    ac->dt_k = (int64_t)ac->dt * ac->k;
    ac->c_f = fx_mul64_shift(dt_g, ac->k, 16U, &sat);
    ac->c_data = fx_mul64_shift(dt_g, (int64_t)ac->gamma * ac->dt, 32U, &sat);
    ac->c_cons = fx_mul64_shift(dt_g, ac->zeta, 16U, &sat);
    if (sat != 0U || ac->c_f > (HA_ADAPT_COEF_MAX << 32) ||
        ac->c_data > (HA_ADAPT_COEF_MAX << 32) || ac->c_cons > (HA_ADAPT_COEF_MAX << 32)) {
        return HA_ERR_ADAPT;
    }
    return HA_OK;
}
#endif

int halpha_adapt_config_init(halpha_adapt_config_t *ac)
{
    if (ac == 0) {
        return HA_ERR_NULL;
    }
    ac->magic = 0U;
    ac->dt_k = 0;
    ac->c_f = 0;
    ac->c_data = 0;
    ac->c_cons = 0;
    if (ac->dt <= 0 || ac->dt > FX_ONE || ac->k < 0 || ac->gain < 0 || ac->gamma < 0 ||
        ac->zeta < 0 || ac->a_min <= 0) {
        return HA_ERR_ADAPT;
    }
#if COV_WITH_CONTINUOUS
    if (derive(ac) != HA_OK) {
        return HA_ERR_ADAPT;
    }
    ac->magic = HA_ADAPT_MAGIC;
    return HA_OK;
#else
    return HA_ERR_ADAPT; /* the step's solve (cov_spd_solve) is not built */
#endif
}

int halpha_adapt_state_init(halpha_adapt_state_t *st, const halpha_adapt_config_t *ac,
                            const halpha_config_t *hc)
{
    unsigned k;
    if (st == 0 || ac == 0 || hc == 0) {
        return HA_ERR_NULL;
    }
    if (ac->magic != HA_ADAPT_MAGIC || hc->magic != HA_MAGIC || hc->law != HA_LAW_MIXING) {
        return HA_ERR_STATE;
    }
    for (k = 0; k < COV_MAX_BASIS; k++) {
        st->a_hat[k] = (k < hc->m) ? ac->a_min : 0;
        st->lambda[k] = 0;
    }
    for (k = 0; k < COV_LAMBDA_LEN; k++) {
        st->Lambda[k] = 0;
    }
    st->steps = 0U;
    st->sat = 0U;
    st->magic = HA_ADAPT_MAGIC;
    return HA_OK;
}

#if COV_WITH_CONTINUOUS
/* v + d saturated at +/-INT64_MAX (the sums of Lambda and lambda). */
static int64_t add_sat(int64_t v, int64_t d, uint32_t *sat)
{
    if ((d > 0 && v > INT64_MAX - d) || (d < 0 && v < -INT64_MAX - d)) {
        (*sat)++;
        return (d > 0) ? INT64_MAX : -INT64_MAX;
    }
    return v + d;
}

/* Lambda += omega kappa kappa^T, lambda += omega kappa grad_meas (Q40;
 * omega is 0 or 1); kk = kappa kappa^T (Q40) in any case. */
static void data_sums(unsigned m, halpha_adapt_state_t *st, int64_t kappa[][2],
                      const int64_t *grad_meas, int omega, int64_t *kk, uint32_t *sat)
{
    unsigned j;
    unsigned k;
    for (j = 0; j < m; j++) {
        for (k = j; k < m; k++) {
            unsigned idx = cov_lam_index(m, j, k);
            /* Q32 x Q32 -> Q40 */
            kk[idx] = fx_mul64_shift(kappa[j][0], kappa[k][0], 24U, sat) +
                      fx_mul64_shift(kappa[j][1], kappa[k][1], 24U, sat);
            if (omega) {
                st->Lambda[idx] = add_sat(st->Lambda[idx], kk[idx], sat);
            }
        }
        if (omega) {
            st->lambda[j] = add_sat(st->lambda[j],
                                    fx_mul64_shift(kappa[j][0], grad_meas[0], 24U, sat) +
                                        fx_mul64_shift(kappa[j][1], grad_meas[1], 24U, sat),
                                    sat);
        }
    }
}

/* An entry of the solve's matrix, clamped to its range (counted). */
static int64_t solve_entry(int64_t v, uint32_t *sat)
{
    if (v > SOLVE_ENTRY_MAX || v < -SOLVE_ENTRY_MAX) {
        (*sat)++;
        return (v > 0) ? SOLVE_ENTRY_MAX : -SOLVE_ENTRY_MAX;
    }
    return v;
}

/* The implicit a-hat step and the projection: A a+ = x (see the header),
 * A from kk and Lambda (Q40) in Q32, x in Q16; cons = sum_j a_j (Q16) over
 * the d consensus neighbours. */
static void ahat_step(const halpha_adapt_config_t *ac, unsigned m, halpha_adapt_state_t *st,
                      const int64_t *kk, const int64_t *cons, unsigned d,
                      halpha_adapt_output_t *o, uint32_t *sat)
{
    int64_t A[COV_LAMBDA_LEN];
    int64_t x[COV_MAX_BASIS];
    int64_t diag = ((int64_t)1 << 32) + ac->c_cons * (int64_t)d; /* <= 2^61 */
    unsigned j;
    unsigned k;
    for (j = 0; j < m; j++) {
        for (k = j; k < m; k++) {
            unsigned idx = cov_lam_index(m, j, k);
            int64_t a = fx_mul64_shift(ac->c_f, kk[idx], 40U, sat) +
                        fx_mul64_shift(ac->c_data, st->Lambda[idx], 40U, sat);
            A[idx] = solve_entry((j == k) ? a + diag : a, sat);
        }
        x[j] = (int64_t)st->a_hat[j] + fx_mul64_shift(ac->c_data, st->lambda[j], 56U, sat) +
               fx_mul64_shift(ac->c_cons, cons[j], 32U, sat);
    }
    (void)cov_spd_solve(m, A, x, sat); /* m in 1..COV_MAX_BASIS, non-NULL */
    for (j = 0; j < m; j++) {
        fx_t a = fx_sat32(x[j], sat);
        if (a < ac->a_min) {
            a = ac->a_min;
            o->step.flags |= HA_FLAG_PROJECTED;
        }
        st->a_hat[j] = a;
    }
}
#endif

int halpha_adapt_step(const halpha_adapt_config_t *ac, const halpha_config_t *hc,
                      const cov_config_t *cov, halpha_work_t *work, halpha_adapt_state_t *st,
                      cov_vec_t pos, const int64_t grad_meas[2], const cov_neighbour_t *nb,
                      unsigned n_nb, halpha_adapt_output_t *out)
{
#if !COV_WITH_CONTINUOUS
    (void)hc;
    (void)cov;
    (void)work;
    (void)st;
    (void)pos;
    (void)grad_meas;
    (void)nb;
    (void)n_nb;
    (void)out;
    return (ac == 0) ? HA_ERR_NULL : HA_ERR_ADAPT;
#else
    halpha_adapt_output_t o;
    cov_vec_t nbp[COV_MAX_NEIGHBOURS];
    int64_t kk[COV_LAMBDA_LEN];
    int64_t cons[COV_MAX_BASIS];
    uint32_t sat = 0U;
    unsigned m;
    unsigned n;
    unsigned d = 0U;
    unsigned j;
    unsigned k;
    int omega;
    int rc;

    if (ac == 0 || hc == 0 || work == 0 || st == 0 || grad_meas == 0 || out == 0 ||
        (n_nb > 0U && nb == 0)) {
        return HA_ERR_NULL;
    }
    if (ac->magic != HA_ADAPT_MAGIC || st->magic != HA_ADAPT_MAGIC || hc->magic != HA_MAGIC) {
        return HA_ERR_STATE;
    }
    if (hc->law != HA_LAW_MIXING) {
        return HA_ERR_LAW;
    }
    if (n_nb > COV_MAX_NEIGHBOURS) {
        return HA_ERR_NEIGHBOURS;
    }
    rc = ha_mixing_inputs(hc, cov, pos, st->a_hat);
    if (rc != HA_OK) {
        return rc;
    }
    m = hc->m;
    /* kappa_i over the neighbours within R */
    o.step.flags = 0U;
    for (j = 0; j < COV_MAX_NEIGHBOURS; j++) {
        o.step.used[j] = 0U;
    }
    for (j = 0; j < n_nb; j++) {
        nbp[j] = nb[j].pos;
    }
    n = ha_in_range(hc, work, pos, nbp, n_nb, &o.step);
    o.step.n_used = (uint16_t)n;
    if (n == 0U) {
        o.step.flags |= HA_FLAG_NO_NEIGHBOURS;
    }
    for (j = 0; j < COV_MAX_BASIS; j++) {
        o.kappa[j][0] = 0;
        o.kappa[j][1] = 0;
    }
    ha_kappa_sum(hc, cov, work, pos, n, o.kappa, &o.step.n_points, &sat);
    /* the estimate kappa^T a-hat (Q32 x Q16 -> Q32) and the waypoint
     * p - dt k grad (Q32 x Q32 -> Q16) */
    for (k = 0; k < 2U; k++) {
        int64_t g = 0;
        for (j = 0; j < m; j++) {
            g += fx_mul64_shift(o.kappa[j][k], st->a_hat[j], 16U, &sat);
        }
        o.step.grad[k] = g;
    }
    o.step.waypoint.x =
        fx_sat32((int64_t)pos.x - fx_mul64_shift(ac->dt_k, o.step.grad[0], 48U, &sat), &sat);
    o.step.waypoint.y =
        fx_sat32((int64_t)pos.y - fx_mul64_shift(ac->dt_k, o.step.grad[1], 48U, &sat), &sat);
    /* the data, then the consensus neighbours' sum */
    omega = ac->window == 0U || st->steps < ac->window;
    o.omega = omega ? FX_ONE : 0;
    data_sums(m, st, o.kappa, grad_meas, omega, kk, &sat);
    for (j = 0; j < m; j++) {
        cons[j] = 0;
    }
    for (k = 0; k < n_nb; k++) {
        if (o.step.used[k] && nb[k].has_ahat) {
            d++;
            for (j = 0; j < m; j++) {
                cons[j] += nb[k].a_hat[j];
            }
        }
    }
    o.n_consensus = (uint16_t)d;
    ahat_step(ac, m, st, kk, cons, d, &o, &sat);
    if (st->steps < UINT32_MAX) {
        st->steps++;
    }
    if (sat != 0U) {
        o.step.flags |= HA_FLAG_SATURATED;
    }
    o.step.sat_step = sat;
    st->sat = (st->sat > UINT32_MAX - sat) ? UINT32_MAX : st->sat + sat;
    *out = o;
    return HA_OK;
#endif
}
