/* Algorithm 1 core: cov_config_init, the validation of the caller-set
 * fields and the derived ones (Q in CCW order, bases, sum order, seeds). */
#include "coverage_internal.h"

#define COORD_LIMIT FX_FROM_INT(8192)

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

/* The mode is known (and compiled in), and gamma and zeta are in its range
 * (gamma in [0, 1], or [0, COV_CONT_GAMMA_MAX] in the continuous mode). */
static int mode_and_gains(const cov_config_t *cfg)
{
    if (cfg->mode > COV_MODE_CONTINUOUS ||
        (cfg->mode == COV_MODE_CONTINUOUS && !COV_WITH_CONTINUOUS)) {
        return COV_ERR_MODE;
    }
    if (cfg->gamma < 0 || cfg->zeta < 0 ||
        cfg->gamma > ((cfg->mode == COV_MODE_CONTINUOUS) ? COV_CONT_GAMMA_MAX : FX_ONE)) {
        return COV_ERR_GAIN;
    }
    return COV_OK;
}

/* The learning law and data weighting are known (and the law compiled in;
 * the continuous mode takes the integral law of (4.13)/(4.22) only). */
static int learning_options(const cov_config_t *cfg)
{
    if (cfg->law > COV_LAW_INSTANT) {
        return COV_ERR_LAW;
    }
    if (cfg->law == COV_LAW_LEAST_SQUARES && !COV_WITH_LEAST_SQUARES) {
        return COV_ERR_LAW;
    }
    if (cfg->mode == COV_MODE_CONTINUOUS && cfg->law != COV_LAW_LMS) {
        return COV_ERR_LAW;
    }
    if (cfg->data_weight > COV_DATA_SPEED) {
        return COV_ERR_DATA_WEIGHT;
    }
    return COV_OK;
}

int cov_config_init(cov_config_t *cfg)
{
    unsigned k;
    int rc;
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
    cov_seeds_init(cfg, xmin, xmax, ymin, ymax);
    rc = mode_and_gains(cfg);
    if (rc != COV_OK) {
        return rc;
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
    rc = learning_options(cfg);
    if (rc == COV_OK) {
        rc = cov_continuous_config(cfg, xmax - xmin, ymax - ymin);
    }
    if (rc == COV_OK) {
        cfg->magic = COV_MAGIC;
    }
    return rc;
}
