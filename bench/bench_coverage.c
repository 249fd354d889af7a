/*
 * bench/bench_coverage.c - cost of one Algorithm 1 step (cov_step).
 *
 * A host benchmark, not firmware.  It sets up the thesis Sec. 5.3.1
 * configuration (2.44 m square, 3 x 3 Gaussians at the centres of a 3 x 3
 * grid, sigma 0.37 m, gamma 0.05, zeta 0.1, a_min 1, binary weighting,
 * forget_shift 12), puts one robot near the middle and n neighbours around
 * it, and calls cov_step 1 + K times with the same inputs (the state learns,
 * the cell stays).  Only cov_step is meant to be measured:
 *
 *   valgrind --tool=callgrind --toggle-collect=cov_step \
 *       build/bench/bench_coverage 16 20 strips 20
 *
 * collects the instructions executed inside cov_step (and its callees) over
 * all its calls; divide by `calls=` from the output.  Everything else here
 * (set-up, the true phi, printing) runs outside cov_step.
 *
 * Layouts:
 *   ring   the n neighbours on a ring around the robot (radius ~0.62 m by
 *          default, with a small deterministic jitter in angle and radius),
 *          so that (nearly) all of them are Voronoi neighbours and the cell
 *          is an n-gon of ~0.3-0.4 m^2, the area of one robot's share of the
 *          2.44 m square in a 16-robot swarm (5.95 m^2 / 16 = 0.37 m^2).
 *   swarm  the n neighbours are the other robots of an (n + 1)-robot swarm
 *          spread uniformly over the square (deterministic pseudo-random
 *          points with a minimum spacing), the robot near the middle.
 *   ch4    not Sec. 5.3.1 but the continuous-time set-up of Sec. 4.8
 *          (hil/scenarios/ch4-consensus.toml): the unit square, 3 x 3
 *          Gaussians at the centres of a 3 x 3 grid, sigma 0.18 m, true
 *          a = 100 on the lower-left and upper-right ones and a_min = 0.1,
 *          mode COV_MODE_CONTINUOUS with k_gain 3, gamma 100, zeta 50,
 *          edge-length weights, dt 0.01 s, forget_shift 12, and the cell
 *          summed on a CELL_GRID x CELL_GRID grid (7 by default).  The 20
 *          robots stand at that scenario's start positions (seed 1, listed
 *          below); the robot is its robot 7 (at (0.311, 0.455) m, the nearest
 *          the middle; a cell of 0.047 m^2, the mean is 1/20), and the n
 *          neighbours are, in order, its BENCH_CH4_DELAUNAY Delaunay
 *          neighbours, then the other robots (n <= 19; n = 7 gives exactly
 *          the robots that bound its cell).  PITCH_MM is cfg.pitch (the
 *          scenario's 10; the cell grid does not use it), RADIUS_MM is
 *          ignored.  Needs a core built with COV_WITH_CONTINUOUS 1 (the
 *          default).
 *
 * Usage: bench_coverage N_NEIGHBOURS PITCH_MM RULE REPS
 *            [LAYOUT [RADIUS_MM [LAW [DATA_WEIGHT [CELL_GRID]]]]]
 *   RULE       strips | centres (or 0 | 1, enum cov_integration)
 *   LAYOUT     ring (default) | swarm | ch4
 *   RADIUS_MM  the ring's radius, or - for the default (620)
 *   LAW        lms (default) | gradient | least_squares | instant (or 0..3,
 *              enum cov_law); least_squares needs a core built with
 *              COV_WITH_LEAST_SQUARES 1 (the default)
 *   DATA_WEIGHT  uniform_forget (default) | window | exponential, or the
 *              number of an enum cov_data_weight value (0..9; the core
 *              rejects one it does not know), or - for the default
 *   CELL_GRID  cfg.cell_grid: 0 (the pitch lattice; the default for ring
 *              and swarm) or 2..16 (n x n points per cell; 7, the default
 *              for ch4), or - for the default
 *
 * Integer only (it is built with -mgeneral-regs-only like the core), so the
 * set-up part is shared with the Cortex-M3 image (bench/arm/main.c includes
 * this file with BENCH_NO_MAIN defined).
 */
