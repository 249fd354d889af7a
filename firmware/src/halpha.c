/* H_alpha core: halpha_step, the order of a step (covctl/halpha.h): the
 * checks, the neighbours within range, the law's sum, the gradient and the
 * waypoint. */
#include "halpha_internal.h"

#include "coverage_internal.h"

/* The mixing law's inputs agree with the config: cov is the coverage
 * config hc was made with, and pos lies within HA_ENV_MAX of the lattice's
 * box. */
int ha_mixing_inputs(const halpha_config_t *hc, const cov_config_t *cov, cov_vec_t pos,
                     const fx_t *a)
{
    int64_t dx;
    int64_t dy;
    if (cov == 0 || a == 0) {
        return HA_ERR_NULL;
    }
    if (cov->magic != COV_MAGIC) {
        return HA_ERR_COV_CONFIG;
    }
    if (cov->pitch != hc->pitch || cov->origin.x != hc->origin.x ||
        cov->origin.y != hc->origin.y || cov->m != hc->m) {
        return HA_ERR_STATE;
    }
    dx = (int64_t)pos.x - hc->origin.x;
    dy = (int64_t)pos.y - hc->origin.y;
    if (dx < -(int64_t)HA_ENV_MAX || dy < -(int64_t)HA_ENV_MAX ||
        dx > (int64_t)hc->cols * hc->pitch + HA_ENV_MAX ||
        dy > (int64_t)hc->rows * hc->pitch + HA_ENV_MAX) {
        return HA_ERR_POSITION;
    }
    return HA_OK;
}

/* The neighbours within range R into w->nb (the test exact in int64);
 * the potential law leaves out one at pos. */
unsigned ha_in_range(const halpha_config_t *hc, halpha_work_t *w, cov_vec_t pos,
                     const cov_vec_t *nb, unsigned n_nb, halpha_output_t *o)
{
    int64_t r = hc->range;
    unsigned n = 0U;
    unsigned j;
    for (j = 0; j < n_nb; j++) {
        int64_t dx = (int64_t)nb[j].x - pos.x;
        int64_t dy = (int64_t)nb[j].y - pos.y;
        o->used[j] = 0U;
        if (dx > r || dx < -r || dy > r || dy < -r || dx * dx + dy * dy > r * r) {
            continue;
        }
        if (hc->law == HA_LAW_POTENTIAL && dx == 0 && dy == 0) {
            o->flags |= HA_FLAG_NEIGH_COINCIDENT;
            continue;
        }
        o->used[j] = 1U;
        w->nb[n++] = nb[j];
    }
    return n;
}

static int64_t neg_sat(int64_t v, int64_t times, uint32_t *sat)
{
    /* -times v for times in {1, 2}, saturated */
    if (v > INT64_MAX / times || v < -(INT64_MAX / times)) {
        if (sat != 0) {
            (*sat)++;
        }
        return (v > 0) ? -INT64_MAX : INT64_MAX;
    }
    return -times * v;
}

int halpha_step(const halpha_config_t *hc, const cov_config_t *cov, halpha_work_t *work,
                cov_vec_t pos, const fx_t *a, const cov_vec_t *nb, unsigned n_nb,
                halpha_output_t *out)
{
    halpha_output_t o;
    uint32_t sat = 0U;
    int64_t u[2];
    unsigned n;
    unsigned j;
    unsigned k;

    if (hc == 0 || work == 0 || out == 0 || (n_nb > 0U && nb == 0)) {
        return HA_ERR_NULL;
    }
    if (hc->magic != HA_MAGIC) {
        return HA_ERR_STATE;
    }
    if (n_nb > COV_MAX_NEIGHBOURS) {
        return HA_ERR_NEIGHBOURS;
    }
    if (hc->law == HA_LAW_MIXING) {
        int rc = ha_mixing_inputs(hc, cov, pos, a);
        if (rc != HA_OK) {
            return rc;
        }
    }
    o.flags = 0U;
    o.n_points = 0U;
    for (j = 0; j < COV_MAX_NEIGHBOURS; j++) {
        o.used[j] = 0U;
    }
    n = ha_in_range(hc, work, pos, nb, n_nb, &o);
    o.n_used = (uint16_t)n;
    if (n == 0U) {
        o.flags |= HA_FLAG_NO_NEIGHBOURS;
    }
    if (hc->law == HA_LAW_MIXING) {
        ha_mixing_sum(hc, cov, work, pos, a, n, u, &o, &sat);
        for (k = 0; k < 2U; k++) {
            o.grad[k] = neg_sat(u[k], 1, &sat);
        }
    } else {
        ha_potential_sum(work, pos, n, u, &sat);
        for (k = 0; k < 2U; k++) {
            o.grad[k] = neg_sat(u[k], 2, &sat);
        }
    }
    /* waypoint = p + k u: k (Q16.16) u (Q32) >> 32 in Q16.16 */
    o.waypoint.x = fx_sat32((int64_t)pos.x + fx_mul64_shift(hc->gain, u[0], 32U, &sat), &sat);
    o.waypoint.y = fx_sat32((int64_t)pos.y + fx_mul64_shift(hc->gain, u[1], 32U, &sat), &sat);
    if (sat != 0U) {
        o.flags |= HA_FLAG_SATURATED;
    }
    o.sat_step = sat;
    *out = o;
    return HA_OK;
}
