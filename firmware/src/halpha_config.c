/* H_alpha core: halpha_config_init, the validation of the caller-set fields
 * and the lattice of the mixing law (which rows and columns of the pitch
 * lattice have their centre strictly inside Q). */
#include "halpha_internal.h"

#include "coverage_internal.h"

/* 1 when q is strictly inside the convex CCW polygon p (every cross
 * product exact in int64: |coordinates| <= 8192 m). */
static int strictly_inside(const geo_poly_t *p, cov_vec_t q)
{
    unsigned k;
    for (k = 0; k < p->n; k++) {
        if (geo_cross(p->v[k], p->v[(k + 1U) % p->n], q) <= 0) {
            return 0;
        }
    }
    return 1;
}

/* The columns of row r whose centres are strictly inside Q (an interval,
 * Q being convex) and the number of them. */
static uint32_t lattice_row(halpha_config_t *hc, const cov_config_t *cov, unsigned r)
{
    int32_t lo = 0;
    int32_t hi = (int32_t)hc->cols - 1;
    cov_vec_t q;
    q.y = cov_lattice_centre(hc->origin.y, hc->pitch, (int64_t)r, 0);
    for (; lo <= hi; lo++) {
        q.x = cov_lattice_centre(hc->origin.x, hc->pitch, lo, 0);
        if (strictly_inside(&cov->q, q)) {
            break;
        }
    }
    for (; hi >= lo; hi--) {
        q.x = cov_lattice_centre(hc->origin.x, hc->pitch, hi, 0);
        if (strictly_inside(&cov->q, q)) {
            break;
        }
    }
    hc->col_lo[r] = (int16_t)lo;
    hc->col_hi[r] = (int16_t)hi;
    return (lo <= hi) ? (uint32_t)(hi - lo + 1) : 0U;
}

static int mixing_config(halpha_config_t *hc, const cov_config_t *cov)
{
    cov_vec_t lo;
    cov_vec_t hi;
    int64_t cols;
    int64_t rows;
    unsigned r;

    if (cov == 0) {
        return HA_ERR_NULL;
    }
    if (cov->magic != COV_MAGIC) {
        return HA_ERR_COV_CONFIG;
    }
    if (hc->alpha == 0 || hc->alpha > HA_ALPHA_MAX || hc->alpha < -HA_ALPHA_MAX ||
        (hc->alpha > 0 && hc->alpha < HA_ALPHA_POS_MIN)) {
        return HA_ERR_ALPHA;
    }
    cov_bounds(&cov->q, &lo, &hi);
    if ((int64_t)hi.x - lo.x > HA_ENV_MAX || (int64_t)hi.y - lo.y > HA_ENV_MAX) {
        return HA_ERR_ENV;
    }
    hc->pitch = cov->pitch;
    hc->origin = cov->origin;
    hc->m = cov->m;
    cols = ((int64_t)hi.x - lo.x) / cov->pitch;
    rows = ((int64_t)hi.y - lo.y) / cov->pitch;
    if (cols > COV_GRID_MAX || rows > COV_GRID_MAX) {
        return HA_ERR_GRID;
    }
    hc->cols = (uint16_t)cols;
    hc->rows = (uint16_t)rows;
    /* beta = (1 - alpha) / alpha = (2^16 - A) 2^32 / A for alpha = A / 2^16 */
    hc->beta = fx_div64(((int64_t)FX_ONE - hc->alpha) * ((int64_t)1 << 32), hc->alpha, 0);
    hc->h2 = (int64_t)cov->pitch * cov->pitch;
    for (r = 0; r < hc->rows; r++) {
        hc->n_grid += lattice_row(hc, cov, r);
    }
    return HA_OK;
}

int halpha_config_init(halpha_config_t *hc, const cov_config_t *cov)
{
    int rc = HA_OK;
    unsigned r;
    if (hc == 0) {
        return HA_ERR_NULL;
    }
    hc->magic = 0U;
    if (hc->law != HA_LAW_MIXING && hc->law != HA_LAW_POTENTIAL) {
        return HA_ERR_LAW;
    }
    if (hc->gain < 0) {
        return HA_ERR_GAIN;
    }
    if (hc->range <= 0 || hc->range > HA_RANGE_MAX) {
        return HA_ERR_RANGE;
    }
    hc->beta = 0;
    hc->h2 = 0;
    hc->pitch = 0;
    hc->origin.x = 0;
    hc->origin.y = 0;
    hc->m = 0U;
    hc->cols = 0U;
    hc->rows = 0U;
    hc->n_grid = 0U;
    for (r = 0; r < COV_GRID_MAX; r++) {
        hc->col_lo[r] = 1;
        hc->col_hi[r] = 0;
    }
    if (hc->law == HA_LAW_MIXING) {
        rc = mixing_config(hc, cov);
    }
    if (rc == HA_OK) {
        hc->magic = HA_MAGIC;
    }
    return rc;
}