#ifndef BENCH_COVERAGE_C
#define BENCH_COVERAGE_C /* included by bench/arm/main.c and bench/bench_halpha.c */

#include <stdint.h>

#include "covctl/coverage.h"

#define BENCH_ENV_MM 2440
#define BENCH_MARGIN_MM 50
#define BENCH_RING_RADIUS_MM 620
#define BENCH_LAYOUT_RING 0
#define BENCH_LAYOUT_SWARM 1
#define BENCH_LAYOUT_CH4 2

/* Sec. 4.8 (layout ch4): robots, the measuring robot, its Delaunay
 * neighbours, the default cell grid. */
#define BENCH_CH4_ROBOTS 20
#define BENCH_CH4_SELF 7
#define BENCH_CH4_DELAUNAY 7
#define BENCH_CH4_CELL_GRID 7

/* x / 1000 m in Q16.16, rounded to nearest (x >= 0 or < 0). */
static fx_t bench_fx_mm(int64_t mm)
{
    int64_t num = mm * FX_ONE;
    return (fx_t)((num >= 0) ? (num + 500) / 1000 : -((-num + 500) / 1000));
}

/* ---------------------------------------------------------------- helpers */

static uint32_t bench_rng_state = 0x9E3779B9U;

static uint32_t bench_rand(void)
{
    uint32_t x = bench_rng_state;
    x ^= x << 13;
    x ^= x >> 17;
    x ^= x << 5;
    bench_rng_state = x;
    return x;
}

/* Uniform-ish integer in [-span, span]. */
static int32_t bench_rand_sym(int32_t span)
{
    return (int32_t)(bench_rand() % (uint32_t)(2 * span + 1)) - span;
}

/* cos and sin of `turn` (2^32 = one full turn) in Q30, by quadrant reduction
 * and Taylor series on [0, pi/2) in Q30 (error a few LSB of Q30). */
static void bench_cos_sin(uint32_t turn, int64_t *c, int64_t *s)
{
    const int64_t half_pi_q30 = 1686629713LL; /* pi/2 * 2^30 */
    const int64_t one = (int64_t)1 << 30;
    unsigned quadrant = (unsigned)(turn >> 30);
    int64_t r = (int64_t)(turn & 0x3FFFFFFFU);     /* Q30 of a quarter turn */
    int64_t x = (r * half_pi_q30) >> 30;           /* radians, Q30 */
    int64_t x2 = (x * x) >> 30;
    int64_t ts = x;   /* current sin term */
    int64_t tc = one; /* current cos term */
    int64_t sn = 0;
    int64_t cs = 0;
    int64_t n;
    for (n = 1; n < 30 && (ts != 0 || tc != 0); n += 2) {
        sn += ts;
        cs += tc;
        ts = -((ts * x2) >> 30) / ((n + 1) * (n + 2));
        tc = -((tc * x2) >> 30) / (n * (n + 1));
    }
    switch (quadrant) {
    case 0U:
        *c = cs;
        *s = sn;
        break;
    case 1U:
        *c = -sn;
        *s = cs;
        break;
    case 2U:
        *c = -cs;
        *s = -sn;
        break;
    default:
        *c = sn;
        *s = -cs;
        break;
    }
}

/* ---------------------------------------------------------------- set-up */

typedef struct {
    cov_config_t cfg;
    cov_state_t st;
    cov_work_t work;
    cov_output_t out;
    cov_neighbour_t nb[COV_MAX_NEIGHBOURS];
    unsigned n_nb;
    cov_vec_t pos;
    fx_t phi;
} bench_t;

/* Thesis Sec. 5.3.1 configuration at the given pitch and rule.  The
 * learning law and data weighting (cfg->law, cfg->data_weight) are the
 * caller's: bench_config leaves them as they are (0, the defaults, in the
 * static bench_t), so that the Cortex-M3 image sets the law outside the
 * code it measures (bench/arm/main.c). */
