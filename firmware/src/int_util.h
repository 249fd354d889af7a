/*
 * int_util.h - private integer helpers of the core (firmware/src only; not
 * part of the public API): bit length, floor and ceiling division, absolute
 * value (and magnitude as unsigned), and the 64 x 64 -> 128-bit unsigned
 * product.
 *
 * Static inline, so that every core file (and every node program that
 * compiles a subset of them) gets them without another source file.
 */
#ifndef COVCTL_INT_UTIL_H
#define COVCTL_INT_UTIL_H

#include <stdint.h>

/* 1 when v fits in int32_t. */
static inline int int_fits32(int64_t v)
{
    return v >= INT32_MIN && v <= INT32_MAX;
}

/* Number of significant bits of v (0 for 0). */
static inline int int_bit_length(uint64_t v)
{
#if defined(__GNUC__)
    return (v == 0U) ? 0 : 64 - __builtin_clzll(v);
#else
    int b = 0;
    unsigned s;
    for (s = 32U; s > 0U; s >>= 1) {
        if ((v >> s) != 0U) {
            v >>= s;
            b += (int)s;
        }
    }
    return b + (int)v;
#endif
}

/* floor(a / b), b != 0, the quotient representable.  Operands that fit in
 * 32 bits take a 32-bit division (a hardware divide on Cortex-M3, not a
 * libgcc call); b == -1 is excluded there for INT32_MIN / -1. */
static inline int64_t int_floor_div(int64_t a, int64_t b)
{
    int64_t q;
    if (int_fits32(a) && int_fits32(b) && b != -1) {
        int32_t q32 = (int32_t)a / (int32_t)b;
        if (((int32_t)a % (int32_t)b != 0) && ((a < 0) != (b < 0))) {
            q32--;
        }
        return q32;
    }
    q = a / b;
    if ((a % b != 0) && ((a < 0) != (b < 0))) {
        q--;
    }
    return q;
}

/* ceil(a / b), b != 0, the quotient representable (32-bit division as in
 * int_floor_div). */
static inline int64_t int_ceil_div(int64_t a, int64_t b)
{
    int64_t q;
    if (int_fits32(a) && int_fits32(b) && b != -1) {
        int32_t q32 = (int32_t)a / (int32_t)b;
        if (((int32_t)a % (int32_t)b != 0) && ((a < 0) == (b < 0))) {
            q32++;
        }
        return q32;
    }
    q = a / b;
    if ((a % b != 0) && ((a < 0) == (b < 0))) {
        q++;
    }
    return q;
}

/* |v| as unsigned, valid for INT64_MIN too. */
static inline uint64_t int_mag64(int64_t v)
{
    return (v < 0) ? (uint64_t)(-(v + 1)) + 1U : (uint64_t)v;
}

/* |v| for v > INT64_MIN. */
static inline int64_t int_abs64(int64_t v)
{
    return (v < 0) ? -v : v;
}

/* An unsigned 128-bit value (no __int128: the Cortex-M3 and ARM7TDMI
 * compilers do not have it). */
typedef struct {
    uint64_t hi;
    uint64_t lo;
} int_u128_t;

/* r = a b in 128 bits, from four 32 x 32-bit multiplies (a, b uint64_t
 * lvalues or values, r an int_u128_t). */
#define INT_MUL_U64_BODY(a, b, r)                                                           \
    do {                                                                                    \
        uint64_t a0_ = (a) & 0xFFFFFFFFU;                                                   \
        uint64_t a1_ = (a) >> 32;                                                           \
        uint64_t b0_ = (b) & 0xFFFFFFFFU;                                                   \
        uint64_t b1_ = (b) >> 32;                                                           \
        uint64_t p00_ = a0_ * b0_;                                                          \
        uint64_t p01_ = a0_ * b1_;                                                          \
        uint64_t p10_ = a1_ * b0_;                                                          \
        uint64_t p11_ = a1_ * b1_;                                                          \
        uint64_t mid_ = (p00_ >> 32) + (p01_ & 0xFFFFFFFFU) + (p10_ & 0xFFFFFFFFU);         \
        (r).lo = (mid_ << 32) | (p00_ & 0xFFFFFFFFU);                                       \
        (r).hi = p11_ + (p01_ >> 32) + (p10_ >> 32) + (mid_ >> 32);                         \
    } while (0)

/* ARMv4T Thumb (the ARM7TDMI build) has no 32 x 32 -> 64-bit multiply in
 * Thumb state: each of the four becomes a libgcc call (__aeabi_lmul, ~50
 * instructions).  That build takes the product from a function in ARM
 * state instead (fixed_wide.c: the same body, four UMULL), the same exact
 * product. */
#if defined(__GNUC__) && defined(__thumb__) && !defined(__thumb2__) && defined(__ARM_ARCH_4T__)
#define INT_MUL_U64_ARM 1
int_u128_t int_mul_u64_arm(uint64_t a, uint64_t b);
#endif

/* a b in 128 bits. */
static inline int_u128_t int_mul_u64(uint64_t a, uint64_t b)
{
#ifdef INT_MUL_U64_ARM
    return int_mul_u64_arm(a, b);
#else
    int_u128_t r;
    INT_MUL_U64_BODY(a, b, r);
    return r;
#endif
}

#endif /* COVCTL_INT_UTIL_H */
