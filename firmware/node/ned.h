/*
 * ned.h - the one place where the node's East-North frame meets MAVLink's
 * NED frame (hil/protocol/ned.py is the Python twin).
 *
 * Inside the firmware: x East, y North (metres, Q16.16), heading
 * counter-clockwise from East (binary angle, covctl/fixed_trig.h).
 * MAVLink local frames: x North, y East, z Down, yaw clockwise from North
 * (radians), all binary32 floats (handled as bit patterns, f32.h).
 *
 *   x_EN = y_NED,  y_EN = x_NED,  heading_EN = pi/2 - yaw_NED.
 *
 * Every conversion validates: NaN, infinity, |coordinate| > NED_POS_LIMIT_M
 * or a quaternion far from unit norm is rejected (-1) and nothing is written.
 */
#ifndef COVCTL_NODE_NED_H
#define COVCTL_NODE_NED_H

#include <stdint.h>

#include "covctl/fixed.h"
#include "covctl/fixed_trig.h"
#include "covctl/geometry.h"

/* Positions beyond this (m) are rejected: the core's environment limit. */
#define NED_POS_LIMIT_M 16384

/* NED (x, y) float bits -> East-North Q16.16.  0 or -1. */
int ned_xy_to_en(uint32_t x_ned, uint32_t y_ned, cov_vec_t *en);

/* East-North Q16.16 (position or velocity) -> NED (x, y) float bits. */
void ned_xy_from_en(cov_vec_t en, uint32_t *x_ned, uint32_t *y_ned);

/* Heading (East-North) from a NED attitude quaternion [w, x, y, z]
 * (ATT_POS_MOCAP.q, body FRD to NED).  Rejects |q|^2 outside [0.8, 1.2]
 * and a body axis too close to vertical for a yaw.  0 or -1. */
int ned_heading_from_quat(const uint32_t q[4], fx_angle_t *heading);

/* Heading from a NED yaw in radians (float bits).  0 or -1. */
int ned_heading_from_yaw(uint32_t yaw_bits, fx_angle_t *heading);

/* NED yaw (float bits, radians in [-pi, pi)) of an East-North heading. */
uint32_t ned_yaw_from_heading(fx_angle_t heading);

/* The NED attitude quaternion [w, x, y, z] (float bits) of a level body
 * with the given East-North heading. */
void ned_quat_from_heading(fx_angle_t heading, uint32_t q[4]);

#endif /* COVCTL_NODE_NED_H */