static int bench_config(cov_config_t *cfg, int32_t pitch_mm, unsigned rule)
{
    unsigned ix;
    unsigned iy;
    cfg->n_env = 4U;
    cfg->env[0].x = 0;
    cfg->env[0].y = 0;
    cfg->env[1].x = bench_fx_mm(BENCH_ENV_MM);
    cfg->env[1].y = 0;
    cfg->env[2].x = bench_fx_mm(BENCH_ENV_MM);
    cfg->env[2].y = bench_fx_mm(BENCH_ENV_MM);
    cfg->env[3].x = 0;
    cfg->env[3].y = bench_fx_mm(BENCH_ENV_MM);
    cfg->m = 9U;
    for (iy = 0; iy < 3U; iy++) {
        for (ix = 0; ix < 3U; ix++) {
            unsigned j = 3U * iy + ix;
            /* centre of grid square: (k + 1/2) * 2.44 / 3 m, rounded */
            int64_t nx = (int64_t)(2U * ix + 1U) * BENCH_ENV_MM * FX_ONE;
            int64_t ny = (int64_t)(2U * iy + 1U) * BENCH_ENV_MM * FX_ONE;
            cfg->mu[j].x = (fx_t)((nx + 3000) / 6000);
            cfg->mu[j].y = (fx_t)((ny + 3000) / 6000);
            cfg->sigma[j] = bench_fx_mm(370);
        }
    }
    cfg->gamma = FX_RATIO(5, 100) + 1;  /* round(0.05 * 2^16) = 3277 */
    cfg->zeta = FX_RATIO(10, 100) + 1;  /* round(0.1 * 2^16) = 6554 */
    cfg->a_min = FX_ONE;
    cfg->pitch = bench_fx_mm(pitch_mm);
    cfg->weighting = (uint8_t)COV_WEIGHT_BINARY;
    cfg->forget_shift = 12U;
    cfg->integration = (uint8_t)rule;
    return cov_config_init(cfg);
}

/* The start positions of hil/scenarios/ch4-consensus.toml (seed 1: 20
 * uniform draws at least 0.02 m inside the unit square), in micrometres. */
static const int32_t bench_ch4_um[BENCH_CH4_ROBOTS][2] = {
    {511349, 932445}, {158393, 930703}, {319358, 426393}, {814594, 412831},
    {547610, 46457},  {743373, 536618}, {336542, 776892}, {311067, 455358},
    {148680, 406988}, {215317, 271821}, {740350, 289192}, {485783, 961508},
    {943191, 715798}, {539578, 285816}, {174226, 951128}, {515426, 131231},
    {618550, 765616}, {608483, 900606}, {58009, 527446},  {460962, 79856}};

/* The order of the other robots as neighbours of robot BENCH_CH4_SELF: its
 * Delaunay neighbours first (scipy.spatial.Delaunay of the positions), then
 * the rest. */
static const uint8_t bench_ch4_order[BENCH_CH4_ROBOTS - 1] = {2,  5,  6,  8,  13, 16, 18,
                                                              0,  1,  3,  4,  9,  10, 11,
                                                              12, 14, 15, 17, 19};

/* x / 10^6 m in Q16.16, rounded to nearest (x >= 0). */
static fx_t bench_fx_um(int64_t um)
{
    return (fx_t)((um * FX_ONE + 500000) / 1000000);
}

/* Thesis Sec. 4.8 configuration (hil/scenarios/ch4-consensus.toml) at the
 * given pitch and rule; law, data weighting and cell_grid are the caller's
 * as in bench_config. */
