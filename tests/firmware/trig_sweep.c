/*
 * trig_sweep.c - error sweep of every function in covctl/fixed_trig.h.
 *
 * Host test program, not firmware: it uses long double and libm.  It links
 * the host build (build/host/libcovctl.a) and prints one JSON line per
 * function on stdout:
 *
 *   {"fn": ..., "max_err": ..., "unit": ..., "where": ..., "n": ...,
 *    "violations": ..., "violation_where": ...}
 *
 *   max_err     largest error over the inputs checked, in `unit`:
 *               "lsb_q30" (sin, cos), "lsb_turn" (binary angles, measured
 *               round the circle), "lsb_q16" (radians, tan), "rel_lsb_q32"
 *               (tan_q32: |err| / max(1, |tan x|) in units of 2^-32).
 *   violations  inputs that broke a documented promise other than the
 *               error bound: an exact symmetry of sin/cos, the
 *               out-of-domain result and saturation count of tan, the
 *               range of angle_to_rad, atan2(0, 0) == 0.
 *
 * References: sinl, cosl, tanl, atan2l in long double (64-bit mantissa,
 * glibc accurate to about one ulp), on inputs that are exact in long double.
 *
 * Inputs (deterministic for a given seed):
 *   sincos        the first octant [0, 2^29] at an odd stride (8.5e6
 *                 angles), 2^22 random angles over the whole turn, and the
 *                 angles next to every octant boundary; for the random
 *                 angles the symmetries sin(-a) = -sin(a), cos(-a) = cos(a),
 *                 sin(a + pi/2) = cos(a), cos(a + pi/2) = -sin(a) and
 *                 sin(pi/2 - a) = cos(a) are checked bit for bit (they
 *                 make the octant the whole domain).
 *   angle_from_rad  an odd stride over all of int32 (2^23 inputs), random
 *                 inputs, and the ends of the range.
 *   angle_to_rad  an odd stride over all 2^32 angles, random angles, edges.
 *   tan_q32, tan  every Q16.16 input with |x| <= FX_HALF_PI_FLOOR, plus the
 *                 out-of-domain inputs next to it and at the int32 ends.
 *   atan2         2^22 random pairs with log-uniform magnitudes up to 2^63
 *                 and random signs, a dense sweep of circles of radius 1,
 *                 2^16, 2^31, 2^45 and 2^62, the axes, the diagonals and
 *                 the int64 extremes.
 *
 * Usage: trig_sweep [seed]
 */
#include <inttypes.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "covctl/fixed_trig.h"

typedef struct {
    const char *fn;
    const char *unit;
    long double max_err;
    char where[160];
    uint64_t n;
    uint64_t violations;
    char violation_where[160];
} result_t;

static const long double PI_L = 3.141592653589793238462643383279502884L;
static uint64_t rng_state;

