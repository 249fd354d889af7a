/*
 * hal_vpb.c - the ARM7TDMI port of the bare-metal node HAL
 * (firmware/targets/mcu/hal_mcu.c), QEMU versatilepb with -cpu ti925t (an
 * ARMv4T core: ARM7TDMI code runs on it).
 *
 *   radio   PL011 UART0 (0x101F1000, VIC interrupt 12)
 *   CAN     PL011 UART1 (0x101F2000, VIC interrupt 13) carrying
 *           can_stream.h frames (as on the Cortex-M3 board)
 *   clock   SP804 timer 0 (0x101E2000, 1 MHz, VIC interrupt 4) reloading
 *           every 1000 counts: the 1 kHz tick, microseconds from the count
 *   storage the .nvram region (versatilepb_node.ld, at 0x00100000)
 *   sleep   CP15 c7, c0, 4 wait-for-interrupt (ARMv4T/v5 cores' form; the
 *           core wakes on a pending interrupt even while IRQs are masked,
 *           as WFI does on the Cortex-M3)
 *
 * ARMv4T has no BLX and its LDR/POP to pc do not change state: the
 * exception vectors, the IRQ entry and the CPSR accessors are ARM code, the
 * rest Thumb (-mthumb), reached by BX or through the linker's interworking
 * veneers.  The FIFOs are left off (LCR_H.FEN = 0): each UART holds one
 * byte, as the Cortex-M3 board's do, and the receive interrupt drains it
 * (hal_mcu.c).  QEMU's -kernel loads the ELF in place, so .data needs no
 * copy; .bss is cleared at reset.
 */
#include <stddef.h>
#include <stdint.h>

#include "hal.h"
#include "hal_port.h"

#define REG(addr) (*(volatile uint32_t *)(addr))

#define UART0_BASE 0x101F1000UL
#define UART1_BASE 0x101F2000UL
#define UART_DR 0x000UL
#define UART_FR 0x018UL
#define UART_LCR_H 0x02CUL
#define UART_CR 0x030UL
#define UART_IMSC 0x038UL
#define UART_ICR 0x044UL
#define UART_FR_RXFE (1UL << 4)
#define UART_FR_TXFF (1UL << 5)
#define UART_CR_ON 0x301UL /* UARTEN, TXE, RXE */
#define UART_INT_RX (1UL << 4)
#define UART_LCR_8N1 0x60UL /* 8 bits, FIFOs off */

#define VIC_BASE 0x10140000UL
#define VIC_IRQSTATUS 0x000UL
#define VIC_INTENABLE 0x010UL
#define VIC_TIMER01 4U
#define VIC_UART0 12U
#define VIC_UART1 13U

#define TIMER0_BASE 0x101E2000UL
#define TIMER_LOAD 0x00UL
#define TIMER_VALUE 0x04UL
#define TIMER_CTRL 0x08UL
#define TIMER_INTCLR 0x0CUL
#define TIMER_RIS 0x10UL
#define TIMER_ON 0xE2UL /* enable, periodic, interrupt, 32-bit */
#define TIMER_HZ 1000000UL
#define TICK_RELOAD (TIMER_HZ / 1000UL - 1UL)

/* From versatilepb_node.ld. */
extern uint32_t vpb_bss_start[], vpb_bss_end[];
int main(int argc, char **argv);
void vpb_reset(void) __attribute__((noreturn));
void vpb_irq(void);
void vpb_vectors(void);

static volatile uint32_t ms_ticks;
static const uint32_t uart_base[2] = {UART0_BASE, UART1_BASE};

/* Exception vectors at address 0 (ARM state); QEMU starts the image here in
 * SVC mode with IRQ and FIQ masked.  Reset sets the IRQ and SVC stacks and
 * goes to vpb_reset (Thumb, by BX).  IRQ saves the caller-saved registers
 * on the IRQ stack, calls vpb_irq (Thumb, BX with the return address in
 * lr) and returns to the interrupted code (SUBS pc-style LDM with ^).  The
 * other exceptions are not expected: they stop the core in a loop. */
__attribute__((section(".vectors"), naked, used, target("arm"))) void vpb_vectors(void)
{
    __asm__ volatile(
        "    b .Lreset\n"
        "    b .Lhang\n"
        "    b .Lhang\n"
        "    b .Lhang\n"
        "    b .Lhang\n"
        "    b .Lhang\n"
        "    b .Lirq\n"
        "    b .Lhang\n"
        ".Lreset:\n"
        "    msr cpsr_c, #0xD2\n" /* IRQ mode, IRQ and FIQ masked */
        "    ldr sp, =vpb_irq_stack_top\n"
        "    msr cpsr_c, #0xD3\n" /* SVC mode */
        "    ldr sp, =hal_stack_top\n"
        "    ldr r0, =vpb_reset\n"
        "    bx r0\n"
        ".Lirq:\n"
        "    sub lr, lr, #4\n"
        "    stmfd sp!, {r0-r3, r12, lr}\n"
        "    ldr r0, =vpb_irq\n"
        "    mov lr, pc\n"
        "    bx r0\n"
        "    ldmfd sp!, {r0-r3, r12, pc}^\n"
        ".Lhang:\n"
        "    b .Lhang\n"
        "    .ltorg\n");
}

