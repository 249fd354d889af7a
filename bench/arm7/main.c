/*
 * bench/arm7/main.c - bench/arm7/cases.c as a bare-metal ARM7TDMI image for
 * QEMU -M versatilepb -cpu ti925t, linked with build/arm7tdmi/libcovctl.a
 * (-mcpu=arm7tdmi -mthumb), output through semihosting (SYS_WRITE0).
 *
 * Each step is timed on the versatilepb's SP804 timer 0 (0x101E2000, 1 MHz
 * in QEMU's model).  Under -icount shift=0 virtual time advances 1 ns per
 * guest instruction, so the timer ticks once per 1000 instructions; the
 * image calibrates that ratio on a loop of known length first and prints
 *   calib insns=N ticks=T
 * and after each `step` line of cases.c a `ticks c=CASE s=STEP t=TICKS`
 * line (the instructions of that cov_step call to within a tick).
 */
#define CASES_NO_MAIN
#include "cases.c"

#include "arm7.h"

#define SP804_LOAD (*(volatile uint32_t *)0x101E2000U)
#define SP804_VALUE (*(volatile uint32_t *)0x101E2004U)
#define SP804_CTRL (*(volatile uint32_t *)0x101E2008U)
#define SP804_ENABLE 0x80U
#define SP804_32BIT 0x02U

#define CALIB_LOOPS 1000000U

static void cases_write(const char *s)
{
    arm7_semihost_write0(s);
}

/* Ticks since the timer started (it counts down from 2^32 - 1). */
static uint32_t timer_ticks(void)
{
    return 0xFFFFFFFFU - SP804_VALUE;
}

/* 2 n + 1 instructions (subs, bne per iteration, then bx; Thumb). */
__attribute__((noinline, naked)) static void known_loop(uint32_t n)
{
    __asm__ volatile(
        "1: sub r0, #1\n" /* SUBS (Thumb-1 divided syntax) */
        "   bne 1b\n"
        "   bx lr\n");
    (void)n;
}

int arm7_main(void)
{
    uint32_t t0;
    uint32_t t1;
    SP804_CTRL = 0U;
    SP804_LOAD = 0xFFFFFFFFU;
    SP804_CTRL = SP804_ENABLE | SP804_32BIT; /* free-running, no interrupt */
    t0 = timer_ticks();
    known_loop(CALIB_LOOPS);
    t1 = timer_ticks();
    put_str("calib insns=");
    put_u64(2ULL * CALIB_LOOPS + 1U);
    put_str(" ticks=");
    put_u64(t1 - t0);
    line_flush();
    return cases_run(timer_ticks);
}
