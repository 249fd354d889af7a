/*
 * unicycle.h - go-to-waypoint controller for a differential-drive
 * ("unicycle") robot: wheel speeds that turn the robot toward the waypoint
 * and drive it there, stopping inside a dead zone (thesis Sec. 5.3.1: 5 cm).
 *
 *   d = w - p, dist = |d|, e = angle(d) - heading (wrapped to [-pi, pi))
 *   dist <= dead_zone:  v = 0, omega = 0                    (flag in_dead_zone)
 *   otherwise:          v     = min(k_v dist max(cos e, 0), v_max)
 *                       omega = clamp(k_w e, -w_max, w_max)
 *   left  = v - omega base / 2,  right = v + omega base / 2  (m/s)
 *
 * Forward motion only: with |e| >= pi/2 the robot turns in place first.
 * Wheel speeds are then scaled together so neither exceeds v_max (the turn
 * is kept).  Q16.16 throughout; outputs in mm/s for the motor board.
 */
#ifndef COVCTL_NODE_UNICYCLE_H
#define COVCTL_NODE_UNICYCLE_H

#include <stdint.h>

#include "covctl/fixed.h"
#include "covctl/fixed_trig.h"
#include "covctl/geometry.h"

typedef struct {
    fx_t k_v;        /* 1/s */
    fx_t k_w;        /* 1/s */
    fx_t v_max;      /* m/s, also the wheel-speed limit (<= 1 m/s) */
    fx_t w_max;      /* rad/s */
    fx_t dead_zone;  /* m */
    fx_t base;       /* wheel separation, m */
} uni_params_t;

typedef struct {
    int16_t left_mm_s;
    int16_t right_mm_s;
    fx_t v;          /* forward speed commanded, m/s */
    fx_t omega;      /* turn rate commanded, rad/s */
    fx_t dist;       /* distance to the waypoint, m */
    uint8_t in_dead_zone;
} uni_output_t;

void uni_control(const uni_params_t *p, cov_vec_t pos, fx_angle_t heading,
                 cov_vec_t waypoint, uni_output_t *out, uint32_t *sat);

#endif /* COVCTL_NODE_UNICYCLE_H */
