/*
 * bench/arm7/cases.c - deterministic Algorithm 1 runs whose every output is
 * printed, for comparing one build of the core with another bit for bit:
 * the ARM7TDMI image (bench/arm7/main.c includes this file with
 * CASES_NO_MAIN defined) against the host build (this file's main, linked
 * with build/host/libcovctl.a); tests/firmware/test_arm7tdmi_run.py runs
 * both.
 *
 * Each case is a set-up of bench/bench_coverage.c (its layouts: a ring of
 * neighbours or a swarm in the Sec. 5.3.1 square, or the Sec. 4.8 start in
 * continuous mode), with the law, data weighting, cell grid, consensus
 * weighting and forgetting of the table below, and a few cov_step calls on
 * one state (cov_config_init, cov_state_init once per case): between steps
 * the robot moves (discrete mode: half-way to its waypoint; continuous mode:
 * to the waypoint, the step's exact flow) and measures the true phi where
 * it now is, and the neighbours' a-hat move a quarter of the way to the
 * robot's, so the learning state is carried through changing inputs.
 *
 * Output (integers in decimal, hashes in hex; the same formatting code on
 * both builds, so the lines compare as strings): per case a line
 *   case c=CASE layout=L nb=N pitch=PITCH rule=R law=LAW data_weight=W
 *        mode=MODE cell_grid=G weighting=W forget_shift=F steps=S move=M
 *        special=SP no_ahat=MASK pos=X,Y phi=PHI
 * (the configuration after the set-up), then one line per step:
 *   step c=CASE s=STEP rc=RC wp=X,Y ce=X,Y M=MASS A=CELL_AREA A2=GEO_AREA2
 *        gs=GRID_SQUARES pu=PITCH_USED fl=FLAGS nv=N_VORONOI vor=MASK
 *        nu=NU sat=SAT_STEP,SAT_TOTAL n=STEPS a=A_HAT,... w=WEIGHT,...
 *        e=EDGE_LEN,... cell=VERTICES,HASH st=HASH
 * (st hashes Lambda, lambda and prev_pos; cell the cell's vertices and
 * labels), then the H_alpha steps (ha_cases below), then the herd box's
 * recursive least squares cases (herd_cases.c: `herd` and `hstep` lines)
 * and `done cases=N steps=M halpha_steps=K herd_updates=U`.  The image also
 * prints, outside
 * those lines, the timer ticks of each step (main.c).
 *
 * Integer only, C99, no heap: the same code runs on both builds.
 */
#include <stdint.h>
#include <string.h>

#define BENCH_NO_MAIN
#define BENCH_NO_HA_MAIN
#include "../bench_halpha.c" /* bench_coverage.c and the H_alpha set-up */

/* The platform's output: one NUL-terminated string, written as it is. */
static void cases_write(const char *s);

/* An up-counting clock (timer ticks), or NULL: with one the steps are timed
 * and a `ticks` line follows each `step` line. */
typedef uint32_t (*cases_clock_t)(void);

#define KEEP 0xFFU /* cfg field left as the layout sets it */

enum case_special {
    SP_NONE = 0,
    SP_COINCIDENT = 1, /* neighbour 0 at the robot's position */
    SP_NB_OUTSIDE = 2, /* the last neighbour 0.3 m outside Q */
    SP_CORNER = 3,     /* the robot near Q's lower-left corner */
    SP_OUTSIDE = 4     /* the robot 0.06 m outside Q */
};

typedef struct {
    uint8_t layout;       /* BENCH_LAYOUT_* */
    uint8_t n_nb;
    uint16_t pitch_mm;
    uint8_t rule;         /* enum cov_integration */
    uint8_t law;          /* enum cov_law */
    uint8_t data_weight;  /* enum cov_data_weight */
    uint8_t cell_grid;
    uint8_t weighting;    /* enum cov_weighting or KEEP */
    uint8_t forget_shift; /* or KEEP */
    uint8_t steps;
    uint8_t move;         /* 1: the robot moves between steps */
    uint8_t special;      /* enum case_special */
    uint16_t radius_mm;   /* ring layout: radius */
    uint32_t no_ahat;     /* neighbours without an a-hat (bit j: input j) */
} arm7_case_t;

