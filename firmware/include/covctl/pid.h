/*
 * covctl/pid.h - the quad-rotor's position loop (thesis Sec. 6.4: "a PID
 * position control loop at 33 Hz" on the ARM module, roll and pitch
 * stabilised by the commercial flight controller), one update per call.
 *
 * Output: ATTITUDE AND THRUST, the commands a stabilised quad-rotor takes
 * (the AscTec-style interface: roll and pitch angles, yaw rate, collective
 * thrust), not accelerations.  Conventions:
 *   roll   rad, positive = right side down: accelerates to the right of the
 *          heading;
 *   pitch  rad, positive = nose up (aerospace): accelerates BACKWARDS, so a
 *          forward acceleration needs a negative pitch;
 *   yaw_rate  rad/s, positive counter-clockwise seen from above (the
 *          East-North-Up sense of the thesis's yaw); FC_ATT_CMD carries it
 *          in this sense unconverted (protocol/quadrotor_fc.dbc, quad.c);
 *   thrust normalised collective thrust, 1.0 = the hover thrust m g.
 * Inputs: the waypoint and the Vicon pose, both (x East, y North, z Up, yaw
 * counter-clockwise from East) in Q16.16 m and rad.
 *
 * One update (period dt, 1/33 s):
 *   v      = v + alpha ((p - p_prev) / dt - v)        velocity estimate
 *            from successive poses (0 on the first update)
 *   e      = p_target - p                             per axis x, y, z
 *   u      = kp e + I - kd v                          desired acceleration,
 *            derivative on the measurement (no kick when the 1 Hz waypoint
 *            jumps); I is the integral term, an acceleration
 *   limits |u_xy| <= a_xy_max (scaled as a vector, direction kept),
 *          -a_down_max <= u_z <= a_up_max
 *   anti-windup (conditional integration): on an axis whose output was
 *          limited, I is frozen while the error would drive it further
 *          into the limit (e u > 0); I is also frozen while |e| > i_zone
 *          or |v| > i_vel_zone: the transient of a step, or the lag behind
 *          the 1 Hz waypoints as they move, is the P and D terms' job
 *          (integrating it is what makes a PID overshoot after every move);
 *          a constant bias is met at rest.  Otherwise I += ki e dt, and
 *          always |I| <= i_max
 *   attitude: with (a_f, a_l) the horizontal command rotated into the
 *          heading frame (forward, left) and a_up = g + u_z > 0,
 *            pitch = -atan2(a_f, a_up),
 *            roll  = atan2(-a_l, sqrt(a_f^2 + a_up^2)),
 *            thrust = sqrt(a_f^2 + a_l^2 + a_up^2) / g,
 *          the exact inverse of a = T g R(roll, pitch, yaw) e3 - g e3
 *          (Z-Y-X Euler angles), then roll and pitch clipped to
 *          +-tilt_max and thrust to [thrust_min, thrust_max]
 *   yaw    yaw_rate = k_yaw wrap(yaw_target - yaw), clipped to
 *          +-yaw_rate_max
 *
 * Default tuning (pid_config_defaults): kp 2.5, ki 0.3, kd 2.4 horizontally,
 * 4, 0.8, 3.2 vertically; integration only within 0.2 m and below 0.02 m/s
 * (so a constant bias up to kp 0.2 = 0.5 m/s^2 horizontally, 0.8 m/s^2
 * vertically, is integrated out at rest, while steps and the lag behind
 * moving waypoints are not integrated); |a_xy| <= 3 m/s^2, tilt <= 0.35 rad.
 * Checked by tests/firmware/test_pid.py on a double integrator with drag
 * 0.3 /s driven by this loop at 33 Hz (hil/world/world_quad.py, the binding hil/bindings/pid_core.py): a 1 m horizontal
 * step settles within 2 cm in under 3.5 s with under 5 % overshoot
 * (measured 2.82 s, 0.09 %), a 1 m vertical step in under 3.0 s with under
 * 5 % (2.45 s, 0.05 %); 0.1 m waypoints at 1 Hz are followed to within 1 cm
 * 3 s after the last one.
 *
 * Formats: positions, velocities, accelerations, angles, gains and limits
 * Q16.16; the integral terms Q31.32 (int64, m/s^2) so that small errors
 * still integrate (1 mm for one 30 ms period is below one Q16.16 LSB).
 * The output limits above are control limits, reported by the flags; an
 * arithmetic saturation (a value leaving its format) is clamped and counted
 * in sat_step and in the state's sat.  No floating point, no heap, no recursion; all state caller-owned.
 */
#ifndef COVCTL_PID_H
#define COVCTL_PID_H

#include <stdint.h>

#include "covctl/fixed.h"

