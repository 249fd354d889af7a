/*
 * hal_mcu.c - the node HAL that the bare-metal targets share: receive rings
 * fed by the UART interrupts, the radio and CAN links over them, the
 * storage region and the boot configuration it holds.  The target's port
 * (hal_port.h) supplies the registers, the interrupt mask, the clock and
 * sleep.
 *
 * Received bytes are moved by the UART receive interrupts into ring
 * buffers, so sleeping in hal_idle ends as soon as input arrives (the tick
 * ends it for the deadlines); the modelled UARTs hold one byte each, and
 * polling them only from the main loop would lose bytes while a control
 * step runs.  When a ring is full the interrupt leaves the byte in the UART
 * and masks its receive interrupt: the sender is held back (flow control)
 * instead of a byte being lost, and ring_read unmasks it once there is
 * room.
 *
 * Boot configuration: system id 1, free-running, disarmed, secure, unless a
 * boot record (node_store, offset 0x340, magic "BOOT", 4 bytes: system id,
 * lockstep, armed, insecure) says otherwise; a settings record (node_store)
 * overrides the controller parameters.  The signing key is provisioned at
 * offset 0x300 as a node_store record (magic "KEY!", 32 bytes), e.g. by the
 * flashing tool.  The storage region (section .nvram of the target's linker
 * script) is not cleared at reset, so a loader (QEMU: -device loader) can
 * provision it.
 */
#include <stdint.h>
#include <string.h>

#include "can_stream.h"
#include "hal.h"
#include "hal_port.h"
#include "node_store.h"

#define KEY_OFF 0x300U
#define KEY_MAGIC 0x2159454BU /* "KEY!" */
#define BOOT_OFF 0x340U
#define BOOT_MAGIC 0x544F4F42U /* "BOOT" */

#define RING_SIZE 64U
typedef struct {
    uint8_t buf[RING_SIZE];
    volatile uint32_t head; /* written by the interrupt */
    volatile uint32_t tail; /* written by the main loop */
    volatile uint32_t held; /* 1: receive interrupt masked, ring was full */
} ring_t;

/* Stack painting: mcu_paint_stack sets every word of the stack region
 * below its own frame to hal_stack_paint; a word that no longer holds it
 * has been used.  The harness reads the region back through QEMU's monitor
 * when a node ends (the lowest changed word is the high-water mark), taking
 * the pattern and the region's bounds from the image's symbols
 * (hal_stack_paint here, hal_stack_bottom and hal_stack_top in the target's
 * linker script, which also keeps the pattern in the image). */
extern uint32_t hal_stack_bottom[];
__attribute__((used)) const uint32_t hal_stack_paint = 0xA5A5A5A5UL;
/* Bytes left unpainted below mcu_paint_stack's frame (that frame and the
 * reset code's above it). */
#define PAINT_GAP 64U

static uint8_t nvram[HAL_STORAGE_SIZE] __attribute__((section(".nvram")));
static uint64_t clock_last; /* newest mcu_clock_us value */
static ring_t rings[2];
static can_stream_rx_t can_rx;
static can_frame_t can_q[4];
static uint32_t can_q_len;
static uint32_t can_q_off;

void mcu_paint_stack(void)
{
    /* volatile stores, so no library call does it below us */
    volatile uint32_t *stack = hal_stack_bottom;
    uint32_t here = 0U;
    uintptr_t lim = (uintptr_t)&here - PAINT_GAP;
    size_t n = (lim - (uintptr_t)hal_stack_bottom) / sizeof(uint32_t);
    size_t i;
    for (i = 0; i < n; i++) {
        stack[i] = hal_stack_paint;
    }
    (void)here;
}

void mcu_uart_rx_isr(unsigned uart)
{
    ring_t *r = &rings[uart & 1U];
    port_rx_ack(uart); /* clear first: a later byte re-raises it */
    while (port_rx_ready(uart)) {
        uint32_t h = r->head;
        if (h - r->tail >= RING_SIZE) {
            port_rx_irq(uart, 0); /* hold the sender back */
            r->held = 1U;
            return;
        }
        r->buf[h & (RING_SIZE - 1U)] = port_rx_take(uart);
        r->head = h + 1U;
    }
}

