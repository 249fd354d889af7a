/* node_runtime.c - the runtime of every node program (node_runtime.h). */
#include "node_runtime.h"

#include <stddef.h>
#include <string.h>

#include "f32.h"
#include "node_store.h"

/* ------------------------------------------------------------ helpers */

uint32_t node_time_ms(const node_t *n)
{
    return (uint32_t)(n->now / NODE_US_PER_MS);
}

int node_fresh(const node_t *n, uint64_t t, uint32_t timeout_ms)
{
    return n->now >= t && n->now - t <= (uint64_t)timeout_ms * NODE_US_PER_MS;
}

int node_periodic_due(const node_t *n, uint64_t *next, uint32_t period_ms)
{
    if (n->now < *next) {
        return 0;
    }
    *next = node_next_multiple(n->now, (uint64_t)period_ms * NODE_US_PER_MS);
    return 1;
}

int node_pose_fresh(const node_t *n, uint32_t timeout_ms)
{
    return n->have_pose && node_fresh(n, n->pose_time, timeout_ms);
}

uint64_t node_next_multiple(uint64_t now, uint64_t period)
{
    return (now / period + 1U) * period;
}

uint32_t node_bad_radio(const node_t *n)
{
    const nl_counters_t *c = &n->link.cnt;
    return c->bad_crc + c->bad_field + c->unsigned_cmd + c->bad_sig + c->replay;
}

void node_can_send(node_t *n, uint32_t id, const uint8_t *data, int len)
{
    static can_frame_t f; /* off the stack of the periodic tasks */
    memset(&f, 0, sizeof f);
    if (len < 0 || len > 8) {
        n->can.can_tx_dropped++;
        return;
    }
    f.id = id;
    f.dlc = (uint8_t)len;
    memcpy(f.data, data, (size_t)len);
    if (n->io.can_send(n->io.ctx, &f) != 0) {
        n->can.can_tx_dropped++;
    }
}

/* Appends src to the text at dst[at..cap) (not terminated: STATUSTEXT's
 * text is zero-padded); returns the new length. */
static size_t put_text(char *dst, size_t cap, size_t at, const char *src)
{
    size_t k;
    for (k = 0; src[k] != '\0' && at < cap; k++) {
        dst[at++] = src[k];
    }
    return at;
}

void node_statustext(node_t *n, uint8_t severity, const char *text)
{
    mavlink_statustext_t *s = nl_tx_begin(&n->link);
    s->severity = severity;
    (void)put_text(s->text, sizeof s->text, 0U, text);
    NL_SEND_BUILT(&n->link, STATUSTEXT);
}

int32_t node_param_value(const node_t *n, unsigned idx)
{
    const node_param_t *p = &n->prog->params[idx];
    const uint8_t *field = (const uint8_t *)n + p->off;
    if (p->size == 2U) {
        uint16_t v;
        memcpy(&v, field, sizeof v);
        return (int32_t)v;
    }
    {
        int32_t v;
        memcpy(&v, field, sizeof v);
        return v;
    }
}

void node_param_store(void *field, const node_param_t *p, int32_t v)
{
    if (p->size == 2U) {
        uint16_t u = (uint16_t)v;
        memcpy(field, &u, sizeof u);
    } else {
        memcpy(field, &v, sizeof v);
    }
}

void node_send_param(node_t *n, unsigned idx)
{
    const node_param_t *p = &n->prog->params[idx];
    int32_t v = node_param_value(n, idx);
    mavlink_param_value_t *m = nl_tx_begin(&n->link);
    size_t len = strlen(p->name);
    memcpy(m->param_id, p->name, len < sizeof m->param_id ? len : sizeof m->param_id);
    MAV_PUT_F32(&m->param_value, f32_from_fixed(v, p->kind == NODE_PARAM_FX ? 16U : 0U));
    m->param_type = MAV_PARAM_TYPE_REAL32;
    m->param_count = n->prog->n_params;
    m->param_index = (uint16_t)idx;
    NL_SEND_BUILT(&n->link, PARAM_VALUE);
}

