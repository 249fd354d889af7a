/* Algorithm 1 core: the Voronoi cell V_i of one robot (Q clipped by the
 * bisectors of its neighbours) in the local frame (coverage_internal.h),
 * its Voronoi neighbours, their weights and the cell's area. */
#include "coverage_internal.h"

#include "int_util.h"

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
int cov_position_in_range(const cov_config_t *cfg, cov_vec_t pos)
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
void cov_cell_geometry(const cov_config_t *cfg, cov_work_t *w, cov_vec_t pos,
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
