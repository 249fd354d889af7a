/*
 * sanitize_driver.c - exercises the public firmware API under AddressSanitizer
 * and UndefinedBehaviorSanitizer.
 *
 * Host test program (tests/firmware/test_static_analysis.py builds it with
 * every firmware/src/ C file and -fsanitize=address,undefined
 * -fno-sanitize-recover=all, then runs it).  Its job is to reach every code
 * path with edge-case and random inputs so that the sanitizers see them; it
 * checks only cheap invariants (accuracy is tests/firmware/fx_sweep.c's job).
 * It exits non-zero when an invariant fails; a sanitizer finding aborts it.
 *
 * Usage: sanitize_driver [iterations [seed]]   (defaults 100000, 1)
 *
 * ADDING A MODULE: write `static void drive_<module>(rng_t *r, unsigned long
 * iters)` that calls each function of the module's public header over its
 * documented domain (edge cases first, then `iters` random inputs; build
 * valid inputs such as convex polygons with the helpers below), guard it with
 * `#if HAVE_<MODULE>` like drive_abi, and add it to `drivers[]` at the end.
 * Use CHECK() for invariants; count calls in the driver's `calls` field.
 */
#include <inttypes.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include "covctl/fixed.h"

/* Optional modules: driven when their header is present. */
#if defined(__has_include)
#if __has_include("covctl/abi.h")
#include "covctl/abi.h"
#define HAVE_ABI 1
#endif
#endif
#ifndef HAVE_ABI
#define HAVE_ABI 0
#endif

/* ------------------------------------------------------------ harness */

static unsigned long failures;
static unsigned long calls;

#define CHECK(cond)                                                                 \
    do {                                                                            \
        if (!(cond)) {                                                              \
            if (failures < 20U) {                                                   \
                fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond); \
            }                                                                       \
            failures++;                                                             \
        }                                                                           \
    } while (0)

typedef struct {
    uint64_t s;
} rng_t;

