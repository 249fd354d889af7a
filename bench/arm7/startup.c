/*
 * bench/arm7/startup.c - minimal ARMv4T start-up for an ARM7TDMI image under
 * QEMU -M versatilepb -cpu ti925t (an ARMv4T core; ARM7TDMI code runs on
 * it): the exception vectors at 0 and the reset code in ARM state, the rest
 * in Thumb, and ARM semihosting for output and exit.  No libc start-up files.
 *
 * ARMv4T has no BLX and its LDR/POP to pc do not change state, so the only
 * ARM-to-Thumb switch is the BX at reset (the literal holds arm7_start with
 * bit 0 set, the linker marking a Thumb function); everything after it,
 * the core library included (-mcpu=arm7tdmi -mthumb, which returns with
 * BX), runs in Thumb and never comes back.  The exception vectors branch
 * to ARM stubs that hand the exception and its return address to
 * arm7_fault (Thumb, by BX on a stack of its own, versatilepb.ld).
 */
#include <stdint.h>

#include "arm7.h"

extern uint32_t __bss_start;
extern uint32_t __bss_end;

/* Exception vectors (ARM state, at address 0) and the reset and fault
 * stubs.  QEMU starts the image here in SVC mode, IRQ and FIQ masked. */
__attribute__((section(".vectors"), naked, used, target("arm"))) void arm7_vectors(void);

void arm7_vectors(void)
{
    __asm__ volatile(
        "    b .Lreset\n"
        "    b .Lundef\n"
        "    b .Lswi\n"
        "    b .Lpabt\n"
        "    b .Ldabt\n"
        "    b .Lreserved\n"
        "    b .Lirq\n"
        "    b .Lfiq\n"
        ".Lreset:\n"
        "    ldr sp, =__stack_top\n"
        "    ldr r0, =arm7_start\n"
        "    bx r0\n"
        ".Lundef:\n"
        "    mov r0, #1\n"
        "    b .Lfault\n"
        ".Lswi:\n"
        "    mov r0, #2\n"
        "    b .Lfault\n"
        ".Lpabt:\n"
        "    mov r0, #3\n"
        "    b .Lfault\n"
        ".Ldabt:\n"
        "    mov r0, #4\n"
        "    b .Lfault\n"
        ".Lreserved:\n"
        "    mov r0, #5\n"
        "    b .Lfault\n"
        ".Lirq:\n"
        "    mov r0, #6\n"
        "    b .Lfault\n"
        ".Lfiq:\n"
        "    mov r0, #7\n"
        ".Lfault:\n"
        "    mov r1, lr\n"
        "    ldr sp, =__fault_stack_top\n"
        "    ldr r2, =arm7_fault\n"
        "    bx r2\n"
        "    .ltorg\n");
}

void arm7_start(void)
{
    uint32_t *p;
    for (p = &__bss_start; p < &__bss_end; p++) {
        *p = 0U;
    }
    arm7_semihost_exit(arm7_main());
}

static const char *const fault_names[8] = {"?", "undefined instruction", "swi",
                                           "prefetch abort", "data abort", "reserved",
                                           "irq", "fiq"};

void arm7_fault(uint32_t kind, uint32_t lr)
{
    char buf[64];
    const char *name = fault_names[kind & 7U];
    unsigned i = 0U;
    int k;
    const char *pre = "fault: ";
    while (*pre != '\0') {
        buf[i++] = *pre++;
    }
    while (*name != '\0' && i < 40U) {
        buf[i++] = *name++;
    }
    buf[i++] = ' ';
    buf[i++] = 'l';
    buf[i++] = 'r';
    buf[i++] = '=';
    for (k = 28; k >= 0; k -= 4) {
        buf[i++] = "0123456789abcdef"[(lr >> (unsigned)k) & 0xFU];
    }
    buf[i++] = '\n';
    buf[i] = '\0';
    arm7_semihost_write0(buf);
    arm7_semihost_exit(1);
}

/* ---------------------------------------------------------------- semihosting */

/* Thumb state: SVC 0xAB (ARM state would be SVC 0x123456; ARMv4T has no
 * BKPT, the M-profile's semihosting call). */
static uint32_t semihost(uint32_t op, const void *arg)
{
    register uint32_t r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("svc 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

void arm7_semihost_write0(const char *s)
{
    (void)semihost(0x04U, s); /* SYS_WRITE0 */
}

void arm7_semihost_exit(int code)
{
    /* SYS_EXIT; on 32-bit ARM the argument is the reason itself:
     * ADP_Stopped_ApplicationExit (QEMU exits 0) or
     * ADP_Stopped_RunTimeErrorUnknown (QEMU exits 1). */
    uint32_t reason = (code == 0) ? 0x20026U : 0x20023U;
    for (;;) {
        (void)semihost(0x18U, (const void *)(uintptr_t)reason);
    }
}
