/* Algorithm 2 core: the boundary sums over Q ∩ ∂B_i.
 *
 * Per boundary point q (in Q, length len): t = (g_q - g_q,i) phi(q) in Q30
 * (|t| <= CAM_PHI_MAX), summed with the normal-velocity factors:
 *
 *   circle, point at angle alpha_k = (k + 1/2) 2 pi / M, n = (cos, sin):
 *     dH/dc = len sum t n,  dH/dz = len tan(theta) sum t
 *   rectangle, edge e with frame normal n_e (e = 0..3: +u, +v, -u, -v):
 *     dH/dc = R(psi)^T sum_e len_e n_e sum t     (R^T n_e in East-North)
 *     dH/dz = sum_e len_e tan(theta)^T |n_e| sum t
 *     dH/dpsi = sum_e len_e sum t (J w) . n_e,  J w = (-v, u) for the point's
 *       frame coordinates w = (u, v): -v on edge 0, u on 1, v on 2, -u on 3
 *       (this is -(q - c)^T R(psi + pi/2)^T n_k, the proof's sign).
 *
 * With a constant phi, t = g_q - g_q,i and the sums are multiplied by c0
 * once at the end.  Sums are Q30 int64 (at most CAM_MAX_BOUNDARY terms of
 * at most 2^42); lengths are Q32; results Q32.
 */
#include "camera_internal.h"

static int64_t phi_scale(const cam_ctx_t *ctx, int64_t acc)
{
    if (ctx->cfg->phi_constant) {
        return fx_mul64_shift(acc, ctx->cfg->phi_c0, 16U, ctx->sat);
    }
    return acc;
}

/* t at a frame point given g_q - g_q,i */
static int64_t weigh(const cam_ctx_t *ctx, int64_t diff, int64_t x, int64_t y)
{
    if (ctx->cfg->phi_constant) {
        return diff;
    }
    return -cam_mul_pos(cam_phi_frame(ctx, x, y), -diff, 24U); /* diff <= 0 */
}

/* ---------------------------------------------------------------- circle */

static void circle_boundary(cam_ctx_t *ctx, cam_output_t *out)
{
    const cam_config_t *cfg = ctx->cfg;
    int64_t two_pi_r = fx_mul64_shift(ctx->r48[0], CAM_TWO_PI_Q60, 76U, ctx->sat); /* Q32 */
    int64_t m = int_ceil_div(two_pi_r, (int64_t)cfg->dq * 65536);
    int64_t len;
    int64_t acc0 = 0;
    int64_t accx = 0;
    int64_t accy = 0;
    uint32_t n_in = 0U;
    int64_t k;

    if (m < 16) {
        m = 16;
    }
    len = fx_div64(two_pi_r, m, ctx->sat);
    for (k = 0; k < m; k++) {
        fx_angle_t a = (fx_angle_t)((((uint64_t)(2 * k + 1) << 31) + (uint64_t)m / 2U) /
                                    (uint64_t)m);
        fx30_t sn;
        fx30_t cs;
        int64_t x;
        int64_t y;
        int64_t t;
        fx_sincos(a, &sn, &cs);
        x = fx_rshift_round(ctx->r * cs, 30U);
        y = fx_rshift_round(ctx->r * sn, 30U);
        if (!cam_point_in_env(ctx, x, y)) {
            continue;
        }
        n_in++;
        t = weigh(ctx, cam_g_diff(ctx, cam_point_nb_sum(ctx, x, y)), x, y);
        acc0 += t;
        accx += fx_mul64_shift(t, cs, 30U, ctx->sat);
        accy += fx_mul64_shift(t, sn, 30U, ctx->sat);
    }
    out->boundary[0] = fx_mul64_shift(phi_scale(ctx, accx), len, 30U, ctx->sat);
    out->boundary[1] = fx_mul64_shift(phi_scale(ctx, accy), len, 30U, ctx->sat);
    out->boundary[2] = fx_mul64_shift(fx_mul64_shift(phi_scale(ctx, acc0), len, 30U, ctx->sat),
                                      cfg->tan_q32[0], 32U, ctx->sat);
    out->boundary[3] = 0;
    out->n_boundary = (uint32_t)m;
    out->n_boundary_in = n_in;
}

