/*
 * covctl/fixed_trig.h - fixed-point trigonometry: sin/cos, tan, atan2 and
 * angle conversions, for the camera core (tan of the half-angles, cos/sin
 * of yaw and of the boundary sample angles) and the PID (attitude from a
 * desired acceleration).
 *
 * Formats:
 *   fx_angle_t  a binary angle in uint32_t: 2^32 is one full turn, so one
 *               LSB is 2 pi / 2^32 = 1.46e-9 rad.  Arithmetic on it is
 *               modulo one turn by construction (unsigned wrap-around is
 *               the intended periodicity here, not an overflow: the
 *               saturate-never-wrap rule of fixed.h applies to magnitudes,
 *               and an angle has none).
 *   sin, cos    Q2.30 (fx30_t), exactly 1.0 = FX30_ONE at 0 and at quarter
 *               turns.
 *   tan         Q31.32 in int64_t (fx_tan_q32) or Q16.16 (fx_tan).
 *   radians     Q16.16 (fx_t).
 *
 * Methods (details in fixed_trig.c):
 *   sin/cos     octant reduction of the binary angle (exact), then the
 *               Taylor polynomials of sin and cos on [0, pi/4] to degree
 *               11 and 12, evaluated by Horner in unsigned Q32 with
 *               normalised reciprocal constants (no division).
 *   tan         sin/cos below pi/4; above, tan(x) = cot(r), r = pi/2 - x
 *               formed in Q62 and normalised, so the relative error stays
 *               at ~2^-31 up to the last Q16.16 input below pi/2.
 *   atan2       reduction to t = min/max in [0, 1] (Q32), then to
 *               u = (t - c_j) / (1 + t c_j) with c_j = tan((2j+1) pi/64),
 *               |u| <= tan(pi/64), and the odd Taylor polynomial to u^7.
 *
 * Error bounds against the exact value of the function at the given
 * (already quantised) input, measured by tests/firmware/trig_sweep.c against
 * long double libm; tests/firmware/test_fixed_trig.py asserts the numbers in
 * brackets:
 *   fx_sincos, fx_sin, fx_cos   0.764 LSB of Q2.30       [0.8 LSB]
 *   fx_angle_from_rad           0.51 LSB of the turn      [0.75 LSB]
 *   fx_angle_to_rad             0.50001 LSB of Q16.16     [0.501 LSB]
 *   fx_tan_q32                  2.63 LSB of Q31.32 times  [3 LSB]
 *                               max(1, |tan x|)
 *   fx_tan                      0.62 LSB of Q16.16        [0.65 LSB]
 *   fx_atan2                    0.73 LSB of the turn      [0.75 LSB]
 * Domains covered: sin/cos, the first octant exhaustively (all 2^29 + 1
 * angles, once, 0.764 LSB; the test re-measures 8.5e6 of them plus random
 * and edge angles in every octant), and the reduction to the first octant
 * is exact: the sweep checks bit for bit that symmetric angles give
 * symmetric results, so the octant bound holds for all 2^32 angles.
 * tan and tan_q32: every Q16.16 input in (-pi/2, pi/2).  Angle conversions:
 * odd strides over all of int32 / uint32 plus random and edge inputs (the
 * bounds follow from one rounding plus a constant's error: 0.25 LSB for
 * the turn per radian, 1e-5 LSB for 2 pi).  atan2: random pairs over the
 * whole int64 plane, dense circles of radius 1 to 2^62, axes, extremes.
 *
 * No floating point, no heap, no recursion, no global state.
 */
#ifndef COVCTL_FIXED_TRIG_H
#define COVCTL_FIXED_TRIG_H

#include <stdint.h>

#include "covctl/fixed.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef uint32_t fx_angle_t;

#define FX_ANGLE_QUARTER ((fx_angle_t)0x40000000U) /* pi/2 */
#define FX_ANGLE_HALF ((fx_angle_t)0x80000000U)    /* pi */

/* pi and 2 pi in Q16.16, rounded to nearest (205887 / 65536 = pi - 1.7e-6). */
#define FX_PI ((fx_t)205887)
#define FX_TWO_PI ((fx_t)411775)
/* Largest Q16.16 input below pi/2 (pi/2 = 102943.7 LSB). */
#define FX_HALF_PI_FLOOR ((fx_t)102943)

/* The binary angle of x radians (Q16.16), modulo one turn, rounded to
 * nearest.  Every int32 input is valid. */
fx_angle_t fx_angle_from_rad(fx_t x);

/* The angle in radians in [-pi, pi) (Q16.16, [-205887, 205887]), rounded
 * to nearest: angles at or above half a turn map to negative values. */
fx_t fx_angle_to_rad(fx_angle_t a);

/* sin(a) and cos(a) in Q2.30.  Either pointer may be NULL. */
void fx_sincos(fx_angle_t a, fx30_t *s, fx30_t *c);
fx30_t fx_sin(fx_angle_t a);
fx30_t fx_cos(fx_angle_t a);

/* tan(x) for x in Q16.16 radians, |x| <= FX_HALF_PI_FLOOR, in Q31.32.
 * Outside the domain the result is +-INT64_MAX (the sign of x) and one
 * saturation is counted. */
int64_t fx_tan_q32(fx_t x, uint32_t *sat);

/* tan(x) in Q16.16: fx_tan_q32 rounded; |tan x| >= 32768 (x within 3e-5
 * rad of +-pi/2) saturates to FX_MAX / FX_MIN and counts, as does an input
 * outside the domain. */
fx_t fx_tan(fx_t x, uint32_t *sat);

/* atan2(y, x) as a binary angle (the angle of the vector (x, y), in
 * (-pi, pi] read as a turn fraction modulo 2^32).  x and y are any two
 * int64 values in the same units; atan2(0, 0) is defined as 0. */
fx_angle_t fx_atan2(int64_t y, int64_t x);

#ifdef __cplusplus
}
#endif

#endif /* COVCTL_FIXED_TRIG_H */
