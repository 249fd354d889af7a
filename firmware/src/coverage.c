/* Algorithm 1: consensus-based adaptive coverage, one robot, one step: the
 * order of a step (the parts are listed in coverage_internal.h). */
#include "coverage_internal.h"

fx_t cov_phi_hat(const cov_config_t *cfg, const fx_t *a_hat, cov_vec_t q, uint32_t *sat)
{
    unsigned j;
    int64_t s = 0;
    for (j = 0; j < cfg->m; j++) {
        fx30_t g = basis_shape(&cfg->basis[j], q, sat);
        s += fx_mul64_shift(cov_peak(cfg, a_hat, j, sat), g, 38U, sat); /* Q24 * Q30 -> Q16 */
    }
    return fx_sat32(s, sat);
}

/* The checks cov_step and cov_cell share, after their own pointer checks
 * and in the order of the errors' precedence; st_magic is the state's
 * (COV_MAGIC for cov_cell, which has no state). */
static int check_inputs(const cov_config_t *cfg, uint32_t st_magic, cov_vec_t pos,
                        const cov_neighbour_t *nb, unsigned n_nb)
{
    if (nb == 0 && n_nb > 0U) {
        return COV_ERR_NULL;
    }
    if (cfg->magic != COV_MAGIC || st_magic != COV_MAGIC) {
        return COV_ERR_STATE;
    }
    if (n_nb > COV_MAX_NEIGHBOURS) {
        return COV_ERR_NEIGHBOURS;
    }
    if (!cov_position_in_range(cfg, pos)) {
        return COV_ERR_POSITION;
    }
    return COV_OK;
}

int cov_cell(const cov_config_t *cfg, cov_work_t *work, cov_vec_t pos, const fx_t *a_hat,
             const cov_neighbour_t *nb, unsigned n_nb, cov_output_t *out, uint32_t *sat)
{
    int rc;
    if (cfg == 0 || work == 0 || a_hat == 0 || out == 0) {
        return COV_ERR_NULL;
    }
    rc = check_inputs(cfg, COV_MAGIC, pos, nb, n_nb);
    if (rc != COV_OK) {
        return rc;
    }
    out->flags = 0U;
    cov_cell_geometry(cfg, work, pos, nb, n_nb, out, sat);
    cov_cell_sums(cfg, work, pos, a_hat, out, 0, sat);
    return COV_OK;
}

int cov_step(const cov_config_t *cfg, cov_state_t *st, cov_work_t *work, cov_vec_t pos,
             fx_t phi, const cov_neighbour_t *nb, unsigned n_nb, cov_output_t *out)
{
    uint32_t sat = 0U;
    int rc;

    if (cfg == 0 || st == 0 || work == 0 || out == 0) {
        return COV_ERR_NULL;
    }
    rc = check_inputs(cfg, st->magic, pos, nb, n_nb);
    if (rc != COV_OK) {
        return rc;
    }
    out->flags = 0U;
#if COV_WITH_CONTINUOUS
    if (cfg->mode == COV_MODE_CONTINUOUS) {
        cov_step_continuous(cfg, st, work, pos, phi, nb, n_nb, out, &sat);
    } else
#endif
    {
        cov_cell_geometry(cfg, work, pos, nb, n_nb, out, &sat);
        cov_learn(cfg, st, pos, phi, nb, n_nb, out, &sat);
        cov_cell_sums(cfg, work, pos, st->a_hat, out, 0, &sat);
    }
    if (sat != 0U) {
        out->flags |= COV_FLAG_SATURATED;
    }
    out->sat_step = sat;
    st->sat = (st->sat > UINT32_MAX - sat) ? UINT32_MAX : st->sat + sat;
    return COV_OK;
}
