/*
 * bench/arm7/herd_cases.c - the herd box's recursive least squares
 * (covctl/herd_rls.h) on deterministic tracks, every state printed, for
 * the same host / ARM7TDMI comparison as the Algorithm 1 cases (cases.c
 * includes this file and runs herd_cases_run before its `done` line).
 *
 * Each case is a herd of m animals walking round a 100 m loop (binary
 * angles, fixed_trig.h) with a few centimetres of deterministic jitter,
 * animal 0 the box's own; n Gaussians of sigma 66.7 m on the 100 m grid
 * over the loop; lambda 0.999, delta 1e4.  Output per case
 *   herd c=CASE m=M n=N p=P steps=S
 * and per update
 *   hstep c=CASE s=STEP rc=RC upd=UPDATES sat=SAT a=THETA0 th=HASH
 * (th hashes theta and P); with a clock an `hticks c=CASE s=STEP t=TICKS`
 * line follows each (the instructions of that herd_rls_update call).
 */
#include "covctl/fixed_trig.h"
#include "covctl/herd_rls.h"

typedef struct {
    uint8_t m;
    uint8_t n;
    uint8_t steps;
} herd_case_t;

static const herd_case_t herd_cases[] = {
    {3U, 12U, 12U},  /* the synthetic herd of 3: p = 29 */
    {10U, 12U, 12U}, /* of 10: p = 43 */
    {10U, HERD_MAX_BASIS, 12U}, /* the build limit: p = 51 */
};

#define N_HERD_CASES (sizeof herd_cases / sizeof herd_cases[0])

static herd_rls_config_t herd_cfg;
static herd_rls_state_t herd_st;

/* Animal a at sample t: on a circle of radius 100 + 4a m round (100, 0),
 * 0.003 turns per sample apart by 0.01 turns, plus jitter of up to
 * +-4 cm from an LCG of (a, t). */
static herd_pos_t herd_pos(unsigned a, unsigned t)
{
    fx30_t s;
    fx30_t c;
    herd_pos_t p;
    uint32_t x = (uint32_t)(a * 7919U + t * 104729U) * 1664525U + 1013904223U;
    int32_t r = (100 + 4 * (int32_t)a) * FX_ONE;
    fx_angle_t ang = (fx_angle_t)(t * 12884902U + a * 42949673U);
    fx_sincos(ang, &s, &c);
    p.e = (fx_t)(100 * FX_ONE + (((int64_t)c * r) >> 30) + (int32_t)((x >> 8) % 5243U) - 2621);
    p.n = (fx_t)((((int64_t)s * r) >> 30) + (int32_t)((x >> 16) % 5243U) - 2621);
    return p;
}

static int herd_setup(const herd_case_t *hc)
{
    unsigned j;
    int rc;
    memset(&herd_cfg, 0, sizeof herd_cfg);
    for (j = 0U; j < hc->n; j++) {
        herd_cfg.center[j].e = (fx_t)((int32_t)(j % 4U) * 100 - 50) * FX_ONE;
        herd_cfg.center[j].n = (fx_t)((int32_t)(j / 4U) * 100 - 150) * FX_ONE;
        herd_cfg.sigma[j] = FX_RATIO(200, 3);
    }
    herd_cfg.lambda = (int32_t)(((int64_t)999 << HERD_Q_LAMBDA) / 1000);
    herd_cfg.delta = FX_FROM_INT(10000);
    herd_cfg.dt = FX_ONE;
    herd_cfg.n_nb = (uint8_t)(hc->m - 1U);
    herd_cfg.n_basis = hc->n;
    rc = herd_rls_config_init(&herd_cfg);
    if (rc == HERD_OK) {
        rc = herd_rls_state_init(&herd_st, &herd_cfg);
    }
    return rc;
}

static uint64_t herd_hash(void)
{
    uint64_t h = HASH_SEED;
    unsigned p = herd_cfg.n_params;
    unsigned i;
    for (i = 0U; i < p; i++) {
        h = hash_u64(h, (uint64_t)herd_st.theta[i]);
    }
    for (i = 0U; i < p * (p + 1U) / 2U; i++) {
        h = hash_u64(h, (uint64_t)herd_st.P[i]);
    }
    return h;
}

/* Every case; the number of updates done. */
static unsigned herd_cases_run(cases_clock_t clock, int *bad)
{
    unsigned c;
    unsigned n = 0U;
    for (c = 0U; c < N_HERD_CASES; c++) {
        const herd_case_t *hc = &herd_cases[c];
        unsigned s;
        int rc = herd_setup(hc);
        if (rc != HERD_OK) {
            put_setup_error("herd ", c, rc);
            *bad = 1;
            continue;
        }
        put_str("herd c=");
        put_u64(c);
        put_key_i64(" m=", hc->m);
        put_key_i64(" n=", hc->n);
        put_key_i64(" p=", herd_cfg.n_params);
        put_key_i64(" steps=", hc->steps);
        line_flush();
        for (s = 0U; s < hc->steps; s++) {
            herd_pos_t own[3];
            herd_pos_t nb[HERD_MAX_NB];
            herd_rls_output_t out;
            uint32_t t0 = 0U;
            uint32_t t1 = 0U;
            unsigned j;
            for (j = 0U; j < 3U; j++) {
                own[j] = herd_pos(0U, s + j);
            }
            for (j = 1U; j < hc->m; j++) {
                nb[j - 1U] = herd_pos(j, s);
            }
            if (clock != 0) {
                t0 = clock();
            }
            rc = herd_rls_update(&herd_cfg, &herd_st, own, nb, &out);
            if (clock != 0) {
                t1 = clock();
            }
            put_str("hstep c=");
            put_u64(c);
            put_str(" s=");
            put_u64(s);
            put_key_i64(" rc=", rc);
            put_key_i64(" upd=", herd_st.updates);
            put_key_i64(" sat=", herd_st.sat);
            put_key_i64(" a=", herd_st.theta[0]);
            put_str(" th=");
            put_hex(herd_hash());
            line_flush();
            n++;
            if (clock != 0) {
                put_ticks("hticks", c, s, t1 - t0);
            }
        }
    }
    return n;
}
