/* unicycle.c - go-to-waypoint controller (see unicycle.h). */
#include "unicycle.h"

#include <string.h>

static int32_t to_mm_s(fx_t v, uint32_t *sat)
{
    int64_t mm = fx_rshift_round((int64_t)v * 1000, 16U);
    if (mm > 1000) {
        (*sat)++;
        return 1000;
    }
    if (mm < -1000) {
        (*sat)++;
        return -1000;
    }
    return (int32_t)mm;
}

static fx_t clamp(fx_t v, fx_t lo, fx_t hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

void uni_control(const uni_params_t *p, cov_vec_t pos, fx_angle_t heading,
                 cov_vec_t waypoint, uni_output_t *out, uint32_t *sat)
{
    int64_t dx = (int64_t)waypoint.x - pos.x;
    int64_t dy = (int64_t)waypoint.y - pos.y;
    uint64_t d2 = (uint64_t)(dx * dx) + (uint64_t)(dy * dy); /* Q32, < 2^64 */
    fx_t dist = fx_sat32((int64_t)fx_isqrt64(d2), sat);
    fx_angle_t err;
    fx_t err_rad;
    fx30_t c;
    fx_t v;
    fx_t w;
    fx_t half_turn;
    fx_t left;
    fx_t right;
    fx_t peak;

    memset(out, 0, sizeof *out);
    out->dist = dist;
    if (dist <= p->dead_zone) {
        out->in_dead_zone = 1U;
        return;
    }
    err = (fx_angle_t)(fx_atan2(dy, dx) - heading);
    err_rad = fx_angle_to_rad(err);
    c = fx_cos(err);
    v = 0;
    if (c > 0) {
        v = fx_sat32(fx_mul64_shift(fx_mul(p->k_v, dist, sat), c, 30U, sat), sat);
    }
    v = clamp(v, 0, p->v_max);
    w = clamp(fx_mul(p->k_w, err_rad, sat), -p->w_max, p->w_max);
    half_turn = fx_mul(w, p->base / 2, sat);
    left = fx_sub(v, half_turn, sat);
    right = fx_add(v, half_turn, sat);
    peak = left < 0 ? -left : left;
    if ((right < 0 ? -right : right) > peak) {
        peak = right < 0 ? -right : right;
    }
    if (peak > p->v_max && peak > 0) {
        fx_t scale = fx_div(p->v_max, peak, sat);
        left = fx_mul(left, scale, sat);
        right = fx_mul(right, scale, sat);
        v = fx_mul(v, scale, sat);
        w = fx_mul(w, scale, sat);
    }
    out->v = v;
    out->omega = w;
    out->left_mm_s = (int16_t)to_mm_s(left, sat);
    out->right_mm_s = (int16_t)to_mm_s(right, sat);
}
