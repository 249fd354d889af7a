/*
 * hal_cm3.c - the node HAL on Cortex-M3, QEMU mps2-an385.
 *
 *   radio   CMSDK UART0 (0x40004000)
 *   CAN     CMSDK UART1 (0x40005000) carrying can_stream.h frames (the
 *           board has no CAN controller; a transceiver bridge or the
 *           harness sits on the other end)
 *   clock   SysTick at 1 kHz from the 25 MHz core clock, microseconds from
 *           the current count
 *   storage the .nvram region (mps2_an385.ld); the signing key is
 *           provisioned there at offset 0x300 as a node_store record
 *           (magic "KEY!", 32 bytes), e.g. by the flashing tool
 *
 * Boot configuration: system id 1, free-running, disarmed, secure; a
 * settings record (node_store) overrides the controller parameters.
 */
#include <stdint.h>
#include <string.h>

#include "can_stream.h"
#include "hal.h"
#include "node_store.h"

#define UART0_BASE 0x40004000UL
#define UART1_BASE 0x40005000UL
#define UART_DATA 0x00UL
#define UART_STATE 0x04UL
#define UART_CTRL 0x08UL
#define UART_BAUDDIV 0x10UL
#define UART_TX_FULL 0x1UL
#define UART_RX_FULL 0x2UL
#define REG(addr) (*(volatile uint32_t *)(addr))

#define SYST_CSR 0xE000E010UL
#define SYST_RVR 0xE000E014UL
#define SYST_CVR 0xE000E018UL
#define CORE_HZ 25000000UL
#define TICK_RELOAD (CORE_HZ / 1000UL - 1UL)

#define KEY_OFF 0x300U
#define KEY_MAGIC 0x2159454BU /* "KEY!" */

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _estack;
int main(int argc, char **argv);
void cm3_reset(void);
void cm3_default(void);
void cm3_systick(void);

static volatile uint32_t ms_ticks;
static uint8_t nvram[HAL_STORAGE_SIZE] __attribute__((section(".nvram")));
static can_stream_rx_t can_rx;
static can_frame_t can_q[4];
static uint32_t can_q_len;
static uint32_t can_q_off;

__attribute__((section(".vectors"), used))
static void (*const vectors[16])(void) = {
    (void (*)(void))(uintptr_t)&_estack, cm3_reset, cm3_default, cm3_default,
    cm3_default, cm3_default, cm3_default, 0, 0, 0, 0, cm3_default, cm3_default, 0,
    cm3_default, cm3_systick,
};

void cm3_reset(void)
{
    uint32_t *src = &_sidata;
    uint32_t *dst;
    for (dst = &_sdata; dst < &_edata; dst++) {
        *dst = *src++;
    }
    for (dst = &_sbss; dst < &_ebss; dst++) {
        *dst = 0U;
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

static void uart_init(uint32_t base)
{
    REG(base + UART_BAUDDIV) = 16U;
    REG(base + UART_CTRL) = 0x3U; /* TX and RX enabled */
}

static int store_read(void *ctx, uint32_t off, void *buf, uint32_t len)
{
    (void)ctx;
    return hal_storage_read(off, buf, len);
}

int hal_init(int argc, char **argv, hal_boot_t *boot)
{
    (void)argc;
    (void)argv;
    uart_init(UART0_BASE);
    uart_init(UART1_BASE);
    REG(SYST_RVR) = TICK_RELOAD;
    REG(SYST_CVR) = 0U;
    REG(SYST_CSR) = 0x7U; /* core clock, interrupt, enable */
    can_stream_init(&can_rx);
    memset(boot, 0, sizeof *boot);
    boot->sysid = 1U;
    if (ns_load(store_read, 0, KEY_OFF, KEY_MAGIC, boot->key, HAL_KEY_LEN) == 0) {
        boot->have_key = 1U;
    }
    return 0;
}

size_t hal_serial_read(unsigned link, uint8_t *buf, size_t cap)
{
    size_t n = 0;
    if (link != HAL_LINK_RADIO) {
        return 0;
    }
    while (n < cap && (REG(UART0_BASE + UART_STATE) & UART_RX_FULL) != 0U) {
        buf[n++] = (uint8_t)REG(UART0_BASE + UART_DATA);
    }
    return n;
}

static void uart_put(uint32_t base, const uint8_t *buf, size_t len)
{
    size_t i;
    for (i = 0; i < len; i++) {
        while ((REG(base + UART_STATE) & UART_TX_FULL) != 0U) {
        }
        REG(base + UART_DATA) = buf[i];
    }
}

size_t hal_serial_write(unsigned link, const uint8_t *buf, size_t len)
{
    if (link != HAL_LINK_RADIO) {
        return 0;
    }
    uart_put(UART0_BASE, buf, len);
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
        if ((REG(UART1_BASE + UART_STATE) & UART_RX_FULL) == 0U) {
            return 0;
        }
        c = (uint8_t)REG(UART1_BASE + UART_DATA);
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
    uart_put(UART1_BASE, buf, n);
    return 0;
}

uint32_t hal_can_errors(void)
{
    return can_rx.errors;
}

uint64_t hal_clock_us(void)
{
    uint32_t ms;
    uint32_t cvr;
    do {
        ms = ms_ticks;
        cvr = REG(SYST_CVR);
    } while (ms != ms_ticks);
    return (uint64_t)ms * 1000U + (TICK_RELOAD - cvr) / (CORE_HZ / 1000000UL);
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

void hal_idle(uint32_t max_us)
{
    (void)max_us;
    __asm__ volatile("wfi"); /* the 1 kHz SysTick wakes us */
}

int hal_should_exit(void)
{
    return 0;
}
