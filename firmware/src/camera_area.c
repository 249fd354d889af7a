/* Algorithm 2 core: the area sum over the squares of Q ∩ B_i,
 *
 *   area = sum_squares 2 g_q^2 / (a~ (b - z_i)^3) phi(q) cell_area
 *        = -(2 / (a~ (z_i - b)^3)) cell_area sum g_q^2 phi(q)      (< 0),
 *
 * with 1 / (a~ (z_i - b)^3) = inv_f_i / (z_i - b).  The squares are rows of
 * the frame (circle: the lattice (k + 1/2) pitch of the East-North frame at
 * c_i, rows of 2K squares clipped to the disc exactly with an integer square
 * root; rectangle: the n1 x n2 tiling of the camera frame), so each row is
 * one cam_line_runs call.  g^2 is Q30; the sum is Q30 in int64 (at most
 * 2^20 squares of at most CAM_PHI_MAX).
 */
#include "camera_internal.h"

typedef struct {
    cam_lattice_t lat;
    int64_t wv;
    int64_t acc;
} area_acc_t;

static int64_t g_squared(cam_ctx_t *ctx, int64_t s)
{
    int64_t g = cam_g_own(ctx, s);
    return fx_rshift_round(g * g, 30U);
}

static void area_run(cam_ctx_t *ctx, void *accp, int32_t ka, int32_t kb, int64_t s)
{
    area_acc_t *a = (area_acc_t *)accp;
    int64_t g2 = g_squared(ctx, s);
    int32_t k;
    if (ctx->cfg->phi_constant) {
        a->acc += g2 * (int64_t)(kb - ka + 1);
        return;
    }
    for (k = ka; k <= kb; k++) {
        int64_t phi = cam_phi_frame(ctx, cam_lat_pos(&a->lat, k), a->wv);
        a->acc += cam_mul_pos(phi, g2, 24U); /* phi < 2^36, g^2 <= 2^30 */
    }
}

/* sum over the disc's squares; returns the number of squares in the disc */
static uint32_t circle_rows(cam_ctx_t *ctx, area_acc_t *acc, cam_output_t *out)
{
    int64_t pitch = (int64_t)ctx->cfg->pitch * ((int64_t)1 << ctx->s);
    int64_t kk = int_ceil_div(ctx->r, pitch);
    int64_t r2 = ctx->r * ctx->r;
    cam_lattice_t *lat = &acc->lat;
    uint32_t n_cells = 0U;
    int32_t j;

    if (kk < 1) {
        kk = 1;
    }
    lat->n = (int32_t)(2 * kk);
    lat->num = pitch / 2; /* pitch is an even number of Q16.16 LSB */
    lat->den = 1;
    for (j = 0; j < lat->n; j++) {
        int64_t y = cam_lat_pos(lat, j);
        int64_t half;
        int32_t k0;
        int32_t k1;
        if (y * y > r2) {
            continue;
        }
        /* x^2 + y^2 <= r^2 for integer x  <=>  |x| <= floor(sqrt(r^2 - y^2)) */
        half = (int64_t)fx_isqrt64((uint64_t)(r2 - y * y));
        k0 = cam_lat_first_geq(lat, -half);
        k1 = cam_lat_last_leq(lat, half);
        if (k0 > k1) {
            continue;
        }
        n_cells += (uint32_t)(k1 - k0 + 1);
        acc->wv = y;
        out->n_cells_in += cam_line_runs(ctx, 0, y, lat, k0, k1, area_run, acc);
    }
    if (n_cells == 0U) {
        /* no square centre in the disc: the reference uses one square at c */
        out->flags |= CAM_FLAG_EMPTY_LATTICE;
        n_cells = 1U;
        if (cam_point_in_env(ctx, 0, 0)) {
            int64_t g2 = g_squared(ctx, cam_point_nb_sum(ctx, 0, 0));
            out->n_cells_in = 1U;
            acc->acc = ctx->cfg->phi_constant
                           ? g2
                           : fx_mul64_shift(g2, cam_phi_frame(ctx, 0, 0), 24U, ctx->sat);
        }
    }
    return n_cells;
}

static uint32_t rect_rows(cam_ctx_t *ctx, area_acc_t *acc, cam_output_t *out)
{
    int64_t pitch = (int64_t)ctx->cfg->pitch * ((int64_t)1 << ctx->s);
    int64_t n1 = int_ceil_div(2 * ctx->h1, pitch);
    int64_t n2 = int_ceil_div(2 * ctx->h2, pitch);
    cam_lattice_t *lu = &acc->lat;
    cam_lattice_t lv;
    int32_t j;
    n1 = (n1 < 1) ? 1 : n1;
    n2 = (n2 < 1) ? 1 : n2;
    lu->n = (int32_t)n1;
    lu->num = ctx->h1;
    lu->den = n1;
    lv.n = (int32_t)n2;
    lv.num = ctx->h2;
    lv.den = n2;
    for (j = 0; j < lv.n; j++) {
        acc->wv = cam_lat_pos(&lv, j);
        out->n_cells_in += cam_line_runs(ctx, 0, acc->wv, lu, 0, lu->n - 1, area_run, acc);
    }
    return (uint32_t)(n1 * n2);
}

void cam_area_sum(cam_ctx_t *ctx, cam_output_t *out)
{
    const cam_config_t *cfg = ctx->cfg;
    area_acc_t acc;
    int64_t whole;
    int64_t sum;
    int64_t factor;
    uint32_t n_cells;

    acc.acc = 0;
    acc.wv = 0;
    acc.lat.n = 0;
    acc.lat.num = 1;
    acc.lat.den = 1;
    out->n_cells_in = 0U;
    if (ctx->rect) {
        n_cells = rect_rows(ctx, &acc, out);
        /* B_i's area 4 h1 h2, Q32 */
        whole = fx_mul64_shift(ctx->r48[0], ctx->r48[1], 62U, ctx->sat);
    } else {
        n_cells = circle_rows(ctx, &acc, out);
        /* pi r^2, Q32 */
        whole = fx_mul64_shift(fx_mul64_shift(ctx->r48[0], ctx->r48[0], 64U, ctx->sat),
                               CAM_PI_Q60, 60U, ctx->sat);
    }
    out->n_cells = n_cells;
    if (cfg->phi_constant) {
        acc.acc = fx_mul64_shift(acc.acc, cfg->phi_c0, 16U, ctx->sat);
    }
    /* cell area = whole / n_cells; the division comes last, because a
     * (2 cm)^2 square is only 1.7e6 LSB of Q32 */
    sum = fx_div64(fx_mul64_shift(acc.acc, whole, 30U, ctx->sat), (int64_t)n_cells, ctx->sat);
    /* inv_f_i / (z_i - b) in Q30: (Q32 << 14) / Q16 */
    factor = fx_div64(ctx->inv_fi * 16384, (int64_t)ctx->z - cfg->b, ctx->sat);
    /* times 2 (shift 29, not 30) */
    out->area = -fx_mul64_shift(sum, factor, 29U, ctx->sat);
}
