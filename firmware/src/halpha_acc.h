/*
 * halpha_acc.h - a signed 128-bit accumulator (two's complement in two
 * uint64: the Cortex-M3 and ARM7TDMI compilers have no __int128) for the
 * H_alpha sums, whose terms v 2^s span more binades than int64 holds.
 * Private to firmware/src; static inline.
 */
#ifndef COVCTL_HALPHA_ACC_H
#define COVCTL_HALPHA_ACC_H

#include <stdint.h>

#include "covctl/fixed.h"
#include "int_util.h"

typedef int_u128_t ha_acc_t; /* two's complement */

static inline void ha_acc_zero(ha_acc_t *a)
{
    a->hi = 0U;
    a->lo = 0U;
}

/* a += v 2^s for s <= 126 - bitlen(|v|) (larger s are taken as that: the
 * callers' bounds keep every term below 2^127): right shifts round to
 * nearest (a term below half an LSB adds nothing). */
static inline void ha_acc_add(ha_acc_t *a, int64_t v, int s)
{
    uint64_t mag;
    uint64_t hi;
    uint64_t lo;
    uint64_t old;
    if (v == 0) {
        return;
    }
    if (s < 0) {
        if (s < -62) {
            return;
        }
        v = fx_rshift_round(v, (unsigned)(-s));
        s = 0;
        if (v == 0) {
            return;
        }
    }
    mag = (v < 0) ? (uint64_t)0 - (uint64_t)v : (uint64_t)v;
    if (s > 126 - int_bit_length(mag)) {
        s = 126 - int_bit_length(mag);
    }
    if (s == 0) {
        hi = 0U;
        lo = mag;
    } else if (s < 64) {
        hi = mag >> (64U - (unsigned)s);
        lo = mag << (unsigned)s;
    } else {
        hi = mag << (unsigned)(s - 64);
        lo = 0U;
    }
    old = a->lo;
    if (v > 0) {
        a->lo = old + lo;
        a->hi += hi + (uint64_t)(a->lo < old);
    } else {
        a->lo = old - lo;
        a->hi -= hi + (uint64_t)(old < lo);
    }
}

/* round(a t / 2^s) saturated to int64, for t > 0 (t < 2^63) and any s
 * (negative: a left shift, saturating). */
static inline int64_t ha_acc_scale(const ha_acc_t *a, int64_t t, int s, uint32_t *sat)
{
    int neg = (a->hi >> 63) != 0U;
    uint64_t hi = a->hi;
    uint64_t lo = a->lo;
    int len;
    int drop;
    int64_t m;
    int64_t r;
    if (neg) { /* magnitude */
        lo = (uint64_t)0 - lo;
        hi = ~hi + (uint64_t)(lo == 0U);
    }
    len = (hi != 0U) ? 64 + int_bit_length(hi) : int_bit_length(lo);
    if (len == 0) {
        return 0;
    }
    /* keep the top 62 bits of the magnitude, rounded */
    drop = (len > 62) ? len - 62 : 0;
    if (drop == 0) {
        m = (int64_t)lo;
    } else {
        uint64_t half;
        uint64_t q;
        if (drop < 64) {
            q = (lo >> drop) | (hi << (64 - drop));
            half = (lo >> (drop - 1)) & 1U;
        } else {
            q = hi >> (drop - 64);
            half = (drop == 64) ? (lo >> 63) : ((hi >> (drop - 65)) & 1U);
        }
        m = (int64_t)(q + half);
    }
    s -= drop;
    if (s > 126) {
        return 0;
    }
    if (s >= 0) {
        r = fx_mul64_shift(m, t, (unsigned)s, sat);
    } else {
        r = fx_mul64_shift(m, t, 0U, sat);
        if (r != INT64_MAX) {
            int b = int_bit_length((uint64_t)r);
            if (b - s > 63) {
                if (sat != 0) {
                    (*sat)++;
                }
                r = INT64_MAX;
            } else {
                r <<= -s;
            }
        }
    }
    return neg ? -r : r;
}

#endif /* COVCTL_HALPHA_ACC_H */
