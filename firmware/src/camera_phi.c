/* Algorithm 2 core: the information per area phi(q) = c0 + sum_j w_j K_j(q)
 * with the normalised Gaussians of (4.57), w_j K_j = peak_j g_j (cam_gauss_t:
 * peak w_j / (2 pi sigma_j^2) in Q24 as Algorithm 1's peaks, shape
 * g_j = exp(-u), u = |q - mu_j|^2 / (2 sigma_j^2), in Q2.30).  phi is held in
 * Q24 (int64), below CAM_PHI_MAX (checked by cam_config_init).
 *
 * At frame points each offset component d (frame units) is first tested
 * against the support (|d| < 6.64 sigma: u = 22 as in covctl/basis.h, where
 * exp is below half an LSB of Q2.30), then scaled to d / sigma in Q28 by one
 * 64-bit product with the configured 2^59 / (sigma 2^F), so u = |d|^2 /
 * (2 sigma^2) = (wx^2 + wy^2) / 2 is formed without 128-bit arithmetic
 * (its error, below 3e-8 absolute, changes exp(-u) by under 3e-8
 * relative).  The products with the peaks split the Q30 shape into two
 * 15-bit halves (cam_mul_pos), exact to a rounding.
 */
#include "camera_internal.h"

/* exp(-d2 inv2s2) for d2 in Q32 m^2 (0 beyond the support). */
static fx30_t shape_q32(const cam_gauss_t *gs, int64_t d2, uint32_t *sat)
{
    if (d2 >= gs->cut2) {
        return 0;
    }
    return fx_exp_neg_q32(fx_mul64_shift(d2, gs->inv2s2, 32U, sat), sat);
}

int64_t cam_mul_pos(int64_t a, int64_t b, unsigned shift)
{
    /* b = bh 2^15 + bl; a bh and a bl are below 2^51 for a < 2^36 */
    int64_t hi = a * (b >> 15);
    int64_t lo = a * (b & 0x7FFF);
    return (hi + ((lo + ((int64_t)1 << 14)) >> 15) + ((int64_t)1 << (shift - 16U))) >>
           (shift - 15U);
}

int64_t cam_phi_frame(const cam_ctx_t *ctx, int64_t x, int64_t y)
{
    const cam_config_t *cfg = ctx->cfg;
    const cam_work_t *w = ctx->w;
    int64_t phi = (int64_t)cfg->phi_c0 * 256; /* Q16 to Q24 */
    unsigned j;
    for (j = 0; j < cfg->n_basis; j++) {
        const cam_gauss_t *gs = &cfg->gauss[j];
        int64_t dx = int_abs64(x - w->mx[j]);
        int64_t dy = int_abs64(y - w->my[j]);
        int64_t cut = gs->cut_lin * ((int64_t)1 << ctx->s);
        int64_t wx;
        int64_t wy;
        int64_t u;
        if (dx >= cut || dy >= cut) {
            continue;
        }
        /* d / sigma in Q28 (below 6.64 2^28 inside the support), then
         * u = (wx^2 + wy^2) / 2 in Q32 */
        wx = (dx * gs->inv_sigma + ((int64_t)1 << 30)) >> 31;
        wy = (dy * gs->inv_sigma + ((int64_t)1 << 30)) >> 31;
        u = (wx * wx + wy * wy + ((int64_t)1 << 24)) >> 25;
        phi += cam_mul_pos(gs->peak, fx_exp_neg_q32(u, ctx->sat), 30U);
    }
    return phi;
}

int64_t cam_phi_abs(const cam_config_t *cfg, cov_vec_t q, uint32_t *sat)
{
    int64_t phi = (int64_t)cfg->phi_c0 * 256;
    unsigned j;
    for (j = 0; j < cfg->n_basis; j++) {
        const cam_gauss_t *gs = &cfg->gauss[j];
        int64_t dx = int_abs64((int64_t)q.x - cfg->mu[j].x);
        int64_t dy = int_abs64((int64_t)q.y - cfg->mu[j].y);
        if (dx >= gs->cut_lin || dy >= gs->cut_lin) {
            continue;
        }
        phi += fx_mul64_shift(gs->peak, shape_q32(gs, dx * dx + dy * dy, sat), 30U, sat);
    }
    return phi;
}

fx_t cam_phi(const cam_config_t *cfg, cov_vec_t q, uint32_t *sat)
{
    if (cfg == 0 || cfg->magic != CAM_MAGIC) {
        return 0;
    }
    return fx_sat32(fx_rshift_round(cam_phi_abs(cfg, q, sat), 8U), sat);
}
