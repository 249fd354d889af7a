/*
 * swarmbot.h - the SwarmBot node program's logic (thesis Sec. 5.2-5.3):
 * Algorithm 1 (covctl/coverage.h) every control period, a go-to-waypoint
 * controller for unicycle kinematics (unicycle.h) every motor period, and
 * the links of one robot:
 *
 *   radio (MAVLink 2)  in:  ATT_POS_MOCAP (overhead-camera pose), SYSTEM_TIME
 *                           (lockstep clock), TIMESYNC, PARAM_*, COMMAND_LONG,
 *                           SET_POSITION_TARGET_LOCAL_NED, COVCTL_AHAT
 *                      out: HEARTBEAT, SYSTEM_TIME (lockstep tick done),
 *                           COVCTL_STEP, COVCTL_STEP_NB, COVCTL_NB_AHAT,
 *                           COVCTL_AHAT, COVCTL_LINK_STATS, LOCAL_POSITION_NED,
 *                           POSITION_TARGET_LOCAL_NED, PARAM_VALUE,
 *                           COMMAND_ACK, STATUSTEXT, TIMESYNC
 *   CAN (on board)     in:  MOTOR_ODOM, IR_RANGE_BEARING, IR_AHAT_RX, LIGHT_PHI
 *                      out: MOTOR_CMD, IR_AHAT_TX
 *
 * It is a program of the node runtime (node_runtime.h: the link, PARAM_*
 * over the table generated from protocol/params/swarmbot.toml, commands,
 * time, heartbeat, the event loop node_main.c), which the fuzzers and tests
 * drive as the HAL does.  A control step runs when node time reaches a
 * multiple of the control period, the motor command at multiples of the
 * motor period.
 */
#ifndef COVCTL_NODE_SWARMBOT_H
#define COVCTL_NODE_SWARMBOT_H

#include <stddef.h>
#include <stdint.h>

#include "can_frame.h"
#include "covctl/coverage.h"
#include "covctl/fixed_trig.h"
#include "node_runtime.h"
#include "unicycle.h"

/* Neighbours tracked; the nearest COV_MAX_NEIGHBOURS fresh ones are used. */
#define SB_MAX_NB (COV_MAX_NEIGHBOURS + 2)

/* Everything PARAM_* edits and storage keeps. */
typedef struct {
    uint16_t n_env;
    uint16_t m;
    cov_vec_t env[COV_MAX_ENV_VERTS];
    cov_vec_t mu[COV_MAX_BASIS];
    fx_t sigma[COV_MAX_BASIS];
    fx_t gamma;
    fx_t zeta;
    fx_t a_min;
    fx_t pitch;
    uint32_t weighting;
    uint32_t forget_shift;
    uint32_t integration;
    uint32_t law;            /* enum cov_law */
    uint32_t data_weight;    /* enum cov_data_weight */
    uni_params_t uni;
    uint32_t period_ms;      /* control step period */
    uint32_t motor_ms;       /* motor command period */
    uint32_t pose_timeout_ms;
    uint32_t phi_timeout_ms;
    uint32_t nb_timeout_ms;  /* IR range/bearing and a-hat freshness */
    uint32_t telem;          /* bit 0: COVCTL_NB_AHAT for every a-hat used */
} sb_settings_t;

typedef struct {
    uint8_t id;              /* 0: free slot */
    uint8_t rb_valid;
    uint8_t quality;
    uint8_t ahat_m;
    uint8_t newest;          /* newest epoch among the entries */
    uint16_t have;           /* bit k: entry k received */
    uint16_t range_mm;
    int16_t bearing;
    uint64_t rb_time;
    uint64_t ahat_time;
    uint8_t epoch[COV_MAX_BASIS];
    fx_t a_hat[COV_MAX_BASIS];
} sb_nb_t;

/* The program's state (node_program.node): the node first. */
typedef struct {
    node_t base;
    uint8_t have_phi;
    uint8_t have_wp;
    uint8_t override;
    uint8_t cfg_pending_bad;  /* settings edited into an invalid config */
    uint8_t motor_seq;
    uint64_t next_step;
    uint64_t next_motor;
    cov_vec_t pos;
    fx_angle_t heading;
    fx_t phi;
    uint64_t phi_time;
    int16_t odom_left;
    int16_t odom_right;
    uint64_t odom_time;
    cov_vec_t waypoint;
    cov_vec_t override_wp;
    uni_output_t uni;
    uint32_t sat;             /* saturations outside the core (controller, geometry) */
    sb_settings_t set;        /* as edited; the coverage fields in force are cfg's */
    cov_config_t cfg;
    cov_state_t st;
    cov_work_t work;
    cov_output_t out;
    cov_neighbour_t nbin[COV_MAX_NEIGHBOURS];
    uint8_t nbin_slot[COV_MAX_NEIGHBOURS];
    sb_nb_t nb[SB_MAX_NB];
} sb_node_t;

/* Defaults: the Sec. 5.3.1 set-up (2.44 m square, 3 x 3 basis, sigma
 * 0.37 m, gamma 0.05, zeta 0.1, a_min 1, pitch 0.02 m, 2 Hz steps). */
void sb_default_settings(sb_settings_t *s);

#endif /* COVCTL_NODE_SWARMBOT_H */
