/*
 * node_runtime.h - the runtime every robot program of a node shares: the
 * MAVLink dispatch (PARAM_* over the program's parameter table,
 * COMMAND_LONG / COMMAND_ACK, SYSTEM_TIME lockstep, TIMESYNC, HEARTBEAT and
 * COVCTL_LINK_STATS, STATUSTEXT), signing and its persisted timestamp, the
 * settings record (MAV_CMD_PREFLIGHT_STORAGE), CAN output, and the clock.
 * node_main.c is the one event loop over hal.h.
 *
 * A robot program (swarmbot.c, quad.c) supplies only:
 *   - its descriptor `const node_program_t node_program` (name, MAVLink
 *     type, the parameter table generated from protocol/params/<robot>.toml
 *     into build/gen/params/<robot>_params.{c,h}, its settings record);
 *   - its state, a struct whose first member is the node_t (one static
 *     instance, node_program.node points at it): a parameter's offset in the
 *     table is from the start of that struct;
 *   - the task hooks prog_* below.
 * Exactly one program is linked into a node image, so the hooks are bound
 * at link time by name (like a table of {init, update, ...} chosen by the
 * build) rather than through function pointers: every call stays direct,
 * so the call graph of -fcallgraph-info, from which the worst-case stack is
 * bounded (tests/node/test_node_stack.py), sees every path.
 *
 * Time.  Free-running: node time is the HAL's monotonic clock.  Lockstep:
 * node time is the harness's SYSTEM_TIME.time_boot_ms; a SYSTEM_TIME stops
 * node_radio_bytes so the loop can drain the CAN bus before node_run acts
 * on the new time, and node_run answers with a SYSTEM_TIME of its own when
 * every output of that tick has been written.
 */
#ifndef COVCTL_NODE_RUNTIME_H
#define COVCTL_NODE_RUNTIME_H

#include <stddef.h>
#include <stdint.h>

#include "can_frame.h"
#include "ned.h"
#include "node_link.h"

#define NODE_COMPID 1U /* MAV_COMP_ID_AUTOPILOT1 */
#define NODE_US_PER_MS 1000ULL
#define NODE_HB_PERIOD_US 1000000ULL
/* +-16384 m (Q16.16): the position range of every pose and vertex. */
#define NODE_POS_LIMIT_FX ((int32_t)(16384 * 65536))

/* Keeps a function out of its caller: a task's helpers, called once, would
 * otherwise be inlined and their locals added to the task's frame, which is
 * on the deepest path (the core's step below it). */
#if defined(__GNUC__)
#define NODE_NOINLINE __attribute__((noinline))
#else
#define NODE_NOINLINE
#endif

typedef struct {
    size_t (*radio_write)(void *ctx, const uint8_t *buf, size_t len);
    int (*can_send)(void *ctx, const can_frame_t *f);
    int (*store_read)(void *ctx, uint32_t off, void *buf, uint32_t len);
    int (*store_write)(void *ctx, uint32_t off, const void *buf, uint32_t len);
    void *ctx;
} node_io_t;

typedef struct {
    uint32_t can_rx;
    uint32_t can_bad_frame;   /* reported by the transport (HAL) */
    uint32_t can_bad_field;
    uint32_t can_unknown;
    uint32_t can_tx_dropped;
    uint32_t storage_errors;
} node_can_counters_t;

/* Kinds of parameter value: on the wire every value is a REAL32. */
enum { NODE_PARAM_FX = 0 /* Q16.16 */, NODE_PARAM_INT = 1 /* integer */ };

/* One parameter (the generated tables, build/gen/params/<robot>_params.c). */
typedef struct {
    const char *name;  /* <= 16 characters */
    uint16_t off;      /* from the start of the program's state */
    uint8_t kind;      /* NODE_PARAM_* */
    uint8_t size;      /* of the C field: 2 or 4 bytes */
    uint8_t cls;       /* the program's class of parameter (its spec) */
    int32_t lo;        /* accepted range, as stored (Q16.16 or integer) */
    int32_t hi;
} node_param_t;

typedef struct node_program node_program_t;

typedef struct {
    node_io_t io;
    nl_link_t link;
    const node_program_t *prog;
    uint8_t sysid;
    uint8_t lockstep;
    uint8_t armed;
    uint8_t tick_pending;
    uint8_t time_valid;
    uint8_t node_flags;       /* COVCTL_NODE_FLAGS: HEARTBEAT custom_mode */
    uint8_t have_pose;        /* an own pose (ATT_POS_MOCAP) was received */
    uint64_t pose_time;       /* node time of the last one */
    uint64_t boot_mono;
    uint64_t now;             /* node time, us */
    uint64_t next_hb;
    node_can_counters_t can;
} node_t;

struct node_program {
    const char *name;             /* in the boot STATUSTEXT */
    uint8_t mav_type;             /* HEARTBEAT type */
    uint16_t n_params;
    const node_param_t *params;   /* n_params, in PARAM_VALUE index order */
    node_t *node;                 /* the program's state (first member) */
    uint32_t state_size;          /* sizeof the program's state */
    uint32_t settings_magic;      /* the settings record (NS_OFF_SETTINGS) */
    uint16_t settings_off;        /* the settings kept: offset in the state */
    uint16_t settings_size;
    void *settings_scratch;       /* settings_size bytes the runtime may use */
};

/* The descriptor of a program whose state, the static object state_ of type
 * type_, has the node as member base and its settings record as member set. */
