/* node_link.c - MAVLink 2 link: framing, resynchronisation, signing. */
#include "node_link.h"

#include <stddef.h>

/* The transmit payload is 8-byte aligned (nl_link_t is, and txmsg's payload
 * is at a multiple of 8 in it): messages are built there in place. */
/* cppcheck-suppress unusedStructMember ; a layout probe, read by offsetof only */
struct nl_align_probe { char c; nl_link_t l; };
typedef char nl_link_aligned[offsetof(struct nl_align_probe, l) % 8U == 0U ? 1 : -1];
typedef char nl_tx_payload_aligned[(offsetof(nl_link_t, txmsg) +
                                    offsetof(mavlink_message_t, payload64)) % 8U == 0U ? 1 : -1];

void nl_init(nl_link_t *l, uint8_t sysid, uint8_t compid, nl_write_fn write, void *ctx)
{
    memset(l, 0, sizeof *l);
    l->sysid = sysid;
    l->compid = compid;
    l->write = write;
    l->write_ctx = ctx;
    l->rxst.parse_state = MAVLINK_PARSE_STATE_IDLE;
}

void nl_set_key(nl_link_t *l, const uint8_t *key, int have_key, int insecure)
{
    l->have_key = (uint8_t)(have_key != 0);
    l->insecure = (uint8_t)(insecure != 0);
    memset(&l->signing, 0, sizeof l->signing);
    memset(&l->streams, 0, sizeof l->streams);
    if (have_key) {
        memcpy(l->signing.secret_key, key, sizeof l->signing.secret_key);
    }
}

void nl_restore_timestamp(nl_link_t *l, uint64_t ts)
{
    /* one tick past the newest timestamp ever accepted */
    if (ts + 1U > l->signing.timestamp) {
        l->signing.timestamp = ts + 1U;
    }
}

uint64_t nl_signing_timestamp(const nl_link_t *l)
{
    return l->signing.timestamp;
}

int nl_len_ok(const mavlink_message_t *msg)
{
    const mavlink_msg_entry_t *e = mavlink_get_msg_entry(msg->msgid);
    return e != NULL && msg->len <= e->max_msg_len;
}

static void win_consume(nl_link_t *l, uint16_t k)
{
    memmove(l->win, &l->win[k], (size_t)(l->win_len - k));
    l->win_len = (uint16_t)(l->win_len - k);
    l->win_pos = (uint16_t)(l->win_pos > k ? (unsigned)l->win_pos - k : 0U);
}

/* A frame starting at win[0] was rejected: restart the parser and rescan
 * from the next start marker after win[0]. */
static void win_reject(nl_link_t *l)
{
    uint16_t k = 1U;
    l->cnt.bad_crc++;
    memset(&l->rxst, 0, sizeof l->rxst);
    l->rxst.parse_state = MAVLINK_PARSE_STATE_IDLE;
    while (k < l->win_len && l->win[k] != MAVLINK_STX && l->win[k] != MAVLINK_STX_MAVLINK1) {
        k++;
    }
    win_consume(l, k);
    l->win_pos = 0;
}

/* Runs the parser over the window; returns non-zero when a handler asked
 * to stop. */
static int win_process(nl_link_t *l, nl_handler_fn h, void *ctx)
{
    while (l->win_pos < l->win_len) {
        uint8_t c = l->win[l->win_pos++];
        /* the parse buffer holds the message until the next byte: no copy */
        uint8_t r = mavlink_frame_char_buffer(&l->rxbuf, &l->rxst, c, NULL, NULL);
        if (r == MAVLINK_FRAMING_OK) {
            win_consume(l, l->win_pos);
            if (l->rxbuf.magic != MAVLINK_STX) {
                l->cnt.bad_field++; /* MAVLink 1 */
                continue;
            }
            l->cnt.rx++;
            if (h(ctx, &l->rxbuf) != 0) {
                return 1;
            }
        } else if (r == MAVLINK_FRAMING_BAD_CRC || r == MAVLINK_FRAMING_BAD_SIGNATURE) {
            win_reject(l);
        } else if (l->rxst.parse_state <= MAVLINK_PARSE_STATE_IDLE) {
            if (l->win_pos == 1U) {
                win_consume(l, 1U); /* a byte outside any frame */
            } else {
                win_reject(l);      /* a frame abandoned by the parser */
            }
        }
    }
    return 0;
}

int nl_partial(const nl_link_t *l)
{
    return l->win_len > 0U;
}

int nl_expire(nl_link_t *l, uint64_t mono_us, nl_handler_fn h, void *ctx)
{
    if (l->win_len == 0U || l->win_pos < l->win_len ||
        mono_us - l->last_rx_us < NL_FRAME_TIMEOUT_US) {
        return win_process(l, h, ctx);
    }
    win_reject(l);
    return win_process(l, h, ctx);
}

size_t nl_feed(nl_link_t *l, const uint8_t *buf, size_t len, uint64_t mono_us,
               nl_handler_fn h, void *ctx)
{
    size_t i = 0;
    if (len > 0U) {
        l->last_rx_us = mono_us;
    }
    if (win_process(l, h, ctx) != 0) {
        return 0;
    }
    while (i < len) {
        if (l->win_len >= sizeof l->win) {
            win_reject(l); /* cannot happen: a frame ends within the window */
            if (win_process(l, h, ctx) != 0) {
                return i;
            }
            continue;
        }
        l->win[l->win_len++] = buf[i++];
        if (win_process(l, h, ctx) != 0) {
            return i;
        }
    }
    return i;
}

int nl_authorise(nl_link_t *l, const mavlink_message_t *msg)
{
    if (!l->have_key) {
        if (l->insecure) {
            return 1;
        }
        l->cnt.unsigned_cmd++;
        return 0;
    }
    if ((msg->incompat_flags & MAVLINK_IFLAG_SIGNED) == 0U) {
        l->cnt.unsigned_cmd++;
        return 0;
    }
    if (!mavlink_signature_check(&l->signing, &l->streams, msg)) {
        if (l->signing.last_status == MAVLINK_SIGNING_STATUS_REPLAY ||
            l->signing.last_status == MAVLINK_SIGNING_STATUS_OLD_TIMESTAMP) {
            l->cnt.replay++;
        } else {
            l->cnt.bad_sig++;
        }
        return 0;
    }
    return 1;
}

void *nl_tx_begin(nl_link_t *l)
{
    memset(_MAV_PAYLOAD_NON_CONST(&l->txmsg), 0, MAVLINK_MAX_PAYLOAD_LEN);
    return _MAV_PAYLOAD_NON_CONST(&l->txmsg);
}

void nl_tx_end(nl_link_t *l, uint32_t msgid, uint8_t len, uint8_t min_len, uint8_t crc_extra)
{
    uint16_t n;
    l->txmsg.msgid = msgid & 0xFFFFFFU;
    n = mavlink_finalize_message_buffer(&l->txmsg, l->sysid, l->compid, &l->txst, min_len,
                                          len, crc_extra);
    /* From magic on, the finalized message is the frame as sent (header,
     * payload, CRC): what mavlink's own signing code hashes. */
    if (l->write(l->write_ctx, (const uint8_t *)&l->txmsg.magic, n) != n) {
        l->cnt.tx_dropped++;
    }
}

void nl_send(nl_link_t *l, uint32_t msgid, const void *payload, uint8_t len,
             uint8_t min_len, uint8_t crc_extra)
{
    memcpy(nl_tx_begin(l), payload, len);
    nl_tx_end(l, msgid, len, min_len, crc_extra);
}
