/*
 * mav.h - the generated MAVLink 2 C headers (build/gen/mavlink/c, from
 * protocol/covctl.xml by mavgen) with the configuration every node file
 * uses.  Include this, never the generated headers directly.
 *
 * Float fields of the generated structs are only ever copied as bit
 * patterns (MAV_GET_F32 / MAV_PUT_F32, converted by f32.h and ned.h): the
 * node has no floating point.  Structs are copied to and from payloads
 * with memcpy, which is what the generated pack/decode do on a
 * little-endian target (x86-64, Cortex-M3).
 */
#ifndef COVCTL_NODE_MAV_H
#define COVCTL_NODE_MAV_H

#define MAVLINK_NO_CONVERSION_HELPERS
/* A new signing stream is accepted only with a timestamp no older than the
 * newest one this node has accepted (persisted across restarts), instead of
 * mavlink's default of up to 60 s older. */
#define MAVLINK_SIGNING_TIMESTAMP_LIMIT 0

#include <stdint.h>
#include <string.h>

#include "covctl/mavlink.h"

#define MAV_GET_F32(field_ptr, bits_ptr) memcpy((bits_ptr), (field_ptr), 4)
#define MAV_PUT_F32(field_ptr, bits) do { uint32_t mav_b_ = (bits); memcpy((field_ptr), &mav_b_, 4); } while (0)

#endif /* COVCTL_NODE_MAV_H */
