/*
 * quad.h - the quad-rotor node program's logic (thesis Sec. 6.3-6.4):
 * Algorithm 2 (covctl/camera.h, cam_step) every coverage period (1 Hz), the
 * position PID (covctl/pid.h, pid_update) at 33 Hz producing attitude and
 * thrust commands for the flight controller, and the links of one robot:
 *
 *   radio (MAVLink 2)  in:  ATT_POS_MOCAP (own Vicon pose, 50 Hz, NED),
 *                           COVCTL_NB_POSE (other robots' poses, relayed),
 *                           SYSTEM_TIME (lockstep clock), TIMESYNC,
 *                           PARAM_* (gains, environment), COMMAND_LONG
 *                           (signed: arm/disarm, storage, NAV_LAND)
 *                      out: HEARTBEAT, COVCTL_LINK_STATS, SYSTEM_TIME
 *                           (lockstep tick done), COVCTL_CAM_STEP,
 *                           PARAM_VALUE, COMMAND_ACK, STATUSTEXT, TIMESYNC
 *   CAN (on board)     in:  FC_STATE_ATT, FC_STATE_RATE
 *                      out: FC_ATT_CMD (every PID update)
 *
 * It is a program of the node runtime (node_runtime.h: the link, PARAM_*
 * over the table generated from protocol/params/quad.toml, commands, time,
 * heartbeat, the event loop node_main.c).  Time works as there:
 * free-running on the HAL clock, or lockstep on the harness's SYSTEM_TIME.
 *
 * Scheduling (node time t, us): the coverage step at multiples of
 * period_ms; the PID at t_k = ceil(k 10^6 / 33) us (k = 0, 1, ...), the
 * first t_k at or after the current time, so in lockstep with 1 ms ticks
 * every update lands on the first tick at or after 1/33 s multiples.  In
 * one tick: coverage step first (its waypoint is the PID's new target),
 * then the PID, then the heartbeat.
 *
 * The PID runs (FC_ATT_CMD arm = 1) while armed, with a fresh Vicon pose
 * and a waypoint (the first coverage step's); otherwise the command is
 * arm = 0 with zero attitude and thrust, and the PID state is reset.
 *
 * FC_ATT_CMD encoding from the PID's Q16.16 outputs (rounded to nearest,
 * halves away from zero, clamped to the signal's range):
 *   roll, pitch   round(v 10000 / 2^16)        (0.0001 rad)
 *   yaw_rate      round(v 1000 / 2^16)         (0.001 rad/s)
 *   thrust        round(t hover 4000 / 2^32)   (0.00025 of full thrust;
 *                 the PID's 1.0 is hover, FC_HOVER the hover fraction)
 */
#ifndef COVCTL_NODE_QUAD_H
#define COVCTL_NODE_QUAD_H

#include <stddef.h>
#include <stdint.h>

#include "can_frame.h"
#include "covctl/camera.h"
#include "covctl/pid.h"
#include "node_runtime.h"

/*
 * The environment Q is a parameter set (default: the Sec. 6.4 skewed
 * rectangle): ENV_NP polygons, ENV_NV<p> vertices each, the vertices of
 * polygon p following those of polygons 0..p-1 in ENV_X<k>, ENV_Y<k>
 * (Q16.16 m, East-North).  Vertex edits are staged (their PARAM_VALUE echoes
 * the staged value, nothing changes in flight); setting ENV_NP or an
 * ENV_NV<p> commits the staged polygons: if the camera core accepts them
 * (cam_config_init: counts, range, simple polygons, frame size) they are in
 * force, else the count is refused (PARAM_VALUE of the value in force and a
 * STATUSTEXT) and nothing changes.  The harness sets the vertices, then the
 * counts.
 *
 * MAV_CMD_NAV_LAND (armed, with a fresh Vicon pose): the coverage steps
 * stop, the PID target holds the current x, y and yaw and its z descends at
 * QD_LAND_RATE to 0; at z <= QD_TOUCHDOWN_Z the node disarms.  Refused with
 * MAV_RESULT_DENIED when disarmed, MAV_RESULT_TEMPORARILY_REJECTED without a
 * fresh pose; COMMAND_ACK ACCEPTED otherwise (also when already landing).
 * Arming again ends a landing.
 */
