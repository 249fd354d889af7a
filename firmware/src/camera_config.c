/* Algorithm 2 core: configuration validation and derived fields, state init. */
#include "camera_internal.h"

#define COORD_LIMIT FX_FROM_INT(16384)
#define THETA_MAX ((fx_t)91507)            /* 80 degrees in Q16.16 rad */
#define F_MIN_Q32 ((int64_t)1 << 16)       /* f~ >= 2^-16 */
#define F_MAX_Q32 ((int64_t)1 << 52)       /* f~ <= 2^20 */
#define FRAME_LIMIT ((int64_t)1 << 29)     /* frame coordinates */
#define FRAME_SHIFT_MAX 14U

/* ---------------------------------------------------------------- polygons */

/* Sign of (a - o) x (b - o), exact for Q16.16 inputs within +-16384 m
 * (each product < 2^62; compared, never subtracted). */
static int orient(cov_vec_t o, cov_vec_t a, cov_vec_t b)
{
    int64_t l = ((int64_t)a.x - o.x) * ((int64_t)b.y - o.y);
    int64_t r = ((int64_t)a.y - o.y) * ((int64_t)b.x - o.x);
    return (l > r) - (l < r);
}

/* q on the closed segment [a, b], given that a, b, q are collinear. */
static int within(cov_vec_t a, cov_vec_t b, cov_vec_t q)
{
    fx_t xl = (a.x < b.x) ? a.x : b.x;
    fx_t xh = (a.x < b.x) ? b.x : a.x;
    fx_t yl = (a.y < b.y) ? a.y : b.y;
    fx_t yh = (a.y < b.y) ? b.y : a.y;
    return q.x >= xl && q.x <= xh && q.y >= yl && q.y <= yh;
}

/* Closed segments [a, b] and [c, d] meet. */
static int segments_meet(cov_vec_t a, cov_vec_t b, cov_vec_t c, cov_vec_t d)
{
    int o1 = orient(a, b, c);
    int o2 = orient(a, b, d);
    int o3 = orient(c, d, a);
    int o4 = orient(c, d, b);
    if (o1 != o2 && o3 != o4 && o1 != 0 && o2 != 0 && o3 != 0 && o4 != 0) {
        return 1;
    }
    return (o1 == 0 && within(a, b, c)) || (o2 == 0 && within(a, b, d)) ||
           (o3 == 0 && within(c, d, a)) || (o4 == 0 && within(c, d, b));
}

/* A simple polygon: no repeated consecutive vertex, adjacent edges do not
 * fold back onto each other, non-adjacent edges do not meet.  Such a
 * polygon cannot have zero area. */
static int polygon_simple(const cov_vec_t *v, unsigned n)
{
    unsigned i;
    unsigned j;
    for (i = 0; i < n; i++) {
        cov_vec_t p = v[i];
        cov_vec_t q = v[(i + 1U) % n];
        cov_vec_t r = v[(i + 2U) % n];
        if (p.x == q.x && p.y == q.y) {
            return 0;
        }
        if (orient(p, q, r) == 0 && (within(p, q, r) || within(q, r, p))) {
            return 0; /* the polygon turns back along itself at q */
        }
    }
    for (i = 0; i < n; i++) {
        for (j = i + 2U; j < n; j++) {
            if (i == 0U && j == n - 1U) {
                continue; /* adjacent through vertex 0 */
            }
            if (segments_meet(v[i], v[(i + 1U) % n], v[j], v[(j + 1U) % n])) {
                return 0;
            }
        }
    }
    return 1;
}

static int check_env(cam_config_t *cfg)
{
    unsigned p;
    unsigned k;
    int first = 1;
    if (cfg->n_polys < 1U || cfg->n_polys > CAM_MAX_POLYS) {
        return CAM_ERR_POLY_COUNT;
    }
    for (p = 0; p < cfg->n_polys; p++) {
        unsigned n = cfg->n_verts[p];
        if (n < 3U || n > CAM_MAX_POLY_VERTS) {
            return CAM_ERR_POLY_VERTS;
        }
        for (k = 0; k < n; k++) {
            cov_vec_t v = cfg->verts[p][k];
            if (v.x > COORD_LIMIT || v.x < -COORD_LIMIT || v.y > COORD_LIMIT ||
                v.y < -COORD_LIMIT) {
                return CAM_ERR_POLY_RANGE;
            }
            if (first || v.x < cfg->bb_lo.x) {
                cfg->bb_lo.x = v.x;
            }
            if (first || v.y < cfg->bb_lo.y) {
                cfg->bb_lo.y = v.y;
            }
            if (first || v.x > cfg->bb_hi.x) {
                cfg->bb_hi.x = v.x;
            }
            if (first || v.y > cfg->bb_hi.y) {
                cfg->bb_hi.y = v.y;
            }
            first = 0;
        }
        if (!polygon_simple(cfg->verts[p], n)) {
            return CAM_ERR_POLY_NOT_SIMPLE;
        }
    }
    return CAM_OK;
}