#define RING BENCH_LAYOUT_RING
#define SWARM BENCH_LAYOUT_SWARM
#define CH4 BENCH_LAYOUT_CH4
#define STRIPS COV_INTEGRATE_STRIPS
#define CENTRES COV_INTEGRATE_CENTRES
#define R620 BENCH_RING_RADIUS_MM
#define LMS COV_LAW_LMS
#define GRAD COV_LAW_GRADIENT
#define LSQ COV_LAW_LEAST_SQUARES
#define INST COV_LAW_INSTANT
#define UNIF COV_DATA_UNIFORM_FORGET
#define WIN COV_DATA_WINDOW
#define EXPO COV_DATA_EXPONENTIAL
#define SPEED COV_DATA_SPEED
#define EDGE COV_WEIGHT_EDGE_LENGTH

static const arm7_case_t cases[] = {
    /* layout, neighbours, pitch (mm), rule, law, data weighting, cell grid,
     * weighting, forget shift, steps, move, special, radius (mm), no a-hat */
    /* the 16-neighbour step, both rules, every law */
    {RING, 16, 20, STRIPS, LMS, UNIF, 0, KEEP, KEEP, 6, 1, SP_NONE, R620, 0},
    {RING, 16, 20, CENTRES, LMS, UNIF, 0, KEEP, KEEP, 6, 1, SP_NONE, R620, 0},
    {RING, 16, 20, STRIPS, GRAD, UNIF, 0, KEEP, KEEP, 4, 1, SP_NONE, R620, 0},
    {RING, 16, 20, CENTRES, LSQ, UNIF, 0, KEEP, KEEP, 4, 1, SP_NONE, R620, 0},
    {RING, 16, 20, STRIPS, INST, UNIF, 0, KEEP, KEEP, 4, 1, SP_NONE, R620, 0},
    /* data weightings, N_w = 4 or 8 steps so that the runs pass it */
    {RING, 16, 20, STRIPS, LMS, UNIF, 0, KEEP, 2, 8, 1, SP_NONE, R620, 0},
    {RING, 16, 20, STRIPS, LMS, WIN, 0, KEEP, 2, 8, 1, SP_NONE, R620, 0},
    {RING, 16, 20, CENTRES, LMS, EXPO, 0, KEEP, 2, 8, 1, SP_NONE, R620, 0},
    {RING, 16, 20, STRIPS, GRAD, SPEED, 0, KEEP, 3, 6, 1, SP_NONE, R620, 0},
    {SWARM, 4, 40, STRIPS, LSQ, EXPO, 0, KEEP, 2, 8, 1, SP_NONE, R620, 0},
    /* other swarms, pitches, weightings */
    {SWARM, 16, 20, STRIPS, LMS, UNIF, 0, KEEP, KEEP, 5, 1, SP_NONE, R620, 0},
    {SWARM, 16, 20, CENTRES, GRAD, UNIF, 0, KEEP, KEEP, 5, 1, SP_NONE, R620, 0},
    {SWARM, 12, 25, CENTRES, INST, UNIF, 0, EDGE, KEEP, 5, 1, SP_NONE, R620, 0},
    {RING, 8, 50, STRIPS, LMS, UNIF, 0, EDGE, KEEP, 5, 1, SP_NONE, R620, 0},
    {RING, 8, 10, CENTRES, LMS, UNIF, 0, KEEP, KEEP, 3, 0, SP_NONE, R620, 0},
    {RING, 16, 10, STRIPS, LMS, UNIF, 0, KEEP, KEEP, 4, 1, SP_NONE, 200, 0},
    {RING, 32, 20, STRIPS, LMS, UNIF, 0, KEEP, KEEP, 3, 1, SP_NONE, R620, 0},
    {RING, 16, 20, CENTRES, LMS, UNIF, 0, KEEP, KEEP, 4, 1, SP_NONE, R620, 0xAAAAU},
    {RING, 16, 20, STRIPS, LMS, UNIF, 7, KEEP, KEEP, 4, 1, SP_NONE, R620, 0},
    /* no neighbours at 5 mm: the cell spans more than COV_GRID_MAX columns */
    {RING, 0, 5, STRIPS, LMS, UNIF, 0, KEEP, KEEP, 3, 1, SP_NONE, R620, 0},
    {RING, 1, 30, CENTRES, LMS, UNIF, 0, KEEP, KEEP, 3, 1, SP_NONE, R620, 0},
    /* degenerate inputs */
    {RING, 6, 20, STRIPS, LMS, UNIF, 0, KEEP, KEEP, 2, 0, SP_COINCIDENT, R620, 0},
    {RING, 6, 20, CENTRES, LMS, UNIF, 0, KEEP, KEEP, 3, 1, SP_NB_OUTSIDE, R620, 0},
    {RING, 8, 20, STRIPS, GRAD, UNIF, 0, KEEP, KEEP, 5, 1, SP_CORNER, R620, 0},
    {RING, 8, 20, STRIPS, LMS, UNIF, 0, KEEP, KEEP, 3, 1, SP_OUTSIDE, R620, 0},
    /* Sec. 4.8, continuous mode: the 7 x 7 cell grid, both rules, all 19
     * neighbours, 16 of them with the speed weighting, the largest grid and
     * the pitch lattice */
    {CH4, 7, 10, STRIPS, LMS, UNIF, 7, KEEP, KEEP, 10, 1, SP_NONE, R620, 0},
    {CH4, 7, 10, CENTRES, LMS, UNIF, 7, KEEP, KEEP, 6, 1, SP_NONE, R620, 0},
    {CH4, 19, 10, STRIPS, LMS, UNIF, 7, KEEP, KEEP, 6, 1, SP_NONE, R620, 0},
    {CH4, 16, 10, STRIPS, LMS, SPEED, 7, KEEP, 3, 6, 1, SP_NONE, R620, 0x0101U},
    {CH4, 7, 10, STRIPS, LMS, UNIF, 16, KEEP, KEEP, 4, 1, SP_NONE, R620, 0},
    {CH4, 7, 20, CENTRES, LMS, EXPO, 0, KEEP, 2, 6, 1, SP_NONE, R620, 0},
};

