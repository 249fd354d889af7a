/* node_store.c - checked records in non-volatile storage (node_store.h). */
#include "node_store.h"

#include "mav.h" /* crc_calculate (CRC-16/X.25) */

typedef struct {
    uint32_t magic;
    uint16_t len;
    uint16_t crc;
} ns_header_t;

static uint16_t record_crc(const ns_header_t *h, const uint8_t *p, uint32_t len)
{
    uint16_t crc = crc_calculate((const uint8_t *)&h->magic, 4U);
    uint32_t i;
    crc_accumulate((uint8_t)(h->len & 0xFFU), &crc);
    crc_accumulate((uint8_t)(h->len >> 8), &crc);
    for (i = 0; i < len; i++) {
        crc_accumulate(p[i], &crc);
    }
    return crc;
}

int ns_load(ns_read_fn rd, void *ctx, uint32_t off, uint32_t magic, void *buf, uint32_t len)
{
    ns_header_t h;
    if (len > NS_MAX_RECORD || rd(ctx, off, &h, (uint32_t)sizeof h) != 0) {
        return -1;
    }
    if (h.magic != magic || h.len != len ||
        rd(ctx, off + (uint32_t)sizeof h, buf, len) != 0) {
        return -1;
    }
    return record_crc(&h, (const uint8_t *)buf, len) == h.crc ? 0 : -1;
}

int ns_save(ns_write_fn wr, void *ctx, uint32_t off, uint32_t magic, const void *buf,
            uint32_t len)
{
    ns_header_t h;
    if (len > NS_MAX_RECORD) {
        return -1;
    }
    h.magic = magic;
    h.len = (uint16_t)len;
    h.crc = record_crc(&h, (const uint8_t *)buf, len);
    if (wr(ctx, off + (uint32_t)sizeof h, buf, len) != 0) {
        return -1;
    }
    return wr(ctx, off, &h, (uint32_t)sizeof h);
}
