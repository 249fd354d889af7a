/*
 * quad_main.c - the quad-rotor node's event loop over hal.h.
 *
 * Each turn: feed the radio bytes received (stopping at a lockstep tick),
 * drain the CAN bus, run what is due, sleep until input or the next
 * deadline.  In lockstep the harness writes a tick's CAN frames before the
 * tick's SYSTEM_TIME, so once the tick is seen every frame of it is already
 * on the bus and draining it before qd_run makes the step deterministic.
 */
#include <stddef.h>
#include <stdint.h>

#include "hal.h"
#include "quad.h"

static qd_node_t node;
static uint8_t rx[128];

static size_t io_radio_write(void *ctx, const uint8_t *buf, size_t len)
{
    (void)ctx;
    return hal_serial_write(HAL_LINK_RADIO, buf, len);
}

static int io_can_send(void *ctx, const can_frame_t *f)
{
    (void)ctx;
    return hal_can_send(f);
}

static int io_store_read(void *ctx, uint32_t off, void *buf, uint32_t len)
{
    (void)ctx;
    return hal_storage_read(off, buf, len);
}

static int io_store_write(void *ctx, uint32_t off, const void *buf, uint32_t len)
{
    (void)ctx;
    return hal_storage_write(off, buf, len);
}

int main(int argc, char **argv)
{
    static hal_boot_t boot;
    qd_io_t io;
    size_t rx_len = 0;
    size_t rx_off = 0;
    if (hal_init(argc, argv, &boot) != 0) {
        return 2;
    }
    io.radio_write = io_radio_write;
    io.can_send = io_can_send;
    io.store_read = io_store_read;
    io.store_write = io_store_write;
    io.ctx = NULL;
    qd_init(&node, &io, boot.sysid, boot.lockstep, boot.armed, boot.insecure,
            boot.have_key ? boot.key : NULL, hal_clock_us());
    while (!hal_should_exit()) {
        can_frame_t f;
        int more;
        if (rx_off == rx_len) {
            rx_len = hal_serial_read(HAL_LINK_RADIO, rx, sizeof rx);
            rx_off = 0;
        }
        if (rx_off < rx_len) {
            rx_off += qd_radio_bytes(&node, &rx[rx_off], rx_len - rx_off, hal_clock_us());
        } else {
            qd_radio_idle(&node, hal_clock_us());
        }
        while (hal_can_recv(&f) > 0) {
            qd_can_frame(&node, &f);
        }
        qd_can_transport_errors(&node, hal_can_errors());
        qd_run(&node, hal_clock_us());
        more = rx_off < rx_len;
        if (!more) {
            hal_idle(qd_idle_us(&node, hal_clock_us()));
        }
    }
    return 0;
}