#define N_CASES (sizeof cases / sizeof cases[0])

static bench_t bench;

/* ---------------------------------------------------------------- output */

static char line[2048];
static unsigned line_len;

static void put_str(const char *s)
{
    while (*s != '\0' && line_len + 1U < sizeof line) {
        line[line_len++] = *s++;
    }
    line[line_len] = '\0';
}

static void put_u64(uint64_t v)
{
    char digits[24];
    unsigned n = 0U;
    char one[2];
    do {
        digits[n++] = (char)('0' + (int)(v % 10U));
        v /= 10U;
    } while (v != 0U);
    one[1] = '\0';
    while (n > 0U) {
        one[0] = digits[--n];
        put_str(one);
    }
}

static void put_i64(int64_t v)
{
    if (v < 0) {
        put_str("-");
        put_u64((uint64_t)(-(v + 1)) + 1U);
    } else {
        put_u64((uint64_t)v);
    }
}

static void put_hex(uint64_t v)
{
    char buf[17];
    int k;
    unsigned i = 0U;
    int started = 0;
    for (k = 60; k >= 0; k -= 4) {
        unsigned d = (unsigned)(v >> (unsigned)k) & 0xFU;
        if (d != 0U || started || k == 0) {
            buf[i++] = "0123456789abcdef"[d];
            started = 1;
        }
    }
    buf[i] = '\0';
    put_str(buf);
}

static void put_key_i64(const char *key, int64_t v)
{
    put_str(key);
    put_i64(v);
}