/* ---------------------------------------------------------------- camera */

static int check_camera(cam_config_t *cfg)
{
    unsigned k;
    unsigned n_theta = (cfg->fov == CAM_FOV_RECT) ? 2U : 1U;
    int64_t dz;
    int64_t f;
    uint32_t sat = 0U;

    if (cfg->a_w <= 0 || cfg->b < 0) {
        return CAM_ERR_CAMERA;
    }
    for (k = 0; k < n_theta; k++) {
        if (cfg->theta[k] <= 0 || cfg->theta[k] > THETA_MAX) {
            return CAM_ERR_THETA;
        }
        cfg->tan_q32[k] = fx_tan_q32(cfg->theta[k], 0);
    }
    if (n_theta == 1U) {
        cfg->tan_q32[1] = cfg->tan_q32[0];
        cfg->ext_tan_q32 = cfg->tan_q32[0];
    } else {
        cfg->ext_tan_q32 = cfg->tan_q32[0] + cfg->tan_q32[1];
    }
    if (cfg->z_min <= cfg->b || cfg->z_max <= cfg->z_min) {
        return CAM_ERR_HEIGHTS;
    }
    dz = (int64_t)cfg->z_min - cfg->b;
    f = fx_mul64_shift(dz * dz, cfg->a_w, 16U, &sat);
    if (f < F_MIN_Q32) {
        return CAM_ERR_AREA_RANGE;
    }
    dz = (int64_t)cfg->z_max - cfg->b;
    f = fx_mul64_shift(dz * dz, cfg->a_w, 16U, &sat);
    if (f > F_MAX_Q32 || sat != 0U) {
        return CAM_ERR_AREA_RANGE;
    }
    return CAM_OK;
}

#define INV_PI_Q32 ((int64_t)1367130551LL) /* 2^32 / pi */

static void gauss_init(cam_gauss_t *g, fx_t sigma, fx_t weight)
{
    int64_t s2 = (int64_t)sigma * sigma;                  /* Q32 m^2 */
    int64_t c;
    g->inv2s2 = fx_div64(INT64_MAX, s2, 0);              /* 2^63 / s2: Q32 of 1/(2 s^2) */
    c = fx_mul64_shift(g->inv2s2, INV_PI_Q32, 32U, 0);   /* 1/(2 pi s^2), Q32 */
    g->peak = fx_mul64_shift(c, weight, 24U, 0);         /* Q24 */
    g->cut2 = 44 * s2;
    g->cut_lin = (int64_t)fx_isqrt64((uint64_t)g->cut2) + 1;
}

static int check_phi(cam_config_t *cfg)
{
    unsigned j;
    int64_t total;
    int any = (cfg->phi_c0 > 0);
    if (cfg->phi_c0 < 0 || cfg->n_basis > CAM_MAX_BASIS) {
        return CAM_ERR_PHI;
    }
    total = (int64_t)cfg->phi_c0 << 8; /* Q24 */
    for (j = 0; j < cfg->n_basis; j++) {
        if (cfg->weight[j] < 0 || cfg->mu[j].x > COORD_LIMIT || cfg->mu[j].x < -COORD_LIMIT ||
            cfg->mu[j].y > COORD_LIMIT || cfg->mu[j].y < -COORD_LIMIT) {
            return CAM_ERR_PHI;
        }
        if (cfg->sigma[j] < CAM_SIGMA_MIN || cfg->sigma[j] > CAM_SIGMA_MAX) {
            return CAM_ERR_SIGMA;
        }
        gauss_init(&cfg->gauss[j], cfg->sigma[j], cfg->weight[j]);
        total += cfg->gauss[j].peak;
        any = any || (cfg->weight[j] > 0);
    }
    if (!any || total > ((int64_t)CAM_PHI_MAX << 8)) {
        return CAM_ERR_PHI;
    }
    cfg->phi_constant = (cfg->n_basis == 0U) ? 1U : 0U;
    return CAM_OK;
}

static int check_rule(cam_config_t *cfg)
{
    if (cfg->gain < 0 || cfg->max_step <= 0 || cfg->max_yaw_step <= 0 ||
        cfg->max_yaw_step > FX_PI) {
        return CAM_ERR_RULE;
    }
    if (cfg->adapt_down <= 0 || cfg->adapt_down > FX_ONE || cfg->adapt_up < FX_ONE) {
        return CAM_ERR_RULE;
    }
    if (cfg->gain_min <= 0 || cfg->gain_max < cfg->gain_min) {
        return CAM_ERR_RULE;
    }
    cfg->adaptive = (cfg->adapt_up != FX_ONE || cfg->adapt_down != FX_ONE) ? 1U : 0U;
    return CAM_OK;
}