/* ATT_POS_MOCAP: NED x, y to East-North, heading from the quaternion, z
 * (Q16.16, NED) checked to +-NODE_POS_LIMIT_FX. */
static void handle_pose(node_t *n, const mavlink_message_t *msg)
{
    cov_vec_t en;
    fx_angle_t heading;
    int64_t z_ned;
    mavlink_att_pos_mocap_t p;
    uint32_t q[4];
    uint32_t bx;
    uint32_t by;
    uint32_t bz;
    unsigned k;
    mavlink_msg_att_pos_mocap_decode(msg, &p);
    for (k = 0; k < 4U; k++) {
        MAV_GET_F32(&p.q[k], &q[k]);
    }
    MAV_GET_F32(&p.x, &bx);
    MAV_GET_F32(&p.y, &by);
    MAV_GET_F32(&p.z, &bz);
    if (ned_xy_to_en(bx, by, &en) != 0 || ned_heading_from_quat(q, &heading) != 0 ||
        f32_to_fixed(bz, 16U, -(int64_t)NODE_POS_LIMIT_FX, (int64_t)NODE_POS_LIMIT_FX, &z_ned) !=
            0) {
        n->link.cnt.bad_field++;
        return;
    }
    prog_pose(n, en, heading, z_ned);
    n->pose_time = n->now;
    n->have_pose = 1U;
}

/* ------------------------------------------------------------ boot */

static void persist_signing(node_t *n)
{
    uint64_t ts = nl_signing_timestamp(&n->link);
    if (ns_save(n->io.store_write, n->io.ctx, NS_OFF_SIGNING, NS_MAGIC_SIGNING, &ts,
                (uint32_t)sizeof ts) != 0) {
        n->can.storage_errors++;
    }
}

void node_init(const node_io_t *io, uint8_t sysid, int lockstep, int armed, int insecure,
               const uint8_t *key, uint64_t mono_us)
{
    node_t *n = node_program.node;
    uint64_t ts = 0;
    mavlink_statustext_t *s;
    size_t at;
    memset(n, 0, node_program.state_size);
    n->prog = &node_program;
    n->io = *io;
    n->sysid = sysid;
    n->lockstep = (uint8_t)(lockstep != 0);
    n->armed = (uint8_t)(armed != 0);
    n->boot_mono = mono_us;
    n->time_valid = (uint8_t)(lockstep == 0);
    nl_init(&n->link, sysid, (uint8_t)NODE_COMPID, io->radio_write, io->ctx);
    nl_set_key(&n->link, key, key != NULL, insecure);
    if (ns_load(io->store_read, io->ctx, NS_OFF_SIGNING, NS_MAGIC_SIGNING, &ts,
                (uint32_t)sizeof ts) == 0) {
        nl_restore_timestamp(&n->link, ts);
    }
    prog_init(n);
    /* "covctl <program> up, <key state>" */
    s = nl_tx_begin(&n->link);
    s->severity = MAV_SEVERITY_INFO;
    at = put_text(s->text, sizeof s->text, 0U, "covctl ");
    at = put_text(s->text, sizeof s->text, at, node_program.name);
    (void)put_text(s->text, sizeof s->text, at,
                   key != NULL ? " up, commands must be signed"
                               : (insecure ? " up, INSECURE: no key"
                                           : " up, no key: commands refused"));
    NL_SEND_BUILT(&n->link, STATUSTEXT);
}

/* ------------------------------------------------------------ periodic */