static void put_pair(const char *key, int64_t x, int64_t y)
{
    put_key_i64(key, x);
    put_str(",");
    put_i64(y);
}

static void line_flush(void)
{
    put_str("\n");
    cases_write(line);
    line_len = 0U;
    line[0] = '\0';
}

/* FNV-1a over the little-endian bytes of v (by value, not memory layout). */
static uint64_t hash_u64(uint64_t h, uint64_t v)
{
    unsigned i;
    for (i = 0; i < 8U; i++) {
        h ^= (v >> (8U * i)) & 0xFFU;
        h *= 0x100000001B3ULL;
    }
    return h;
}

#define HASH_SEED 0xCBF29CE484222325ULL

static void put_step(unsigned c, unsigned s, int rc, const arm7_case_t *cs)
{
    const cov_output_t *o = &bench.out;
    const cov_state_t *st = &bench.st;
    const geo_poly_t *cell = &bench.work.cell;
    uint32_t vor = 0U;
    uint64_t h = HASH_SEED;
    unsigned j;
    put_str("step c=");
    put_u64(c);
    put_str(" s=");
    put_u64(s);
    put_key_i64(" rc=", rc);
    put_pair(" wp=", o->waypoint.x, o->waypoint.y);
    put_pair(" ce=", o->centroid.x, o->centroid.y);
    put_key_i64(" M=", o->mass);
    put_key_i64(" A=", o->cell_area);
    put_key_i64(" A2=", bench_cell_area2(&bench));
    put_key_i64(" gs=", o->grid_squares);
    put_key_i64(" pu=", o->pitch_used);
    put_str(" fl=");
    put_hex(o->flags);
    put_key_i64(" nv=", o->n_voronoi);
    for (j = 0; j < cs->n_nb; j++) {
        vor |= (uint32_t)(o->voronoi[j] != 0U) << j;
    }
    put_str(" vor=");
    put_hex(vor);
    put_key_i64(" nu=", o->nu);
    put_pair(" sat=", o->sat_step, st->sat);
    put_key_i64(" n=", st->steps);
    put_str(" a=");
    for (j = 0; j < bench.cfg.m; j++) {
        if (j > 0U) {
            put_str(",");
        }
        put_i64(st->a_hat[j]);
    }
    put_str(" w=");
    for (j = 0; j < cs->n_nb; j++) {
        if (j > 0U) {
            put_str(",");
        }
        put_i64(o->weight[j]);
    }
    put_str(" e=");
    for (j = 0; j < cs->n_nb; j++) {
        if (j > 0U) {
            put_str(",");
        }
        put_i64(o->edge_len[j]);
    }
    for (j = 0; j < cell->n; j++) {
        h = hash_u64(h, (uint64_t)(uint32_t)cell->v[j].x);
        h = hash_u64(h, (uint64_t)(uint32_t)cell->v[j].y);
        h = hash_u64(h, (uint64_t)(int64_t)cell->label[j]);
    }
    put_key_i64(" cell=", cell->n);
    put_str(",");
    put_hex(h);
    h = HASH_SEED;
    for (j = 0; j < COV_LAMBDA_LEN; j++) {
        h = hash_u64(h, (uint64_t)st->Lambda[j]);
    }
    for (j = 0; j < COV_MAX_BASIS; j++) {
        h = hash_u64(h, (uint64_t)st->lambda[j]);
    }
    h = hash_u64(h, (uint64_t)(uint32_t)st->prev_pos.x);
    h = hash_u64(h, (uint64_t)(uint32_t)st->prev_pos.y);
    put_str(" st=");
    put_hex(h);
    line_flush();
}

