/*
 * exp(-x) for x >= 0, output Q2.30.
 *
 * Method: x = k ln2 + T[j] + s with k >= 0, j in 0..15 (T[j] = j ln2 / 16
 * rounded to Q32) and s in [0, ln2/16 + 2^-32); then
 * exp(-x) = 2^-k E[j] exp(-s), where E[j] = exp(-T[j]) in Q32 and
 * exp(-s) = 1 - q, q = s p1(s), is the degree-5 Taylor polynomial
 * (truncation error < 1e-11) evaluated by Horner in Q32 with rounded steps,
 * the last product q kept in Q36.  E[j] (1 - q) is formed in Q62 and
 * rounded once to Q30.
 *
 * Error bound, in LSB of the Q2.30 output, before the final rounding
 * (worst case at k = 0; at k >= 1 the first three terms halve per step):
 *   E[j] rounded to Q32 (|err| <= 0.48 * 2^-32)     0.12
 *   q: Horner steps and Q36 rounding                 0.014
 *   Taylor truncation (s^6 / 720 < 9.2e-12)          0.010
 *   ln2 in Q32 (k 2^-k * 0.18 * 2^-32 * 2^30)        0.023 (k = 1, 2)
 * plus 0.5 for the final rounding: below 0.65 LSB for every input (the
 * sums are 0.643 at k = 0 and 0.595 at k = 1).  tests/firmware/fx_sweep.c
 * measures 0.624 over every Q16.16 input and 0.625 on a dense sweep of
 * the Q31.32 domain; tests/firmware/test_fixed.py asserts 0.65.
 * (The earlier version kept s and the polynomial in Q31 with truncating
 * steps and E[j] in Q31, and reached 1.31 LSB.)
 */
#include "covctl/fixed.h"

#define LN2_Q32 ((int64_t)2977044472LL)
#define INV_LN2_Q30 ((int64_t)1549082005LL)
/* exp(-x) < 2^-31 (half an LSB of Q2.30) for x > 21.49; 22 is safe. */
#define EXP_ZERO_Q32 ((int64_t)22 << 32)
#define ONE_Q32 ((uint64_t)1 << 32)

static const uint32_t exp_T[16] = {
    0U,          186065279U,  372130559U,  558195838U,
    744261118U,  930326397U,  1116391677U, 1302456956U,
    1488522236U, 1674587515U, 1860652795U, 2046718074U,
    2232783354U, 2418848633U, 2604913913U, 2790979192U};

/* exp(-T[j] / 2^32) in Q32, rounded; E[0] = 1.0 needs 33 bits. */
static const uint64_t exp_E[16] = {
    4294967296U, 4112874774U, 3938502376U, 3771522797U,
    3611622603U, 3458501653U, 3311872529U, 3171460000U,
    3037000500U, 2908241643U, 2784941738U, 2666869345U,
    2553802833U, 2445529972U, 2341847524U, 2242560872U};

/* round(a * b / 2^32) for a < 2^28, b <= 2^32 (product < 2^60). */
static uint64_t mul_q32(uint64_t a, uint64_t b)
{
    return (a * b + ((uint64_t)1 << 31)) >> 32;
}

fx30_t fx_exp_neg_q32(int64_t x, uint32_t *sat)
{
    int64_t k;
    int64_t r;
    uint64_t s;
    uint64_t p;
    uint64_t q;
    uint64_t e;
    uint64_t prod;
    unsigned j;
    unsigned shift;

    if (x < 0) {
        if (sat != 0) {
            (*sat)++;
        }
        return FX30_ONE;
    }
    if (x >= EXP_ZERO_Q32) {
        return 0;
    }
    /* k ~ x / ln2 from the top bits, then corrected exactly. */
    k = ((x >> 16) * INV_LN2_Q30) >> 46;
    r = x - k * LN2_Q32;
    while (r < 0) {
        k--;
        r += LN2_Q32;
    }
    while (r >= LN2_Q32) {
        k++;
        r -= LN2_Q32;
    }
    /* x < 22 gives k <= 31; the guard keeps the shift below 64. */
    if (k > 31) {
        return 0;
    }
    /* j = largest index with T[j] <= r (binary search over 16 entries). */
    j = 0U;
    if (r >= (int64_t)exp_T[8]) {
        j = 8U;
    }
    if (r >= (int64_t)exp_T[j + 4U]) {
        j += 4U;
    }
    if (r >= (int64_t)exp_T[j + 2U]) {
        j += 2U;
    }
    if (r >= (int64_t)exp_T[j + 1U]) {
        j += 1U;
    }
    s = (uint64_t)(r - (int64_t)exp_T[j]); /* Q32, 0 <= s < 1.87e8 (< 2^28) */
    /* Horner in Q32: p1 = 1 - s/2(1 - s/3(1 - s/4(1 - s/5))), each step
     * rounded to nearest; every intermediate stays in (0, 2^32]. */
    /* The dividends are below 2^29: divide in 32 bits (a hardware divide
     * on Cortex-M3; a 64-bit one would be a libgcc call). */
    p = ONE_Q32 - (uint64_t)((uint32_t)(s + 2U) / 5U);
    p = ONE_Q32 - (uint64_t)((uint32_t)(mul_q32(s, p) + 2U) / 4U);
    p = ONE_Q32 - (uint64_t)((uint32_t)(mul_q32(s, p) + 1U) / 3U);
    p = ONE_Q32 - (uint64_t)((uint32_t)(mul_q32(s, p) + 1U) / 2U);
    /* q = s p1 in Q36 (< 0.0434 * 2^36 < 2^32), so exp(-s) = 1 - q. */
    q = (s * p + ((uint64_t)1 << 27)) >> 28;
    /* E (1 - q) in Q62: E << 30 minus E q (Q68, < 2^64) shifted by 6. */
    e = exp_E[j];
    prod = (e << 30) - ((e * q + 32U) >> 6);
    /* Q62 to Q30 is a shift by 32 + k <= 63. */
    shift = 32U + (unsigned)k;
    return (fx30_t)((prod + ((uint64_t)1 << (shift - 1U))) >> shift);
}

fx30_t fx_exp_neg(fx_t x, uint32_t *sat)
{
    return fx_exp_neg_q32((int64_t)x * 65536, sat);
}