static void heartbeat(node_t *n)
{
    mavlink_heartbeat_t *h;
    mavlink_covctl_link_stats_t *s;
    const nl_counters_t *c = &n->link.cnt;
    prog_heartbeat(n);
    h = nl_tx_begin(&n->link);
    h->type = n->prog->mav_type;
    h->autopilot = MAV_AUTOPILOT_GENERIC;
    h->base_mode = (uint8_t)(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED |
                             (n->armed ? MAV_MODE_FLAG_SAFETY_ARMED : 0));
    h->custom_mode = n->node_flags;
    h->system_status = n->armed ? MAV_STATE_ACTIVE : MAV_STATE_STANDBY;
    h->mavlink_version = 3U;
    NL_SEND_BUILT(&n->link, HEARTBEAT);
    s = nl_tx_begin(&n->link);
    s->time_usec = n->now;
    s->radio_rx = c->rx;
    s->radio_bad_crc = c->bad_crc;
    s->radio_bad_field = c->bad_field;
    s->radio_unsigned = c->unsigned_cmd;
    s->radio_bad_sig = c->bad_sig;
    s->radio_replay = c->replay;
    s->radio_ignored = c->ignored;
    s->can_rx = n->can.can_rx;
    s->can_bad_frame = n->can.can_bad_frame;
    s->can_bad_field = n->can.can_bad_field;
    s->can_unknown = n->can.can_unknown;
    s->tx_dropped = c->tx_dropped + n->can.can_tx_dropped;
    s->storage_errors = n->can.storage_errors;
    NL_SEND_BUILT(&n->link, COVCTL_LINK_STATS);
}

void node_run(node_t *n, uint64_t mono_us)
{
    if (!n->lockstep) {
        n->now = mono_us >= n->boot_mono ? mono_us - n->boot_mono : 0U;
    }
    if (n->time_valid) {
        prog_run(n);
        if (n->now >= n->next_hb) {
            heartbeat(n);
            n->next_hb = node_next_multiple(n->now, NODE_HB_PERIOD_US);
        }
    }
    if (n->tick_pending) {
        mavlink_system_time_t *t = nl_tx_begin(&n->link);
        t->time_boot_ms = node_time_ms(n);
        NL_SEND_BUILT(&n->link, SYSTEM_TIME);
        n->tick_pending = 0U;
    }
}

uint32_t node_idle_us(const node_t *n, uint64_t mono_us)
{
    uint64_t now = mono_us >= n->boot_mono ? mono_us - n->boot_mono : 0U;
    uint64_t next = prog_next_due(n);
    if (nl_partial(&n->link)) {
        return NL_FRAME_TIMEOUT_US / 2U;
    }
    if (n->lockstep) {
        return 100000U;
    }
    if (n->next_hb < next) {
        next = n->next_hb;
    }
    if (next <= now) {
        return 0U;
    }
    return next - now > 100000U ? 100000U : (uint32_t)(next - now);
}

/* ------------------------------------------------------------ radio input */

/* 1 when a message addressed to sys, comp is for this node, else 0 and
 * counted as ignored. */
static int for_us(node_t *n, uint8_t sys, uint8_t comp)
{
    if (sys == n->sysid && (comp == 0U || comp == NODE_COMPID)) {
        return 1;
    }
    n->link.cnt.ignored++;
    return 0;
}

int node_accept_command(node_t *n, const mavlink_message_t *msg, uint8_t sys, uint8_t comp)
{
    if (!for_us(n, sys, comp)) {
        return 0;
    }
    if (!nl_authorise(&n->link, msg)) {
        return 0;
    }
    persist_signing(n);
    return 1;
}

static int find_param(const node_t *n, const char *id)
{
    unsigned idx;
    for (idx = 0; idx < n->prog->n_params; idx++) {
        if (strncmp(n->prog->params[idx].name, id, 16) == 0) {
            return (int)idx;
        }
    }
    return -1;
}

