/* Algorithm 2 core: the gradient of one robot and the step rule.
 *
 * The step rule is the reference's StepRule with its GainState
 * (hil/reference/camera.py): adapt the gain from the sign of the dot
 * product of the new and the stored gradient, then a translational step of
 * length min(max_step, k |grad_xyz|) along -grad_xyz, a yaw step of
 * -k dH/dpsi clipped to +-max_yaw_step, z clamped, psi wrapped.
 *
 * Lengths of gradient vectors (Q32, any magnitude) are taken after
 * normalising the largest component to [2^29, 2^30) by a power of two (left
 * shifts exact), so the integer square root keeps 29 significant bits.
 */
#include <string.h>

#include "camera_internal.h"

#define NORM_HI ((int64_t)1 << 30)

/* Scales v[0..n-1] by 2^shift (shift > 0: left, exact; < 0: right, rounded)
 * so that the largest magnitude lies in [2^29, 2^30); returns the shift,
 * or INT32_MIN when all are zero. */
static int32_t normalise(const int64_t *v, unsigned n, int64_t *out)
{
    int64_t m = 0;
    int32_t shift;
    unsigned i;
    for (i = 0; i < n; i++) {
        int64_t a = int_abs64(v[i]);
        m = (a > m) ? a : m;
    }
    if (m == 0) {
        return INT32_MIN;
    }
    shift = 30 - (int32_t)int_bit_length((uint64_t)m);
    for (i = 0; i < n; i++) {
        out[i] = (shift >= 0) ? v[i] * ((int64_t)1 << (unsigned)shift)
                              : fx_rshift_round(v[i], (unsigned)(-shift));
    }
    return shift;
}

/* 1 when a . b >= 0 (GainState: same sign keeps going up). */
static int dot_nonneg(const int64_t *a, const int64_t *b, unsigned n)
{
    int64_t na[4];
    int64_t nb[4];
    int64_t dot = 0;
    unsigned i;
    if (normalise(a, n, na) == INT32_MIN || normalise(b, n, nb) == INT32_MIN) {
        return 1; /* a zero vector: dot product 0 */
    }
    for (i = 0; i < n; i++) {
        dot += na[i] * nb[i]; /* each < 2^60 */
    }
    return dot >= 0;
}

/* ---------------------------------------------------------------- gradient */

static int check_args(const cam_config_t *cfg, const void *work, const cam_pose_t *own,
                      const cam_pose_t *nb, unsigned n_nb, const void *out)
{
    if (cfg == 0 || work == 0 || own == 0 || out == 0 || (n_nb > 0U && nb == 0)) {
        return CAM_ERR_NULL;
    }
    if (cfg->magic != CAM_MAGIC) {
        return CAM_ERR_STATE;
    }
    if (n_nb > CAM_MAX_NEIGHBOURS) {
        return CAM_ERR_NEIGHBOURS;
    }
    return CAM_OK;
}

static void gradient_core(const cam_config_t *cfg, cam_work_t *work, const cam_pose_t *own,
                          const cam_pose_t *nb, unsigned n_nb, cam_output_t *o)
{
    cam_ctx_t ctx;
    uint32_t sat = 0U;
    unsigned k;

    memset(o, 0, sizeof *o);
    memset(&ctx, 0, sizeof ctx);
    ctx.cfg = cfg;
    ctx.w = work;
    ctx.sat = &sat;
    if (n_nb == 0U) {
        o->flags |= CAM_FLAG_NO_NEIGHBOURS;
    }
    if (cam_frame_setup(&ctx, own, nb, n_nb, o)) {
        cam_boundary_sums(&ctx, o);
        cam_area_sum(&ctx, o);
    }
    for (k = 0; k < 4U; k++) {
        o->grad[k] = o->boundary[k];
    }
    o->grad[2] = o->boundary[2] - o->area;
    if (o->n_boundary_in == 0U && o->n_cells_in == 0U) {
        o->flags |= CAM_FLAG_OUTSIDE_Q;
    }
    o->waypoint = *own;
    o->waypoint.z = ctx.z; /* the height the gradient used (clamped) */
    o->sat_step = sat;
    if (sat != 0U) {
        o->flags |= CAM_FLAG_SATURATED;
    }
}

int cam_gradient(const cam_config_t *cfg, cam_work_t *work, const cam_pose_t *own,
                 const cam_pose_t *nb, unsigned n_nb, cam_output_t *out)
{
    cam_output_t o;
    int rc = check_args(cfg, work, own, nb, n_nb, out);
    if (rc != CAM_OK) {
        return rc;
    }
    gradient_core(cfg, work, own, nb, n_nb, &o);
    *out = o;
    return CAM_OK;
}

/* ---------------------------------------------------------------- step */