/* The configuration a case ran with (after its set-up). */
static void put_case(unsigned c, const arm7_case_t *cs)
{
    const cov_config_t *cfg = &bench.cfg;
    put_str("case c=");
    put_u64(c);
    put_key_i64(" layout=", cs->layout);
    put_key_i64(" nb=", cs->n_nb);
    put_key_i64(" pitch=", cfg->pitch);
    put_key_i64(" rule=", cfg->integration);
    put_key_i64(" law=", cfg->law);
    put_key_i64(" data_weight=", cfg->data_weight);
    put_key_i64(" mode=", cfg->mode);
    put_key_i64(" cell_grid=", cfg->cell_grid);
    put_key_i64(" weighting=", cfg->weighting);
    put_key_i64(" forget_shift=", cfg->forget_shift);
    put_key_i64(" steps=", cs->steps);
    put_key_i64(" move=", cs->move);
    put_key_i64(" special=", cs->special);
    put_str(" no_ahat=");
    put_hex(cs->no_ahat);
    put_pair(" pos=", bench.pos.x, bench.pos.y);
    put_key_i64(" phi=", bench.phi);
    line_flush();
}

/* ---------------------------------------------------------------- the runs */

/* The case's set-up; returns COV_OK or the set-up's error. */
static int case_setup(const arm7_case_t *cs)
{
    int rc;
    unsigned j;
    memset(&bench, 0, sizeof bench);
    bench.cfg.law = cs->law;
    bench.cfg.data_weight = cs->data_weight;
    bench.cfg.cell_grid = cs->cell_grid;
    rc = bench_setup(&bench, cs->n_nb, cs->pitch_mm, cs->rule, cs->layout, cs->radius_mm);
    if (rc != COV_OK) {
        return rc;
    }
    if (cs->weighting != KEEP || cs->forget_shift != KEEP) {
        if (cs->weighting != KEEP) {
            bench.cfg.weighting = cs->weighting;
        }
        if (cs->forget_shift != KEEP) {
            bench.cfg.forget_shift = cs->forget_shift;
        }
        rc = cov_config_init(&bench.cfg);
        if (rc == COV_OK) {
            rc = cov_state_init(&bench.st, &bench.cfg);
        }
        if (rc != COV_OK) {
            return rc;
        }
    }
    for (j = 0; j < cs->n_nb; j++) {
        if ((cs->no_ahat >> j) & 1U) {
            bench.nb[j].has_ahat = 0U;
        }
    }
    switch (cs->special) {
    case SP_COINCIDENT:
        bench.nb[0].pos = bench.pos;
        break;
    case SP_NB_OUTSIDE:
        bench.nb[cs->n_nb - 1U].pos.x = -bench_fx_mm(300);
        break;
    case SP_CORNER:
        bench.pos.x = bench_fx_mm(250);
        bench.pos.y = bench_fx_mm(180);
        break;
    case SP_OUTSIDE:
        bench.pos.x = -bench_fx_mm(60);
        bench.pos.y = bench_fx_mm(1300);
        break;
    default:
        break;
    }
    bench.phi = bench_true_phi(&bench.cfg, bench.pos, cs->layout);
    return COV_OK;
}

/* Between steps: the robot moves and measures again, the neighbours'
 * a-hat follow the robot's a quarter of the way. */
static void case_move(const arm7_case_t *cs)
{
    unsigned j;
    unsigned k;
    if (bench.cfg.mode == COV_MODE_CONTINUOUS) {
        bench.pos = bench.out.waypoint;
    } else {
        bench.pos.x += (fx_t)(((int64_t)bench.out.waypoint.x - bench.pos.x) / 2);
        bench.pos.y += (fx_t)(((int64_t)bench.out.waypoint.y - bench.pos.y) / 2);
    }
    bench.phi = bench_true_phi(&bench.cfg, bench.pos, cs->layout);
    for (j = 0; j < cs->n_nb; j++) {
        for (k = 0; k < bench.cfg.m; k++) {
            int64_t d = (int64_t)bench.st.a_hat[k] - bench.nb[j].a_hat[k];
            bench.nb[j].a_hat[k] += (fx_t)(d / 4);
        }
    }
}

/* ---------------------------------------------------------------- H_alpha */

