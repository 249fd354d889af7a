/* f32.c - binary32 <-> fixed point without floating point (see f32.h). */
#include "f32.h"

int f32_is_special(uint32_t bits)
{
    return ((bits >> 23) & 0xFFU) == 0xFFU;
}

int f32_to_fixed(uint32_t bits, unsigned frac, int64_t lo, int64_t hi, int64_t *out)
{
    uint32_t exp_field = (bits >> 23) & 0xFFU;
    uint64_t mant = bits & 0x7FFFFFU;
    int neg = (bits >> 31) != 0U;
    int shift; /* value * 2^frac = mant * 2^shift */
    uint64_t mag;
    int64_t v;
    if (exp_field == 0xFFU || frac > 40U) {
        return -1;
    }
    if (exp_field == 0U) {
        shift = -149 + (int)frac; /* subnormal (or zero) */
    } else {
        mant |= 0x800000U;
        shift = (int)exp_field - 150 + (int)frac;
    }
    if (mant == 0U || shift < -40) {
        mag = 0; /* zero, or below half an LSB */
    } else if (shift >= 0) {
        if (shift > 38) {
            return -1; /* >= 2^62: out of any range we accept */
        }
        mag = mant << (unsigned)shift;
    } else {
        unsigned s = (unsigned)(-shift);
        uint64_t q = mant >> s;
        uint64_t rem = mant & ((1ULL << s) - 1U);
        uint64_t half = 1ULL << (s - 1U);
        if (rem > half || (rem == half && (q & 1U) != 0U)) {
            q++;
        }
        mag = q;
    }
    v = neg ? -(int64_t)mag : (int64_t)mag;
    if (v < lo || v > hi) {
        return -1;
    }
    *out = v;
    return 0;
}

uint32_t f32_from_fixed(int64_t v, unsigned frac)
{
    uint32_t sign = 0;
    uint64_t mag;
    int e; /* value = mag * 2^(-frac); normalise mag to 24 bits */
    unsigned msb = 0;
    uint64_t t;
    uint64_t m;
    int32_t exp_field;
    if (v == 0 || frac > 62U) {
        return 0U;
    }
    if (v < 0) {
        sign = 0x80000000U;
        mag = (uint64_t)0 - (uint64_t)v;
    } else {
        mag = (uint64_t)v;
    }
    for (t = mag; t > 1U; t >>= 1) {
        msb++;
    }
    /* value = mag * 2^-frac, mag in [2^msb, 2^(msb+1)) */
    if (msb > 23U) {
        unsigned s = msb - 23U;
        uint64_t rem = mag & ((1ULL << s) - 1U);
        uint64_t half = 1ULL << (s - 1U);
        m = mag >> s;
        if (rem > half || (rem == half && (m & 1U) != 0U)) {
            m++;
            if (m == (1ULL << 24)) {
                m >>= 1;
                msb++;
            }
        }
    } else {
        m = mag << (23U - msb);
    }
    e = (int)msb - (int)frac; /* value = 1.xxx * 2^e */
    exp_field = (int32_t)(e + 127);
    if (exp_field <= 0) {
        return sign; /* below the normal range: flush to zero (never needed here) */
    }
    if (exp_field >= 255) {
        return sign | 0x7F800000U;
    }
    return sign | ((uint32_t)exp_field << 23) | (uint32_t)(m & 0x7FFFFFU);
}

int f32_to_int(uint32_t bits, int32_t lo, int32_t hi, int32_t *out)
{
    int64_t v;
    if (f32_to_fixed(bits, 16U, (int64_t)lo * 65536, (int64_t)hi * 65536, &v) != 0 ||
        (v & 0xFFFF) != 0) {
        return -1;
    }
    *out = (int32_t)(v / 65536);
    return 0;
}
