/*
 * node_store.h - records in the HAL's non-volatile storage, each with a
 * magic word, a length and a CRC (CRC-16/X.25 of mavlink's checksum.h), so
 * a blank or torn record is detected and ignored.
 *
 * Layout (offsets in HAL storage):
 *   0x000  signing record: newest accepted MAVLink signing timestamp (u64)
 *   0x040  settings record: the node's parameters (PARAM_*), written by
 *          MAV_CMD_PREFLIGHT_STORAGE
 */
#ifndef COVCTL_NODE_STORE_H
#define COVCTL_NODE_STORE_H

#include <stdint.h>

#define NS_OFF_SIGNING 0x000U
#define NS_OFF_SETTINGS 0x040U
#define NS_MAGIC_SIGNING 0x4E474953U  /* "SIGN" */
#define NS_MAGIC_SETTINGS 0x534D5250U /* "PRMS" */
#define NS_MAX_RECORD 512U

typedef int (*ns_read_fn)(void *ctx, uint32_t off, void *buf, uint32_t len);
typedef int (*ns_write_fn)(void *ctx, uint32_t off, const void *buf, uint32_t len);

/* 0 when a valid record of exactly len bytes with this magic is at off
 * (copied to buf); -1 otherwise (buf may have been overwritten). */
int ns_load(ns_read_fn rd, void *ctx, uint32_t off, uint32_t magic, void *buf, uint32_t len);

/* 0, or -1 when the write failed. */
int ns_save(ns_write_fn wr, void *ctx, uint32_t off, uint32_t magic, const void *buf,
            uint32_t len);

#endif /* COVCTL_NODE_STORE_H */