#define NODE_PROGRAM(name_, mav_type_, params_, n_params_, type_, state_, magic_, scratch_)   \
    {(name_), (mav_type_), (uint16_t)(n_params_), (params_), &(state_).base,                  \
     (uint32_t)sizeof(state_), (magic_), (uint16_t)offsetof(type_, set),                      \
     (uint16_t)sizeof(state_).set, (scratch_)}

/* The program linked into this image. */
extern const node_program_t node_program;

/* ---------------------------------------------------------------- hooks
 * (each program defines every one of them) */

/* Program state set-up at boot (the node_t part is set, the link is up,
 * the signing timestamp restored); the boot STATUSTEXT follows. */
void prog_init(node_t *n);
/* The own pose of an ATT_POS_MOCAP (checked: East-North position, heading,
 * z NED within +-NODE_POS_LIMIT_FX); n->pose_time and n->have_pose follow. */
void prog_pose(node_t *n, cov_vec_t en, fx_angle_t heading, int64_t z_ned);
/* A message the runtime does not handle; 1 when the program handled it
 * (0: counted as ignored). */
int prog_message(node_t *n, const mavlink_message_t *msg);
/* Tasks due at n->now (time valid), before the heartbeat. */
void prog_run(node_t *n);
/* The earliest deadline of the program's tasks (node time). */
uint64_t prog_next_due(const node_t *n);
/* Just before HEARTBEAT: brings n->node_flags up to date. */
void prog_heartbeat(node_t *n);
/* A signed COMMAND_LONG for this node, param1 as an integer: 1 and *result
 * set when the program handles the command (0: the runtime's). */
int prog_command(node_t *n, uint16_t command, int32_t p1, uint8_t *result);
/* MAV_CMD_COMPONENT_ARM_DISARM changed n->armed. */
void prog_armed(node_t *n);
/* PARAM_SET of parameter idx to v (in its range); the runtime then answers
 * the value in force (PARAM_VALUE). */
void prog_param_set(node_t *n, unsigned idx, int32_t v);
/* The settings record: defaults into s; s put in force (0, or non-zero when
 * it is not, e.g. a core rejects it); whether the settings may be saved. */
void prog_settings_defaults(void *s);
int prog_settings_apply(node_t *n, const void *s);
int prog_settings_savable(const node_t *n);
/* One received CAN frame (standard id, dlc <= 8). */
void prog_can_frame(node_t *n, const can_frame_t *f);

/* ---------------------------------------------------------------- runtime */

/* Boots the node: signing timestamp from storage, prog_init, a STATUSTEXT.
 * key may be NULL (no key).  mono_us: the HAL clock now. */
void node_init(const node_io_t *io, uint8_t sysid, int lockstep, int armed, int insecure,
               const uint8_t *key, uint64_t mono_us);

/* Received radio bytes (mono_us: the HAL clock); returns how many were
 * consumed (stops after a lockstep SYSTEM_TIME: call node_run, then feed
 * the rest). */
size_t node_radio_bytes(node_t *n, const uint8_t *buf, size_t len, uint64_t mono_us);

/* Call when no radio bytes are waiting: abandons a frame left incomplete
 * too long (node_link.h) and rescans it. */
void node_radio_idle(node_t *n, uint64_t mono_us);

/* One received CAN frame. */
void node_can_frame(node_t *n, const can_frame_t *f);

/* The transport's count of rejected CAN frames (HAL). */
void node_can_transport_errors(node_t *n, uint32_t errors);

/* Runs whatever is due at the node time (mono_us: the HAL clock, used in
 * free-running mode). */
void node_run(node_t *n, uint64_t mono_us);

/* Microseconds until node_run has something to do (free-running). */
uint32_t node_idle_us(const node_t *n, uint64_t mono_us);

/* ---------------------------------------------------------------- helpers
 * for the programs */

/* Sends a CAN frame of len bytes (a cantools pack result: < 0 is an error,
 * counted as dropped like a full bus). */
void node_can_send(node_t *n, uint32_t id, const uint8_t *data, int len);
void node_statustext(node_t *n, uint8_t severity, const char *text);
/* PARAM_VALUE of parameter idx (the value at its offset). */
void node_send_param(node_t *n, unsigned idx);
uint32_t node_time_ms(const node_t *n);
/* A command message (PARAM_SET, COMMAND_LONG, ...) addressed to sys, comp:
 * 1 when it is for this node and authorised (its signing timestamp is then
 * persisted); otherwise 0 and counted. */
int node_accept_command(node_t *n, const mavlink_message_t *msg, uint8_t sys, uint8_t comp);
/* 1 when t (node time) is at most timeout_ms old. */
int node_fresh(const node_t *n, uint64_t t, uint32_t timeout_ms);
/* 1 when an own pose was received at most timeout_ms ago. */
int node_pose_fresh(const node_t *n, uint32_t timeout_ms);
uint64_t node_next_multiple(uint64_t now, uint64_t period);
/* A task run at multiples of period_ms: 1 when it is due at the node time
 * (*next, its deadline, then moves to the next multiple), else 0. */
int node_periodic_due(const node_t *n, uint64_t *next, uint32_t period_ms);
/* Radio frames rejected (CRC, fields, signing), for the step telemetry. */
uint32_t node_bad_radio(const node_t *n);
/* The value of parameter idx at its offset in the state. */
int32_t node_param_value(const node_t *n, unsigned idx);
/* Stores v into a field of parameter p's size (its place in the state, or
 * the same field of a copy). */
void node_param_store(void *field, const node_param_t *p, int32_t v);

#endif /* COVCTL_NODE_RUNTIME_H */
