/*
 * fx_sweep.c - error and saturation sweep of every function in covctl/fixed.h.
 *
 * Host test program, not firmware: it uses double, libm and __int128.  It
 * links the host build (build/host/libcovctl.a) and, for each function,
 * prints one JSON line on stdout:
 *
 *   {"fn": ..., "max_err_lsb": ..., "where": ..., "n": ...,
 *    "saturations_expected_ok": ..., ...}
 *
 *   max_err_lsb   largest |result - exact value| over the non-saturating
 *                 inputs, in LSBs of the result's format (the "lsb" key).
 *   where         the input at which it occurs.
 *   n             number of inputs checked.
 *   saturations_expected_ok
 *                 true when every input whose exact, rounded result leaves
 *                 the format returned the clamped value and counted exactly
 *                 one saturation, every defined out-of-domain input (division
 *                 by zero, sqrt or exp of a negative) gave its documented
 *                 value and counted exactly one, and no other input counted
 *                 any.  The counter starts at a non-zero value on every call,
 *                 so "set to 1" instead of "increment" is caught too.
 *   n_saturating  how many inputs had to saturate (or were out of domain).
 *   sat_violations, sat_violation_where   the failures behind the flag.
 *   rounding_mismatches
 *                 results that differ from the correctly rounded (ties away
 *                 from zero) value, for the functions that promise it.
 *
 * Reference values.  sqrt and exp use float64 libm (sqrt is correctly
 * rounded and its argument x * 2^16 < 2^47 is exact; glibc exp is accurate
 * to < 1 ulp, i.e. < 2^-22 LSB of Q2.30).  For the products, quotients and
 * shifts the exact value is a rational number; the residual
 * result * divisor - numerator is formed exactly in __int128 and divided in
 * float64, so the reported error is exact to float64 precision.  (A plain
 * float64 reference such as (double)a * b / 65536 would itself be rounded
 * by up to 2^-22 LSB once |a * b| > 2^53 and would blur the exact 0.5 LSB
 * ties.)
 *
 * Usage: fx_sweep [seed [scale]]; seed defaults to 1, scale (default 1)
 * multiplies the number of random inputs.  Per-sweep CPU times go to stderr.
 *
 * Inputs (all deterministic for a given seed):
 *   fx_exp_neg     every Q16.16 input in [0, 22]; every larger int32 must
 *                  give 0; every negative int32 must give 1.0 and count (in
 *                  a forked child, to use the second core).
 *   fx_exp_neg_q32 stride sweep of [0, 22) in Q31.32 with an odd stride,
 *                  probes at every range-reduction breakpoint k ln2 + T[j],
 *                  random points, larger and negative inputs.
 *   fx_sqrt        every input in [0, 2^22), a stride over [2^22, 2^31),
 *                  random points, negatives.
 *   fx_mul, fx30_mul, fx_div, fx_div64, fx_mul64_shift, fx_add, fx_sub,
 *   fx_sat32, fx_rshift_round
 *                  millions of random operands, log-uniform in magnitude
 *                  (uniform bit length, then uniform mantissa) with random
 *                  sign, plus every pair of edge values (0, +-1 LSB,
 *                  +-FX_ONE, INT_MIN/MAX, ...), exact-tie probes and probes
 *                  at the saturation threshold.
 *   fx_isqrt64     every input below 2^24, both sides of random squares,
 *                  random 64-bit inputs; result must be exactly floor(sqrt).
 */
#define _POSIX_C_SOURCE 200809L /* fork, pipe */

#include <inttypes.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "covctl/fixed.h"

__extension__ typedef __int128 i128;
__extension__ typedef unsigned __int128 u128;

#define SAT0 1000U /* the counter's value before every call */

/* ------------------------------------------------------------ bookkeeping */

typedef struct {
    const char *fn;
    const char *lsb;
    double max_err;
    char where[160];
    uint64_t n;
    uint64_t n_sat;
    uint64_t viol;
    char viol_where[240];
    uint64_t round_mismatch;
    char round_where[160];
    int has_rounding;
    const char *extra_key; /* optional boolean property, e.g. monotone */
    int extra_ok;
} stats_t;

static void st_init(stats_t *st, const char *fn, const char *lsb, int has_rounding)
{
    memset(st, 0, sizeof *st);
    st->fn = fn;
    st->lsb = lsb;
    st->has_rounding = has_rounding;
    st->max_err = 0.0;
    st->extra_ok = 1;
}

static void st_err(stats_t *st, double err, const char *fmt, ...)
{
    st->n++;
    if (err > st->max_err || st->n == 1U) {
        va_list ap;
        st->max_err = err > st->max_err ? err : st->max_err;
        va_start(ap, fmt);
        vsnprintf(st->where, sizeof st->where, fmt, ap);
        va_end(ap);
    }
}

static void st_viol(stats_t *st, const char *fmt, ...)
{
    if (st->viol++ == 0) {
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(st->viol_where, sizeof st->viol_where, fmt, ap);
        va_end(ap);
    }
}

