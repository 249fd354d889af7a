/*
 * hal_cm3.c - the Cortex-M3 port of the bare-metal node HAL
 * (firmware/targets/mcu/hal_mcu.c), QEMU mps2-an385.
 *
 *   radio   CMSDK UART0 (0x40004000, RX interrupt: IRQ 0)
 *   CAN     CMSDK UART1 (0x40005000, RX interrupt: IRQ 2) carrying
 *           can_stream.h frames (the board has no CAN controller; a
 *           transceiver bridge or the harness sits on the other end)
 *   clock   SysTick at 1 kHz from the 25 MHz core clock, microseconds from
 *           the current count
 *   storage the .nvram region (mps2_an385.ld, at 0x20100000)
 *
 * The vector table and reset: the stack painted (hal_mcu.c), .data copied,
 * .bss cleared, main.
 */
#include <stddef.h>
#include <stdint.h>

#include "hal.h"
#include "hal_port.h"

#define UART0_BASE 0x40004000UL
#define UART1_BASE 0x40005000UL
#define UART_DATA 0x00UL
#define UART_STATE 0x04UL
#define UART_CTRL 0x08UL
#define UART_INT 0x0CUL /* status; write 1 to clear */
#define UART_BAUDDIV 0x10UL
#define UART_TX_FULL 0x1UL
#define UART_RX_FULL 0x2UL
#define UART_CTRL_TX_RX 0x3UL
#define UART_CTRL_RX_INT 0x8UL
#define UART_INT_RX 0x2UL
#define UART0_RX_IRQ 0U
#define UART1_RX_IRQ 2U
#define REG(addr) (*(volatile uint32_t *)(addr))

#define SYST_CSR 0xE000E010UL
#define SYST_RVR 0xE000E014UL
#define SYST_CVR 0xE000E018UL
#define NVIC_ISER0 0xE000E100UL
#define SCB_ICSR 0xE000ED04UL
#define ICSR_PENDSTSET (1UL << 26)
#define CORE_HZ 25000000UL
#define TICK_RELOAD (CORE_HZ / 1000UL - 1UL)

/* From mps2_an385.ld (arrays of unknown size: only their addresses count). */
extern uint32_t cm3_data_load[], cm3_data_start[], cm3_data_end[];
extern uint32_t cm3_bss_start[], cm3_bss_end[], hal_stack_top[];
int main(int argc, char **argv);
void cm3_reset(void);
void cm3_default(void);
void cm3_systick(void);
void cm3_uart0_rx(void);
void cm3_uart1_rx(void);

static volatile uint32_t ms_ticks;
static const uint32_t uart_base[2] = {UART0_BASE, UART1_BASE};

/* 16 system exceptions, then external interrupts 0..3 (UART0 RX/TX, UART1
 * RX/TX on mps2-an385). */
__attribute__((section(".vectors"), used))
static void (*const vectors[20])(void) = {
    (void (*)(void))(uintptr_t)hal_stack_top, cm3_reset, cm3_default, cm3_default,
    cm3_default, cm3_default, cm3_default, 0, 0, 0, 0, cm3_default, cm3_default, 0,
    cm3_default, cm3_systick,
    cm3_uart0_rx, cm3_default, cm3_uart1_rx, cm3_default,
};

void cm3_reset(void)
{
    /* sizes from the addresses: the symbols are distinct objects to C */
    size_t n_data = ((uintptr_t)cm3_data_end - (uintptr_t)cm3_data_start) / sizeof(uint32_t);
    size_t n_bss = ((uintptr_t)cm3_bss_end - (uintptr_t)cm3_bss_start) / sizeof(uint32_t);
    size_t i;
    mcu_paint_stack();
    for (i = 0; i < n_data; i++) {
        cm3_data_start[i] = cm3_data_load[i];
    }
    for (i = 0; i < n_bss; i++) {
        cm3_bss_start[i] = 0U;
    }
    (void)main(0, 0);
    for (;;) {
    }
}

void cm3_default(void)
{
    for (;;) {
    }
}

void cm3_systick(void)
{
    ms_ticks++;
}

void cm3_uart0_rx(void)
{
    mcu_uart_rx_isr(MCU_UART_RADIO);
}

void cm3_uart1_rx(void)
{
    mcu_uart_rx_isr(MCU_UART_CAN);
}

void port_irq_off(void)
{
    __asm__ volatile("cpsid i" ::: "memory");
}

void port_irq_on(void)
{
    __asm__ volatile("cpsie i" ::: "memory");
}

int port_rx_ready(unsigned uart)
{
    return (REG(uart_base[uart] + UART_STATE) & UART_RX_FULL) != 0U;
}

uint8_t port_rx_take(unsigned uart)
{
    return (uint8_t)REG(uart_base[uart] + UART_DATA);
}

void port_rx_ack(unsigned uart)
{
    REG(uart_base[uart] + UART_INT) = UART_INT_RX;
}

void port_rx_irq(unsigned uart, int enabled)
{
    REG(uart_base[uart] + UART_CTRL) = UART_CTRL_TX_RX | (enabled ? UART_CTRL_RX_INT : 0UL);
}

void port_tx(unsigned uart, uint8_t b)
{
    while ((REG(uart_base[uart] + UART_STATE) & UART_TX_FULL) != 0U) {
    }
    REG(uart_base[uart] + UART_DATA) = b;
}

static void uart_init(unsigned uart, uint32_t irq)
{
    REG(uart_base[uart] + UART_BAUDDIV) = 16U;
    REG(uart_base[uart] + UART_INT) = 0xFU;
    REG(uart_base[uart] + UART_CTRL) = UART_CTRL_TX_RX | UART_CTRL_RX_INT;
    REG(NVIC_ISER0) = 1UL << irq;
}

void port_init(void)
{
    uart_init(MCU_UART_RADIO, UART0_RX_IRQ);
    uart_init(MCU_UART_CAN, UART1_RX_IRQ);
    REG(SYST_RVR) = TICK_RELOAD;
    REG(SYST_CVR) = 0U;
    REG(SYST_CSR) = 0x7U; /* core clock, interrupt, enable */
    port_irq_on();
}

uint64_t hal_clock_us(void)
{
    uint32_t ms;
    uint32_t cvr;
    uint64_t us;
    /* With interrupts masked, a wrap of the counter shows as a pending
     * SysTick that ms_ticks does not yet include: count it here, else the
     * clock would step back by a millisecond. */
    port_irq_off();
    ms = ms_ticks;
    cvr = REG(SYST_CVR);
    if ((REG(SCB_ICSR) & ICSR_PENDSTSET) != 0U) {
        ms++;
        cvr = REG(SYST_CVR);
    }
    /* Until the first reload the counter reads 0 (port_init clears it),
     * which would read as the end of millisecond 0: mcu_clock_us holds it. */
    us = mcu_clock_us(ms, (TICK_RELOAD - cvr) / (CORE_HZ / 1000000UL));
    port_irq_on();
    return us;
}

void hal_idle(uint32_t max_us)
{
    /* Sleep only when no input is waiting; an interrupt taken between this
     * check and the WFI leaves its pending state set, and a pending
     * interrupt makes WFI return at once (interrupts masked: PRIMASK). */
    port_irq_off();
    if (max_us > 0U && !mcu_input_waiting()) {
        __asm__ volatile("wfi" ::: "memory");
    }
    port_irq_on();
}
