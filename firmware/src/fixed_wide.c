/* 64 x 64 -> 128-bit multiply with rounding shift, portable C99 (no
 * __int128: Cortex-M3 and ARM7TDMI compilers do not have it). */
#include "covctl/fixed.h"

#include "int_util.h"

#ifdef INT_MUL_U64_ARM
/* int_util.h's product in ARM state, where a 32 x 32 -> 64-bit multiply is
 * one UMULL (Thumb-1 has none); called through the linker's interworking
 * veneer, returns with BX. */
__attribute__((target("arm"), noinline)) int_u128_t int_mul_u64_arm(uint64_t a, uint64_t b)
{
    int_u128_t r;
    INT_MUL_U64_BODY(a, b, r);
    return r;
}
#endif

static int_u128_t shr_u128(int_u128_t v, unsigned s)
{
    int_u128_t r;
    if (s == 0U) {
        return v;
    }
    if (s >= 64U) {
        r.lo = (s >= 128U) ? 0U : (v.hi >> (s - 64U));
        r.hi = 0U;
        return r;
    }
    r.lo = (v.lo >> s) | (v.hi << (64U - s));
    r.hi = v.hi >> s;
    return r;
}

static int_u128_t add_u128(int_u128_t v, uint64_t x)
{
    int_u128_t r;
    r.lo = v.lo + x;
    r.hi = v.hi + ((r.lo < v.lo) ? 1U : 0U);
    return r;
}

static int64_t mul64_shift_wide(int64_t a, int64_t b, unsigned shift, uint32_t *sat)
{
    int negative = ((a < 0) != (b < 0)) && a != 0 && b != 0;
    uint64_t ua = (a < 0) ? (uint64_t)(-(a + 1)) + 1U : (uint64_t)a;
    uint64_t ub = (b < 0) ? (uint64_t)(-(b + 1)) + 1U : (uint64_t)b;
    int_u128_t p = int_mul_u64(ua, ub);

    if (shift > 126U) {
        shift = 126U;
    }
    if (shift > 0U) {
        /* add half an LSB of the result before shifting: ties away from 0 */
        int_u128_t half;
        if (shift - 1U >= 64U) {
            half.hi = (uint64_t)1 << (shift - 1U - 64U);
            half.lo = 0U;
        } else {
            half.hi = 0U;
            half.lo = (uint64_t)1 << (shift - 1U);
        }
        p = add_u128(p, half.lo);
        p.hi += half.hi;
        p = shr_u128(p, shift);
    }
    if (p.hi != 0U || p.lo > (uint64_t)INT64_MAX + (negative ? 1U : 0U)) {
        if (sat != 0) {
            (*sat)++;
        }
        return negative ? INT64_MIN : INT64_MAX;
    }
    if (negative) {
        return (p.lo == (uint64_t)INT64_MAX + 1U) ? INT64_MIN : -(int64_t)p.lo;
    }
    return (int64_t)p.lo;
}

int64_t fx_mul64_shift(int64_t a, int64_t b, unsigned shift, uint32_t *sat)
{
    /* Fast path: both operands fit in 32 bits, so the product fits in 63. */
    if (a >= INT32_MIN && a <= INT32_MAX && b >= INT32_MIN && b <= INT32_MAX && shift <= 62U) {
        return fx_rshift_round(a * b, shift);
    }
    return mul64_shift_wide(a, b, shift, sat);
}