#ifdef __cplusplus
extern "C" {
#endif

enum pid_error {
    PID_OK = 0,
    PID_ERR_NULL = 1,    /* a required pointer is NULL */
    PID_ERR_PERIOD = 2,  /* dt <= 0 or above 1 s, or g <= 0 */
    PID_ERR_GAIN = 3,    /* a gain < 0 */
    PID_ERR_LIMIT = 4,   /* a limit out of range: i_max, i_zone or
                            i_vel_zone < 0, a_xy_max,
                            a_up_max <= 0, a_down_max not in (0, g),
                            tilt_max not in (0, 1.4 rad], thrust limits not
                            0 <= min < 1 < max, yaw_rate_max <= 0 */
    PID_ERR_FILTER = 5,  /* vel_alpha not in (0, 1] */
    PID_ERR_STATE = 6    /* config or state not initialised */
};

#define PID_FLAG_FIRST          (1U << 0) /* first update: no velocity yet */
#define PID_FLAG_XY_LIMITED     (1U << 1) /* |u_xy| clipped to a_xy_max */
#define PID_FLAG_Z_LIMITED      (1U << 2) /* u_z clipped */
#define PID_FLAG_TILT_LIMITED   (1U << 3) /* roll or pitch clipped */
#define PID_FLAG_THRUST_LIMITED (1U << 4) /* thrust clipped */
#define PID_FLAG_YAW_LIMITED    (1U << 5) /* yaw rate clipped */
#define PID_FLAG_I_FROZEN       (1U << 6) /* an integrator held (anti-windup) */
#define PID_FLAG_I_CLAMPED      (1U << 7) /* an integrator at +-i_max */
#define PID_FLAG_SATURATED      (1U << 8) /* a saturation in this update */

typedef struct {
    fx_t x;   /* m, East */
    fx_t y;   /* m, North */
    fx_t z;   /* m, Up */
    fx_t yaw; /* rad, counter-clockwise from East (any value) */
} pid_pose_t;

typedef struct {
    fx_t dt;            /* update period, s (1/33) */
    fx_t g;             /* gravity, m/s^2 */
    fx_t kp_xy;         /* 1/s^2 */
    fx_t ki_xy;         /* 1/s^3 */
    fx_t kd_xy;         /* 1/s */
    fx_t kp_z;
    fx_t ki_z;
    fx_t kd_z;
    fx_t i_max_xy;      /* bound on each horizontal integral term, m/s^2 */
    fx_t i_max_z;       /* bound on the vertical integral term, m/s^2 */
    fx_t i_zone_xy;     /* integrate only while |e| <= i_zone, m */
    fx_t i_zone_z;
    fx_t i_vel_zone;    /* ... and |v| <= i_vel_zone on the axis, m/s */
    fx_t a_xy_max;      /* m/s^2 */
    fx_t a_up_max;      /* m/s^2 */
    fx_t a_down_max;    /* m/s^2, magnitude, below g */
    fx_t tilt_max;      /* rad */
    fx_t thrust_min;    /* normalised */
    fx_t thrust_max;
    fx_t k_yaw;         /* 1/s */
    fx_t yaw_rate_max;  /* rad/s */
    fx_t vel_alpha;     /* weight of a new velocity sample, (0, 1] */
    uint32_t magic;     /* set by pid_config_init */
} pid_config_t;

typedef struct {
    int64_t integ[3];   /* integral terms, Q31.32 m/s^2 */
    fx_t prev[3];       /* last pose, m */
    fx_t vel[3];        /* velocity estimate, m/s */
    uint8_t primed;     /* 1 after the first update */
    uint32_t updates;
    uint32_t sat;       /* saturation events, ever */
    uint32_t magic;
} pid_state_t;

typedef struct {
    fx_t roll;          /* rad */
    fx_t pitch;         /* rad */
    fx_t yaw_rate;      /* rad/s */
    fx_t thrust;        /* normalised */
    fx_t acc[3];        /* the limited acceleration command, m/s^2 (E, N, U) */
    fx_t vel[3];        /* the velocity estimate used, m/s */
    uint32_t flags;     /* PID_FLAG_* */
    uint32_t sat_step;  /* saturations in this update */
} pid_output_t;

/* Fills cfg with the default tuning for 33 Hz (see above) and initialises
 * it (returns pid_config_init's result). */
int pid_config_defaults(pid_config_t *cfg);

/* Validates cfg; PID_OK or the first pid_error.  A config that failed must
 * not be used (pid_update rejects it with PID_ERR_STATE). */
int pid_config_init(pid_config_t *cfg);

/* Zero integrators, no previous pose. */
int pid_state_init(pid_state_t *st, const pid_config_t *cfg);

/* One update; see the top of this file.  On error st and out are unchanged. */
int pid_update(const pid_config_t *cfg, pid_state_t *st, const pid_pose_t *target,
               const pid_pose_t *pose, pid_output_t *out);

#ifdef __cplusplus
}
#endif

#endif /* COVCTL_PID_H */
