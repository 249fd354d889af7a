/* Division with round-to-nearest and defined behaviour at zero. */
#include "covctl/fixed.h"

#include "int_util.h"

int64_t fx_div64(int64_t num, int64_t den, uint32_t *sat)
{
    uint64_t n;
    uint64_t d;
    uint64_t q;
    uint64_t r;
    int negative;

    if (den == 0) {
        if (num == 0) {
            if (sat != 0) {
                (*sat)++;
            }
            return 0;
        }
        if (sat != 0) {
            (*sat)++;
        }
        return (num > 0) ? INT64_MAX : INT64_MIN;
    }
    negative = ((num < 0) != (den < 0));
    n = int_mag64(num);
    d = int_mag64(den);
    q = n / d;
    r = n % d;
    if (r >= d - r) {
        q++; /* round half away from zero */
    }
    if (negative) {
        if (q > (uint64_t)INT64_MAX + 1U) {
            if (sat != 0) {
                (*sat)++;
            }
            return INT64_MIN;
        }
        return (q == (uint64_t)INT64_MAX + 1U) ? INT64_MIN : -(int64_t)q;
    }
    if (q > (uint64_t)INT64_MAX) {
        if (sat != 0) {
            (*sat)++;
        }
        return INT64_MAX;
    }
    return (int64_t)q;
}

fx_t fx_div(fx_t a, fx_t b, uint32_t *sat)
{
    if (b == 0) {
        if (sat != 0) {
            (*sat)++;
        }
        if (a == 0) {
            return 0;
        }
        return (a > 0) ? FX_MAX : FX_MIN;
    }
    return fx_sat32(fx_div64((int64_t)a * FX_ONE, (int64_t)b, sat), sat);
}
