/*
 * bench/bench_halpha.c - cost of one H_alpha step (covctl/halpha.h) beside
 * the Voronoi step and Algorithm 1's step, on the same robot and neighbours.
 *
 * A host benchmark, not firmware.  The set-up is bench_coverage.c's (the
 * Sec. 5.3.1 configuration: 2.44 m square, 3 x 3 Gaussians of sigma 0.37 m,
 * the pitch given; layout swarm: the robot near the middle of an
 * (n + 1)-robot swarm), with phi = K(q)^T a for Sec. 5.3.1's true a (200 on
 * the lower-right and upper-left Gaussians, 1 elsewhere).  KIND:
 *   0  H_alpha, alpha = -1 (minimum variance)
 *   1  H_alpha, alpha = -20 (near Voronoi)
 *   2  H_alpha, alpha = 1 (w = 1: no powers, no neighbours)
 *   3  the potential field (3.16)
 *   4  the Voronoi step with phi known (2.19): cov_cell with the true a
 *   5  Algorithm 1's step (cov_step: the cell, the learning, the centroid)
 *   6  the adaptive H_alpha step of Sec. 4.5 (covctl/halpha_adaptive.h),
 *      alpha = -1: kappa_i (m x 2 lattice sums), the data, the m x m solve;
 *      K = 3, Gamma = 1e4, gamma = 100, zeta = 1e-3, dt = 0.01 s, the
 *      measured gradient that of the true a
 * The H_alpha kinds hear every neighbour (range HA_RANGE_MAX), so n is the
 * number of robots in g_alpha.  Only bench_ha_step is meant to be measured:
 *
 *   valgrind --tool=callgrind --toggle-collect=bench_ha_step \
 *       build/bench/bench_halpha 0 8 20 2
 *
 * Usage: bench_halpha KIND N_NEIGHBOURS PITCH_MM REPS [LAYOUT]
 * (LAYOUT 0 ring, 1 swarm (the default)).  The Cortex-M3 image
 * (bench/arm/main_halpha.c) includes this file with BENCH_NO_HA_MAIN.
 */
#define BENCH_NO_MAIN
#include "bench_coverage.c"

#include "covctl/halpha.h"
#include "covctl/halpha_adaptive.h"

#define BENCH_HA_KINDS 7
#define BENCH_HA_CELL 4
#define BENCH_HA_STEP 5
#define BENCH_HA_ADAPT 6

typedef struct {
    halpha_config_t cfg;
    halpha_work_t work;
    halpha_output_t out;
    fx_t a[COV_MAX_BASIS];
    cov_vec_t nb[COV_MAX_NEIGHBOURS];
    halpha_adapt_config_t acfg;
    halpha_adapt_state_t ast;
    halpha_adapt_output_t aout;
    int64_t grad[2]; /* the measured gradient of the adaptive kind */
    unsigned kind;
} bench_ha_t;

static bench_ha_t bench_ha;

/* bench_setup's robot and neighbours (strips rule), then the H_alpha
 * config of KIND. */
static int bench_ha_setup(bench_t *b, unsigned n_nb, int32_t pitch_mm, unsigned kind,
                          unsigned layout, int32_t radius_mm)
{
    static const fx_t alpha[4] = {-FX_ONE, -20 * FX_ONE, FX_ONE, FX_ONE};
    unsigned j;
    int rc;
    if (kind >= BENCH_HA_KINDS || layout > BENCH_LAYOUT_SWARM) {
        return -1;
    }
    rc = bench_setup(b, n_nb, pitch_mm, (unsigned)COV_INTEGRATE_STRIPS, layout, radius_mm);
    if (rc != COV_OK) {
        return rc;
    }
    bench_ha.kind = kind;
    for (j = 0; j < COV_MAX_BASIS; j++) {
        bench_ha.a[j] = (j == 2U || j == 6U) ? FX_FROM_INT(200) : FX_ONE;
    }
    for (j = 0; j < n_nb; j++) {
        bench_ha.nb[j] = b->nb[j].pos;
    }
    if (kind == BENCH_HA_CELL || kind == BENCH_HA_STEP) {
        return COV_OK;
    }
    bench_ha.cfg.law = (uint8_t)((kind == 3U) ? HA_LAW_POTENTIAL : HA_LAW_MIXING);
    bench_ha.cfg.alpha = (kind == BENCH_HA_ADAPT) ? -FX_ONE : alpha[kind];
    bench_ha.cfg.gain = FX_RATIO(1, 10);
    bench_ha.cfg.range = HA_RANGE_MAX;
    rc = halpha_config_init(&bench_ha.cfg, &b->cfg);
    if (rc != HA_OK || kind != BENCH_HA_ADAPT) {
        return rc;
    }
    /* the adaptive kind: its gains, its state, the measured gradient */
    bench_ha.acfg.k = FX_FROM_INT(3);
    bench_ha.acfg.gain = FX_FROM_INT(10000);
    bench_ha.acfg.gamma = FX_FROM_INT(100);
    bench_ha.acfg.zeta = FX_RATIO(1, 1000);
    bench_ha.acfg.a_min = FX_RATIO(1, 10);
    bench_ha.acfg.dt = FX_RATIO(1, 100);
    bench_ha.acfg.window = 0U;
    rc = halpha_adapt_config_init(&bench_ha.acfg);
    if (rc == HA_OK) {
        rc = halpha_adapt_state_init(&bench_ha.ast, &bench_ha.acfg, &bench_ha.cfg);
    }
    if (rc == HA_OK) {
        rc = halpha_step(&bench_ha.cfg, &b->cfg, &bench_ha.work, b->pos, bench_ha.a, bench_ha.nb,
                         n_nb, &bench_ha.out);
        bench_ha.grad[0] = bench_ha.out.grad[0];
        bench_ha.grad[1] = bench_ha.out.grad[1];
    }
    return rc;
}

