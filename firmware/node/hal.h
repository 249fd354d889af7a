/*
 * hal.h - what a node program needs from its board.  One implementation per
 * target in firmware/targets/<target>/ (host: POSIX file descriptors under
 * the HIL harness; cortex-m3: QEMU mps2-an385 UARTs).
 *
 * Every call is non-blocking unless it says otherwise, and none allocates.
 * Serial links carry bytes (MAVLink on HAL_LINK_RADIO); the CAN bus carries
 * frames (a target without a CAN controller frames them over a stream,
 * can_stream.h).  Storage is a small byte-addressed non-volatile area.
 */
#ifndef COVCTL_NODE_HAL_H
#define COVCTL_NODE_HAL_H

#include <stddef.h>
#include <stdint.h>

#include "can_frame.h"

enum { HAL_LINK_RADIO = 0, HAL_LINK_COUNT = 1 };

#define HAL_STORAGE_SIZE 1024U
#define HAL_KEY_LEN 32U

/* How the target was started (host: the command line; embedded: defaults
 * and storage). */
typedef struct {
    uint8_t sysid;        /* robot id = MAVLink system id, 1..250 */
    uint8_t lockstep;     /* 1: node time comes from the harness's SYSTEM_TIME */
    uint8_t armed;        /* 1: start armed (coverage running, wheels enabled) */
    uint8_t insecure;     /* 1: accept unsigned commands when no key is loaded */
    uint8_t have_key;     /* 1: key[] holds the MAVLink signing key */
    uint8_t key[HAL_KEY_LEN];
} hal_boot_t;

/* Brings the board up.  Returns 0, or non-zero when the node cannot run
 * (the host prints why). */
int hal_init(int argc, char **argv, hal_boot_t *boot);

/* Up to cap bytes received on a serial link (0 when none). */
size_t hal_serial_read(unsigned link, uint8_t *buf, size_t cap);

/* Queues len bytes; returns how many were accepted (the rest is dropped). */
size_t hal_serial_write(unsigned link, const uint8_t *buf, size_t len);

/* 1 and *f filled when a CAN frame was received, else 0. */
int hal_can_recv(can_frame_t *f);

/* 0 when the frame was queued, -1 when the bus is full or the frame bad. */
int hal_can_send(const can_frame_t *f);

/* CAN frames the controller (or stream transport) rejected since boot. */
uint32_t hal_can_errors(void);

/* Monotonic microseconds since an arbitrary origin. */
uint64_t hal_clock_us(void);

/* Non-volatile storage, offsets 0 .. HAL_STORAGE_SIZE.  0 or -1. */
int hal_storage_read(uint32_t off, void *buf, uint32_t len);
int hal_storage_write(uint32_t off, const void *buf, uint32_t len);

/* Sleeps until input may be available or max_us passed (may return early). */
void hal_idle(uint32_t max_us);

/* Non-zero when the node should stop (host: the radio link closed). */
int hal_should_exit(void);

#endif /* COVCTL_NODE_HAL_H */
