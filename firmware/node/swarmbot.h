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
 * The logic owns no I/O: it writes through sb_io_t, so the event loop
 * (swarmbot_main.c over hal.h), the fuzzers and tests drive it alike.
 *
 * Time.  Free-running: node time is the HAL's monotonic clock.  Lockstep:
 * node time is the harness's SYSTEM_TIME.time_boot_ms; a SYSTEM_TIME stops
 * sb_radio_bytes so the loop can drain the CAN bus before sb_run acts on the
 * new time, and sb_run answers with a SYSTEM_TIME of its own when every
 * output of that tick has been written.  A control step runs when node time
 * reaches a multiple of the control period, the motor command at multiples
 * of the motor period.
 */
#ifndef COVCTL_NODE_SWARMBOT_H
#define COVCTL_NODE_SWARMBOT_H

#include <stddef.h>
#include <stdint.h>

#include "can_frame.h"
#include "covctl/coverage.h"
#include "covctl/fixed_trig.h"
#include "node_link.h"
#include "unicycle.h"

/* Neighbours tracked; the nearest COV_MAX_NEIGHBOURS fresh ones are used. */
#define SB_MAX_NB (COV_MAX_NEIGHBOURS + 2)
#define SB_COMPID 1U /* MAV_COMP_ID_AUTOPILOT1 */

typedef struct {
    size_t (*radio_write)(void *ctx, const uint8_t *buf, size_t len);
    int (*can_send)(void *ctx, const can_frame_t *f);
    int (*store_read)(void *ctx, uint32_t off, void *buf, uint32_t len);
    int (*store_write)(void *ctx, uint32_t off, const void *buf, uint32_t len);
    void *ctx;
} sb_io_t;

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

typedef struct {
    uint32_t can_rx;
    uint32_t can_bad_frame;   /* reported by the transport (HAL) */
    uint32_t can_bad_field;
    uint32_t can_unknown;
    uint32_t can_tx_dropped;
    uint32_t storage_errors;
} sb_can_counters_t;

typedef struct {
    sb_io_t io;
    nl_link_t link;
    uint8_t sysid;
    uint8_t lockstep;
    uint8_t armed;
    uint8_t tick_pending;
    uint8_t time_valid;
    uint8_t have_pose;
    uint8_t have_phi;
    uint8_t have_wp;
    uint8_t override;
    uint8_t cfg_pending_bad;  /* settings edited into an invalid config */
    uint8_t motor_seq;
    uint8_t node_flags;       /* COVCTL_NODE_FLAGS of the last step */
    uint64_t boot_mono;
    uint64_t now;             /* node time, us */
    uint64_t next_step;
    uint64_t next_motor;
    uint64_t next_hb;
    cov_vec_t pos;
    fx_angle_t heading;
    uint64_t pose_time;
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
    sb_can_counters_t can;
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

/* Boots the node: settings and signing timestamp from storage, a STATUSTEXT.
 * key may be NULL (no key).  mono_us: the HAL clock now. */
void sb_init(sb_node_t *n, const sb_io_t *io, uint8_t sysid, int lockstep, int armed,
             int insecure, const uint8_t *key, uint64_t mono_us);

/* Received radio bytes (mono_us: the HAL clock); returns how many were
 * consumed (stops after a lockstep SYSTEM_TIME: call sb_run, then feed the
 * rest). */
size_t sb_radio_bytes(sb_node_t *n, const uint8_t *buf, size_t len, uint64_t mono_us);

/* Call when no radio bytes are waiting: abandons a frame left incomplete
 * too long (node_link.h) and rescans it. */
void sb_radio_idle(sb_node_t *n, uint64_t mono_us);

/* One received CAN frame. */
void sb_can_frame(sb_node_t *n, const can_frame_t *f);

/* The transport's count of rejected CAN frames (HAL). */
void sb_can_transport_errors(sb_node_t *n, uint32_t errors);

/* Runs whatever is due at the node time (mono_us: the HAL clock, used in
 * free-running mode). */
void sb_run(sb_node_t *n, uint64_t mono_us);

/* Microseconds until sb_run has something to do (free-running). */
uint32_t sb_idle_us(const sb_node_t *n, uint64_t mono_us);

#endif /* COVCTL_NODE_SWARMBOT_H */
