/*
 * covctl/fixed_log.h - base-2 logarithm and powers of two in fixed point,
 * for the mixing function of Chapter 3 (covctl/halpha.h): the powers
 * f^alpha and (f_i / g)^(alpha - 1) are taken as 2^(alpha log2 f), and the
 * potential field's d^-3 and d^-4 as 2^(-1.5 log2 d^2) and 2^(-2 log2 d^2).
 *
 * Formats:
 *   log2        Q31.32 in int64_t (2^-32 = 2.3e-10 of a doubling).
 *   2^-y        y >= 0 in Q31.32, the result in Q2.30 (fx30_t), in [0, 1].
 *   2^y         any y in Q31.32, as a mantissa m in Q2.30, m in [2^29, 2^30]
 *               (0.5 .. 1), and an integer exponent e: 2^y = m 2^(e - 30).
 *
 * Methods (details in fixed_log.c):
 *   log2        x = 2^k (1 + j/64) (1 + v): k from the bit length, j the six
 *               bits below the leading one, v = (fraction below them) / (1 +
 *               j/64) by a tabled reciprocal, |v| < 2^-6; log2(1 + j/64) is
 *               tabled in Q40 and ln(1 + v) is the degree-5 Taylor polynomial
 *               (truncation < 2^-38.6) by Horner in Q32, times 1/ln 2.
 *   2^y         y = e - f with e = ceil(y), f in [0, 1): 2^-f = exp(-f ln 2)
 *               by fx_exp_neg_q32 (covctl/fixed.h) on f ln 2 rounded to Q32.
 *
 * Error bounds against the exact value at the given input (measured by
 * tests/firmware/log_sweep.c, driven from numpy by
 * tests/firmware/test_fixed_log.py, which asserts the numbers in brackets):
 *   fx_log2_u64       0.55 LSB of Q31.32 by analysis (final rounding 0.5;
 *                     v's three roundings 0.033; ln(1 + v) rounded to Q38
 *                     0.006; Horner, truncation, 1/ln 2 and the table
 *                     < 0.008), measured 0.537      [0.55 LSB]
 *   fx_exp2_q32       mantissa: 0.82 LSB of Q2.30 by analysis (fx_exp_neg_q32's
 *                     0.65 plus 0.17 from f ln 2 rounded to Q32), i.e. a
 *                     relative error below 1.6e-9; measured 0.734
 *                                                 [0.85 LSB]
 *   fx_exp2_neg_q32   0.91 LSB of Q2.30 by analysis (the mantissa's 0.82 at
 *                     y < 1; half of it plus a final rounding beyond),
 *                     measured 0.855              [0.95 LSB]
 *
 * No floating point, no heap, no recursion, no global state.
 */
#ifndef COVCTL_FIXED_LOG_H
#define COVCTL_FIXED_LOG_H

#include <stdint.h>

#include "covctl/fixed.h"

#ifdef __cplusplus
extern "C" {
#endif

/* log2(x) in Q31.32 for an integer x >= 1 (a value in Qn is log2(x) - n);
 * the result lies in [0, 64 * 2^32).  x = 0 is outside the domain: the
 * result is INT64_MIN and a saturation is counted. */
int64_t fx_log2_u64(uint64_t x, uint32_t *sat);

/* 2^y for y in Q31.32 (any int64): returns the mantissa m in Q2.30,
 * 2^29 <= m <= 2^30, and sets *e to ceil(y / 2^32), so that
 * 2^y = m 2^(*e - 30).  e == NULL is a caller error: the result is 0 and a
 * saturation is counted. */
fx30_t fx_exp2_q32(int64_t y, int32_t *e, uint32_t *sat);

/* 2^-y for y >= 0 in Q31.32, in Q2.30, rounded (0 once 2^-y is below half
 * an LSB, y > 31).  y < 0 is outside the domain: the result is 1.0 and a
 * saturation is counted. */
fx30_t fx_exp2_neg_q32(int64_t y, uint32_t *sat);

#ifdef __cplusplus
}
#endif

#endif /* COVCTL_FIXED_LOG_H */
