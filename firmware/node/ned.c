/* ned.c - East-North <-> NED at the MAVLink boundary (see ned.h). */
#include "ned.h"

#include "f32.h"

#define POS_LIM_FX ((int64_t)NED_POS_LIMIT_M * 65536)

int ned_xy_to_en(uint32_t x_ned, uint32_t y_ned, cov_vec_t *en)
{
    int64_t n;
    int64_t e;
    if (f32_to_fixed(x_ned, 16U, -POS_LIM_FX, POS_LIM_FX, &n) != 0 ||
        f32_to_fixed(y_ned, 16U, -POS_LIM_FX, POS_LIM_FX, &e) != 0) {
        return -1;
    }
    en->x = (int32_t)e;
    en->y = (int32_t)n;
    return 0;
}

void ned_xy_from_en(cov_vec_t en, uint32_t *x_ned, uint32_t *y_ned)
{
    *x_ned = f32_from_fixed(en.y, 16U);
    *y_ned = f32_from_fixed(en.x, 16U);
}

int ned_heading_from_quat(const uint32_t q[4], fx_angle_t *heading)
{
    int64_t c[4]; /* w, x, y, z in Q30 */
    int64_t n2;
    int64_t num;
    int64_t den;
    unsigned k;
    fx_angle_t yaw;
    for (k = 0; k < 4U; k++) {
        if (f32_to_fixed(q[k], 30U, -((1LL << 30) * 5) / 4, ((1LL << 30) * 5) / 4, &c[k]) != 0) {
            return -1;
        }
    }
    /* |q|^2 in Q30 (each product Q60, summed, shifted) */
    n2 = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2] + c[3] * c[3]) >> 30;
    if (n2 < ((1LL << 30) * 4) / 5 || n2 > ((1LL << 30) * 6) / 5) {
        return -1;
    }
    /* yaw = atan2(2 (w z + x y), w^2 + x^2 - y^2 - z^2): the same as the
     * textbook 1 - 2 (y^2 + z^2) for a unit quaternion, and scale-free. */
    num = 2 * ((c[0] * c[3] + c[1] * c[2]) >> 2);
    den = (c[0] * c[0] + c[1] * c[1] - c[2] * c[2] - c[3] * c[3]) >> 2;
    if ((num < 0 ? -num : num) + (den < 0 ? -den : den) < (1LL << 52)) {
        return -1; /* nose (almost) vertical: no yaw */
    }
    yaw = fx_atan2(num, den);
    *heading = (fx_angle_t)(FX_ANGLE_QUARTER - yaw);
    return 0;
}

int ned_heading_from_yaw(uint32_t yaw_bits, fx_angle_t *heading)
{
    int64_t yaw;
    /* any finite yaw up to +-64 turns (the angle is taken modulo a turn) */
    if (f32_to_fixed(yaw_bits, 16U, -(1LL << 25), 1LL << 25, &yaw) != 0) {
        return -1;
    }
    *heading = (fx_angle_t)(FX_ANGLE_QUARTER - fx_angle_from_rad((fx_t)yaw));
    return 0;
}

uint32_t ned_yaw_from_heading(fx_angle_t heading)
{
    fx_angle_t yaw = (fx_angle_t)(FX_ANGLE_QUARTER - heading);
    return f32_from_fixed(fx_angle_to_rad(yaw), 16U);
}

void ned_quat_from_heading(fx_angle_t heading, uint32_t q[4])
{
    fx_angle_t yaw = (fx_angle_t)(FX_ANGLE_QUARTER - heading);
    fx30_t s;
    fx30_t c;
    fx_sincos((fx_angle_t)(yaw >> 1), &s, &c); /* half angle */
    q[0] = f32_from_fixed(c, 30U);
    q[1] = 0U;
    q[2] = 0U;
    q[3] = f32_from_fixed(s, 30U);
}