#define QD_ENV_VERTS (CAM_MAX_POLYS * CAM_MAX_POLY_VERTS)
#define QD_LAND_RATE_FX 16384     /* 0.25 m/s, Q16.16 */
#define QD_TOUCHDOWN_Z_FX 3277    /* 0.05 m, Q16.16 */

/* Neighbours tracked and given to cam_step (COVCTL_CAM_STEP carries 8). */
#define QD_MAX_NB 8U
#define QD_FC_STATUS_NONE 255U

typedef struct {
    uint32_t n_polys;                 /* ENV_NP */
    uint32_t n_verts[CAM_MAX_POLYS];  /* ENV_NV<p> */
    int32_t x[QD_ENV_VERTS];          /* ENV_X<k>, Q16.16 m */
    int32_t y[QD_ENV_VERTS];          /* ENV_Y<k> */
} qd_env_t;

/* Everything PARAM_* edits and storage keeps (the camera's a, b and w,
 * phi and the discretisation are the Sec. 6.4 set-up, compiled in; the
 * field of view's shape and half-angles are parameters: CAM_FOV, a circle
 * of half-angle CAM_THETA1 (Theorem 6.1, the default) or a rectangle of
 * half-angles CAM_THETA1 x CAM_THETA2 turned by the robot's yaw (Theorem
 * 6.3), whose yaw waypoint is the PID's yaw target). */
typedef struct {
    pid_config_t pid;        /* dt, g and magic are not parameters */
    fx_t cam_gain;
    fx_t cam_max_step;
    fx_t cam_max_yaw_step;
    fx_t cam_z_min;
    fx_t cam_z_max;
    fx_t cam_adapt_up;
    fx_t cam_adapt_down;
    fx_t cam_gain_min;
    fx_t cam_gain_max;
    uint32_t cam_fov;        /* enum cam_fov: circle or rectangle with yaw */
    fx_t cam_theta1;         /* half-angle: the circle's, or along the camera's first axis */
    fx_t cam_theta2;         /* the rectangle's across it */
    fx_t fc_hover;           /* hover thrust as a fraction of full thrust */
    uint32_t period_ms;      /* coverage step period */
    uint32_t pose_timeout_ms;
    uint32_t nb_timeout_ms;
    uint32_t fc_timeout_ms;
    qd_env_t env;            /* the environment Q */
} qd_settings_t;

typedef struct {
    uint8_t id;              /* 0: free slot */
    cam_pose_t pose;
    uint64_t time;           /* node time of reception */
} qd_nb_t;

/* The program's state (node_program.node): the node first. */
typedef struct {
    node_t base;
    uint8_t have_wp;
    uint8_t pid_running;
    uint8_t cmd_seq;
    uint8_t fc_status;
    uint8_t n_in;            /* neighbours given to the last step */
    uint8_t landing;         /* MAV_CMD_NAV_LAND in progress */
    uint64_t next_step;
    uint64_t next_pid;
    uint64_t fc_time;
    cam_pose_t pose;         /* latest Vicon pose, East-North-Up */
    cam_pose_t waypoint;
    qd_env_t env_stage;      /* ENV_* as edited, committed by ENV_NP / ENV_NV */
    int16_t fc_att[3];       /* FC_STATE_ATT roll, pitch, yaw (raw) */
    uint16_t fc_battery;     /* FC_STATE_RATE battery (raw, mV) */
    uint32_t sat;
    qd_settings_t set;
    pid_config_t pid_cfg;
    pid_state_t pid_st;
    pid_output_t pid_out;
    cam_config_t cfg;
    cam_state_t st;
    cam_work_t work;
    cam_output_t out;
    cam_pose_t nbin[QD_MAX_NB];
    uint8_t nbin_id[QD_MAX_NB];
    qd_nb_t nb[QD_MAX_NB];
} qd_node_t;

/* Defaults: pid_config_defaults, the reference's StepRule defaults, 1 Hz,
 * hover at half thrust. */
void qd_default_settings(qd_settings_t *s);

/* The Sec. 6.4 camera problem with the field of view and the step rule of
 * s (cam_config_init's result). */
int qd_camera_config(cam_config_t *c, const qd_settings_t *s);

#endif /* COVCTL_NODE_QUAD_H */
