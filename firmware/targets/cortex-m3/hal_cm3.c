/*
 * hal_cm3.c - the node HAL on Cortex-M3, QEMU mps2-an385.
 *
 *   radio   CMSDK UART0 (0x40004000, RX interrupt: IRQ 0)
 *   CAN     CMSDK UART1 (0x40005000, RX interrupt: IRQ 2) carrying
 *           can_stream.h frames (the board has no CAN controller; a
 *           transceiver bridge or the harness sits on the other end)
 *   clock   SysTick at 1 kHz from the 25 MHz core clock, microseconds from
 *           the current count
 *   storage the .nvram region (mps2_an385.ld); the signing key is
 *           provisioned there at offset 0x300 as a node_store record
 *           (magic "KEY!", 32 bytes), e.g. by the flashing tool
 *
 * Received bytes are moved by the UART RX interrupts into ring buffers, so
 * the WFI in hal_idle wakes as soon as input arrives (the SysTick wakes it
 * for the deadlines); the UARTs hold one byte each, and polling them only
 * from the main loop would also lose bytes while a control step runs.
 *
 * Boot configuration: system id 1, free-running, disarmed, secure, unless a
 * boot record (node_store, offset 0x340, magic "BOOT", 4 bytes: system id,
 * lockstep, armed, insecure) says otherwise; a settings record (node_store)
 * overrides the controller parameters.  The .nvram region is not cleared at
 * reset, so a loader (QEMU: -device loader,file=nv.bin,addr=0x20100000)
 * can provision it.
 *
 * Stack painting: at reset every word of the stack region below the reset
 * handler's own frame is set to cm3_stack_paint before anything else runs;
 * a word that no longer holds it has been used.  The harness reads the
 * region back through QEMU's monitor when a node ends (the lowest changed
 * word is the high-water mark), taking the pattern and the region's bounds
 * from the image's symbols, so they are defined here and in the linker
 * script only.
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

#define KEY_OFF 0x300U
#define KEY_MAGIC 0x2159454BU /* "KEY!" */
#define BOOT_OFF 0x340U
#define BOOT_MAGIC 0x544F4F42U /* "BOOT" */

/* Receive rings (producer: the RX interrupt; consumer: the main loop).
 * When a ring is full the interrupt leaves the byte in the UART and masks
 * its RX interrupt: the sender is held back (flow control) instead of a
 * byte being lost, and ring_read unmasks it once there is room. */
#define RING_SIZE 64U
typedef struct {
    uint8_t buf[RING_SIZE];
    volatile uint32_t head; /* written by the interrupt */
    volatile uint32_t tail; /* written by the main loop */
    volatile uint32_t held; /* 1: RX interrupt masked, ring was full */
    uint32_t base;
} ring_t;

/* From mps2_an385.ld (arrays of unknown size: only their addresses count). */
extern uint32_t cm3_data_load[], cm3_data_start[], cm3_data_end[];
extern uint32_t cm3_bss_start[], cm3_bss_end[], cm3_stack_bottom[], cm3_stack_top[];
int main(int argc, char **argv);
void cm3_reset(void);
void cm3_default(void);
void cm3_systick(void);
void cm3_uart0_rx(void);
void cm3_uart1_rx(void);

/* The stack's paint (see the header); read by the harness from the image. */
__attribute__((used)) const uint32_t cm3_stack_paint = 0xA5A5A5A5UL;
/* Bytes left unpainted below the reset handler's frame: that frame and the
 * calls the handler makes before main (none) stay above this. */
#define PAINT_GAP 64U

static volatile uint32_t ms_ticks;
static uint64_t clock_last; /* newest hal_clock_us value */
static uint8_t nvram[HAL_STORAGE_SIZE] __attribute__((section(".nvram")));
static ring_t radio_ring = {{0}, 0U, 0U, 0U, UART0_BASE};
static ring_t can_ring = {{0}, 0U, 0U, 0U, UART1_BASE};
static can_stream_rx_t can_rx;
static can_frame_t can_q[4];
static uint32_t can_q_len;
static uint32_t can_q_off;

/* 16 system exceptions, then external interrupts 0..3 (UART0 RX/TX, UART1
 * RX/TX on mps2-an385). */