/* One step of KIND (the measured call). */
__attribute__((noinline)) static int bench_ha_step(bench_t *b)
{
    uint32_t sat = 0U;
    if (bench_ha.kind == BENCH_HA_CELL) {
        return cov_cell(&b->cfg, &b->work, b->pos, bench_ha.a, b->nb, b->n_nb, &b->out, &sat);
    }
    if (bench_ha.kind == BENCH_HA_STEP) {
        return bench_step(b);
    }
    if (bench_ha.kind == BENCH_HA_ADAPT) {
        return halpha_adapt_step(&bench_ha.acfg, &bench_ha.cfg, &b->cfg, &bench_ha.work,
                                 &bench_ha.ast, b->pos, bench_ha.grad, b->nb, b->n_nb,
                                 &bench_ha.aout);
    }
    return halpha_step(&bench_ha.cfg, &b->cfg, &bench_ha.work, b->pos, bench_ha.a, bench_ha.nb,
                       b->n_nb, &bench_ha.out);
}

#ifndef BENCH_NO_HA_MAIN
#include <stdio.h>
#include <stdlib.h>

static bench_t bench;

int main(int argc, char **argv)
{
    long kind;
    long n_nb;
    long pitch_mm;
    long reps;
    long layout = BENCH_LAYOUT_SWARM;
    long k;
    int rc;
    if (argc < 5 || argc > 6) {
        fprintf(stderr, "usage: %s KIND N_NEIGHBOURS PITCH_MM REPS [LAYOUT]\n", argv[0]);
        return 2;
    }
    kind = strtol(argv[1], 0, 10);
    n_nb = strtol(argv[2], 0, 10);
    pitch_mm = strtol(argv[3], 0, 10);
    reps = strtol(argv[4], 0, 10);
    if (argc == 6) {
        layout = strtol(argv[5], 0, 10);
    }
    if (kind < 0 || n_nb < 0 || pitch_mm <= 0 || reps < 1 || layout < 0) {
        fprintf(stderr, "bad arguments\n");
        return 2;
    }
    rc = bench_ha_setup(&bench, (unsigned)n_nb, (int32_t)pitch_mm, (unsigned)kind,
                        (unsigned)layout, BENCH_RING_RADIUS_MM);
    if (rc != 0) {
        printf("setup_error=%d\n", rc);
        return 1;
    }
    for (k = 0; k <= reps; k++) { /* one warm-up */
        rc |= bench_ha_step(&bench);
    }
    if (rc != 0) {
        printf("step_error=%d\n", rc);
        return 1;
    }
    printf("calls=%ld\n", reps + 1);
    printf("kind=%ld\nneighbours=%ld\npitch_mm=%ld\n", kind, n_nb, pitch_mm);
    printf("n_grid=%lu\nn_points=%lu\n", (unsigned long)bench_ha.cfg.n_grid,
           (unsigned long)((kind == BENCH_HA_ADAPT) ? bench_ha.aout.step.n_points
                                                    : bench_ha.out.n_points));
    printf("grid_squares=%lu\n", (unsigned long)bench.out.grid_squares);
    printf("cell_area2_q32=%lld\n", (long long)bench_cell_area2(&bench));
    return 0;
}
#endif