/* ---------------------------------------------------------------- frame, counts */

static int choose_frame(cam_config_t *cfg)
{
    int64_t w = (int64_t)cfg->bb_hi.x - cfg->bb_lo.x;
    int64_t h = (int64_t)cfg->bb_hi.y - cfg->bb_lo.y;
    int64_t span = (w > h) ? w : h;
    /* largest half extent of a field of view's box, Q16 (z_max tan sums) */
    int64_t ext = fx_rshift_round((int64_t)cfg->z_max * cfg->ext_tan_q32, 32U) + 1;
    int64_t lim = 2 * span + 6 * ext + 2;
    unsigned s = 0U;
    if (lim > FRAME_LIMIT) {
        return CAM_ERR_FRAME;
    }
    while (s < FRAME_SHIFT_MAX && (lim << (s + 1U)) <= FRAME_LIMIT) {
        s++;
    }
    cfg->frame_shift = (uint8_t)s;
    return CAM_OK;
}

/* The frame-dependent part of each Gaussian (after choose_frame). */
static void gauss_frame(cam_config_t *cfg)
{
    unsigned j;
    unsigned F = 16U + cfg->frame_shift;
    for (j = 0; j < cfg->n_basis; j++) {
        /* 2^59 / (sigma 2^F) with sigma = sigma_fx 2^-16: 2^(75 - F) / sigma_fx */
        cfg->gauss[j].inv_sigma = fx_div64((int64_t)1 << (75U - F), cfg->sigma[j], 0);
    }
}

static int check_disc(cam_config_t *cfg)
{
    unsigned F;
    int64_t dq;
    int64_t pitch;
    if (cfg->dq <= 0 || cfg->pitch < 2) {
        return CAM_ERR_DISC;
    }
    cfg->pitch &= ~(fx_t)1;
    F = 16U + cfg->frame_shift;
    dq = (int64_t)cfg->dq << cfg->frame_shift;
    pitch = (int64_t)cfg->pitch << cfg->frame_shift;
    if (cfg->fov == CAM_FOV_CIRCLE) {
        int64_t r = cam_half_size(cfg, cfg->z_max, 0U, F);
        int64_t two_pi_r = fx_mul64_shift(r, CAM_TWO_PI_Q60, 60U, 0); /* F bits */
        if (int_ceil_div(two_pi_r, dq) > CAM_MAX_BOUNDARY ||
            2 * int_ceil_div(r, pitch) > CAM_MAX_LINE_CELLS) {
            return CAM_ERR_DISC;
        }
    } else {
        int64_t h1 = cam_half_size(cfg, cfg->z_max, 0U, F);
        int64_t h2 = cam_half_size(cfg, cfg->z_max, 1U, F);
        if (2 * (int_ceil_div(2 * h1, dq) + int_ceil_div(2 * h2, dq)) + 16 > CAM_MAX_BOUNDARY ||
            int_ceil_div(2 * h1, pitch) > CAM_MAX_LINE_CELLS ||
            int_ceil_div(2 * h2, pitch) > CAM_MAX_LINE_CELLS) {
            return CAM_ERR_DISC;
        }
    }
    return CAM_OK;
}

int cam_config_init(cam_config_t *cfg)
{
    int rc;
    if (cfg == 0) {
        return CAM_ERR_NULL;
    }
    cfg->magic = 0U;
    if (cfg->fov != CAM_FOV_CIRCLE && cfg->fov != CAM_FOV_RECT) {
        return CAM_ERR_FOV;
    }
    rc = check_env(cfg);
    if (rc == CAM_OK) {
        rc = check_camera(cfg);
    }
    if (rc == CAM_OK) {
        rc = check_phi(cfg);
    }
    if (rc == CAM_OK) {
        rc = check_rule(cfg);
    }
    if (rc == CAM_OK) {
        rc = choose_frame(cfg);
    }
    if (rc == CAM_OK) {
        gauss_frame(cfg);
        rc = check_disc(cfg);
    }
    if (rc == CAM_OK) {
        cfg->magic = CAM_MAGIC;
    }
    return rc;
}

int cam_state_init(cam_state_t *st, const cam_config_t *cfg)
{
    unsigned k;
    if (st == 0 || cfg == 0) {
        return CAM_ERR_NULL;
    }
    if (cfg->magic != CAM_MAGIC) {
        return CAM_ERR_STATE;
    }
    st->gain = cfg->gain;
    st->has_last = 0U;
    for (k = 0; k < 4U; k++) {
        st->last_grad[k] = 0;
    }
    st->steps = 0U;
    st->sat = 0U;
    st->magic = CAM_MAGIC;
    return CAM_OK;
}
