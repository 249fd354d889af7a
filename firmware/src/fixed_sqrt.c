/* Integer and Q16.16 square roots (bit-by-bit, no division). */
#include "covctl/fixed.h"

#include "int_util.h"

uint32_t fx_isqrt64(uint64_t v)
{
    uint64_t res = 0;
    uint64_t bit;

    if (v == 0U) {
        return 0U;
    }
    /* the highest power of 4 <= v */
    bit = (uint64_t)1 << ((unsigned)(int_bit_length(v) - 1) & ~1U);
    while (bit != 0U) {
        if (v >= res + bit) {
            v -= res + bit;
            res = (res >> 1) + bit;
        } else {
            res >>= 1;
        }
        bit >>= 2;
    }
    return (uint32_t)res;
}

fx_t fx_sqrt(fx_t x, uint32_t *sat)
{
    uint64_t v;
    uint64_t r;

    if (x < 0) {
        if (sat != 0) {
            (*sat)++;
        }
        return 0;
    }
    v = (uint64_t)x << FX_FRAC_BITS;
    r = fx_isqrt64(v);
    /* Round to nearest: (r + 1/2)^2 = r^2 + r + 1/4, so round up when
     * v - r^2 > r. */
    if (v - r * r > r) {
        r++;
    }
    return (fx_t)r; /* sqrt(2^31 * 2^16) < 2^24, never saturates */
}
