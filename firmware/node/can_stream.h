/*
 * can_stream.h - CAN frames over a byte stream (a pipe, socket or UART).
 *
 * Used where the node's CAN controller is reached through a stream: the host
 * HAL (a socket or pipe the harness provides; SocketCAN is not assumed) and
 * the Cortex-M3 target (a UART).  hil/protocol/can_stream.py is the Python
 * side.  One frame on the wire, 8 + dlc bytes:
 *
 *   offset  size  field
 *   0       1     sync 0xC5
 *   1       1     flags: bits 0-3 dlc (0..8), bit 4 extended id,
 *                 bits 5-7 zero (RTR, error and FD frames are not carried)
 *   2       4     identifier, little-endian (< 2^11, or < 2^29 if extended)
 *   6       dlc   data
 *   6+dlc   2     CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF), little-
 *                 endian, over bytes 1 .. 5+dlc
 *
 * Decoding: a header that cannot be a frame (dlc > 8, reserved bits, id out
 * of range) or a CRC mismatch rejects the frame and counts one error; the
 * decoder then resynchronises on the next 0xC5 *after the rejected sync
 * byte*, so a good frame that began inside garbage is still found.  The
 * decoder holds at most one frame (16 bytes); no heap, no recursion.
 */
#ifndef COVCTL_NODE_CAN_STREAM_H
#define COVCTL_NODE_CAN_STREAM_H

#include <stddef.h>
#include <stdint.h>

#include "can_frame.h"

#define CAN_STREAM_SYNC 0xC5U
#define CAN_STREAM_MAX 16U

typedef struct {
    uint8_t buf[CAN_STREAM_MAX];
    uint8_t len;
    uint32_t errors;   /* frames rejected (bad header or CRC) */
    uint32_t frames;   /* frames decoded */
} can_stream_rx_t;

void can_stream_init(can_stream_rx_t *rx);

/* Feeds bytes; decoded frames are written to out[] (at most max_out) and
 * their number returned.  *used tells how many input bytes were consumed
 * (all of them unless out[] filled up): call again with the rest. */
size_t can_stream_feed(can_stream_rx_t *rx, const uint8_t *data, size_t len,
                       can_frame_t *out, size_t max_out, size_t *used);

/* Encodes a frame into buf (at least CAN_STREAM_MAX bytes); returns the
 * length, or 0 when the frame is invalid (dlc > 8, id out of range). */
size_t can_stream_encode(const can_frame_t *f, uint8_t *buf);

uint16_t can_stream_crc(const uint8_t *p, size_t n);

#endif /* COVCTL_NODE_CAN_STREAM_H */
