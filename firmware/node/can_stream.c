/* can_stream.c - see can_stream.h for the wire format. */
#include "can_stream.h"

#include <string.h>

uint16_t can_stream_crc(const uint8_t *p, size_t n)
{
    uint16_t crc = 0xFFFFU;
    size_t i;
    for (i = 0; i < n; i++) {
        unsigned b;
        crc = (uint16_t)(crc ^ (uint16_t)((uint16_t)p[i] << 8));
        for (b = 0; b < 8U; b++) {
            if ((crc & 0x8000U) != 0U) {
                crc = (uint16_t)((uint16_t)(crc << 1) ^ 0x1021U);
            } else {
                crc = (uint16_t)(crc << 1);
            }
        }
    }
    return crc;
}

void can_stream_init(can_stream_rx_t *rx)
{
    memset(rx, 0, sizeof *rx);
}

static uint32_t get_id(const uint8_t *b)
{
    return (uint32_t)b[0] | ((uint32_t)b[1] << 8) | ((uint32_t)b[2] << 16) |
           ((uint32_t)b[3] << 24);
}

/* 1: the bytes so far can still start a frame; 0: they cannot. */
static int header_ok(const uint8_t *buf, uint8_t len)
{
    uint8_t flags;
    if (len >= 1U && buf[0] != CAN_STREAM_SYNC) {
        return 0;
    }
    if (len < 2U) {
        return 1;
    }
    flags = buf[1];
    if ((flags & 0xE0U) != 0U || (flags & 0x0FU) > 8U) {
        return 0;
    }
    if (len >= 6U) {
        uint32_t id = get_id(&buf[2]);
        uint32_t max = ((flags & 0x10U) != 0U) ? CAN_EXT_ID_MAX : CAN_STD_ID_MAX;
        if (id > max) {
            return 0;
        }
    }
    return 1;
}

/* Drops the sync byte of a rejected frame and moves to the next sync byte
 * in the buffer (or empties it); the bytes kept are re-examined. */
static void resync(can_stream_rx_t *rx)
{
    uint8_t k = 1U;
    while (k < rx->len && rx->buf[k] != CAN_STREAM_SYNC) {
        k++;
    }
    memmove(rx->buf, &rx->buf[k], (size_t)(rx->len - k));
    rx->len = (uint8_t)(rx->len - k);
}

size_t can_stream_feed(can_stream_rx_t *rx, const uint8_t *data, size_t len,
                       can_frame_t *out, size_t max_out, size_t *used)
{
    size_t n_out = 0;
    size_t i = 0;
    while (n_out < max_out) {
        uint8_t need;
        /* Validate what is buffered; resynchronise until it is plausible. */
        while (rx->len > 0U && !header_ok(rx->buf, rx->len)) {
            if (rx->buf[0] == CAN_STREAM_SYNC) {
                rx->errors++;
            }
            resync(rx);
        }
        need = (rx->len >= 2U) ? (uint8_t)(8U + (rx->buf[1] & 0x0FU)) : 2U;
        /* after a resynchronisation the buffer may hold more than one frame */
        if (rx->len >= 2U && rx->len >= need) {
            uint8_t dlc = (uint8_t)(rx->buf[1] & 0x0FU);
            uint16_t crc = can_stream_crc(&rx->buf[1], (size_t)(5U + dlc));
            uint16_t got = (uint16_t)(rx->buf[6U + dlc] | ((uint16_t)rx->buf[7U + dlc] << 8));
            if (crc != got) {
                rx->errors++;
                resync(rx);
                continue;
            }
            memset(&out[n_out], 0, sizeof out[n_out]);
            out[n_out].id = get_id(&rx->buf[2]);
            out[n_out].ext = (uint8_t)((rx->buf[1] & 0x10U) != 0U);
            out[n_out].dlc = dlc;
            memcpy(out[n_out].data, &rx->buf[6], dlc);
            n_out++;
            rx->frames++;
            memmove(rx->buf, &rx->buf[need], (size_t)(rx->len - need));
            rx->len = (uint8_t)(rx->len - need);
            continue;
        }
        if (i >= len) {
            break;
        }
        if (rx->len == 0U && data[i] != CAN_STREAM_SYNC) {
            i++; /* garbage between frames */
            continue;
        }
        rx->buf[rx->len++] = data[i++];
    }
    if (used != NULL) {
        *used = i;
    }
    return n_out;
}

size_t can_stream_encode(const can_frame_t *f, uint8_t *buf)
{
    uint32_t max;
    uint16_t crc;
    if (f->dlc > 8U || f->ext > 1U) {
        return 0;
    }
    max = f->ext ? CAN_EXT_ID_MAX : CAN_STD_ID_MAX;
    if (f->id > max) {
        return 0;
    }
    buf[0] = (uint8_t)CAN_STREAM_SYNC;
    buf[1] = (uint8_t)(f->dlc | (f->ext ? 0x10U : 0U));
    buf[2] = (uint8_t)(f->id & 0xFFU);
    buf[3] = (uint8_t)((f->id >> 8) & 0xFFU);
    buf[4] = (uint8_t)((f->id >> 16) & 0xFFU);
    buf[5] = (uint8_t)((f->id >> 24) & 0xFFU);
    memcpy(&buf[6], f->data, f->dlc);
    crc = can_stream_crc(&buf[1], (size_t)(5U + f->dlc));
    buf[6U + f->dlc] = (uint8_t)(crc & 0xFFU);
    buf[7U + f->dlc] = (uint8_t)(crc >> 8);
    return (size_t)(8U + f->dlc);
}
