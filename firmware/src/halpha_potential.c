/* H_alpha core: the potential-field law (3.16),
 *   u_i = sum_j (d^-3 - d^-4 / 3) (p_j - p_i),  d = |p_j - p_i|,
 * with l = log2 d^2 (Q32, d^2 exact in Q32) and the two powers
 * d^-3 = 2^(-3 l / 2), d^-4 / 3 = 2^(-2 l - log2 3) as mantissa and exponent
 * (covctl/fixed_log.h), each times p_j - p_i (Q16.16, below 2^25 LSB within
 * HA_RANGE_MAX) summed in 128 bits in Q32 and saturated once to Q31.32. */
#include "halpha_internal.h"

#include "covctl/fixed_log.h"
#include "halpha_acc.h"

#define LOG2_3_Q32 ((int64_t)6807362106LL)
#define Q32_LOG2 ((int64_t)32 << 32)

void ha_potential_sum(const halpha_work_t *w, cov_vec_t pos, unsigned n, int64_t u[2],
                      uint32_t *sat)
{
    ha_acc_t ax;
    ha_acc_t ay;
    unsigned j;
    ha_acc_zero(&ax);
    ha_acc_zero(&ay);
    for (j = 0; j < n; j++) {
        int64_t dx = (int64_t)w->nb[j].x - pos.x;
        int64_t dy = (int64_t)w->nb[j].y - pos.y;
        int64_t l = fx_log2_u64((uint64_t)(dx * dx + dy * dy), sat) - Q32_LOG2;
        int32_t k3;
        int32_t k4;
        fx30_t m3 = fx_exp2_q32(-(3 * l) / 2, &k3, sat);
        fx30_t m4 = fx_exp2_q32(-2 * l - LOG2_3_Q32, &k4, sat);
        /* T dx in Q32 = m dx 2^(k - 30 - 16 + 32); k <= 63 for d >= 2^-16 m */
        ha_acc_add(&ax, (int64_t)m3 * dx, k3 - 14);
        ha_acc_add(&ay, (int64_t)m3 * dy, k3 - 14);
        ha_acc_add(&ax, -(int64_t)m4 * dx, k4 - 14);
        ha_acc_add(&ay, -(int64_t)m4 * dy, k4 - 14);
    }
    u[0] = ha_acc_scale(&ax, 1, 0, sat);
    u[1] = ha_acc_scale(&ay, 1, 0, sat);
}
