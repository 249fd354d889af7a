/*
 * fuzz_common.h - the SwarmBot node program (node_program) with stub I/O for the libFuzzer targets
 * (tests/protocol/test_fuzz.py builds them with
 * clang -fsanitize=fuzzer,address,undefined).
 */
#ifndef COVCTL_FUZZ_COMMON_H
#define COVCTL_FUZZ_COMMON_H

#include <stdint.h>
#include <string.h>

#include "swarmbot.h"

static sb_node_t *fz_node; /* node_program.node */
static uint8_t fz_store[1024];
static size_t fz_out;

static size_t fz_write(void *ctx, const uint8_t *buf, size_t len)
{
    (void)ctx;
    (void)buf;
    fz_out += len;
    return len;
}

static int fz_can(void *ctx, const can_frame_t *f)
{
    (void)ctx;
    fz_out += f->dlc;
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

/* A node in lockstep, armed, with the all-0x42 key (the seed generator
 * signs its commands with it). */
static void fz_boot(void)
{
    static const uint8_t key[32] = {
        0x42, 0x42, 0x42, 0x42, 0x42, 0x42, 0x42, 0x42, 0x42, 0x42, 0x42,
        0x42, 0x42, 0x42, 0x42, 0x42, 0x42, 0x42, 0x42, 0x42, 0x42, 0x42,
        0x42, 0x42, 0x42, 0x42, 0x42, 0x42, 0x42, 0x42, 0x42, 0x42};
    node_io_t io;
    io.radio_write = fz_write;
    io.can_send = fz_can;
    io.store_read = fz_rd;
    io.store_write = fz_wr;
    io.ctx = NULL;
    memset(fz_store, 0, sizeof fz_store);
    node_init(&io, 1U, 1, 1, 0, key, 0U);
    fz_node = (sb_node_t *)(void *)node_program.node;
}

#endif