/* ---------------------------------------------------------------- rectangle */

typedef struct {
    unsigned edge;
    int axis;
    int64_t wv;
    const cam_lattice_t *lat;
    int64_t acc0;
    int64_t accp;
} edge_acc_t;

static void edge_run(cam_ctx_t *ctx, void *accp, int32_t ka, int32_t kb, int64_t s)
{
    edge_acc_t *e = (edge_acc_t *)accp;
    int64_t diff = cam_g_diff(ctx, s);
    int32_t k;
    for (k = ka; k <= kb; k++) {
        int64_t pos = cam_lat_pos(e->lat, k);
        int64_t x = (e->axis == 0) ? pos : e->wv;
        int64_t y = (e->axis == 0) ? e->wv : pos;
        int64_t t = weigh(ctx, diff, x, y);
        /* (J w) . n_e: -v, +u, +v, -u; along the edge the point's other
         * coordinate is pos */
        int64_t factor = (e->edge == 0U || e->edge == 3U) ? -pos : pos;
        e->acc0 += t;
        e->accp += fx_mul64_shift(t, factor, ctx->F, ctx->sat);
    }
}

static void rect_boundary(cam_ctx_t *ctx, cam_output_t *out)
{
    const cam_config_t *cfg = ctx->cfg;
    int64_t dq = (int64_t)cfg->dq * ((int64_t)1 << ctx->s);
    int64_t sum[4];
    int64_t mom[4];
    int64_t gu;
    int64_t gv;
    unsigned e;
    uint32_t n_all = 0U;
    uint32_t n_in = 0U;

    for (e = 0; e < 4U; e++) {
        /* edges 0 and 2 are columns u = +-h1 (points along v, half h2),
         * edges 1 and 3 rows v = +-h2 (points along u, half h1) */
        int64_t half = ((e & 1U) == 0U) ? ctx->h2 : ctx->h1;
        int64_t half48 = ctx->r48[((e & 1U) == 0U) ? 1U : 0U];
        int64_t across = ((e & 1U) == 0U) ? ctx->h1 : ctx->h2;
        int64_t m = int_ceil_div(2 * half, dq);
        cam_lattice_t lat;
        edge_acc_t acc;
        int64_t len;
        if (m < 4) {
            m = 4;
        }
        lat.n = (int32_t)m;
        lat.num = half;
        lat.den = m;
        acc.edge = e;
        acc.axis = ((e & 1U) == 0U) ? 1 : 0;
        acc.wv = (e < 2U) ? across : -across;
        acc.lat = &lat;
        acc.acc0 = 0;
        acc.accp = 0;
        n_in += cam_line_runs(ctx, acc.axis, acc.wv, &lat, 0, lat.n - 1, edge_run, &acc);
        n_all += (uint32_t)m;
        len = fx_div64(fx_rshift_round(half48, 15U), m, ctx->sat); /* 2 half / m, Q32 */
        sum[e] = fx_mul64_shift(phi_scale(ctx, acc.acc0), len, 30U, ctx->sat);
        mom[e] = fx_mul64_shift(phi_scale(ctx, acc.accp), len, 30U, ctx->sat);
    }
    gu = sum[0] - sum[2];
    gv = sum[1] - sum[3];
    out->boundary[0] = fx_mul64_shift(gu, ctx->cs, 30U, ctx->sat) -
                       fx_mul64_shift(gv, ctx->sn, 30U, ctx->sat);
    out->boundary[1] = fx_mul64_shift(gu, ctx->sn, 30U, ctx->sat) +
                       fx_mul64_shift(gv, ctx->cs, 30U, ctx->sat);
    out->boundary[2] = fx_mul64_shift(sum[0] + sum[2], cfg->tan_q32[0], 32U, ctx->sat) +
                       fx_mul64_shift(sum[1] + sum[3], cfg->tan_q32[1], 32U, ctx->sat);
    out->boundary[3] = mom[0] + mom[1] + mom[2] + mom[3];
    out->n_boundary = n_all;
    out->n_boundary_in = n_in;
}

void cam_boundary_sums(cam_ctx_t *ctx, cam_output_t *out)
{
    if (ctx->rect) {
        rect_boundary(ctx, out);
    } else {
        circle_boundary(ctx, out);
    }
}