static void st_round(stats_t *st, const char *fmt, ...)
{
    if (st->round_mismatch++ == 0) {
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(st->round_where, sizeof st->round_where, fmt, ap);
        va_end(ap);
    }
}

static void st_print(const stats_t *st)
{
    printf("{\"fn\": \"%s\", \"max_err_lsb\": %.9g, \"where\": \"%s\", \"n\": %" PRIu64
           ", \"saturations_expected_ok\": %s, \"n_saturating\": %" PRIu64
           ", \"sat_violations\": %" PRIu64 ", \"sat_violation_where\": \"%s\"",
           st->fn, st->max_err, st->where, st->n, st->viol == 0 ? "true" : "false",
           st->n_sat, st->viol, st->viol_where);
    if (st->has_rounding) {
        printf(", \"rounding_mismatches\": %" PRIu64 ", \"rounding_mismatch_where\": \"%s\"",
               st->round_mismatch, st->round_where);
    }
    if (st->extra_key != NULL) {
        printf(", \"%s\": %s", st->extra_key, st->extra_ok ? "true" : "false");
    }
    printf(", \"lsb\": \"%s\"}\n", st->lsb);
    fflush(stdout);
}

/* ------------------------------------------------------------ random */

static uint64_t rng_s[4];

static uint64_t splitmix64(uint64_t *x)
{
    uint64_t z = (*x += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

static void rng_seed(uint64_t seed)
{
    int i;
    for (i = 0; i < 4; i++) {
        rng_s[i] = splitmix64(&seed);
    }
}

static uint64_t rotl(uint64_t x, int k)
{
    return (x << k) | (x >> (64 - k));
}

/* xoshiro256** */
static uint64_t rng(void)
{
    const uint64_t result = rotl(rng_s[1] * 5U, 7) * 9U;
    const uint64_t t = rng_s[1] << 17;
    rng_s[2] ^= rng_s[0];
    rng_s[3] ^= rng_s[1];
    rng_s[1] ^= rng_s[2];
    rng_s[0] ^= rng_s[3];
    rng_s[2] ^= t;
    rng_s[3] = rotl(rng_s[3], 45);
    return result;
}

/* Uniform bit length in 0..bits, uniform mantissa below the leading one. */
static uint64_t rand_mag(unsigned bits)
{
    unsigned len = (unsigned)(rng() % (uint64_t)(bits + 1U));
    uint64_t m;
    if (len == 0U) {
        return 0U;
    }
    m = rng();
    if (len < 64U) {
        m &= ((uint64_t)1 << len) - 1U;
    }
    return m | ((uint64_t)1 << (len - 1U));
}

/* Log-uniform int32 with random sign; bit length 32 stands for INT32_MIN. */
static int32_t rand_i32(void)
{
    uint64_t m = rand_mag(32U);
    int neg = (int)(rng() & 1U);
    if (m > (uint64_t)INT32_MAX) {
        return neg ? INT32_MIN : INT32_MAX;
    }
    return neg ? -(int32_t)m : (int32_t)m;
}

static int64_t rand_i64(void)
{
    uint64_t m = rand_mag(64U);
    int neg = (int)(rng() & 1U);
    if (m > (uint64_t)INT64_MAX) {
        return neg ? INT64_MIN : INT64_MAX;
    }
    return neg ? -(int64_t)m : (int64_t)m;
}

/* ------------------------------------------------------------ exact helpers */

static i128 i128_abs(i128 v)
{
    return v < 0 ? -v : v;
}

/* round(p / 2^s), ties away from zero, exact. */
static i128 round_shift(i128 p, unsigned s)
{
    i128 m;
    i128 q;
    if (s == 0U) {
        return p;
    }
    m = i128_abs(p);
    q = (m + ((i128)1 << (s - 1U))) >> s;
    return p < 0 ? -q : q;
}

/* round(n / d), ties away from zero, exact; d != 0. */
static i128 round_div(i128 n, i128 d)
{
    i128 an = i128_abs(n);
    i128 ad = i128_abs(d);
    i128 q = an / ad;
    i128 r = an % ad;
    if (2 * r >= ad) {
        q++;
    }
    return ((n < 0) != (d < 0)) ? -q : q;
}

static double i128_to_double(i128 v)
{
    return (double)v;
}

static const int32_t edges32[] = {
    0, 1, -1, 2, -2, 3, -3, 0x7fff, -0x7fff, 0x8000, -0x8000, 0x8001, -0x8001,
    0xffff, -0xffff, 0x10000, -0x10000, 0x10001, -0x10001, 0x18000, -0x18000,
    46340, -46340, 46341, -46341, 0x00b504f3, -0x00b504f3, 0x00b504f4, -0x00b504f4,
    0x20000000, -0x20000000, 0x3fffffff, -0x3fffffff, 0x40000000, -0x40000000,
    0x40000001, -0x40000001, 0x7ffeffff, 0x7fff0000, -0x7fff0000, 0x7fff8000,
    INT32_MAX - 1, INT32_MAX, INT32_MIN + 1, INT32_MIN};
#define N_EDGES32 (sizeof edges32 / sizeof edges32[0])

static const int64_t edges64[] = {
    0, 1, -1, 2, -2, 3, -3, 0x7fffffffLL, -0x7fffffffLL, 0x80000000LL, -0x80000000LL,
    0x100000000LL, -0x100000000LL, 0x7fffffffffffLL, (int64_t)1 << 62, -((int64_t)1 << 62),
    ((int64_t)1 << 62) + 1, INT64_MAX - 1, INT64_MAX, INT64_MIN + 1, INT64_MIN};
#define N_EDGES64 (sizeof edges64 / sizeof edges64[0])

/* ------------------------------------------------------------ fx_sat32 */

static void check_sat32(stats_t *st, int64_t v)
{
    uint32_t sat = SAT0;
    int32_t got = fx_sat32(v, &sat);
    uint32_t cnt = sat - SAT0;
    if (v > INT32_MAX || v < INT32_MIN) {
        int32_t want = v > 0 ? INT32_MAX : INT32_MIN;
        st->n++;
        st->n_sat++;
        if (got != want || cnt != 1U) {
            st_viol(st, "v=%" PRId64 " got=%" PRId32 " count=%" PRIu32, v, got, cnt);
        }
        return;
    }
    if (cnt != 0U) {
        st_viol(st, "v=%" PRId64 " counted %" PRIu32 " without saturating", v, cnt);
    }
    st_err(st, fabs((double)got - (double)v), "v=%" PRId64, v);
}

static void sweep_sat32(uint64_t n_rand)
{
    stats_t st;
    uint64_t i;
    size_t k;
    st_init(&st, "fx_sat32", "1 (int32)", 0);
    for (k = 0; k < N_EDGES64; k++) {
        check_sat32(&st, edges64[k]);
    }
    for (i = 0; i < 64; i++) {
        check_sat32(&st, (int64_t)INT32_MAX - 32 + (int64_t)i);
        check_sat32(&st, (int64_t)INT32_MIN - 32 + (int64_t)i);
    }
    for (i = 0; i < n_rand; i++) {
        check_sat32(&st, rand_i64());
    }
    st_print(&st);
}

/* ------------------------------------------------------------ fx_add / fx_sub */

static void check_addsub(stats_t *st, int sub, int32_t a, int32_t b)
{
    uint32_t sat = SAT0;
    int32_t got = sub ? fx_sub(a, b, &sat) : fx_add(a, b, &sat);
    uint32_t cnt = sat - SAT0;
    int64_t exact = sub ? (int64_t)a - b : (int64_t)a + b;
    if (exact > INT32_MAX || exact < INT32_MIN) {
        int32_t want = exact > 0 ? INT32_MAX : INT32_MIN;
        st->n++;
        st->n_sat++;
        if (got != want || cnt != 1U) {
            st_viol(st, "a=%" PRId32 " b=%" PRId32 " got=%" PRId32 " count=%" PRIu32, a, b,
                    got, cnt);
        }
        return;
    }
    if (cnt != 0U) {
        st_viol(st, "a=%" PRId32 " b=%" PRId32 " counted %" PRIu32 " without saturating", a,
                b, cnt);
    }
    st_err(st, fabs((double)got - (double)exact), "a=%" PRId32 " b=%" PRId32, a, b);
}

static void sweep_addsub(int sub, uint64_t n_rand)
{
    stats_t st;
    uint64_t i;
    size_t p;
    size_t q;
    st_init(&st, sub ? "fx_sub" : "fx_add", "Q16.16", 0);
    for (p = 0; p < N_EDGES32; p++) {
        for (q = 0; q < N_EDGES32; q++) {
            check_addsub(&st, sub, edges32[p], edges32[q]);
        }
    }
    for (i = 0; i < n_rand; i++) {
        check_addsub(&st, sub, rand_i32(), rand_i32());
    }
    st_print(&st);
}

/* ------------------------------------------------------------ fx_mul / fx30_mul */

typedef fx_t (*mul_fn)(fx_t, fx_t, uint32_t *);

static void check_mul(stats_t *st, mul_fn f, unsigned s, int32_t a, int32_t b)
{
    uint32_t sat = SAT0;
    int32_t got = f(a, b, &sat);
    uint32_t cnt = sat - SAT0;
    i128 p = (i128)a * b;
    i128 r = round_shift(p, s);
    double err;
    if (r > INT32_MAX || r < INT32_MIN) {
        int32_t want = r > 0 ? INT32_MAX : INT32_MIN;
        st->n++;
        st->n_sat++;
        if (got != want || cnt != 1U) {
            st_viol(st, "a=%" PRId32 " b=%" PRId32 " got=%" PRId32 " count=%" PRIu32, a, b,
                    got, cnt);
        }
        return;
    }
    if (cnt != 0U) {
        st_viol(st, "a=%" PRId32 " b=%" PRId32 " counted %" PRIu32 " without saturating", a,
                b, cnt);
    }
    if ((i128)got != r) {
        st_round(st, "a=%" PRId32 " b=%" PRId32 " got=%" PRId32, a, b, got);
    }
    err = fabs(i128_to_double((i128)got * ((i128)1 << s) - p)) / ldexp(1.0, (int)s);
    st_err(st, err, "a=%" PRId32 " b=%" PRId32, a, b);
}

static void sweep_mul(const char *name, const char *lsb, mul_fn f, unsigned s, uint64_t n_rand)
{
    stats_t st;
    uint64_t i;
    size_t p;
    size_t q;
    int d;
    st_init(&st, name, lsb, 1);
    for (p = 0; p < N_EDGES32; p++) {
        for (q = 0; q < N_EDGES32; q++) {
            check_mul(&st, f, s, edges32[p], edges32[q]);
        }
    }
    for (i = 0; i < n_rand; i++) {
        check_mul(&st, f, s, rand_i32(), rand_i32());
    }
    /* Exact ties: an odd a times 2^(s-1) has a remainder of exactly half. */
    for (i = 0; i < 100000U; i++) {
        int32_t a = rand_i32() | 1;
        int32_t b = (int32_t)1 << (s - 1U);
        check_mul(&st, f, s, a, b);
        check_mul(&st, f, s, a, -b);
    }
    /* Around the saturation threshold |a b| / 2^s ~ 2^31. */
    for (i = 0; i < 200000U; i++) {
        int32_t a = rand_i32();
        i128 b0;
        if (a == 0) {
            continue;
        }
        b0 = ((i128)1 << (31U + s)) / a;
        for (d = -3; d <= 3; d++) {
            i128 b = b0 + d;
            if (b >= INT32_MIN && b <= INT32_MAX) {
                check_mul(&st, f, s, a, (int32_t)b);
            }
            b = -b0 + d;
            if (b >= INT32_MIN && b <= INT32_MAX) {
                check_mul(&st, f, s, a, (int32_t)b);
            }
        }
    }
    st_print(&st);
}

/* ------------------------------------------------------------ fx_div */

static void check_div(stats_t *st, int32_t a, int32_t b)
{
    uint32_t sat = SAT0;
    int32_t got = fx_div(a, b, &sat);
    uint32_t cnt = sat - SAT0;
    i128 n = (i128)a * 65536;
    i128 r;
    double err;
    if (b == 0) {
        int32_t want = (a == 0) ? 0 : (a > 0 ? FX_MAX : FX_MIN);
        st->n++;
        st->n_sat++;
        if (got != want || cnt != 1U) {
            st_viol(st, "a=%" PRId32 " b=0 got=%" PRId32 " count=%" PRIu32, a, got, cnt);
        }
        return;
    }
    r = round_div(n, b);
    if (r > INT32_MAX || r < INT32_MIN) {
        int32_t want = r > 0 ? INT32_MAX : INT32_MIN;
        st->n++;
        st->n_sat++;
        if (got != want || cnt != 1U) {
            st_viol(st, "a=%" PRId32 " b=%" PRId32 " got=%" PRId32 " count=%" PRIu32, a, b,
                    got, cnt);
        }
        return;
    }
    if (cnt != 0U) {
        st_viol(st, "a=%" PRId32 " b=%" PRId32 " counted %" PRIu32 " without saturating", a,
                b, cnt);
    }
    if ((i128)got != r) {
        st_round(st, "a=%" PRId32 " b=%" PRId32 " got=%" PRId32, a, b, got);
    }
    err = fabs(i128_to_double((i128)got * b - n)) / fabs((double)b);
    st_err(st, err, "a=%" PRId32 " b=%" PRId32, a, b);
}

static void sweep_div(uint64_t n_rand)
{
    stats_t st;
    uint64_t i;
    size_t p;
    size_t q;
    int d;
    st_init(&st, "fx_div", "Q16.16", 1);
    for (p = 0; p < N_EDGES32; p++) {
        for (q = 0; q < N_EDGES32; q++) {
            check_div(&st, edges32[p], edges32[q]);
        }
    }
    for (i = 0; i < n_rand; i++) {
        check_div(&st, rand_i32(), rand_i32());
    }
    /* Exact ties: a / 2^17 for odd a is k + 1/2. */
    for (i = 0; i < 100000U; i++) {
        int32_t a = rand_i32() | 1;
        check_div(&st, a, 1 << 17);
        check_div(&st, a, -(1 << 17));
        check_div(&st, a, 3 << 17);
    }
    /* Around the saturation threshold |a 2^16 / b| ~ 2^31. */
    for (i = 0; i < 200000U; i++) {
        int32_t a = rand_i32();
        int32_t b0 = a / 32768;
        for (d = -3; d <= 3; d++) {
            int64_t b = (int64_t)b0 + d;
            check_div(&st, a, (int32_t)b);
            check_div(&st, a, (int32_t)-b);
        }
    }
    st_print(&st);
}

/* ------------------------------------------------------------ fx_div64 */

static void check_div64(stats_t *st, int64_t num, int64_t den)
{
    uint32_t sat = SAT0;
    int64_t got = fx_div64(num, den, &sat);
    uint32_t cnt = sat - SAT0;
    i128 r;
    double err;
    if (den == 0) {
        int64_t want = (num == 0) ? 0 : (num > 0 ? INT64_MAX : INT64_MIN);
        st->n++;
        st->n_sat++;
        if (got != want || cnt != 1U) {
            st_viol(st, "num=%" PRId64 " den=0 got=%" PRId64 " count=%" PRIu32, num, got, cnt);
        }
        return;
    }
    r = round_div(num, den);
    if (r > INT64_MAX || r < INT64_MIN) {
        int64_t want = r > 0 ? INT64_MAX : INT64_MIN;
        st->n++;
        st->n_sat++;
        if (got != want || cnt != 1U) {
            st_viol(st, "num=%" PRId64 " den=%" PRId64 " got=%" PRId64 " count=%" PRIu32, num,
                    den, got, cnt);
        }
        return;
    }
    if (cnt != 0U) {
        st_viol(st, "num=%" PRId64 " den=%" PRId64 " counted %" PRIu32 " without saturating",
                num, den, cnt);
    }
    if ((i128)got != r) {
        st_round(st, "num=%" PRId64 " den=%" PRId64 " got=%" PRId64, num, den, got);
    }
    err = fabs(i128_to_double((i128)got * den - num)) / fabs((double)den);
    st_err(st, err, "num=%" PRId64 " den=%" PRId64, num, den);
}

static void sweep_div64(uint64_t n_rand)
{
    stats_t st;
    uint64_t i;
    size_t p;
    size_t q;
    st_init(&st, "fx_div64", "1 (int64)", 1);
    for (p = 0; p < N_EDGES64; p++) {
        for (q = 0; q < N_EDGES64; q++) {
            check_div64(&st, edges64[p], edges64[q]);
        }
    }
    for (i = 0; i < n_rand; i++) {
        check_div64(&st, rand_i64(), rand_i64());
    }
    /* Quotients of similar magnitude (the log-uniform pairs mostly give 0
     * or huge quotients) and exact ties. */
    for (i = 0; i < n_rand / 4U; i++) {
        int64_t den = rand_i64();
        int64_t num = (int64_t)((uint64_t)den * (rng() % 1000U)) + rand_i64() / 1024;
        check_div64(&st, num, den);
        check_div64(&st, rand_i64() | 1, 2);
        check_div64(&st, rand_i64() | 1, -2);
    }
    st_print(&st);
}

/* ------------------------------------------------------------ fx_mul64_shift */

static void check_mul64(stats_t *st, int64_t a, int64_t b, unsigned s)
{
    uint32_t sat = SAT0;
    int64_t got = fx_mul64_shift(a, b, s, &sat);
    uint32_t cnt = sat - SAT0;
    i128 p = (i128)a * b; /* |a b| <= 2^126: exact */
    i128 r = round_shift(p, s);
    double err;
    if (r > INT64_MAX || r < INT64_MIN) {
        int64_t want = r > 0 ? INT64_MAX : INT64_MIN;
        st->n++;
        st->n_sat++;
        if (got != want || cnt != 1U) {
            st_viol(st, "a=%" PRId64 " b=%" PRId64 " s=%u got=%" PRId64 " count=%" PRIu32, a,
                    b, s, got, cnt);
        }
        return;
    }
    if (cnt != 0U) {
        st_viol(st, "a=%" PRId64 " b=%" PRId64 " s=%u counted %" PRIu32 " without saturating",
                a, b, s, cnt);
    }
    if ((i128)got != r) {
        st_round(st, "a=%" PRId64 " b=%" PRId64 " s=%u got=%" PRId64, a, b, s, got);
    }
    /* |got 2^s - p| <= 2^(s-1): no overflow since got is within range */
    err = ldexp(fabs(i128_to_double((i128)got * ((i128)1 << s) - p)), -(int)s);
    st_err(st, err, "a=%" PRId64 " b=%" PRId64 " s=%u", a, b, s);
}

static unsigned bitlen64(int64_t v)
{
    uint64_t m = v < 0 ? (uint64_t)(-(v + 1)) + 1U : (uint64_t)v;
    unsigned n = 0U;
    while (m != 0U) {
        n++;
        m >>= 1;
    }
    return n;
}

static void sweep_mul64(uint64_t n_rand)
{
    stats_t st;
    uint64_t i;
    size_t p;
    size_t q;
    unsigned s;
    st_init(&st, "fx_mul64_shift", "2^-shift of the product (int64 result)", 1);
    for (p = 0; p < N_EDGES64; p++) {
        for (q = 0; q < N_EDGES64; q++) {
            for (s = 0; s <= 126U; s++) {
                check_mul64(&st, edges64[p], edges64[q], s);
            }
        }
    }
    for (i = 0; i < n_rand; i++) {
        int64_t a = rand_i64();
        int64_t b = rand_i64();
        unsigned len = bitlen64(a) + bitlen64(b);
        /* any shift, and shifts that put the result near the int64 limit */
        check_mul64(&st, a, b, (unsigned)(rng() % 127U));
        s = len > 63U ? len - 63U : 0U;
        s += (unsigned)(rng() % 5U);
        s = s >= 2U ? s - 2U : 0U;
        if (s <= 126U) {
            check_mul64(&st, a, b, s);
        }
        /* exact ties: odd a times 2^(s-1) */
        s = 1U + (unsigned)(rng() % 62U);
        check_mul64(&st, rand_i64() | 1, (int64_t)1 << (s - 1U), s);
        check_mul64(&st, rand_i64() | 1, -((int64_t)1 << (s - 1U)), s);
    }
    st_print(&st);
}

/* ------------------------------------------------------------ fx_rshift_round */

static void check_rshift(stats_t *st, int64_t v, unsigned s)
{
    int64_t got = fx_rshift_round(v, s);
    i128 r = round_shift(v, s);
    double err = fabs(i128_to_double((i128)got * ((i128)1 << s) - v)) / ldexp(1.0, (int)s);
    if ((i128)got != r) {
        st_round(st, "v=%" PRId64 " s=%u got=%" PRId64, v, s, got);
    }
    st_err(st, err, "v=%" PRId64 " s=%u", v, s);
}

static void sweep_rshift(uint64_t n_rand)
{
    stats_t st;
    uint64_t i;
    size_t k;
    unsigned s;
    st_init(&st, "fx_rshift_round", "2^s", 1);
    for (k = 0; k < N_EDGES64; k++) {
        for (s = 0; s <= 62U; s++) {
            check_rshift(&st, edges64[k], s);
        }
    }
    for (i = 0; i < n_rand; i++) {
        s = (unsigned)(rng() % 63U);
        check_rshift(&st, rand_i64(), s);
        if (s > 0U) {
            /* exact tie: odd multiple of 2^(s-1) */
            int64_t t = (int64_t)((rng() >> (s + 1U)) | 1U) << (s - 1U);
            check_rshift(&st, t, s);
            check_rshift(&st, -t, s);
        }
    }
    st_print(&st);
}

/* ------------------------------------------------------------ fx_sqrt */

static void check_sqrt(stats_t *st, int32_t x)
{
    uint32_t sat = SAT0;
    int32_t got = fx_sqrt(x, &sat);
    uint32_t cnt = sat - SAT0;
    uint64_t v;
    uint64_t r;
    double err;
    if (x < 0) {
        st->n++;
        st->n_sat++;
        if (got != 0 || cnt != 1U) {
            st_viol(st, "x=%" PRId32 " got=%" PRId32 " count=%" PRIu32, x, got, cnt);
        }
        return;
    }
    if (cnt != 0U) {
        st_viol(st, "x=%" PRId32 " counted %" PRIu32, x, cnt);
    }
    /* correctly rounded reference (no ties possible): r = round(sqrt(v)) */
    v = (uint64_t)x << 16;
    r = (uint64_t)sqrt((double)v);
    while (r * r > v) {
        r--;
    }
    while ((r + 1U) * (r + 1U) <= v) {
        r++;
    }
    if (v - r * r > r) {
        r++;
    }
    if ((uint64_t)got != r) {
        st_round(st, "x=%" PRId32 " got=%" PRId32, x, got);
    }
    err = fabs((double)got - sqrt((double)v));
    st_err(st, err, "x=%" PRId32, x);
}

static void sweep_sqrt(uint64_t n_rand)
{
    stats_t st;
    int64_t x;
    uint64_t i;
    size_t k;
    st_init(&st, "fx_sqrt", "Q16.16", 1);
    for (x = 0; x < ((int64_t)1 << 22); x++) {
        check_sqrt(&st, (int32_t)x);
    }
    for (x = (int64_t)1 << 22; x <= INT32_MAX; x += 211) {
        check_sqrt(&st, (int32_t)x);
    }
    for (x = INT32_MAX - 100000; x <= INT32_MAX; x++) {
        check_sqrt(&st, (int32_t)x);
    }
    for (x = INT32_MIN; x < 0; x += 65521) {
        check_sqrt(&st, (int32_t)x);
    }
    for (k = 0; k < N_EDGES32; k++) {
        check_sqrt(&st, edges32[k]);
    }
    for (i = 0; i < n_rand; i++) {
        check_sqrt(&st, rand_i32());
        check_sqrt(&st, (int32_t)(rng() >> 33));
    }
    st_print(&st);
}

/* ------------------------------------------------------------ fx_isqrt64 */

static void check_isqrt(stats_t *st, uint64_t v)
{
    uint32_t got = fx_isqrt64(v);
    u128 g = got;
    uint64_t r;
    /* exact floor(sqrt(v)) */
    r = (uint64_t)sqrt((double)v);
    if (r > 0xffffffffULL) {
        r = 0xffffffffULL;
    }
    while ((u128)r * r > v) {
        r--;
    }
    while ((u128)(r + 1U) * (r + 1U) <= v) {
        r++;
    }
    if (!(g * g <= v && (g + 1U) * (g + 1U) > v)) {
        st_round(st, "v=%" PRIu64 " got=%" PRIu32, v, got);
    }
    st_err(st, fabs((double)got - (double)r), "v=%" PRIu64, v);
}

static void sweep_isqrt(uint64_t n_rand)
{
    stats_t st;
    uint64_t v;
    uint64_t i;
    st_init(&st, "fx_isqrt64", "1 (uint32, exact floor)", 1);
    for (v = 0; v < ((uint64_t)1 << 24); v++) {
        check_isqrt(&st, v);
    }
    for (i = 0; i < 64; i++) {
        check_isqrt(&st, UINT64_MAX - i);
        check_isqrt(&st, ((uint64_t)1 << i) - 1U);
        check_isqrt(&st, (uint64_t)1 << i);
    }
    for (i = 0; i < n_rand; i++) {
        uint64_t r = rand_mag(32U);
        uint64_t sq = r * r;
        check_isqrt(&st, sq);
        if (sq > 0U) {
            check_isqrt(&st, sq - 1U);
        }
        check_isqrt(&st, rand_mag(64U));
    }
    st_print(&st);
}

/* ------------------------------------------------------------ fx_exp_neg */

static const double TWO30 = 1073741824.0;
static const double LN2 = 0.693147180559945309417232121458;

/* Every negative int32 must give 1.0 and count one saturation.  Returns the
 * number of violations and writes the first one to where. */
static uint64_t exp_negative_tail(char *where, size_t size)
{
    int64_t x;
    uint64_t viol = 0U;
    where[0] = '\0';
    for (x = INT32_MIN; x < 0; x++) {
        uint32_t sat = SAT0;
        int32_t got = fx_exp_neg((fx_t)x, &sat);
        if (got != FX30_ONE || sat != SAT0 + 1U) {
            if (viol++ == 0U) {
                snprintf(where, size, "x=%" PRId64 " got=%" PRId32 " count=%" PRIu32, x, got,
                         sat - SAT0);
            }
        }
    }
    return viol;
}

typedef struct {
    uint64_t viol;
    char where[200];
} tail_result_t;

static void sweep_exp(void)
{
    stats_t st;
    int64_t x;
    int32_t prev = FX30_ONE;
    const int32_t top = 22 * 65536;
    tail_result_t neg;
    int fds[2];
    pid_t child = -1;
    st_init(&st, "fx_exp_neg", "Q2.30", 0);
    st.extra_key = "monotone";
    /* The negative half (2^31 calls) runs in a child process on the other
     * core; it only needs to report violations. */
    memset(&neg, 0, sizeof neg);
    if (pipe(fds) == 0) {
        fflush(stdout);
        child = fork();
        if (child == 0) {
            close(fds[0]);
            neg.viol = exp_negative_tail(neg.where, sizeof neg.where);
            _exit(write(fds[1], &neg, sizeof neg) == (ssize_t)sizeof neg ? 0 : 1);
        }
        close(fds[1]);
        if (child < 0) {
            close(fds[0]);
        }
    }
    /* every input in [0, 22] */
    for (x = 0; x <= top; x++) {
        uint32_t sat = SAT0;
        int32_t got = fx_exp_neg((fx_t)x, &sat);
        double ref = exp(-(double)x / 65536.0) * TWO30;
        if (sat != SAT0) {
            st_viol(&st, "x=%" PRId64 " counted %" PRIu32, x, sat - SAT0);
        }
        if (got > prev) {
            st.extra_ok = 0;
        }
        prev = got;
        st_err(&st, fabs((double)got - ref), "x=%" PRId64 " (%.6f)", x, (double)x / 65536.0);
    }
    /* every larger input gives 0, counting nothing */
    for (x = (int64_t)top + 1; x <= INT32_MAX; x++) {
        uint32_t sat = SAT0;
        int32_t got = fx_exp_neg((fx_t)x, &sat);
        if (got != 0 || sat != SAT0) {
            st_viol(&st, "x=%" PRId64 " got=%" PRId32 " count=%" PRIu32, x, got, sat - SAT0);
        }
    }
    st.n += (uint64_t)INT32_MAX - (uint64_t)top;
    if (child > 0) {
        int status = 0;
        ssize_t got = read(fds[0], &neg, sizeof neg);
        close(fds[0]);
        waitpid(child, &status, 0);
        if (got != (ssize_t)sizeof neg || !WIFEXITED(status) || WEXITSTATUS(status) != 0) {
            neg.viol = 1U;
            snprintf(neg.where, sizeof neg.where, "negative-input child process failed");
        }
    } else {
        neg.viol = exp_negative_tail(neg.where, sizeof neg.where);
    }
    if (neg.viol > 0U) {
        st.viol += neg.viol - 1U;
        st_viol(&st, "%s", neg.where);
    }
    st.n += (uint64_t)1 << 31;
    st.n_sat += (uint64_t)1 << 31;
    st_print(&st);
}

static void check_exp_q32(stats_t *st, int64_t x)
{
    uint32_t sat = SAT0;
    int32_t got = fx_exp_neg_q32(x, &sat);
    uint32_t cnt = sat - SAT0;
    double ref;
    if (x < 0) {
        st->n++;
        st->n_sat++;
        if (got != FX30_ONE || cnt != 1U) {
            st_viol(st, "x=%" PRId64 " got=%" PRId32 " count=%" PRIu32, x, got, cnt);
        }
        return;
    }
    if (cnt != 0U) {
        st_viol(st, "x=%" PRId64 " counted %" PRIu32, x, cnt);
    }
    if (x >= ((int64_t)22 << 32)) {
        /* exp(-22) * 2^30 = 0.30 LSB, so 0 is within the bound here */
        st->n++;
        if (got != 0) {
            st_viol(st, "x=%" PRId64 " got=%" PRId32 " (must be 0)", x, got);
        }
        return;
    }
    ref = exp(-ldexp((double)x, -32)) * TWO30;
    st_err(st, fabs((double)got - ref), "x=%" PRId64 " (%.10f)", x, ldexp((double)x, -32));
}

static void sweep_exp_q32(uint64_t n_rand)
{
    stats_t st;
    int64_t x;
    uint64_t i;
    int64_t k;
    int64_t j;
    int64_t d;
    const int64_t top = (int64_t)22 << 32;
    const int64_t ln2_q32 = 2977044472LL;
    st_init(&st, "fx_exp_neg_q32", "Q2.30", 0);
    /* stride sweep; the odd stride walks through every low-bit pattern */
    for (x = 0; x < top; x += 4093) {
        check_exp_q32(&st, x);
    }
    /* both sides of every range-reduction breakpoint k ln2 + j ln2 / 16
     * (near the Q32 values the firmware uses, and the exact ones) */
    for (k = 0; k <= 32; k++) {
        for (j = 0; j < 16; j++) {
            int64_t b1 = k * ln2_q32 + (int64_t)llround(ldexp((double)j * LN2 / 16.0, 32));
            int64_t b2 = (int64_t)llround(ldexp(((double)k + (double)j / 16.0) * LN2, 32));
            for (d = -8; d <= 8; d++) {
                if (b1 + d >= 0) {
                    check_exp_q32(&st, b1 + d);
                }
                if (b2 + d >= 0) {
                    check_exp_q32(&st, b2 + d);
                }
            }
        }
    }
    for (i = 0; i < n_rand; i++) {
        check_exp_q32(&st, (int64_t)(rng() % (uint64_t)top));
        check_exp_q32(&st, rand_i64());
    }
    for (d = -1000; d <= 1000; d++) {
        check_exp_q32(&st, top + d);
    }
    check_exp_q32(&st, INT64_MAX);
    check_exp_q32(&st, INT64_MIN);
    check_exp_q32(&st, -1);
    st_print(&st);
}

/* ------------------------------------------------------------ main */

/* Per-sweep CPU time on stderr, to keep the run within its budget. */
static void lap(clock_t *t0, const char *what)
{
    clock_t t = clock();
    fprintf(stderr, "fx_sweep: %-14s %.2f s\n", what, (double)(t - *t0) / CLOCKS_PER_SEC);
    *t0 = t;
}


int main(int argc, char **argv)
{
    uint64_t seed = 1U;
    uint64_t scale = 1U;
    clock_t t0 = clock();
    if (argc > 1) {
        seed = strtoull(argv[1], NULL, 0);
    }
    if (argc > 2) {
        scale = strtoull(argv[2], NULL, 0);
        if (scale == 0U) {
            scale = 1U;
        }
    }
    rng_seed(seed);
    sweep_sat32(2000000U * scale);
    lap(&t0, "fx_sat32");
    sweep_addsub(0, 2000000U * scale);
    sweep_addsub(1, 2000000U * scale);
    lap(&t0, "fx_add/fx_sub");
    sweep_mul("fx_mul", "Q16.16", fx_mul, 16U, 20000000U * scale);
    lap(&t0, "fx_mul");
    sweep_mul("fx30_mul", "Q2.30", fx30_mul, 30U, 20000000U * scale);
    lap(&t0, "fx30_mul");
    sweep_div(20000000U * scale);
    lap(&t0, "fx_div");
    sweep_div64(10000000U * scale);
    lap(&t0, "fx_div64");
    sweep_mul64(4000000U * scale);
    lap(&t0, "fx_mul64_shift");
    sweep_rshift(4000000U * scale);
    lap(&t0, "fx_rshift_round");
    sweep_sqrt(2000000U * scale);
    lap(&t0, "fx_sqrt");
    sweep_isqrt(2000000U * scale);
    lap(&t0, "fx_isqrt64");
    sweep_exp();
    lap(&t0, "fx_exp_neg");
    sweep_exp_q32(4000000U * scale);
    lap(&t0, "fx_exp_neg_q32");
    return 0;
}