static uint64_t rnd64(void)
{
    /* splitmix64 */
    uint64_t z = (rng_state += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

/* `where` records the input(s) as "(a, b)"; single-input functions pass b = 0. */
static void note(result_t *r, long double err, int64_t a, int64_t b)
{
    r->n++;
    if (err > r->max_err) {
        r->max_err = err;
        snprintf(r->where, sizeof r->where, "(%" PRId64 ", %" PRId64 ")", a, b);
    }
}

static void violate(result_t *r, const char *what, int64_t a, int64_t b)
{
    if (r->violations == 0U) {
        snprintf(r->violation_where, sizeof r->violation_where, "%s at (%" PRId64 ", %" PRId64 ")",
                 what, a, b);
    }
    r->violations++;
}

static void emit(const result_t *r)
{
    printf("{\"fn\": \"%s\", \"max_err\": %.6Lf, \"unit\": \"%s\", \"where\": \"%s\", "
           "\"n\": %" PRIu64 ", \"violations\": %" PRIu64 ", \"violation_where\": \"%s\"}\n",
           r->fn, r->max_err, r->unit, r->where, r->n, r->violations, r->violation_where);
}

/* circular distance of an angle result from an exact turn value t (in
 * [0, 2^32) or any real), in LSB of the turn */
static long double turn_err(fx_angle_t got, long double exact)
{
    long double d = fmodl((long double)got - exact, 4294967296.0L);
    if (d < 0) {
        d += 4294967296.0L;
    }
    if (d > 2147483648.0L) {
        d = 4294967296.0L - d;
    }
    return d;
}

/* ---------------------------------------------------------------- sincos */

static void check_sincos(result_t *r, fx_angle_t a)
{
    fx30_t s;
    fx30_t c;
    long double ang = (long double)a * (2.0L * PI_L / 4294967296.0L);
    long double es;
    long double ec;
    fx_sincos(a, &s, &c);
    es = fabsl((long double)s - sinl(ang) * 1073741824.0L);
    ec = fabsl((long double)c - cosl(ang) * 1073741824.0L);
    note(r, es > ec ? es : ec, (int64_t)a, 0);
    if (fx_sin(a) != s || fx_cos(a) != c) {
        violate(r, "fx_sin/fx_cos differ from fx_sincos", (int64_t)a, 0);
    }
}

static void check_symmetry(result_t *r, fx_angle_t a)
{
    fx30_t s;
    fx30_t c;
    fx30_t s2;
    fx30_t c2;
    fx_sincos(a, &s, &c);
    fx_sincos((fx_angle_t)(0U - a), &s2, &c2);
    if (s2 != -s || c2 != c) {
        violate(r, "sin/cos(-a) not symmetric", (int64_t)a, 0);
    }
    fx_sincos((fx_angle_t)(a + FX_ANGLE_QUARTER), &s2, &c2);
    if (s2 != c || c2 != -s) {
        violate(r, "sin/cos(a + pi/2) not a rotation", (int64_t)a, 0);
    }
    fx_sincos((fx_angle_t)(FX_ANGLE_QUARTER - a), &s2, &c2);
    if (s2 != c || c2 != s) {
        violate(r, "sin(pi/2 - a) != cos(a)", (int64_t)a, 0);
    }
}

static void sweep_sincos(void)
{
    result_t r = {"fx_sincos", "lsb_q30", 0, "", 0, 0, ""};
    uint64_t a;
    unsigned k;
    for (a = 0; a <= ((uint64_t)1 << 29); a += 63U) {
        check_sincos(&r, (fx_angle_t)a);
    }
    for (k = 0; k < 8U; k++) {
        int d;
        for (d = -64; d <= 64; d++) {
            fx_angle_t b = (fx_angle_t)((uint32_t)k * 0x20000000U + (uint32_t)d);
            check_sincos(&r, b);
            check_symmetry(&r, b);
        }
    }
    for (k = 0; k < (1U << 22); k++) {
        fx_angle_t b = (fx_angle_t)(rnd64() >> 32);
        check_sincos(&r, b);
        check_symmetry(&r, b);
    }
    {
        fx30_t s;
        fx30_t c;
        fx_sincos(0U, &s, &c);
        if (s != 0 || c != FX30_ONE) {
            violate(&r, "sincos(0) != (0, 1): got (s, c)", s, c);
        }
        fx_sincos(FX_ANGLE_QUARTER, &s, &c);
        if (s != FX30_ONE || c != 0) {
            violate(&r, "sincos(pi/2) != (1, 0): got (s, c)", s, c);
        }
    }
    emit(&r);
}

/* ---------------------------------------------------------------- angles */

static void check_from_rad(result_t *r, fx_t x)
{
    long double exact = (long double)x * 65536.0L / (2.0L * PI_L);
    note(r, turn_err(fx_angle_from_rad(x), exact), (int64_t)x, 0);
}

static void sweep_from_rad(void)
{
    result_t r = {"fx_angle_from_rad", "lsb_turn", 0, "", 0, 0, ""};
    int64_t x;
    unsigned k;
    for (x = INT32_MIN; x <= INT32_MAX; x += 511) {
        check_from_rad(&r, (fx_t)x);
    }
    for (k = 0; k < (1U << 20); k++) {
        check_from_rad(&r, (fx_t)(int32_t)(uint32_t)(rnd64() >> 32));
    }
    for (x = -4096; x <= 4096; x++) {
        check_from_rad(&r, (fx_t)x);
        check_from_rad(&r, (fx_t)(INT32_MAX - 4096 + (x + 4096) / 2));
        check_from_rad(&r, (fx_t)(INT32_MIN + 4096 + (x - 4096) / 2));
    }
    emit(&r);
}

static void check_to_rad(result_t *r, fx_angle_t a)
{
    long double s = (a >= FX_ANGLE_HALF) ? (long double)a - 4294967296.0L : (long double)a;
    long double exact = s * (2.0L * PI_L / 4294967296.0L) * 65536.0L;
    fx_t got = fx_angle_to_rad(a);
    note(r, fabsl((long double)got - exact), (int64_t)a, 0);
    if (got < -FX_PI || got > FX_PI) {
        violate(r, "angle_to_rad out of [-pi, pi]", (int64_t)a, 0);
    }
}

static void sweep_to_rad(void)
{
    result_t r = {"fx_angle_to_rad", "lsb_q16", 0, "", 0, 0, ""};
    uint64_t a;
    unsigned k;
    for (a = 0; a < ((uint64_t)1 << 32); a += 511U) {
        check_to_rad(&r, (fx_angle_t)a);
    }
    for (k = 0; k < (1U << 20); k++) {
        check_to_rad(&r, (fx_angle_t)(rnd64() >> 32));
    }
    for (k = 0; k < 4096U; k++) {
        check_to_rad(&r, (fx_angle_t)k);
        check_to_rad(&r, (fx_angle_t)(0U - k));
        check_to_rad(&r, (fx_angle_t)(FX_ANGLE_HALF + k));
        check_to_rad(&r, (fx_angle_t)(FX_ANGLE_HALF - k));
    }
    emit(&r);
}

/* ---------------------------------------------------------------- tan */

static void sweep_tan(void)
{
    result_t rq = {"fx_tan_q32", "rel_lsb_q32", 0, "", 0, 0, ""};
    result_t r16 = {"fx_tan", "lsb_q16", 0, "", 0, 0, ""};
    int64_t x;
    static const int64_t outside[] = {FX_HALF_PI_FLOOR + 1, FX_HALF_PI_FLOOR + 2, 1000000,
                                      INT32_MAX, -FX_HALF_PI_FLOOR - 1, -1000000, INT32_MIN};
    unsigned k;

    for (x = -FX_HALF_PI_FLOOR; x <= FX_HALF_PI_FLOOR; x++) {
        long double t = tanl((long double)x / 65536.0L);
        long double mag = fabsl(t) > 1.0L ? fabsl(t) : 1.0L;
        uint32_t sat = 7U;
        int64_t q = fx_tan_q32((fx_t)x, &sat);
        long double exact16 = t * 65536.0L;
        fx_t t16;
        note(&rq, fabsl((long double)q - t * 4294967296.0L) / mag, x, 0);
        if (sat != 7U) {
            violate(&rq, "tan_q32 counted a saturation inside the domain", x, 0);
        }
        sat = 7U;
        t16 = fx_tan((fx_t)x, &sat);
        if (roundl(exact16) > (long double)INT32_MAX || roundl(exact16) < (long double)INT32_MIN) {
            fx_t want = exact16 > 0 ? FX_MAX : FX_MIN;
            if (t16 != want || sat != 8U) {
                violate(&r16, "tan did not saturate (once)", x, 0);
            }
        } else {
            note(&r16, fabsl((long double)t16 - exact16), x, 0);
            if (sat != 7U) {
                violate(&r16, "tan counted a saturation", x, 0);
            }
        }
    }
    for (k = 0; k < sizeof outside / sizeof outside[0]; k++) {
        uint32_t sat = 3U;
        int64_t q = fx_tan_q32((fx_t)outside[k], &sat);
        int64_t want = outside[k] > 0 ? INT64_MAX : -INT64_MAX;
        if (q != want || sat != 4U) {
            violate(&rq, "tan_q32 out of domain not saturated", outside[k], 0);
        }
        sat = 3U;
        if (fx_tan((fx_t)outside[k], &sat) != (outside[k] > 0 ? FX_MAX : FX_MIN) || sat != 4U) {
            violate(&r16, "tan out of domain not saturated", outside[k], 0);
        }
    }
    emit(&rq);
    emit(&r16);
}

/* ---------------------------------------------------------------- atan2 */

static void check_atan2(result_t *r, int64_t y, int64_t x)
{
    long double exact;
    if (x == 0 && y == 0) {
        if (fx_atan2(0, 0) != 0U) {
            violate(r, "atan2(0, 0) != 0", 0, 0);
        }
        return;
    }
    exact = atan2l((long double)y, (long double)x) * (4294967296.0L / (2.0L * PI_L));
    if (exact < 0) {
        exact += 4294967296.0L;
    }
    note(r, turn_err(fx_atan2(y, x), exact), y, x);
}

static int64_t rnd_log(void)
{
    unsigned bits = (unsigned)(rnd64() % 64U); /* magnitude below 2^bits */
    uint64_t m = (bits == 0U) ? 0U : (rnd64() >> (64U - bits));
    int64_t v = (int64_t)(m >> 1);
    return (rnd64() & 1U) ? -v : v;
}

static void sweep_atan2(void)
{
    result_t r = {"fx_atan2", "lsb_turn", 0, "", 0, 0, ""};
    static const long double radii[] = {1.0L, 65536.0L, 2147483648.0L, 35184372088832.0L,
                                        4611686018427387904.0L};
    static const int64_t edge[] = {0, 1, -1, 2, 65536, -65536, INT32_MAX, INT32_MIN,
                                   INT64_MAX, INT64_MIN, INT64_MAX - 1, INT64_MIN + 1};
    unsigned k;
    unsigned i;
    unsigned j;
    for (k = 0; k < (1U << 22); k++) {
        check_atan2(&r, rnd_log(), rnd_log());
    }
    for (i = 0; i < sizeof radii / sizeof radii[0]; i++) {
        for (k = 0; k < (1U << 18); k++) {
            long double ang = (long double)k * (2.0L * PI_L / 262144.0L) + 1e-7L;
            long double xr = roundl(radii[i] * cosl(ang));
            long double yr = roundl(radii[i] * sinl(ang));
            check_atan2(&r, (int64_t)yr, (int64_t)xr);
        }
    }
    for (i = 0; i < sizeof edge / sizeof edge[0]; i++) {
        for (j = 0; j < sizeof edge / sizeof edge[0]; j++) {
            check_atan2(&r, edge[i], edge[j]);
        }
    }
    emit(&r);
}

int main(int argc, char **argv)
{
    rng_state = (argc > 1) ? strtoull(argv[1], NULL, 0) : 1U;
    sweep_sincos();
    sweep_from_rad();
    sweep_to_rad();
    sweep_tan();
    sweep_atan2();
    return 0;
}
