/*
 * node_link.h - one MAVLink 2 link of a node: framing with
 * resynchronisation, signing checks on commands, sending, and counters of
 * everything rejected.  Shared by the node programs.
 *
 * Receiving: bytes go through the generated parser (CRC with CRC_EXTRA,
 * length, incompatibility flags).  Unlike the bare parser, a rejected frame
 * (bad CRC, impossible header, unknown id) is rescanned from the byte after
 * its start marker, so a good frame that began inside garbage is not lost.
 * MAVLink 1 frames are rejected (MAVLink 2 only).
 *
 * Signing (MAVLink 2 message signing, SHA-256 based): the parser itself
 * accepts signed and unsigned frames; nl_authorise() decides for command
 * messages.  With a key loaded an unsigned command, a wrong signature and a
 * replayed or stale timestamp are rejected and counted; the newest accepted
 * timestamp is persisted by the caller (nl_signing_timestamp) and restored
 * at boot one tick later (nl_restore_timestamp), so a restarted node does
 * not accept any packet it could have accepted before.
 */
#ifndef COVCTL_NODE_LINK_H
#define COVCTL_NODE_LINK_H

#include <stddef.h>
#include <stdint.h>

#include "mav.h"

typedef struct {
    uint32_t rx;          /* messages accepted by the framing */
    uint32_t bad_crc;     /* frames rejected: CRC, length, header, unknown id */
    uint32_t bad_field;   /* messages with a field out of bounds */
    uint32_t unsigned_cmd;
    uint32_t bad_sig;
    uint32_t replay;
    uint32_t ignored;     /* valid but not for us / not handled */
    uint32_t tx_dropped;
} nl_counters_t;

typedef size_t (*nl_write_fn)(void *ctx, const uint8_t *buf, size_t len);
/* Called for every good frame; return non-zero to stop feeding (the rest
 * of the input stays queued for the next nl_feed call). */
typedef int (*nl_handler_fn)(void *ctx, const mavlink_message_t *msg);

typedef struct {
    /* First, after 4 bytes: the (packed) message's payload, where messages
     * are built in place (nl_tx_begin), starts on an 8-byte boundary, as
     * the generated structs need (node_link.c checks it). */
    uint8_t sysid;
    uint8_t compid;
    uint8_t have_key;
    uint8_t insecure;
    mavlink_message_t txmsg;
    mavlink_status_t rxst;
    mavlink_message_t rxbuf;
    uint8_t win[MAVLINK_MAX_PACKET_LEN];
    uint16_t win_len;
    uint16_t win_pos;
    uint64_t last_rx_us;   /* when the last byte arrived (HAL clock) */
    mavlink_status_t txst;
    mavlink_signing_t signing;
    mavlink_signing_streams_t streams;
    nl_counters_t cnt;
    nl_write_fn write;
    void *write_ctx;
} nl_link_t;

void nl_init(nl_link_t *l, uint8_t sysid, uint8_t compid, nl_write_fn write, void *ctx);

/* Loads the signing key (32 bytes); insecure: with no key, accept unsigned
 * commands (otherwise every command is rejected). */
void nl_set_key(nl_link_t *l, const uint8_t *key, int have_key, int insecure);
void nl_restore_timestamp(nl_link_t *l, uint64_t ts);
uint64_t nl_signing_timestamp(const nl_link_t *l);

/* Feeds received bytes (mono_us: the HAL clock); returns how many were
 * consumed (all, unless the handler asked to stop). */
size_t nl_feed(nl_link_t *l, const uint8_t *buf, size_t len, uint64_t mono_us,
               nl_handler_fn h, void *ctx);

/* A frame left incomplete for NL_FRAME_TIMEOUT_US after its last byte (a
 * corrupted length swallowing what follows) is rejected and the bytes after
 * its start are rescanned.  Returns non-zero when a handler asked to stop. */
#define NL_FRAME_TIMEOUT_US 20000U
int nl_expire(nl_link_t *l, uint64_t mono_us, nl_handler_fn h, void *ctx);

/* 1 while a frame is incomplete (the caller should call nl_expire soon). */
int nl_partial(const nl_link_t *l);

/* 1 when a command message may be acted on; otherwise 0 and counted. */
int nl_authorise(nl_link_t *l, const mavlink_message_t *msg);

/* Sends a payload given as the generated struct (see NL_SEND). */
void nl_send(nl_link_t *l, uint32_t msgid, const void *payload, uint8_t len,
             uint8_t min_len, uint8_t crc_extra);

/* Building a message in place, in the link's transmit buffer (no copy of
 * the payload on the caller's stack): nl_tx_begin returns the payload area,
 * zeroed, to fill as the generated struct; NL_SEND_BUILT sends it.  Nothing
 * else may be sent in between. */
void *nl_tx_begin(nl_link_t *l);
void nl_tx_end(nl_link_t *l, uint32_t msgid, uint8_t len, uint8_t min_len, uint8_t crc_extra);

#define NL_SEND_BUILT(link, NAME)                                                    \
    nl_tx_end((link), MAVLINK_MSG_ID_##NAME, MAVLINK_MSG_ID_##NAME##_LEN,            \
              MAVLINK_MSG_ID_##NAME##_MIN_LEN, MAVLINK_MSG_ID_##NAME##_CRC)

#define NL_SEND(link, NAME, structp)                                                 \
    nl_send((link), MAVLINK_MSG_ID_##NAME, (structp), MAVLINK_MSG_ID_##NAME##_LEN,   \
            MAVLINK_MSG_ID_##NAME##_MIN_LEN, MAVLINK_MSG_ID_##NAME##_CRC)

/* 1 when the payload length is legal for the message id (MAVLink 2 trims
 * trailing zeros, so anything up to the largest length is). */
int nl_len_ok(const mavlink_message_t *msg);

#endif /* COVCTL_NODE_LINK_H */