static int bench_config_ch4(cov_config_t *cfg, int32_t pitch_mm, unsigned rule)
{
    unsigned ix;
    unsigned iy;
    cfg->n_env = 4U;
    cfg->env[0].x = 0;
    cfg->env[0].y = 0;
    cfg->env[1].x = FX_ONE;
    cfg->env[1].y = 0;
    cfg->env[2].x = FX_ONE;
    cfg->env[2].y = FX_ONE;
    cfg->env[3].x = 0;
    cfg->env[3].y = FX_ONE;
    cfg->m = 9U;
    for (iy = 0; iy < 3U; iy++) {
        for (ix = 0; ix < 3U; ix++) {
            unsigned j = 3U * iy + ix;
            /* centre of grid square: (k + 1/2) / 3 m, rounded */
            cfg->mu[j].x = (fx_t)(((int64_t)(2U * ix + 1U) * FX_ONE + 3) / 6);
            cfg->mu[j].y = (fx_t)(((int64_t)(2U * iy + 1U) * FX_ONE + 3) / 6);
            cfg->sigma[j] = bench_fx_mm(180);
        }
    }
    cfg->gamma = FX_FROM_INT(100);
    cfg->zeta = FX_FROM_INT(50);
    cfg->a_min = FX_RATIO(1, 10) + 1; /* round(0.1 * 2^16) = 6554 */
    cfg->pitch = bench_fx_mm(pitch_mm);
    cfg->weighting = (uint8_t)COV_WEIGHT_EDGE_LENGTH;
    cfg->forget_shift = 12U;
    cfg->integration = (uint8_t)rule;
    cfg->mode = (uint8_t)COV_MODE_CONTINUOUS;
#if COV_WITH_CONTINUOUS
    cfg->dt = FX_RATIO(1, 100); /* round(0.01 * 2^16) = 655 */
    cfg->k_gain = FX_FROM_INT(3);
#endif
    return cov_config_init(cfg);
}

/* The true phi at q: Sec. 5.3.1 (a = 200 on the lower-right and upper-left
 * Gaussians, 1 elsewhere), or Sec. 4.8 (a = 100 on the lower-left and
 * upper-right ones, a_min = 0.1 elsewhere). */
static fx_t bench_true_phi(const cov_config_t *cfg, cov_vec_t q, unsigned layout)
{
    fx_t a[COV_MAX_BASIS];
    unsigned j;
    uint32_t sat = 0U;
    for (j = 0; j < COV_MAX_BASIS; j++) {
        if (layout == BENCH_LAYOUT_CH4) {
            a[j] = (j == 0U || j == 8U) ? FX_FROM_INT(100) : cfg->a_min;
        } else {
            a[j] = (j == 2U || j == 6U) ? FX_FROM_INT(200) : FX_ONE;
        }
    }
    return cov_phi_hat(cfg, a, q, &sat);
}

static void bench_neighbour_ahat(cov_neighbour_t *nb, unsigned j)
{
    unsigned k;
    nb->has_ahat = 1U;
    for (k = 0; k < COV_MAX_BASIS; k++) {
        /* a_min plus a deterministic spread of 0..4.5 */
        nb->a_hat[k] = (k < 9U) ? FX_ONE + (fx_t)(((j * 7U + k * 3U) % 10U) * (FX_ONE / 2)) : 0;
    }
}

static void bench_ring(bench_t *b, unsigned n, int32_t radius_mm)
{
    unsigned j;
    int64_t r_q16 = bench_fx_mm(radius_mm);
    for (j = 0; j < n; j++) {
        /* evenly spaced, offset by half a step, jitter +-1/16 of the spacing
         * in angle and +-4 % in radius */
        uint32_t spacing = (uint32_t)(((uint64_t)1 << 32) / n);
        uint32_t turn = spacing * j + spacing / 2U +
                        (uint32_t)bench_rand_sym((int32_t)(spacing / 16U));
        int64_t rj = r_q16 + (r_q16 * bench_rand_sym(40)) / 1000;
        int64_t c;
        int64_t s;
        bench_cos_sin(turn, &c, &s);
        b->nb[j].pos.x = b->pos.x + (fx_t)((rj * c) >> 30);
        b->nb[j].pos.y = b->pos.y + (fx_t)((rj * s) >> 30);
        bench_neighbour_ahat(&b->nb[j], j);
    }
}

