/* Saturating add, subtract, multiply and shifts for Q16.16 and Q2.30. */
#include "covctl/fixed.h"

/* External definitions of the inline functions in fixed.h. */
extern inline int32_t fx_sat32(int64_t v, uint32_t *sat);
extern inline int64_t fx_rshift_round(int64_t v, unsigned s);

fx_t fx_add(fx_t a, fx_t b, uint32_t *sat)
{
    return fx_sat32((int64_t)a + (int64_t)b, sat);
}

fx_t fx_sub(fx_t a, fx_t b, uint32_t *sat)
{
    return fx_sat32((int64_t)a - (int64_t)b, sat);
}

fx_t fx_mul(fx_t a, fx_t b, uint32_t *sat)
{
    return fx_sat32(fx_rshift_round((int64_t)a * (int64_t)b, FX_FRAC_BITS), sat);
}

fx30_t fx30_mul(fx30_t a, fx30_t b, uint32_t *sat)
{
    return fx_sat32(fx_rshift_round((int64_t)a * (int64_t)b, 30U), sat);
}
