/*
 * covctl/fixed.h - saturating fixed-point arithmetic.
 *
 * Formats (see firmware/docs/formats.md for the project-wide table):
 *   fx_t    Q16.16 in int32_t: range [-32768, 32768 - 2^-16], step 2^-16.
 *   fx30_t  Q2.30  in int32_t: range [-2, 2 - 2^-30], step 2^-30; used for
 *           values known to lie in [0, 1] (normalised basis functions,
 *           exp(-x), ratios).
 *
 * Promises:
 *   - Every operation that can leave its format saturates to the nearest
 *     representable value instead of wrapping, and increments *sat (when sat
 *     is non-NULL).  Nothing here wraps.
 *   - Products and quotients use 64-bit intermediates and round to nearest
 *     (ties away from zero).
 *   - No floating point, no heap, no recursion, no global state: the
 *     saturation counter is owned by the caller.
 *
 * Error bounds against the exact value, in LSB of the result (measured
 * over the whole input domain against float64 by tests/firmware/fx_sweep.c;
 * the bound in brackets is what tests/firmware/test_fixed.py asserts):
 *   fx_add, fx_sub, fx_sat32  exact         [0]
 *   fx_mul, fx30_mul          0.5 LSB       [0.5 LSB]  (correctly rounded)
 *   fx_div, fx_div64          0.5 LSB       [0.5 LSB]  (correctly rounded)
 *   fx_mul64_shift            0.5 LSB       [0.5 LSB]  (correctly rounded)
 *   fx_rshift_round           0.5 LSB       [0.5 LSB]  (correctly rounded)
 *   fx_sqrt                   < 0.5 LSB     [0.5 LSB]  (correctly rounded)
 *   fx_isqrt64                exact floor   [0]
 *   fx_exp_neg, fx_exp_neg_q32
 *                             0.625 LSB of Q2.30 measured, < 0.65 by
 *                             analysis (fixed_exp.c header)  [0.65 LSB]
 * The exp bound is for the input as given: a real x rounded to Q16.16
 * carries up to 2^-17 of its own error, which exp turns into 2^-17 of
 * relative error; fx_exp_neg_q32 takes the argument with 32 fractional bits
 * when that matters.
 */
#ifndef COVCTL_FIXED_H
#define COVCTL_FIXED_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef int32_t fx_t;
typedef int32_t fx30_t;

#define FX_FRAC_BITS 16
#define FX_ONE ((fx_t)65536)
#define FX_MAX ((fx_t)INT32_MAX)
#define FX_MIN ((fx_t)INT32_MIN)
#define FX30_ONE ((fx30_t)(1L << 30))

/* Integer literal helpers for compile-time constants (no float involved):
 * FX_FROM_INT(3) == 3.0, FX_RATIO(1, 4) == 0.25. */
#define FX_FROM_INT(n) ((fx_t)((int32_t)(n) * FX_ONE))
#define FX_RATIO(num, den) ((fx_t)(((int64_t)(num) * FX_ONE) / (den)))

/* Clamp a 64-bit value into int32_t, counting a saturation when clamped.
 * Inline (the definition is at the end of this file). */
inline int32_t fx_sat32(int64_t v, uint32_t *sat);

/* a + b, a - b in Q16.16 (also valid for any int32 format). */
fx_t fx_add(fx_t a, fx_t b, uint32_t *sat);
fx_t fx_sub(fx_t a, fx_t b, uint32_t *sat);

/* a * b in Q16.16, rounded to nearest. */
fx_t fx_mul(fx_t a, fx_t b, uint32_t *sat);

/* a * b where a, b, result are Q2.30, rounded to nearest. */
fx30_t fx30_mul(fx30_t a, fx30_t b, uint32_t *sat);

/* a / b in Q16.16, rounded to nearest.  Division by zero is defined:
 * 0 / 0 == 0; a / 0 == FX_MAX for a > 0 and FX_MIN for a < 0; each
 * division by zero counts one saturation. */
fx_t fx_div(fx_t a, fx_t b, uint32_t *sat);

/* Round-to-nearest 64-bit signed division num / den (ties away from zero).
 * den == 0 gives 0 for num == 0, else INT64_MAX or INT64_MIN, and counts a
 * saturation.  Used for ratios of wide accumulators. */
int64_t fx_div64(int64_t num, int64_t den, uint32_t *sat);

/* (a * b) >> shift with the product formed exactly in 128 bits and rounded
 * to nearest; results outside int64 saturate and count (shift 0..126). */
int64_t fx_mul64_shift(int64_t a, int64_t b, unsigned shift, uint32_t *sat);

/* Arithmetic shift right by s with round-to-nearest (s in 0..62).
 * Inline (the definition is at the end of this file). */
inline int64_t fx_rshift_round(int64_t v, unsigned s);

/* sqrt(x) in Q16.16, rounded to nearest.  x < 0 gives 0 and counts a
 * saturation. */
fx_t fx_sqrt(fx_t x, uint32_t *sat);

/* floor(sqrt(v)) for an unsigned 64-bit integer (exact). */
uint32_t fx_isqrt64(uint64_t v);

/* exp(-x) for x >= 0 given in Q16.16; result in Q2.30, in [0, 1].
 * x < 0 is outside the domain: it is treated as 0 (result 1.0) and counts a
 * saturation.  Results below half an LSB of Q2.30 (x > ~21.5) are 0. */
fx30_t fx_exp_neg(fx_t x, uint32_t *sat);

/* exp(-x) for x >= 0 given with 32 fractional bits (int64, Q31.32), result
 * in Q2.30.  The wide input keeps the argument's own error below the
 * output's resolution; fx_exp_neg is this with the input shifted. */
fx30_t fx_exp_neg_q32(int64_t x, uint32_t *sat);

/* ---------------------------------------------------------------- inline
 * C99 inline definitions of the two smallest operations, which the hot
 * loops call most: every file that includes this header may inline them,
 * and fixed_basic.c holds their external definitions (extern inline), so
 * the symbols exist for callers that do not inline them (and for foreign
 * bindings). */

inline int32_t fx_sat32(int64_t v, uint32_t *sat)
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

inline int64_t fx_rshift_round(int64_t v, unsigned s)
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

#ifdef __cplusplus
}
#endif

#endif /* COVCTL_FIXED_H */