static void bench_swarm(bench_t *b, unsigned n)
{
    /* minimum spacing^2 = A / (2 (n + 1)) (about 0.42 m for 17 robots),
     * relaxed by 10 % whenever 2000 tries fail */
    int64_t env = bench_fx_mm(BENCH_ENV_MM);
    int64_t margin = bench_fx_mm(BENCH_MARGIN_MM);
    int64_t span = env - 2 * margin;
    int64_t dmin2 = (env * env) / (2 * ((int64_t)n + 1));
    unsigned j;
    for (j = 0; j < n; j++) {
        unsigned tries = 0U;
        for (;;) {
            cov_vec_t p;
            unsigned k;
            int ok = 1;
            int64_t dx;
            int64_t dy;
            p.x = (fx_t)(margin + (int64_t)(bench_rand() % (uint32_t)span));
            p.y = (fx_t)(margin + (int64_t)(bench_rand() % (uint32_t)span));
            dx = (int64_t)p.x - b->pos.x;
            dy = (int64_t)p.y - b->pos.y;
            ok = (dx * dx + dy * dy >= dmin2);
            for (k = 0; ok && k < j; k++) {
                dx = (int64_t)p.x - b->nb[k].pos.x;
                dy = (int64_t)p.y - b->nb[k].pos.y;
                ok = (dx * dx + dy * dy >= dmin2);
            }
            if (ok) {
                b->nb[j].pos = p;
                break;
            }
            if (++tries >= 2000U) {
                tries = 0U;
                dmin2 = (dmin2 * 81) / 100;
            }
        }
        bench_neighbour_ahat(&b->nb[j], j);
    }
}

/* Sec. 4.8: robot BENCH_CH4_SELF and the first n others of bench_ch4_order. */
static void bench_ch4(bench_t *b, unsigned n)
{
    unsigned j;
    b->pos.x = bench_fx_um(bench_ch4_um[BENCH_CH4_SELF][0]);
    b->pos.y = bench_fx_um(bench_ch4_um[BENCH_CH4_SELF][1]);
    for (j = 0; j < n; j++) {
        unsigned r = bench_ch4_order[j];
        b->nb[j].pos.x = bench_fx_um(bench_ch4_um[r][0]);
        b->nb[j].pos.y = bench_fx_um(bench_ch4_um[r][1]);
        bench_neighbour_ahat(&b->nb[j], j);
    }
}

/* Fills b (b->cfg.law, b->cfg.data_weight and b->cfg.cell_grid as the
 * caller set them); returns COV_OK or the cov_error of cov_config_init /
 * cov_state_init (COV_ERR_LAW for an unknown law or one the core was built
 * without; COV_ERR_MODE, COV_ERR_CELL_GRID for a core without the
 * continuous mode), or -1 for bad arguments.  The law changes nothing else
 * of the set-up. */
static int bench_setup(bench_t *b, unsigned n_nb, int32_t pitch_mm, unsigned rule,
                       unsigned layout, int32_t radius_mm)
{
    int rc;
    if (n_nb > COV_MAX_NEIGHBOURS || pitch_mm <= 0 || rule > 1U || layout > 2U ||
        (layout == BENCH_LAYOUT_CH4 && n_nb > BENCH_CH4_ROBOTS - 1U)) {
        return -1;
    }
    bench_rng_state = 0x9E3779B9U;
    rc = (layout == BENCH_LAYOUT_CH4) ? bench_config_ch4(&b->cfg, pitch_mm, rule)
                                      : bench_config(&b->cfg, pitch_mm, rule);
    if (rc != COV_OK) {
        return rc;
    }
    rc = cov_state_init(&b->st, &b->cfg);
    if (rc != COV_OK) {
        return rc;
    }
    /* near the middle, off the basis centre */
    b->pos.x = bench_fx_mm(BENCH_ENV_MM / 2 + 13);
    b->pos.y = bench_fx_mm(BENCH_ENV_MM / 2 - 7);
    b->n_nb = n_nb;
    if (layout == BENCH_LAYOUT_RING) {
        bench_ring(b, n_nb, radius_mm);
    } else if (layout == BENCH_LAYOUT_SWARM) {
        bench_swarm(b, n_nb);
    } else {
        bench_ch4(b, n_nb);
    }
    b->phi = bench_true_phi(&b->cfg, b->pos, layout);
    return COV_OK;
}

/* Twice the area of the cell the last step used (Q32.32 m^2), from the
 * polygon itself so that it does not depend on cov_output_t's formats. */
static int64_t bench_cell_area2(const bench_t *b)
{
    return geo_area2(&b->work.cell);
}

/* One step (the measured call).  With the speed data weighting the robot
 * is made to have come half a pitch (omega = 1/4, every sample product
 * weighted), as a moving robot's step; the inputs and the cell are the same. */