static fx_t adapt(const cam_config_t *cfg, const cam_state_t *st, const int64_t *grad,
                  cam_output_t *o, uint32_t *sat)
{
    fx_t k;
    if (!cfg->adaptive) {
        return cfg->gain;
    }
    k = st->gain;
    if (st->has_last) {
        if (dot_nonneg(grad, st->last_grad, 4U)) {
            k = fx_mul(k, cfg->adapt_up, sat);
            o->flags |= CAM_FLAG_GAIN_UP;
        } else {
            k = fx_mul(k, cfg->adapt_down, sat);
            o->flags |= CAM_FLAG_GAIN_DOWN;
        }
    }
    if (k < cfg->gain_min) {
        k = cfg->gain_min;
    }
    if (k > cfg->gain_max) {
        k = cfg->gain_max;
    }
    return k;
}

/* Translational step (Q16.16 m) for gradient g[0..2] (Q32) and gain k. */
static void translate(const cam_config_t *cfg, const int64_t *g, fx_t k, cam_output_t *o,
                      int64_t *d, uint32_t *sat)
{
    int64_t gn[3];
    int32_t shift = normalise(g, 3U, gn);
    int64_t nrm;
    int64_t len;
    unsigned i;

    d[0] = d[1] = d[2] = 0;
    if (shift == INT32_MIN || k == 0) {
        return;
    }
    nrm = (int64_t)fx_isqrt64((uint64_t)(gn[0] * gn[0] + gn[1] * gn[1] + gn[2] * gn[2]));
    /* |g| = nrm 2^-shift 2^-32 m; k |g| in Q16 = k nrm 2^-(32 + shift) */
    if (32 + shift < 0) {
        len = INT64_MAX; /* |g| beyond 2^31 m: certainly clipped */
    } else {
        len = fx_mul64_shift(k, nrm, (unsigned)(32 + shift), sat);
    }
    if (len > cfg->max_step) {
        len = cfg->max_step;
        o->flags |= CAM_FLAG_STEP_LIMITED;
    }
    o->step_len = (fx_t)len;
    for (i = 0; i < 3U; i++) {
        d[i] = -fx_div64(len * gn[i], nrm, sat);
    }
}

static fx_t wrap_angle(fx_t psi)
{
    if (psi > FX_PI || psi < -FX_PI) {
        return fx_angle_to_rad(fx_angle_from_rad(psi));
    }
    return psi;
}

int cam_step(const cam_config_t *cfg, cam_state_t *st, cam_work_t *work,
             const cam_pose_t *own, const cam_pose_t *nb, unsigned n_nb,
             cam_output_t *out)
{
    cam_output_t o;
    uint32_t sat = 0U;
    int64_t d[3];
    int64_t z;
    fx_t k;
    unsigned i;
    int rc = check_args(cfg, work, own, nb, n_nb, out);
    if (rc != CAM_OK) {
        return rc;
    }
    if (st == 0) {
        return CAM_ERR_NULL;
    }
    if (st->magic != CAM_MAGIC) {
        return CAM_ERR_STATE;
    }
    gradient_core(cfg, work, own, nb, n_nb, &o);
    k = adapt(cfg, st, o.grad, &o, &sat);
    o.gain_used = k;
    translate(cfg, o.grad, k, &o, d, &sat);
    o.waypoint.c.x = fx_sat32((int64_t)own->c.x + d[0], &sat);
    o.waypoint.c.y = fx_sat32((int64_t)own->c.y + d[1], &sat);
    z = (int64_t)o.waypoint.z + d[2]; /* from the (clamped) height */
    if (z < cfg->z_min || z > cfg->z_max) {
        z = (z < cfg->z_min) ? cfg->z_min : cfg->z_max;
        o.flags |= CAM_FLAG_Z_LIMITED;
    }
    o.waypoint.z = (fx_t)z;
    if (cfg->fov == CAM_FOV_RECT) {
        int64_t dp = -fx_mul64_shift(o.grad[3], k, 32U, &sat); /* Q16 rad */
        if (dp > cfg->max_yaw_step || dp < -(int64_t)cfg->max_yaw_step) {
            dp = (dp > 0) ? cfg->max_yaw_step : -(int64_t)cfg->max_yaw_step;
            o.flags |= CAM_FLAG_YAW_LIMITED;
        }
        /* psi wrapped first, so the sum stays within +-(pi + max_yaw_step) */
        o.waypoint.psi = wrap_angle((fx_t)((int64_t)wrap_angle(own->psi) + dp));
    }
    o.sat_step += sat;
    if (o.sat_step != 0U) {
        o.flags |= CAM_FLAG_SATURATED;
    }
    st->gain = k;
    for (i = 0; i < 4U; i++) {
        st->last_grad[i] = o.grad[i];
    }
    st->has_last = 1U;
    if (st->steps != UINT32_MAX) {
        st->steps++;
    }
    st->sat += o.sat_step;
    *out = o;
    return CAM_OK;
}