/* H_alpha steps (covctl/halpha.h) on bench_halpha.c's set-ups: KIND (0..3;
 * 6 the adaptive step of covctl/halpha_adaptive.h, its state carried),
 * neighbours, pitch (mm), alpha (Q16.16; 0 keeps the kind's), range (mm;
 * 0 keeps HA_RANGE_MAX), steps (the robot moves to its waypoint, gain
 * 1/500, between them).  Printed per step:
 *   halpha c=CASE s=STEP kind=K rc=RC g=GX,GY wp=X,Y np=N_POINTS nu=N_USED
 *          used=MASK fl=FLAGS sat=SAT
 * and for the adaptive kind also  a=A_HAT,... k=KAPPA_0X,KAPPA_0Y nc=N_CONSENSUS */
typedef struct {
    uint8_t kind;
    uint8_t n_nb;
    uint16_t pitch_mm;
    int32_t alpha;
    uint16_t range_mm;
    uint8_t steps;
} ha_case_t;

static const ha_case_t ha_cases[] = {
    {0, 5, 100, 0, 0, 2},                   /* alpha = -1 */
    {1, 5, 100, 0, 0, 2},                   /* alpha = -20 */
    {0, 5, 100, -5 * 65536, 0, 2},          /* alpha = -5 */
    {0, 5, 100, -32768, 0, 2},              /* alpha = -1/2 */
    {0, 5, 100, 32768, 0, 2},               /* alpha = 1/2 */
    {2, 5, 100, 0, 0, 2},                   /* alpha = 1 */
    {0, 5, 100, 2 * 65536, 0, 2},           /* alpha = 2 */
    {0, 5, 100, 5 * 65536, 0, 2},           /* alpha = 5 */
    {0, 5, 100, -4096 * 65536, 0, 1},       /* alpha = -4096 */
    {0, 16, 80, 0, 900, 2},                 /* a communication range */
    {3, 16, 20, 0, 0, 3},                   /* the potential field */
    {3, 16, 20, 0, 700, 2},                 /* ... within a range */
    {6, 5, 100, 0, 0, 3},                   /* adaptive, alpha = -1 */
    {6, 5, 100, 2 * 65536, 0, 2},           /* adaptive, alpha = 2 */
    {6, 16, 80, 0, 900, 2},                 /* adaptive within a range */
};

#define N_HA_CASES (sizeof ha_cases / sizeof ha_cases[0])

static void put_ha_step(unsigned c, unsigned s, int rc, const ha_case_t *hs)
{
    const halpha_output_t *o =
        (hs->kind == BENCH_HA_ADAPT) ? &bench_ha.aout.step : &bench_ha.out;
    uint32_t used = 0U;
    unsigned j;
    put_str("halpha c=");
    put_u64(c);
    put_str(" s=");
    put_u64(s);
    put_key_i64(" kind=", hs->kind);
    put_key_i64(" rc=", rc);
    put_pair(" g=", o->grad[0], o->grad[1]);
    put_pair(" wp=", o->waypoint.x, o->waypoint.y);
    put_key_i64(" np=", o->n_points);
    put_key_i64(" nu=", o->n_used);
    for (j = 0; j < hs->n_nb; j++) {
        used |= (uint32_t)(o->used[j] != 0U) << j;
    }
    put_str(" used=");
    put_hex(used);
    put_str(" fl=");
    put_hex(o->flags);
    put_key_i64(" sat=", o->sat_step);
    if (hs->kind == BENCH_HA_ADAPT) {
        put_str(" a=");
        for (j = 0; j < bench_ha.cfg.m; j++) {
            if (j > 0U) {
                put_str(",");
            }
            put_i64(bench_ha.ast.a_hat[j]);
        }
        put_pair(" k=", bench_ha.aout.kappa[0][0], bench_ha.aout.kappa[0][1]);
        put_key_i64(" nc=", bench_ha.aout.n_consensus);
    }
    line_flush();
}

/* Every H_alpha case; returns the number of steps, *bad set on a set-up
 * error. */
