/*
 * bench/arm/startup.c - minimal Cortex-M3 start-up for the benchmark image
 * (QEMU -M mps2-an385): vector table, reset handler (copy .data, zero .bss,
 * call bench_main), SysTick handler counting wraps, and
 * ARM semihosting (BKPT 0xAB) for output and exit.  No libc start-up files.
 */
#include <stdint.h>

#include "bench_arm.h"

extern uint32_t __data_load;
extern uint32_t __data_start;
extern uint32_t __data_end;
extern uint32_t __bss_start;
extern uint32_t __bss_end;
extern uint32_t __stack_top;

void bench_reset(void);
void bench_fault(void);
void bench_systick(void);

volatile uint32_t bench_systick_wraps;

void bench_systick(void)
{
    bench_systick_wraps++;
}

void bench_fault(void)
{
    bench_semihost_write0("fault\n");
    bench_semihost_exit(1);
}

void bench_reset(void)
{
    uint32_t *src = &__data_load;
    uint32_t *dst = &__data_start;
    uint32_t *p;
    while (dst < &__data_end) {
        *dst++ = *src++;
    }
    for (p = &__bss_start; p < &__bss_end; p++) {
        *p = 0U;
    }
    bench_semihost_exit(bench_main());
}

typedef void (*bench_vector_t)(void);

__attribute__((section(".vectors"), used)) static const bench_vector_t bench_vectors[16] = {
    (bench_vector_t)(uintptr_t)&__stack_top, /* initial SP */
    bench_reset,                              /* reset */
    bench_fault,                              /* NMI */
    bench_fault,                              /* HardFault */
    bench_fault,                              /* MemManage */
    bench_fault,                              /* BusFault */
    bench_fault,                              /* UsageFault */
    0, 0, 0, 0,                               /* reserved */
    bench_fault,                              /* SVCall */
    bench_fault,                              /* DebugMonitor */
    0,                                        /* reserved */
    bench_fault,                              /* PendSV */
    bench_systick,                            /* SysTick */
};

/* ---------------------------------------------------------------- semihosting */

static uint32_t semihost(uint32_t op, const void *arg)
{
    register uint32_t r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

void bench_semihost_write0(const char *s)
{
    (void)semihost(0x04U, s); /* SYS_WRITE0 */
}

void bench_semihost_exit(int code)
{
    /* SYS_EXIT with ADP_Stopped_ApplicationExit; on 32-bit ARM the
     * argument is the reason itself, so report failures as
     * ADP_Stopped_RunTimeErrorUnknown (QEMU exits with status 1). */
    uint32_t reason = (code == 0) ? 0x20026U : 0x20023U;
    for (;;) {
        (void)semihost(0x18U, (const void *)(uintptr_t)reason);
    }
}