uint64_t mcu_clock_us(uint32_t ms, uint32_t us_in_ms)
{
    uint64_t us = (uint64_t)ms * 1000U + us_in_ms;
    if (us < clock_last) {
        us = clock_last;
    }
    clock_last = us;
    return us;
}

int mcu_input_waiting(void)
{
    return rings[MCU_UART_RADIO].head != rings[MCU_UART_RADIO].tail ||
           rings[MCU_UART_CAN].head != rings[MCU_UART_CAN].tail;
}

static size_t ring_read(unsigned uart, uint8_t *buf, size_t cap)
{
    ring_t *r = &rings[uart];
    size_t n = 0;
    uint32_t t = r->tail;
    uint32_t h = r->head;
    while (n < cap && t != h) {
        buf[n++] = r->buf[t & (RING_SIZE - 1U)];
        t++;
    }
    r->tail = t;
    if (r->held != 0U && n > 0U) {
        /* a byte that came while the interrupt was masked raised nothing */
        port_irq_off();
        r->held = 0U;
        port_rx_irq(uart, 1);
        mcu_uart_rx_isr(uart);
        port_irq_on();
    }
    return n;
}

static int store_read(void *ctx, uint32_t off, void *buf, uint32_t len)
{
    (void)ctx;
    return hal_storage_read(off, buf, len);
}

int hal_init(int argc, char **argv, hal_boot_t *boot)
{
    uint8_t rec[4];
    (void)argc;
    (void)argv;
    can_stream_init(&can_rx);
    memset(boot, 0, sizeof *boot);
    boot->sysid = 1U;
    if (ns_load(store_read, 0, BOOT_OFF, BOOT_MAGIC, rec, (uint32_t)sizeof rec) == 0 &&
        rec[0] >= 1U && rec[0] <= 250U) {
        boot->sysid = rec[0];
        boot->lockstep = (uint8_t)(rec[1] != 0U);
        boot->armed = (uint8_t)(rec[2] != 0U);
        boot->insecure = (uint8_t)(rec[3] != 0U);
    }
    if (ns_load(store_read, 0, KEY_OFF, KEY_MAGIC, boot->key, HAL_KEY_LEN) == 0) {
        boot->have_key = 1U;
    }
    port_init();
    return 0;
}

size_t hal_serial_read(unsigned link, uint8_t *buf, size_t cap)
{
    if (link != HAL_LINK_RADIO) {
        return 0;
    }
    return ring_read(MCU_UART_RADIO, buf, cap);
}

static void uart_put(unsigned uart, const uint8_t *buf, size_t len)
{
    size_t i;
    for (i = 0; i < len; i++) {
        port_tx(uart, buf[i]);
    }
}

size_t hal_serial_write(unsigned link, const uint8_t *buf, size_t len)
{
    if (link != HAL_LINK_RADIO) {
        return 0;
    }
    uart_put(MCU_UART_RADIO, buf, len);
    return len;
}

int hal_can_recv(can_frame_t *f)
{
    for (;;) {
        uint8_t c;
        size_t used = 0;
        if (can_q_off < can_q_len) {
            *f = can_q[can_q_off++];
            return 1;
        }
        can_q_off = 0;
        can_q_len = 0;
        if (ring_read(MCU_UART_CAN, &c, 1U) == 0U) {
            return 0;
        }
        can_q_len = (uint32_t)can_stream_feed(&can_rx, &c, 1U, can_q, 4U, &used);
    }
}

int hal_can_send(const can_frame_t *f)
{
    uint8_t buf[CAN_STREAM_MAX];
    size_t n = can_stream_encode(f, buf);
    if (n == 0U) {
        return -1;
    }
    uart_put(MCU_UART_CAN, buf, n);
    return 0;
}

uint32_t hal_can_errors(void)
{
    return can_rx.errors;
}

int hal_storage_read(uint32_t off, void *buf, uint32_t len)
{
    if (off > HAL_STORAGE_SIZE || len > HAL_STORAGE_SIZE - off) {
        return -1;
    }
    memcpy(buf, &nvram[off], len);
    return 0;
}

int hal_storage_write(uint32_t off, const void *buf, uint32_t len)
{
    if (off > HAL_STORAGE_SIZE || len > HAL_STORAGE_SIZE - off) {
        return -1;
    }
    memcpy(&nvram[off], buf, len);
    return 0;
}

int hal_should_exit(void)
{
    return 0;
}