__attribute__((section(".vectors"), used))
static void (*const vectors[20])(void) = {
    (void (*)(void))(uintptr_t)cm3_stack_top, cm3_reset, cm3_default, cm3_default,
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
    {
        /* the paint: volatile stores, so no library call does it below us */
        volatile uint32_t *stack = cm3_stack_bottom;
        uint32_t here = 0U;
        uintptr_t lim = (uintptr_t)&here - PAINT_GAP;
        size_t n_stack = (lim - (uintptr_t)cm3_stack_bottom) / sizeof(uint32_t);
        for (i = 0; i < n_stack; i++) {
            stack[i] = cm3_stack_paint;
        }
        (void)here;
    }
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

/* Moves the bytes the UART holds into the ring (interrupt context, or
 * interrupts masked). */
static void uart_drain(ring_t *r)
{
    REG(r->base + UART_INT) = UART_INT_RX; /* clear first: a later byte re-raises it */
    while ((REG(r->base + UART_STATE) & UART_RX_FULL) != 0U) {
        uint32_t h = r->head;
        if (h - r->tail >= RING_SIZE) {
            REG(r->base + UART_CTRL) = UART_CTRL_TX_RX; /* hold the sender back */
            r->held = 1U;
            return;
        }
        r->buf[h & (RING_SIZE - 1U)] = (uint8_t)REG(r->base + UART_DATA);
        r->head = h + 1U;
    }
}

void cm3_uart0_rx(void)
{
    uart_drain(&radio_ring);
}

void cm3_uart1_rx(void)
{
    uart_drain(&can_ring);
}

static size_t ring_read(ring_t *r, uint8_t *buf, size_t cap)
{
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
        __asm__ volatile("cpsid i" ::: "memory");
        r->held = 0U;
        REG(r->base + UART_CTRL) = UART_CTRL_TX_RX | UART_CTRL_RX_INT;
        uart_drain(r);
        __asm__ volatile("cpsie i" ::: "memory");
    }
    return n;
}

static void uart_init(uint32_t base, uint32_t irq)
{
    REG(base + UART_BAUDDIV) = 16U;
    REG(base + UART_INT) = 0xFU;
    REG(base + UART_CTRL) = UART_CTRL_TX_RX | UART_CTRL_RX_INT;
    REG(NVIC_ISER0) = 1UL << irq;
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
    uart_init(UART0_BASE, UART0_RX_IRQ);
    uart_init(UART1_BASE, UART1_RX_IRQ);
    REG(SYST_RVR) = TICK_RELOAD;
    REG(SYST_CVR) = 0U;
    REG(SYST_CSR) = 0x7U; /* core clock, interrupt, enable */
    __asm__ volatile("cpsie i" ::: "memory");
    return 0;
}

size_t hal_serial_read(unsigned link, uint8_t *buf, size_t cap)
{
    if (link != HAL_LINK_RADIO) {
        return 0;
    }
    return ring_read(&radio_ring, buf, cap);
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
        if (ring_read(&can_ring, &c, 1U) == 0U) {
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
    uint64_t us;
    /* With interrupts masked, a wrap of the counter shows as a pending
     * SysTick that ms_ticks does not yet include: count it here, else the
     * clock would step back by a millisecond. */
    __asm__ volatile("cpsid i" ::: "memory");
    ms = ms_ticks;
    cvr = REG(SYST_CVR);
    if ((REG(SCB_ICSR) & ICSR_PENDSTSET) != 0U) {
        ms++;
        cvr = REG(SYST_CVR);
    }
    us = (uint64_t)ms * 1000U + (TICK_RELOAD - cvr) / (CORE_HZ / 1000000UL);
    /* Until the first reload the counter reads 0 (hal_init clears it), which
     * would read as the end of millisecond 0: never step back. */
    if (us < clock_last) {
        us = clock_last;
    }
    clock_last = us;
    __asm__ volatile("cpsie i" ::: "memory");
    return us;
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
    /* Sleep only when no input is waiting; an interrupt taken between this
     * check and the WFI leaves its pending state set, and a pending
     * interrupt makes WFI return at once (interrupts masked: PRIMASK). */
    __asm__ volatile("cpsid i" ::: "memory");
    if (max_us > 0U && radio_ring.head == radio_ring.tail && can_ring.head == can_ring.tail) {
        __asm__ volatile("wfi" ::: "memory");
    }
    __asm__ volatile("cpsie i" ::: "memory");
}

int hal_should_exit(void)
{
    return 0;
}