/* splitmix64 */
static uint64_t rng_next(rng_t *r)
{
    uint64_t z = (r->s += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

/* Uniform bit length in 0..64, uniform mantissa, random sign. */
static int64_t rng_i64(rng_t *r)
{
    unsigned len = (unsigned)(rng_next(r) % 65U);
    uint64_t m;
    if (len == 0U) {
        return 0;
    }
    m = rng_next(r);
    if (len < 64U) {
        m = (m & (((uint64_t)1 << len) - 1U)) | ((uint64_t)1 << (len - 1U));
    }
    if (m > (uint64_t)INT64_MAX) {
        return (rng_next(r) & 1U) ? INT64_MIN : INT64_MAX;
    }
    return (rng_next(r) & 1U) ? -(int64_t)m : (int64_t)m;
}

/* The same for int32: bit length 0..31, or 32 for INT32_MIN / INT32_MAX. */
static int32_t rng_i32(rng_t *r)
{
    unsigned len = (unsigned)(rng_next(r) % 33U);
    uint32_t m;
    if (len == 0U) {
        return 0;
    }
    if (len == 32U) {
        return (rng_next(r) & 1U) ? INT32_MIN : INT32_MAX;
    }
    m = (uint32_t)(rng_next(r) & (((uint64_t)1 << len) - 1U)) | ((uint32_t)1 << (len - 1U));
    return (rng_next(r) & 1U) ? -(int32_t)m : (int32_t)m;
}

static const int32_t edge32[] = {
    0, 1, -1, 2, -2, 0x7fff, 0x8000, -0x8000, 0xffff, FX_ONE, -FX_ONE, FX_ONE + 1,
    22 * FX_ONE, 22 * FX_ONE + 1, 0x3fffffff, 0x40000000, -0x40000000,
    INT32_MAX - 1, INT32_MAX, INT32_MIN + 1, INT32_MIN};
#define N_EDGE32 (sizeof edge32 / sizeof edge32[0])

static const int64_t edge64[] = {
    0, 1, -1, 2, -2, 0x7fffffffLL, -0x80000000LL, 0x100000000LL, (int64_t)22 << 32,
    ((int64_t)22 << 32) - 1, (int64_t)1 << 62, -((int64_t)1 << 62), INT64_MAX - 1,
    INT64_MAX, INT64_MIN + 1, INT64_MIN};
#define N_EDGE64 (sizeof edge64 / sizeof edge64[0])

/* ------------------------------------------------------------ fixed.h */

/* Every fixed.h function counts at most one saturation per call, and
 * accepts a NULL counter. */
static void fixed_pair32(int32_t a, int32_t b)
{
    uint32_t sat = 0U;
    uint32_t before;
    int32_t r;

    before = sat;
    (void)fx_add(a, b, &sat);
    CHECK(sat - before <= 1U);
    before = sat;
    (void)fx_sub(a, b, &sat);
    CHECK(sat - before <= 1U);
    before = sat;
    (void)fx_mul(a, b, &sat);
    CHECK(sat - before <= 1U);
    before = sat;
    (void)fx30_mul(a, b, &sat);
    CHECK(sat - before <= 1U);
    before = sat;
    r = fx_div(a, b, &sat);
    CHECK(sat - before <= 1U);
    CHECK(b != 0 || r == (a == 0 ? 0 : (a > 0 ? FX_MAX : FX_MIN)));
    (void)fx_add(a, b, NULL);
    (void)fx_sub(a, b, NULL);
    (void)fx_mul(a, b, NULL);
    (void)fx30_mul(a, b, NULL);
    (void)fx_div(a, b, NULL);
    calls += 10U;
}

static void fixed_pair64(int64_t a, int64_t b, unsigned shift)
{
    uint32_t sat = 0U;
    uint32_t before = sat;
    (void)fx_div64(a, b, &sat);
    CHECK(sat - before <= 1U);
    before = sat;
    (void)fx_mul64_shift(a, b, shift, &sat);
    CHECK(sat - before <= 1U);
    (void)fx_div64(a, b, NULL);
    (void)fx_mul64_shift(a, b, shift, NULL);
    (void)fx_rshift_round(a, shift % 63U);
    calls += 5U;
}

static void fixed_unary32(int32_t x)
{
    uint32_t sat = 0U;
    int32_t r = fx_sqrt(x, &sat);
    CHECK(sat == (x < 0 ? 1U : 0U));
    CHECK(r >= 0 && r < (1 << 24));
    sat = 0U;
    r = fx_exp_neg(x, &sat);
    CHECK(sat == (x < 0 ? 1U : 0U));
    CHECK(r >= 0 && r <= FX30_ONE);
    (void)fx_sqrt(x, NULL);
    (void)fx_exp_neg(x, NULL);
    calls += 4U;
}

static void fixed_unary64(int64_t v)
{
    uint32_t sat = 0U;
    int32_t r = fx_exp_neg_q32(v, &sat);
    uint64_t u = (uint64_t)v;
    uint64_t q = fx_isqrt64(u);
    CHECK(sat == (v < 0 ? 1U : 0U));
    CHECK(r >= 0 && r <= FX30_ONE);
    CHECK(q * q <= u && (q == 0xffffffffULL || (q + 1U) * (q + 1U) > u));
    sat = 0U;
    (void)fx_sat32(v, &sat);
    CHECK(sat == ((v > INT32_MAX || v < INT32_MIN) ? 1U : 0U));
    (void)fx_sat32(v, NULL);
    (void)fx_exp_neg_q32(v, NULL);
    calls += 5U;
}

static void drive_fixed(rng_t *r, unsigned long iters)
{
    size_t i;
    size_t j;
    unsigned s;
    unsigned long n;
    int32_t x;

    for (i = 0; i < N_EDGE32; i++) {
        fixed_unary32(edge32[i]);
        for (j = 0; j < N_EDGE32; j++) {
            fixed_pair32(edge32[i], edge32[j]);
        }
    }
    for (i = 0; i < N_EDGE64; i++) {
        fixed_unary64(edge64[i]);
        for (j = 0; j < N_EDGE64; j++) {
            for (s = 0U; s <= 126U; s++) {
                fixed_pair64(edge64[i], edge64[j], s);
            }
        }
    }
    /* every exp table segment and range-reduction step, in Q16.16 */
    for (x = 0; x <= 23 * FX_ONE; x += 97) {
        fixed_unary32(x);
    }
    for (n = 0; n < iters; n++) {
        fixed_pair32(rng_i32(r), rng_i32(r));
        fixed_pair64(rng_i64(r), rng_i64(r), (unsigned)(rng_next(r) % 127U));
        fixed_unary32(rng_i32(r));
        fixed_unary64(rng_i64(r));
        fixed_unary64((int64_t)(rng_next(r) % ((uint64_t)23 << 32)));
    }
}

/* ------------------------------------------------------------ abi.h */

#if HAVE_ABI
static void drive_abi(rng_t *r, unsigned long iters)
{
    uint32_t which;
    unsigned long n;
    for (which = 0U; which < 64U; which++) {
        (void)covctl_struct_size(which);
        calls++;
    }
    CHECK(covctl_struct_size(COVCTL_ABI_CONFIG) > 0U);
    CHECK(covctl_struct_size(COVCTL_ABI_STATE) > 0U);
    (void)covctl_struct_size(UINT32_MAX);
    for (n = 0; n < iters / 16U; n++) {
        (void)covctl_struct_size((uint32_t)rng_next(r));
        calls++;
    }
}
#endif

/* ------------------------------------------------------------ registry */

typedef struct {
    const char *name;
    void (*run)(rng_t *r, unsigned long iters);
} driver_t;

static const driver_t drivers[] = {
    {"fixed", drive_fixed},
#if HAVE_ABI
    {"abi", drive_abi},
#endif
    /* {"geometry", drive_geometry}, {"basis", drive_basis},
     * {"coverage", drive_coverage}: add new modules here. */
};

int main(int argc, char **argv)
{
    unsigned long iters = 100000UL;
    rng_t r;
    size_t i;

    r.s = 1U;
    if (argc > 1) {
        iters = strtoul(argv[1], NULL, 0);
    }
    if (argc > 2) {
        r.s = strtoull(argv[2], NULL, 0);
    }
    for (i = 0; i < sizeof drivers / sizeof drivers[0]; i++) {
        unsigned long before = calls;
        drivers[i].run(&r, iters);
        printf("sanitize_driver: %s: %lu calls\n", drivers[i].name, calls - before);
    }
    printf("sanitize_driver: %lu calls, %lu failed checks\n", calls, failures);
    return failures == 0U ? 0 : 1;
}
