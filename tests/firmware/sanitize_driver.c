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
#if defined(__has_include)
#if __has_include("covctl/coverage.h")
#include "covctl/coverage.h"
#define HAVE_COVERAGE 1
#endif
#endif
#ifndef HAVE_COVERAGE
#define HAVE_COVERAGE 0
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


/* ------------------------------------------------------------ coverage.h */

#if HAVE_COVERAGE
/* Uniform in [lo, hi] (Q16.16). */
static fx_t rng_range(rng_t *r, fx_t lo, fx_t hi)
{
    uint64_t span = (uint64_t)((int64_t)hi - lo) + 1U;
    return (fx_t)((int64_t)lo + (int64_t)(rng_next(r) % span));
}

/* A random convex polygon: n points on a circle at increasing angles
 * (a few quadrant corners), radius 0.3..50 m around a centre within 100 m. */
static unsigned random_convex(rng_t *r, cov_vec_t *v, unsigned max_n)
{
    static const int32_t cs[8][2] = {{65536, 0}, {46341, 46341}, {0, 65536}, {-46341, 46341},
                                     {-65536, 0}, {-46341, -46341}, {0, -65536},
                                     {46341, -46341}};
    unsigned n = 3U + (unsigned)(rng_next(r) % (max_n - 2U));
    fx_t rad = rng_range(r, FX_RATIO(3, 10), FX_FROM_INT(50));
    fx_t cx = rng_range(r, -FX_FROM_INT(100), FX_FROM_INT(100));
    fx_t cy = rng_range(r, -FX_FROM_INT(100), FX_FROM_INT(100));
    unsigned k;
    unsigned used = 0U;
    if (n > 8U) {
        n = 8U;
    }
    for (k = 0; k < 8U && used < n; k++) {
        /* keep n of the 8 directions, in order (always convex) */
        if ((unsigned)(rng_next(r) % (8U - k)) < n - used) {
            v[used].x = (fx_t)(cx + (fx_t)(((int64_t)cs[k][0] * rad) >> 16));
            v[used].y = (fx_t)(cy + (fx_t)(((int64_t)cs[k][1] * rad) >> 16));
            used++;
        }
    }
    return used;
}

static fx_t clamp32(int64_t v)
{
    return (fx_t)((v > INT32_MAX) ? INT32_MAX : ((v < INT32_MIN) ? INT32_MIN : v));
}

static int32_t wild32(rng_t *r, fx_t lo, fx_t hi)
{
    /* mostly plausible values, sometimes anything an int32 can hold */
    return (rng_next(r) % 8U == 0U) ? rng_i32(r) : rng_range(r, lo, hi);
}

