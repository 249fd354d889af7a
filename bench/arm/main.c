/*
 * bench/arm/main.c - the cov_step benchmark as a bare-metal Cortex-M3 image
 * for QEMU -M mps2-an385.  Same set-up as the host benchmark (it includes
 * bench/bench_coverage.c without its main).
 *
 * Instructions are counted with QEMU's -icount shift=0, where virtual time
 * advances exactly 1 ns per guest instruction: SysTick (processor clock,
 * 25 MHz on the AN385 model) then ticks once per 40 instructions.  The image
 * calibrates that ratio itself on a loop of known length and prints raw
 * ticks, so the host side can check it.
 *
 * Arguments (semihosting command line, QEMU -append):
 *   N_NEIGHBOURS PITCH_MM RULE(0 strips, 1 centres) REPS
 *   [LAYOUT(0 ring, 1 swarm, 2 ch4) [CALIB_LOOPS [LAW [DATA_WEIGHT [CELL_GRID]]]]]
 * LAW is the learning law, enum cov_law (0 LMS, 1 gradient, 2 least squares,
 * 3 instantaneous gradient; an unknown one fails the set-up with
 * COV_ERR_LAW); DATA_WEIGHT the data weighting, enum cov_data_weight;
 * CELL_GRID cfg.cell_grid (0 or 2..16).  Layout 2 is the Sec. 4.8 set-up in
 * continuous mode (see bench_coverage.c).
 * Defaults: 16 20 0 10 0 1000000 0 0, and CELL_GRID 7 for layout 2, else 0
 * (CALIB_LOOPS 0 skips the calibration).
 *
 * The measured steps run between calls of bench_mark_begin() and
 * bench_mark_end(), so that an instruction trace (QEMU -d exec with one
 * instruction per block) can be cut to exactly those steps.
 *
 * Output (semihosting SYS_WRITE0), one key=value per line.
 */
#define BENCH_NO_MAIN
#include "../bench_coverage.c"

#include "bench_arm.h"

#define SYST_CSR (*(volatile uint32_t *)0xE000E010U)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014U)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018U)

extern volatile uint32_t bench_systick_wraps;
extern uint32_t __stack_bottom;

static bench_t bench;

static void put_u64(const char *key, uint64_t v)
{
    char buf[64];
    char digits[24];
    unsigned n = 0U;
    unsigned i = 0U;
    while (*key != '\0' && i < 36U) {
        buf[i++] = *key++;
    }
    buf[i++] = '=';
    do {
        digits[n++] = (char)('0' + (int)(v % 10U));
        v /= 10U;
    } while (v != 0U && n < sizeof digits);
    while (n > 0U) {
        buf[i++] = digits[--n];
    }
    buf[i++] = '\n';
    buf[i] = '\0';
    bench_semihost_write0(buf);
}

static void put_i64(const char *key, int64_t v)
{
    if (v < 0) {
        /* only used for small values; keep the sign in the key */
        char k2[40];
        unsigned i = 0U;
        while (key[i] != '\0' && i < 30U) {
            k2[i] = key[i];
            i++;
        }
        k2[i++] = '=';
        k2[i++] = '-';
        k2[i] = '\0';
        bench_semihost_write0(k2);
        put_u64("", (uint64_t)(-v));
        return;
    }
    put_u64(key, (uint64_t)v);
}

/* SysTick ticks since start (24-bit down-counter plus counted wraps). */
static uint64_t ticks_now(void)
{
    uint32_t w0;
    uint32_t w1;
    uint32_t cvr;
    do {
        w0 = bench_systick_wraps;
        cvr = SYST_CVR;
        w1 = bench_systick_wraps;
    } while (w0 != w1);
    return ((uint64_t)w0 << 24) + (0xFFFFFFU - cvr);
}

/* 2 n + 1 instructions (subs, bne per iteration, then bx). */
__attribute__((noinline, naked)) static void known_loop(uint32_t n)
{
    __asm__ volatile(
        "1: subs r0, r0, #1\n"
        "   bne 1b\n"
        "   bx lr\n");
    (void)n;
}

