/*
 * node_main.c - the event loop of every node program over hal.h (the
 * program itself, node_program, is chosen by what is linked).
 *
 * Each turn: feed the radio bytes received (stopping at a lockstep tick),
 * drain the CAN bus, run what is due, sleep until input or the next
 * deadline.  In lockstep the harness writes a tick's CAN frames before the
 * tick's SYSTEM_TIME, so once the tick is seen every frame of it is already
 * on the bus and draining it before node_run makes the step deterministic.
 */
#include <stddef.h>
#include <stdint.h>

#include "hal.h"
#include "node_runtime.h"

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

static const node_io_t io = {io_radio_write, io_can_send, io_store_read, io_store_write, NULL};

/* The board, then the node (its own frame: not on the loop's). */
NODE_NOINLINE static int boot_node(int argc, char **argv)
{
    static hal_boot_t boot;
    if (hal_init(argc, argv, &boot) != 0) {
        return -1;
    }
    node_init(&io, boot.sysid, boot.lockstep, boot.armed, boot.insecure,
              boot.have_key ? boot.key : NULL, hal_clock_us());
    return 0;
}

int main(int argc, char **argv)
{
    static can_frame_t f;
    node_t *node = node_program.node;
    size_t rx_len = 0;
    size_t rx_off = 0;
    if (boot_node(argc, argv) != 0) {
        return 2;
    }
    while (!hal_should_exit()) {
        if (rx_off == rx_len) {
            rx_len = hal_serial_read(HAL_LINK_RADIO, rx, sizeof rx);
            rx_off = 0;
        }
        if (rx_off < rx_len) {
            rx_off += node_radio_bytes(node, &rx[rx_off], rx_len - rx_off, hal_clock_us());
        } else {
            node_radio_idle(node, hal_clock_us());
        }
        while (hal_can_recv(&f) > 0) {
            node_can_frame(node, &f);
        }
        node_can_transport_errors(node, hal_can_errors());
        node_run(node, hal_clock_us());
        if (rx_off == rx_len) {
            hal_idle(node_idle_us(node, hal_clock_us()));
        }
    }
    return 0;
}
