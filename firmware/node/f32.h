/*
 * f32.h - IEEE 754 binary32 values as bit patterns, converted to and from
 * fixed point with integer arithmetic only.
 *
 * MAVLink's standard messages carry 32-bit floats; the firmware has no
 * floating point, so a float field is read into a uint32_t (memcpy of the
 * decoded struct member) and converted here, and written back the same way.
 * Conversions round to nearest, ties to even (what numpy.round and
 * struct.pack('<f', ...) do on the Python side, so both sides agree to the
 * bit).
 */
#ifndef COVCTL_NODE_F32_H
#define COVCTL_NODE_F32_H

#include <stdint.h>

/* Non-zero when the bits are a NaN or an infinity. */
int f32_is_special(uint32_t bits);

/* v = round(value * 2^frac) as an int64 (frac 0..40).  Returns 0 when the
 * value is finite and lo <= v <= hi (then *out = v), -1 otherwise (NaN,
 * infinity, or out of [lo, hi]; *out unchanged). */
int f32_to_fixed(uint32_t bits, unsigned frac, int64_t lo, int64_t hi, int64_t *out);

/* An integral value in [lo, hi]: 0 and *out set, or -1 (NaN, infinity, a
 * fraction, or out of range; *out unchanged).  PARAM_SET carries integers
 * as REAL32. */
int f32_to_int(uint32_t bits, int32_t lo, int32_t hi, int32_t *out);

/* The binary32 nearest to v / 2^frac (frac 0..62). */
uint32_t f32_from_fixed(int64_t v, unsigned frac);

#endif /* COVCTL_NODE_F32_H */