static int bench_step(bench_t *b)
{
    if (b->cfg.data_weight == COV_DATA_SPEED) {
        b->st.prev_pos.x = b->pos.x - b->cfg.pitch / 2;
        b->st.prev_pos.y = b->pos.y;
    }
    return cov_step(&b->cfg, &b->st, &b->work, b->pos, b->phi, b->nb, b->n_nb, &b->out);
}

#ifndef BENCH_NO_MAIN
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static bench_t bench;

/* Q32.32 as a decimal with 6 places, without floating point. */
static void print_q32(const char *key, int64_t v)
{
    uint64_t mag = (v < 0) ? (uint64_t)(-(v + 1)) + 1U : (uint64_t)v;
    uint64_t whole = mag >> 32;
    uint64_t micro = ((mag & 0xFFFFFFFFU) * 1000000U + (1U << 31)) >> 32;
    if (micro >= 1000000U) {
        whole++;
        micro -= 1000000U;
    }
    printf("%s=%s%llu.%06llu\n", key, (v < 0) ? "-" : "", (unsigned long long)whole,
           (unsigned long long)micro);
}

/* Q16.16 as a decimal with 6 places, without floating point. */
static void print_q16(const char *key, int64_t v)
{
    int64_t mag = (v < 0) ? -v : v;
    int64_t micro = (mag * 1000000 + FX_ONE / 2) / FX_ONE;
    printf("%s=%s%lld.%06lld\n", key, (v < 0) ? "-" : "", (long long)(micro / 1000000),
           (long long)(micro % 1000000));
}

static const char *const law_names[] = {"lms", "gradient", "least_squares", "instant"};
static const char *const data_weight_names[] = {"uniform_forget", "window", "exponential",
                                                 "speed"};
static const char *const layout_names[] = {"ring", "swarm", "ch4"};

static int usage(const char *prog)
{
    fprintf(stderr,
            "usage: %s N_NEIGHBOURS PITCH_MM strips|centres REPS [ring|swarm|ch4 [RADIUS_MM|- "
            "[lms|gradient|least_squares|instant [DATA_WEIGHT|- [CELL_GRID|-]]]]]\n",
            prog);
    return 2;
}

/* enum cov_data_weight of a name or a number 0..9, or -1. */
static int parse_data_weight(const char *s)
{
    unsigned k;
    for (k = 0; k < sizeof data_weight_names / sizeof data_weight_names[0]; k++) {
        if (strcmp(s, data_weight_names[k]) == 0) {
            return (int)k;
        }
    }
    return (s[0] >= '0' && s[0] <= '9' && s[1] == '\0') ? s[0] - '0' : -1;
}

/* enum cov_law of a name or its number, or -1. */
static int parse_law(const char *s)
{
    unsigned k;
    for (k = 0; k < sizeof law_names / sizeof law_names[0]; k++) {
        if (strcmp(s, law_names[k]) == 0 || (s[0] == (char)('0' + k) && s[1] == '\0')) {
            return (int)k;
        }
    }
    return -1;
}

