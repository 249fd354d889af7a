/* fuzz_quad.c - libFuzzer target over every input of the quad-rotor node
 * (tests/node/test_quad_node.py builds it with mk/quad.mk's quad-fuzz and
 * runs it).  Byte 0 selects the entry point: even, the rest is radio bytes
 * (MAVLink framing, signing, every handler, with the lockstep ticks it
 * contains driving Algorithm 2 steps and PID updates); odd, the rest is
 * CAN frames of 11 bytes each (id low, id high, dlc, 8 data bytes). */
#include <stdint.h>
#include <string.h>

#include "quad.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static qd_node_t *fz_node; /* node_program.node */
static uint8_t fz_store[1024];

static size_t fz_write(void *ctx, const uint8_t *buf, size_t len)
{
    (void)ctx;
    (void)buf;
    return len;
}

static int fz_can(void *ctx, const can_frame_t *f)
{
    (void)ctx;
    (void)f;
    return 0;
}

static int fz_rd(void *ctx, uint32_t off, void *buf, uint32_t len)
{
    (void)ctx;
    if (off > sizeof fz_store || len > sizeof fz_store - off) {
        return -1;
    }
    memcpy(buf, &fz_store[off], len);
    return 0;
}

static int fz_wr(void *ctx, uint32_t off, const void *buf, uint32_t len)
{
    (void)ctx;
    if (off > sizeof fz_store || len > sizeof fz_store - off) {
        return -1;
    }
    memcpy(&fz_store[off], buf, len);
    return 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    node_io_t io;
    size_t off = 1;
    if (size < 1) {
        return 0;
    }
    io.radio_write = fz_write;
    io.can_send = fz_can;
    io.store_read = fz_rd;
    io.store_write = fz_wr;
    io.ctx = NULL;
    memset(fz_store, 0, sizeof fz_store);
    node_init(&io, 2U, 1, 1, 1, NULL, 0U);
    fz_node = (qd_node_t *)(void *)node_program.node;
    if ((data[0] & 1U) == 0U) {
        unsigned guard = 0;
        while (off < size && guard++ < 100000U) {
            off += node_radio_bytes(&fz_node->base, data + off, size - off, (uint64_t)off);
            node_run(&fz_node->base, 0U);
        }
        node_radio_idle(&fz_node->base, (uint64_t)size + 1000000U);
        node_run(&fz_node->base, 0U);
        return 0;
    }
    while (off + 11U <= size) {
        can_frame_t f;
        memset(&f, 0, sizeof f);
        f.id = (uint32_t)data[off] | ((uint32_t)(data[off + 1] & 7U) << 8);
        f.dlc = (uint8_t)(data[off + 2] % 9U);
        memcpy(f.data, &data[off + 3], f.dlc);
        node_can_frame(&fz_node->base, &f);
        off += 11U;
    }
    fz_node->base.now = 1000U;
    fz_node->base.time_valid = 1U;
    node_run(&fz_node->base, 0U);
    return 0;
}
