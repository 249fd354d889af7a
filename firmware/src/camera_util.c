/* Algorithm 2 core: 1/f~ (area per pixel), field-of-view sizes, z clamp. */
#include "camera_internal.h"

int64_t cam_recip_q32(int64_t f_q32)
{
    /* 2^64 = UINT64_MAX + 1: quotient and remainder of UINT64_MAX by f,
     * then one more unit, then round to nearest. */
    uint64_t f = (uint64_t)f_q32;
    uint64_t q = UINT64_MAX / f;
    uint64_t r = UINT64_MAX % f + 1U;
    if (r == f) {
        q++;
        r = 0U;
    }
    if (r >= f - r) {
        q++;
    }
    return (int64_t)q;
}

int64_t cam_inv_f(const cam_config_t *cfg, fx_t z, uint32_t *sat)
{
    int64_t dz = (int64_t)z - cfg->b;             /* Q16, > 0 */
    int64_t f = fx_mul64_shift(dz * dz, cfg->a_w, 16U, sat); /* a~ dz^2, Q32 */
    if (f < ((int64_t)1 << 16)) {
        /* below 2^-16: excluded by cam_config_init on [z_min, z_max] */
        if (sat != 0) {
            (*sat)++;
        }
        f = (int64_t)1 << 16;
    }
    return cam_recip_q32(f);
}

int64_t cam_half_size(const cam_config_t *cfg, fx_t z, unsigned which, unsigned F)
{
    /* z (Q16) tan (Q32) is Q48; the config bounds it below 2^61 */
    return fx_rshift_round((int64_t)z * cfg->tan_q32[which], 48U - F);
}

fx_t cam_clamp_z(const cam_config_t *cfg, fx_t z, int *clamped)
{
    if (z < cfg->z_min) {
        *clamped = 1;
        return cfg->z_min;
    }
    if (z > cfg->z_max) {
        *clamped = 1;
        return cfg->z_max;
    }
    return z;
}
