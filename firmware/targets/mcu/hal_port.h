/*
 * hal_port.h - what a bare-metal target supplies to the HAL it shares with
 * the others (hal_mcu.c): two UARTs (MCU_UART_RADIO carries MAVLink, MCU_UART_CAN
 * carries can_stream.h frames: the boards model no CAN controller), their
 * receive interrupts, the interrupt mask, the tick and clock, and sleep.
 *
 * The port's UART receive interrupt handlers call mcu_uart_rx_isr; every
 * port_* function below is the port's.  Implementations:
 * firmware/targets/cortex-m3/hal_cm3.c (QEMU mps2-an385, CMSDK UARTs) and
 * firmware/targets/arm7tdmi/hal_vpb.c (QEMU versatilepb, PL011 UARTs).
 */
#ifndef COVCTL_HAL_PORT_H
#define COVCTL_HAL_PORT_H

#include <stdint.h>

enum { MCU_UART_RADIO = 0, MCU_UART_CAN = 1 };

/* The UARTs (receive interrupts on), the 1 kHz tick and the clock; then
 * interrupts on. */
void port_init(void);
/* Interrupts masked / unmasked (not nested). */
void port_irq_off(void);
void port_irq_on(void);
/* A received byte waits in the UART / take it. */
int port_rx_ready(unsigned uart);
uint8_t port_rx_take(unsigned uart);
/* The receive interrupt cleared (before the UART is drained) / enabled or
 * masked (flow control: a full ring masks it, holding the sender back). */
void port_rx_ack(unsigned uart);
void port_rx_irq(unsigned uart, int enabled);
/* One byte sent (waits while the transmitter is full). */
void port_tx(unsigned uart, uint8_t b);

/* The shared HAL's: the stack region painted (first thing at reset, before
 * .data and .bss are set up: it uses neither). */
void mcu_paint_stack(void);
/* The bytes the UART holds moved into its ring
 * (interrupt context). */
void mcu_uart_rx_isr(unsigned uart);
/* The clock from the port's tick count and the microseconds into the
 * current tick (interrupts masked), never stepping back: a port whose
 * counter reads as the end of a tick before its first reload is held. */
uint64_t mcu_clock_us(uint32_t ms, uint32_t us_in_ms);
/* Whether received input is waiting in a ring (interrupts masked). */
int mcu_input_waiting(void);

#endif