void vpb_reset(void)
{
    size_t n_bss = ((uintptr_t)vpb_bss_end - (uintptr_t)vpb_bss_start) / sizeof(uint32_t);
    size_t i;
    mcu_paint_stack();
    for (i = 0; i < n_bss; i++) {
        vpb_bss_start[i] = 0U;
    }
    (void)main(0, 0);
    for (;;) {
    }
}

/* The VIC's pending sources, each handled once per entry (a source still
 * pending raises the IRQ again on return). */
void vpb_irq(void)
{
    uint32_t st = REG(VIC_BASE + VIC_IRQSTATUS);
    if ((st & (1UL << VIC_TIMER01)) != 0U) {
        REG(TIMER0_BASE + TIMER_INTCLR) = 1U;
        ms_ticks++;
    }
    if ((st & (1UL << VIC_UART0)) != 0U) {
        mcu_uart_rx_isr(MCU_UART_RADIO);
    }
    if ((st & (1UL << VIC_UART1)) != 0U) {
        mcu_uart_rx_isr(MCU_UART_CAN);
    }
}

__attribute__((target("arm"), noinline)) void port_irq_off(void)
{
    uint32_t t;
    __asm__ volatile("mrs %0, cpsr\n orr %0, %0, #0x80\n msr cpsr_c, %0" : "=r"(t)::"memory");
}

__attribute__((target("arm"), noinline)) void port_irq_on(void)
{
    uint32_t t;
    __asm__ volatile("mrs %0, cpsr\n bic %0, %0, #0x80\n msr cpsr_c, %0" : "=r"(t)::"memory");
}

/* Wait for interrupt (CP15 c7, c0, 4): a coprocessor instruction, ARM
 * state only on ARMv4T. */
__attribute__((target("arm"), noinline)) static void vpb_wait(void)
{
    __asm__ volatile("mcr p15, 0, %0, c7, c0, 4" ::"r"(0U) : "memory");
}

int port_rx_ready(unsigned uart)
{
    return (REG(uart_base[uart] + UART_FR) & UART_FR_RXFE) == 0U;
}

uint8_t port_rx_take(unsigned uart)
{
    return (uint8_t)REG(uart_base[uart] + UART_DR);
}

void port_rx_ack(unsigned uart)
{
    REG(uart_base[uart] + UART_ICR) = UART_INT_RX;
}

void port_rx_irq(unsigned uart, int enabled)
{
    REG(uart_base[uart] + UART_IMSC) = enabled ? UART_INT_RX : 0UL;
}

void port_tx(unsigned uart, uint8_t b)
{
    while ((REG(uart_base[uart] + UART_FR) & UART_FR_TXFF) != 0U) {
    }
    REG(uart_base[uart] + UART_DR) = b;
}

static void uart_init(unsigned uart, uint32_t irq)
{
    REG(uart_base[uart] + UART_LCR_H) = UART_LCR_8N1;
    REG(uart_base[uart] + UART_ICR) = 0x7FFU;
    REG(uart_base[uart] + UART_IMSC) = UART_INT_RX;
    REG(uart_base[uart] + UART_CR) = UART_CR_ON;
    REG(VIC_BASE + VIC_INTENABLE) = 1UL << irq;
}

void port_init(void)
{
    uart_init(MCU_UART_RADIO, VIC_UART0);
    uart_init(MCU_UART_CAN, VIC_UART1);
    /* QEMU's PL011 takes a byte even before the UART is enabled, and the
     * interrupt clear above forgets it: with one byte held and no
     * interrupt, nothing more would come.  So what is held is drained now. */
    mcu_uart_rx_isr(MCU_UART_RADIO);
    mcu_uart_rx_isr(MCU_UART_CAN);
    REG(TIMER0_BASE + TIMER_LOAD) = TICK_RELOAD;
    REG(TIMER0_BASE + TIMER_CTRL) = TIMER_ON;
    REG(VIC_BASE + VIC_INTENABLE) = 1UL << VIC_TIMER01;
    port_irq_on();
}

uint64_t hal_clock_us(void)
{
    uint32_t ms;
    uint32_t value;
    uint64_t us;
    /* With interrupts masked, a reload shows as a raised timer interrupt
     * that ms_ticks does not yet include: count it here, else the clock
     * would step back by a millisecond. */
    port_irq_off();
    ms = ms_ticks;
    value = REG(TIMER0_BASE + TIMER_VALUE);
    if ((REG(TIMER0_BASE + TIMER_RIS) & 1U) != 0U) {
        ms++;
        value = REG(TIMER0_BASE + TIMER_VALUE);
    }
    if (value > TICK_RELOAD) {
        value = TICK_RELOAD;
    }
    us = mcu_clock_us(ms, (TICK_RELOAD - value) / (TIMER_HZ / 1000000UL));
    port_irq_on();
    return us;
}

void hal_idle(uint32_t max_us)
{
    port_irq_off();
    if (max_us > 0U && !mcu_input_waiting()) {
        vpb_wait();
    }
    port_irq_on();
}