int main(int argc, char **argv)
{
    long n_nb;
    long pitch_mm;
    long reps;
    long radius_mm = BENCH_RING_RADIUS_MM;
    unsigned rule;
    unsigned layout = BENCH_LAYOUT_RING;
    int law = COV_LAW_LMS;
    int data_weight = COV_DATA_UNIFORM_FORGET;
    long cell_grid = -1; /* the layout's default */
    long k;
    int rc;
    unsigned j;

    if (argc < 5 || argc > 10) {
        return usage(argv[0]);
    }
    n_nb = strtol(argv[1], 0, 10);
    pitch_mm = strtol(argv[2], 0, 10);
    if (strcmp(argv[3], "strips") == 0 || strcmp(argv[3], "0") == 0) {
        rule = COV_INTEGRATE_STRIPS;
    } else if (strcmp(argv[3], "centres") == 0 || strcmp(argv[3], "1") == 0) {
        rule = COV_INTEGRATE_CENTRES;
    } else {
        return usage(argv[0]);
    }
    reps = strtol(argv[4], 0, 10);
    if (argc >= 6) {
        if (strcmp(argv[5], "ring") == 0) {
            layout = BENCH_LAYOUT_RING;
        } else if (strcmp(argv[5], "swarm") == 0) {
            layout = BENCH_LAYOUT_SWARM;
        } else if (strcmp(argv[5], "ch4") == 0) {
            layout = BENCH_LAYOUT_CH4;
        } else {
            return usage(argv[0]);
        }
    }
    if (argc >= 7 && strcmp(argv[6], "-") != 0) {
        radius_mm = strtol(argv[6], 0, 10);
    }
    if (argc >= 8) {
        law = parse_law(argv[7]);
        if (law < 0) {
            return usage(argv[0]);
        }
    }
    if (argc >= 9 && strcmp(argv[8], "-") != 0) {
        data_weight = parse_data_weight(argv[8]);
        if (data_weight < 0) {
            return usage(argv[0]);
        }
    }
    if (argc >= 10 && strcmp(argv[9], "-") != 0) {
        cell_grid = strtol(argv[9], 0, 10);
        if (cell_grid < 0 || cell_grid > 255) {
            return usage(argv[0]);
        }
    }
    if (cell_grid < 0) {
        cell_grid = (layout == BENCH_LAYOUT_CH4) ? BENCH_CH4_CELL_GRID : 0;
    }
    if (n_nb < 0 || n_nb > COV_MAX_NEIGHBOURS || pitch_mm <= 0 || pitch_mm > 2440 || reps < 1 ||
        radius_mm <= 0 || radius_mm > 1200) {
        return usage(argv[0]);
    }
    bench.cfg.law = (uint8_t)law;
    bench.cfg.data_weight = (uint8_t)data_weight;
    bench.cfg.cell_grid = (uint8_t)cell_grid;
    rc = bench_setup(&bench, (unsigned)n_nb, (int32_t)pitch_mm, rule, layout,
                     (int32_t)radius_mm);
    if (rc != COV_OK) {
        fprintf(stderr, "set-up failed: %d\n", rc);
        return 1;
    }
    /* 1 warm-up + reps measured; callgrind collects all of them */
    for (k = 0; k < 1 + reps; k++) {
        rc = bench_step(&bench);
        if (rc != COV_OK) {
            fprintf(stderr, "cov_step failed: %d\n", rc);
            return 1;
        }
    }
    printf("neighbours=%ld\n", n_nb);
    printf("layout=%s\n", layout_names[layout]);
    printf("pitch_mm=%ld\n", pitch_mm);
    printf("rule=%s\n", (rule == COV_INTEGRATE_STRIPS) ? "strips" : "centres");
    printf("law=%s\n", law_names[law]);
    /* only when not the defaults, so that the older command lines print
     * what they did */
    if (data_weight != COV_DATA_UNIFORM_FORGET) {
        printf("data_weight=%d\n", data_weight);
    }
    if (bench.cfg.mode != COV_MODE_DISCRETE || cell_grid != 0) {
        printf("mode=%s\n", (bench.cfg.mode == COV_MODE_CONTINUOUS) ? "continuous" : "discrete");
        printf("cell_grid=%ld\n", cell_grid);
    }
    printf("calls=%ld\n", 1 + reps);
    printf("measured=%ld\n", reps);
    print_q32("cell_area_m2", bench_cell_area2(&bench) / 2);
    printf("grid_squares=%lu\n", (unsigned long)bench.out.grid_squares);
    print_q16("pitch_used_m", bench.out.pitch_used);
    printf("cell_vertices=%u\n", (unsigned)bench.work.cell.n);
    printf("n_voronoi=%u\n", (unsigned)bench.out.n_voronoi);
    printf("flags=0x%lx\n", (unsigned long)bench.out.flags);
    print_q16("waypoint_x", bench.out.waypoint.x);
    print_q16("waypoint_y", bench.out.waypoint.y);
    print_q16("pos_x", bench.pos.x);
    print_q16("pos_y", bench.pos.y);
    for (j = 0; j < bench.n_nb; j++) {
        printf("nb%u=%ld,%ld voronoi=%u\n", j, (long)bench.nb[j].pos.x, (long)bench.nb[j].pos.y,
               (unsigned)bench.out.voronoi[j]);
    }
    return 0;
}
#endif /* BENCH_NO_MAIN */

#endif /* BENCH_COVERAGE_C */