static uint32_t semihost_op(uint32_t op, void *arg)
{
    register uint32_t r0 __asm__("r0") = op;
    register void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

/* Integers after the first token of the semihosting command line. */
static unsigned get_args(int32_t *v, unsigned max)
{
    static char line[256];
    struct {
        char *buf;
        uint32_t len;
    } blk;
    unsigned n = 0U;
    unsigned i = 0U;
    blk.buf = line;
    blk.len = sizeof line - 1U;
    if (semihost_op(0x15U, &blk) != 0U) { /* SYS_GET_CMDLINE */
        return 0U;
    }
    line[blk.len < sizeof line ? blk.len : sizeof line - 1U] = '\0';
    while (line[i] != '\0' && line[i] != ' ') {
        i++; /* image name */
    }
    while (line[i] != '\0' && n < max) {
        int32_t x = 0;
        int any = 0;
        while (line[i] == ' ') {
            i++;
        }
        while (line[i] >= '0' && line[i] <= '9') {
            x = x * 10 + (line[i] - '0');
            any = 1;
            i++;
        }
        if (!any) {
            break;
        }
        v[n++] = x;
    }
    return n;
}

/* Markers around the measured steps (found by name in an exec trace). */
__attribute__((noinline)) void bench_mark_begin(void);
__attribute__((noinline)) void bench_mark_end(void);

__attribute__((noinline)) void bench_mark_begin(void)
{
    __asm__ volatile("" ::: "memory");
}

__attribute__((noinline)) void bench_mark_end(void)
{
    __asm__ volatile("" ::: "memory");
}

static uint32_t read_sp(void)
{
    uint32_t sp;
    __asm__ volatile("mov %0, sp" : "=r"(sp));
    return sp;
}

/* The measurement, for the law already in bench.cfg.law. */
__attribute__((noinline)) static int bench_measure(void)
{
    int32_t args[6] = {16, 20, 0, 10, 0, 1000000};
    int32_t got[6];
    unsigned n_got = get_args(got, 6U);
    unsigned k;
    uint64_t t0;
    uint64_t t1;
    uint64_t c0;
    uint64_t c1;
    uint32_t sp;
    uint32_t *p;
    int rc;
    uint32_t calib_n;

    for (k = 0; k < n_got; k++) {
        args[k] = got[k];
    }
    SYST_RVR = 0xFFFFFFU;
    SYST_CVR = 0U;
    SYST_CSR = 7U; /* enable, interrupt, processor clock */
    while (SYST_CVR == 0U) {
        /* the first tick loads RVR */
    }
    bench_systick_wraps = 0U;

    calib_n = (uint32_t)args[5];
    if (calib_n > 0U) {
        c0 = ticks_now();
        known_loop(calib_n);
        c1 = ticks_now();
        put_u64("calib_insns", 2ULL * calib_n + 1U);
        put_u64("calib_ticks", c1 - c0);
    }

    rc = bench_setup(&bench, (unsigned)args[0], args[1], (unsigned)args[2], (unsigned)args[4],
                     BENCH_RING_RADIUS_MM);
    if (rc != COV_OK) {
        put_i64("setup_error", rc);
        return 1;
    }
    if (bench_step(&bench) != COV_OK) { /* warm-up */
        put_u64("step_error", 1U);
        return 1;
    }
    /* paint the free stack below this frame for the high-water mark */
    sp = read_sp();
    for (p = &__stack_bottom; (uint32_t)(uintptr_t)p < sp - 64U; p++) {
        *p = BENCH_STACK_PAINT;
    }
    t0 = ticks_now();
    bench_mark_begin();
    for (k = 0; k < (unsigned)args[3]; k++) {
        rc |= bench_step(&bench);
    }
    bench_mark_end();
    t1 = ticks_now();
    if (rc != COV_OK) {
        put_u64("step_error", (uint64_t)rc);
        return 1;
    }
    for (p = &__stack_bottom; *p == BENCH_STACK_PAINT; p++) {
    }
    put_u64("neighbours", (uint64_t)args[0]);
    put_u64("pitch_mm", (uint64_t)args[1]);
    put_u64("rule", (uint64_t)args[2]);
    put_u64("layout", (uint64_t)args[4]);
    put_u64("measured", (uint64_t)args[3]);
    put_u64("step_ticks", t1 - t0);
    put_u64("stack_used_by_steps", (uint64_t)(sp - (uint32_t)(uintptr_t)p));
    put_u64("cell_area2_q32", (uint64_t)bench_cell_area2(&bench));
    put_u64("grid_squares", bench.out.grid_squares);
    put_u64("n_voronoi", bench.out.n_voronoi);
    put_u64("waypoint_x_q16", (uint64_t)(uint32_t)bench.out.waypoint.x);
    put_u64("waypoint_y_q16", (uint64_t)(uint32_t)bench.out.waypoint.y);
    return 0;
}

/* Reads the law, the data weighting and the cell grid (the seventh to ninth
 * arguments) into bench.cfg, then measures.  Kept out of bench_measure so
 * that its code (the steps' set-up, the timer readings, the measured loop)
 * is the same whatever they are.  The SysTick phase at the first reading
 * still depends on every instruction before it, so any change here can move
 * a per-step figure by one tick over the measured steps (ARM_REPS 10: 4
 * instructions, the resolution tools/bench.py prints).  data_weight and
 * cell_grid are printed only when given, so that the older command lines
 * print what they did. */
int bench_main(void)
{
    int32_t got[9];
    unsigned n = get_args(got, 9U);
    unsigned law = (n >= 7U) ? (unsigned)got[6] : (unsigned)COV_LAW_LMS;
    unsigned data_weight = (n >= 8U) ? (unsigned)got[7] : (unsigned)COV_DATA_UNIFORM_FORGET;
    unsigned cell_grid = (n >= 5U && got[4] == BENCH_LAYOUT_CH4) ? BENCH_CH4_CELL_GRID : 0U;
    if (n >= 9U) {
        cell_grid = (unsigned)got[8];
    }
    bench.cfg.law = (uint8_t)law;
    bench.cfg.data_weight = (uint8_t)data_weight;
    bench.cfg.cell_grid = (uint8_t)cell_grid;
    put_u64("law", law);
    if (n >= 8U) {
        put_u64("data_weight", data_weight);
    }
    if (n >= 9U || cell_grid != 0U) {
        put_u64("cell_grid", cell_grid);
    }
    return bench_measure();
}