static unsigned ha_run(int *bad)
{
    unsigned c;
    unsigned n_steps = 0U;
    for (c = 0; c < N_HA_CASES; c++) {
        const ha_case_t *hs = &ha_cases[c];
        unsigned s;
        int rc;
        memset(&bench, 0, sizeof bench);
        rc = bench_ha_setup(&bench, hs->n_nb, hs->pitch_mm, hs->kind, BENCH_LAYOUT_SWARM,
                            BENCH_RING_RADIUS_MM);
        if (rc == 0) {
            /* a small gain: phi peaks at ~230 here, the gradient at ~10 */
            bench_ha.cfg.gain = FX_RATIO(1, 500);
            if (hs->alpha != 0) {
                bench_ha.cfg.alpha = hs->alpha;
            }
            if (hs->range_mm != 0U) {
                bench_ha.cfg.range = bench_fx_mm(hs->range_mm);
            }
            rc = halpha_config_init(&bench_ha.cfg, &bench.cfg);
        }
        if (rc != 0) {
            put_str("setup_error halpha c=");
            put_u64(c);
            put_key_i64(" rc=", rc);
            line_flush();
            *bad = 1;
            continue;
        }
        for (s = 0; s < hs->steps; s++) {
            rc = bench_ha_step(&bench);
            put_ha_step(c, s, rc, hs);
            n_steps++;
            bench.pos = (hs->kind == BENCH_HA_ADAPT) ? bench_ha.aout.step.waypoint
                                                     : bench_ha.out.waypoint;
        }
    }
    return n_steps;
}

/* Every case; 0 when every set-up succeeded (a step's error is printed as
 * its rc and compared like the rest). */
/* A `ticks` line (kind "ticks" or "hticks"): the timer ticks of one step. */
static void put_ticks(const char *kind, unsigned c, unsigned s, uint32_t t)
{
    put_str(kind);
    put_str(" c=");
    put_u64(c);
    put_str(" s=");
    put_u64(s);
    put_str(" t=");
    put_u64(t);
    line_flush();
}

/* `setup_error` line of a case that did not set up (what: "" or "herd "). */
static void put_setup_error(const char *what, unsigned c, int rc)
{
    put_str("setup_error ");
    put_str(what);
    put_str("c=");
    put_u64(c);
    put_key_i64(" rc=", rc);
    line_flush();
}

#include "herd_cases.c"

static int cases_run(cases_clock_t clock)
{
    unsigned c;
    unsigned n_steps = 0U;
    unsigned n_ha;
    unsigned n_herd;
    int bad = 0;
    for (c = 0; c < N_CASES; c++) {
        const arm7_case_t *cs = &cases[c];
        unsigned s;
        int rc = case_setup(cs);
        if (rc != COV_OK) {
            put_setup_error("", c, rc);
            bad = 1;
            continue;
        }
        put_case(c, cs);
        for (s = 0; s < cs->steps; s++) {
            uint32_t t0 = 0U;
            uint32_t t1 = 0U;
            if (clock != 0) {
                t0 = clock();
            }
            rc = bench_step(&bench);
            if (clock != 0) {
                t1 = clock();
            }
            put_step(c, s, rc, cs);
            n_steps++;
            if (clock != 0) {
                put_ticks("ticks", c, s, t1 - t0);
            }
            if (cs->move) {
                case_move(cs);
            }
        }
    }
    n_ha = ha_run(&bad);
    n_herd = herd_cases_run(clock, &bad);
    put_str("done cases=");
    put_u64(N_CASES);
    put_str(" steps=");
    put_u64(n_steps);
    put_str(" halpha_steps=");
    put_u64(n_ha);
    put_str(" herd_updates=");
    put_u64(n_herd);
    line_flush();
    return bad;
}

#ifndef CASES_NO_MAIN
#include <stdio.h>

static void cases_write(const char *s)
{
    (void)fputs(s, stdout);
}

int main(void)
{
    return cases_run(0);
}
#endif /* CASES_NO_MAIN */