static void handle_param_set(node_t *n, const mavlink_message_t *msg)
{
    mavlink_param_set_t p;
    const node_param_t *pp;
    int idx;
    uint32_t bits;
    int64_t val;
    int32_t iv;
    mavlink_msg_param_set_decode(msg, &p);
    if (!node_accept_command(n, msg, p.target_system, p.target_component)) {
        return;
    }
    idx = find_param(n, p.param_id);
    if (idx < 0) {
        n->link.cnt.ignored++;
        return;
    }
    pp = &n->prog->params[idx];
    MAV_GET_F32(&p.param_value, &bits);
    if (pp->kind == NODE_PARAM_FX) {
        if (f32_to_fixed(bits, 16U, pp->lo, pp->hi, &val) != 0) {
            n->link.cnt.bad_field++;
            node_send_param(n, (unsigned)idx);
            return;
        }
        iv = (int32_t)val;
    } else if (f32_to_int(bits, pp->lo, pp->hi, &iv) != 0) {
        n->link.cnt.bad_field++;
        node_send_param(n, (unsigned)idx);
        return;
    }
    prog_param_set(n, (unsigned)idx, iv);
    node_send_param(n, (unsigned)idx); /* the value in force */
}

static void handle_param_read(node_t *n, const mavlink_message_t *msg)
{
    mavlink_param_request_read_t p;
    int idx;
    mavlink_msg_param_request_read_decode(msg, &p);
    if (!for_us(n, p.target_system, p.target_component)) {
        return;
    }
    if (p.param_index >= 0) {
        if ((unsigned)p.param_index < n->prog->n_params) {
            node_send_param(n, (unsigned)p.param_index);
        } else {
            n->link.cnt.bad_field++;
        }
        return;
    }
    idx = find_param(n, p.param_id);
    if (idx >= 0) {
        node_send_param(n, (unsigned)idx);
    } else {
        n->link.cnt.ignored++;
    }
}

static void handle_param_list(node_t *n, const mavlink_message_t *msg)
{
    mavlink_param_request_list_t r;
    unsigned i;
    mavlink_msg_param_request_list_decode(msg, &r);
    if (!for_us(n, r.target_system, r.target_component)) {
        return;
    }
    for (i = 0; i < n->prog->n_params; i++) {
        node_send_param(n, i);
    }
}

static void command_ack(node_t *n, const mavlink_message_t *msg, uint16_t cmd, uint8_t result)
{
    mavlink_command_ack_t *a = nl_tx_begin(&n->link);
    a->command = cmd;
    a->result = result;
    a->target_system = msg->sysid;
    a->target_component = msg->compid;
    NL_SEND_BUILT(&n->link, COMMAND_ACK);
}

/* MAV_CMD_PREFLIGHT_STORAGE: 0 load, 1 save, 2 defaults. */
static uint8_t storage_command(node_t *n, int32_t p1)
{
    const node_program_t *g = n->prog;
    if (p1 == 1) {
        if (!prog_settings_savable(n)) {
            return MAV_RESULT_DENIED; /* the edited settings are not in force */
        }
        if (ns_save(n->io.store_write, n->io.ctx, NS_OFF_SETTINGS, g->settings_magic,
                    (const uint8_t *)n + g->settings_off, g->settings_size) != 0) {
            n->can.storage_errors++;
            return MAV_RESULT_FAILED;
        }
        return MAV_RESULT_ACCEPTED;
    }
    if (p1 == 0) {
        if (ns_load(n->io.store_read, n->io.ctx, NS_OFF_SETTINGS, g->settings_magic,
                    g->settings_scratch, g->settings_size) != 0 ||
            prog_settings_apply(n, g->settings_scratch) != 0) {
            return MAV_RESULT_FAILED;
        }
        return MAV_RESULT_ACCEPTED;
    }
    if (p1 == 2) {
        prog_settings_defaults(g->settings_scratch);
        (void)prog_settings_apply(n, g->settings_scratch);
        return MAV_RESULT_ACCEPTED;
    }
    return MAV_RESULT_DENIED;
}