static void drive_coverage(rng_t *r, unsigned long iters)
{
    static cov_config_t cfg;
    static cov_state_t st;
    static cov_work_t work;
    static cov_output_t out;
    static cov_neighbour_t nb[COV_MAX_NEIGHBOURS + 1];
    unsigned long configs = iters / 100U + 20U;
    unsigned long c;

    for (c = 0; c < configs; c++) {
        unsigned k;
        unsigned step;
        int rc;
        fx_t lo;
        fx_t hi;
        cfg.n_env = (uint16_t)random_convex(r, cfg.env, COV_MAX_ENV_VERTS);
        lo = clamp32((int64_t)cfg.env[0].x - FX_FROM_INT(60));
        hi = clamp32((int64_t)cfg.env[0].x + FX_FROM_INT(60));
        cfg.m = (uint16_t)(1U + rng_next(r) % COV_MAX_BASIS);
        for (k = 0; k < cfg.m; k++) {
            cfg.mu[k].x = rng_range(r, lo, hi);
            cfg.mu[k].y = rng_range(r, clamp32((int64_t)cfg.env[0].y - FX_FROM_INT(60)),
                                    clamp32((int64_t)cfg.env[0].y + FX_FROM_INT(60)));
            cfg.sigma[k] = (rng_next(r) % 50U == 0U) ? rng_i32(r)
                                                      : rng_range(r, BASIS_SIGMA_MIN, FX_FROM_INT(30));
        }
        cfg.gamma = (rng_next(r) % 20U == 0U) ? rng_i32(r) : rng_range(r, 0, FX_FROM_INT(5));
        cfg.zeta = (rng_next(r) % 20U == 0U) ? rng_i32(r) : rng_range(r, 0, FX_ONE);
        cfg.a_min = (rng_next(r) % 20U == 0U) ? rng_i32(r) : rng_range(r, 1, FX_FROM_INT(10));
        cfg.pitch = (rng_next(r) % 20U == 0U) ? rng_i32(r) : rng_range(r, 2, FX_FROM_INT(2));
        cfg.weighting = (uint8_t)(rng_next(r) % 3U);
        cfg.integration = (uint8_t)(rng_next(r) % 3U);
        cfg.forget_shift = (uint8_t)(rng_next(r) % 22U);
        /* half the configurations in the continuous mode (Sec. 4.8), some
         * with a cell grid, now and then an unknown mode */
        cfg.mode = (uint8_t)((rng_next(r) % 2U == 0U) ? 0U : ((rng_next(r) % 20U == 0U) ? 2U : 1U));
        cfg.cell_grid = (uint8_t)((rng_next(r) % 3U == 0U) ? rng_next(r) % 18U : 0U);
#if COV_WITH_CONTINUOUS
        cfg.dt = (rng_next(r) % 20U == 0U) ? rng_i32(r) : rng_range(r, 1, FX_ONE);
        cfg.k_gain = (rng_next(r) % 20U == 0U) ? rng_i32(r) : rng_range(r, 1, FX_FROM_INT(20));
        if (cfg.mode == COV_MODE_CONTINUOUS && rng_next(r) % 2U == 0U) {
            cfg.gamma = rng_range(r, 0, FX_FROM_INT(400));
            cfg.zeta = rng_range(r, 0, FX_FROM_INT(60));
        }
#endif
        rc = cov_config_init(&cfg);
        calls++;
        CHECK((rc >= COV_OK && rc <= 15) || (rc >= COV_ERR_MODE && rc <= COV_ERR_CONT_RANGE));
        if (rc != COV_OK) {
            CHECK(cov_state_init(&st, &cfg) == COV_ERR_STATE);
            continue;
        }
        CHECK(cov_state_init(&st, &cfg) == COV_OK);
        for (step = 0; step < 4U; step++) {
            unsigned n_nb = (unsigned)(rng_next(r) % (COV_MAX_NEIGHBOURS + 2U));
            cov_vec_t pos;
            fx_t phi = wild32(r, 0, FX_FROM_INT(500));
            pos.x = wild32(r, lo, hi);
            pos.y = wild32(r, clamp32((int64_t)cfg.env[0].y - FX_FROM_INT(60)),
                           clamp32((int64_t)cfg.env[0].y + FX_FROM_INT(60)));
            for (k = 0; k < n_nb; k++) {
                unsigned j;
                if (k > 0U && rng_next(r) % 10U == 0U) {
                    nb[k].pos = nb[k - 1U].pos; /* duplicates */
                } else if (rng_next(r) % 10U == 0U) {
                    nb[k].pos = pos; /* coincident with the robot */
                } else {
                    nb[k].pos.x = wild32(r, clamp32((int64_t)pos.x - FX_FROM_INT(5)),
                                         clamp32((int64_t)pos.x + FX_FROM_INT(5)));
                    nb[k].pos.y = wild32(r, clamp32((int64_t)pos.y - FX_FROM_INT(5)),
                                         clamp32((int64_t)pos.y + FX_FROM_INT(5)));
                }
                nb[k].has_ahat = (uint8_t)(rng_next(r) % 3U);
                for (j = 0; j < COV_MAX_BASIS; j++) {
                    nb[k].a_hat[j] = wild32(r, 0, FX_FROM_INT(300));
                }
            }
            rc = cov_step(&cfg, &st, &work, pos, phi, nb, n_nb, &out);
            calls++;
            if (n_nb > COV_MAX_NEIGHBOURS) {
                CHECK(rc == COV_ERR_NEIGHBOURS);
                continue;
            }
            CHECK(rc == COV_OK || rc == 15);
            if (rc != COV_OK) {
                continue;
            }
            CHECK(work.cell.n <= GEO_MAX_VERTS);
            CHECK(out.n_voronoi <= n_nb);
            for (k = 0; k < cfg.m; k++) {
                CHECK(st.a_hat[k] >= cfg.a_min);
            }
            {
                fx_t ph = cov_phi_hat(&cfg, st.a_hat, pos, 0);
                (void)ph;
                calls++;
            }
        }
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
#if HAVE_COVERAGE
    {"coverage", drive_coverage}, /* geometry.h and basis.h through it */
#endif
    /* add new modules here */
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
