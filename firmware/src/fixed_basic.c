/* Saturating add, subtract, multiply and shifts for Q16.16 and Q2.30. */
#include "covctl/fixed.h"

int32_t fx_sat32(int64_t v, uint32_t *sat)
{
    if (v > INT32_MAX) {
        if (sat != 0) {
            (*sat)++;
        }
        return INT32_MAX;
    }
    if (v < INT32_MIN) {
        if (sat != 0) {
            (*sat)++;
        }
        return INT32_MIN;
    }
    return (int32_t)v;
}

fx_t fx_add(fx_t a, fx_t b, uint32_t *sat)
{
    return fx_sat32((int64_t)a + (int64_t)b, sat);
}

fx_t fx_sub(fx_t a, fx_t b, uint32_t *sat)
{
    return fx_sat32((int64_t)a - (int64_t)b, sat);
}

int64_t fx_rshift_round(int64_t v, unsigned s)
{
    if (s == 0U) {
        return v;
    }
    if (v >= 0) {
        return (int64_t)(((uint64_t)v + ((uint64_t)1 << (s - 1U))) >> s);
    }
    /* Round half away from zero, symmetric with the positive branch. */
    return -(int64_t)(((uint64_t)(-(v + 1)) + 1U + ((uint64_t)1 << (s - 1U))) >> s);
}

fx_t fx_mul(fx_t a, fx_t b, uint32_t *sat)
{
    return fx_sat32(fx_rshift_round((int64_t)a * (int64_t)b, FX_FRAC_BITS), sat);
}

fx30_t fx30_mul(fx30_t a, fx30_t b, uint32_t *sat)
{
    return fx_sat32(fx_rshift_round((int64_t)a * (int64_t)b, 30U), sat);
}