static void handle_command(node_t *n, const mavlink_message_t *msg)
{
    mavlink_command_long_t c;
    uint32_t bits;
    int32_t p1;
    uint8_t result = MAV_RESULT_UNSUPPORTED;
    mavlink_msg_command_long_decode(msg, &c);
    if (!node_accept_command(n, msg, c.target_system, c.target_component)) {
        return;
    }
    MAV_GET_F32(&c.param1, &bits);
    if (f32_to_int(bits, -1000000, 1000000, &p1) != 0) {
        n->link.cnt.bad_field++;
        command_ack(n, msg, c.command, MAV_RESULT_DENIED);
        return;
    }
    if (!prog_command(n, c.command, p1, &result)) {
        switch (c.command) {
        case MAV_CMD_COMPONENT_ARM_DISARM:
            if (p1 == 0 || p1 == 1) {
                n->armed = (uint8_t)p1;
                prog_armed(n);
                result = MAV_RESULT_ACCEPTED;
            } else {
                result = MAV_RESULT_DENIED;
            }
            break;
        case MAV_CMD_PREFLIGHT_STORAGE: result = storage_command(n, p1); break;
        default: break;
        }
    }
    command_ack(n, msg, c.command, result);
}

static int handle_system_time(node_t *n, const mavlink_message_t *msg)
{
    mavlink_system_time_t t;
    uint64_t us;
    if (!n->lockstep) {
        n->link.cnt.ignored++;
        return 0;
    }
    mavlink_msg_system_time_decode(msg, &t);
    us = (uint64_t)t.time_boot_ms * NODE_US_PER_MS;
    if (n->time_valid && us < n->now) {
        n->link.cnt.bad_field++; /* time never runs backwards */
        return 0;
    }
    n->now = us;
    n->time_valid = 1U;
    n->tick_pending = 1U;
    return 1;
}

static void handle_timesync(node_t *n, const mavlink_message_t *msg)
{
    mavlink_timesync_t t;
    mavlink_msg_timesync_decode(msg, &t);
    if (t.tc1 != 0) {
        n->link.cnt.ignored++;
        return;
    }
    t.tc1 = (int64_t)(n->now * 1000U);
    NL_SEND(&n->link, TIMESYNC, &t);
}

static int on_message(void *ctx, const mavlink_message_t *msg)
{
    node_t *n = (node_t *)ctx;
    if (!nl_len_ok(msg)) {
        n->link.cnt.bad_field++;
        return 0;
    }
    switch (msg->msgid) {
    case MAVLINK_MSG_ID_ATT_POS_MOCAP: handle_pose(n, msg); break;
    case MAVLINK_MSG_ID_SYSTEM_TIME: return handle_system_time(n, msg);
    case MAVLINK_MSG_ID_TIMESYNC: handle_timesync(n, msg); break;
    case MAVLINK_MSG_ID_PARAM_REQUEST_LIST: handle_param_list(n, msg); break;
    case MAVLINK_MSG_ID_PARAM_REQUEST_READ: handle_param_read(n, msg); break;
    case MAVLINK_MSG_ID_PARAM_SET: handle_param_set(n, msg); break;
    case MAVLINK_MSG_ID_COMMAND_LONG: handle_command(n, msg); break;
    default:
        if (!prog_message(n, msg)) {
            n->link.cnt.ignored++;
        }
        break;
    }
    return 0;
}

size_t node_radio_bytes(node_t *n, const uint8_t *buf, size_t len, uint64_t mono_us)
{
    return nl_feed(&n->link, buf, len, mono_us, on_message, n);
}

void node_radio_idle(node_t *n, uint64_t mono_us)
{
    (void)nl_expire(&n->link, mono_us, on_message, n);
}

/* ------------------------------------------------------------ CAN input */

void node_can_transport_errors(node_t *n, uint32_t errors)
{
    n->can.can_bad_frame = errors;
}

void node_can_frame(node_t *n, const can_frame_t *f)
{
    if (f->ext != 0U || f->dlc > 8U) {
        n->can.can_unknown++;
        return;
    }
    prog_can_frame(n, f);
}
