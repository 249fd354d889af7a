/* swarmbot.c - SwarmBot node logic (see swarmbot.h). */
#include "swarmbot.h"

#include <stddef.h>
#include <string.h>

#include "f32.h"
#include "ned.h"
#include "node_store.h"
#include "swarmbot_ir.h"
#include "swarmbot_light.h"
#include "swarmbot_motor.h"
#include "swarmbot_params.h"

#define NB_PER_MSG 8U

/* ------------------------------------------------------------ settings */

void sb_default_settings(sb_settings_t *s)
{
    static const int32_t c3[3] = {26650, 79951, 133252}; /* (k + 1/2) 2.44 / 3 m */
    unsigned i;
    unsigned j;
    memset(s, 0, sizeof *s);
    s->n_env = 4U;
    s->env[1].x = 159908; /* 2.44 m */
    s->env[2].x = 159908;
    s->env[2].y = 159908;
    s->env[3].y = 159908;
    s->m = 9U;
    for (i = 0; i < 3U; i++) {
        for (j = 0; j < 3U; j++) {
            s->mu[i * 3U + j].x = c3[j];
            s->mu[i * 3U + j].y = c3[i];
            s->sigma[i * 3U + j] = 24248; /* 0.37 m */
        }
    }
    s->gamma = 65536;  /* 1.0 */
    s->zeta = 6554;    /* 0.1 */
    s->a_min = FX_ONE; /* 1 */
    s->pitch = 1310;   /* 0.02 m (even LSB) */
    s->weighting = COV_WEIGHT_BINARY;
    s->forget_shift = 12U;
    s->integration = COV_INTEGRATE_STRIPS;
    s->law = COV_LAW_LMS;
    s->data_weight = COV_DATA_UNIFORM_FORGET;
    s->uni.k_v = FX_ONE;
    s->uni.k_w = 2 * FX_ONE;
    s->uni.v_max = 13107;   /* 0.2 m/s */
    s->uni.w_max = 2 * FX_ONE;
    s->uni.dead_zone = 3277; /* 0.05 m: thesis Sec. 5.3.1 */
    s->uni.base = 7864;      /* 0.12 m */
    s->period_ms = 500U;
    s->motor_ms = 100U;
    s->pose_timeout_ms = 1000U;
    s->phi_timeout_ms = 1000U;
    s->nb_timeout_ms = 1500U;
    s->telem = 1U;
}

/* ------------------------------------------------------------ config */

static void config_from(cov_config_t *c, const sb_settings_t *s)
{
    memset(c, 0, sizeof *c);
    c->n_env = s->n_env;
    memcpy(c->env, s->env, sizeof c->env);
    c->m = s->m;
    memcpy(c->mu, s->mu, sizeof c->mu);
    memcpy(c->sigma, s->sigma, sizeof c->sigma);
    c->gamma = s->gamma;
    c->zeta = s->zeta;
    c->a_min = s->a_min;
    c->pitch = s->pitch;
    c->weighting = (uint8_t)s->weighting;
    c->forget_shift = (uint8_t)s->forget_shift;
    c->integration = (uint8_t)s->integration;
    c->law = (uint8_t)s->law;
    c->data_weight = (uint8_t)s->data_weight;
}

static void clear_neighbours(sb_node_t *n)
{
    memset(n->nb, 0, sizeof n->nb);
}

/* Puts n->set in force if it makes a valid configuration; otherwise keeps
 * the configuration in force (its caller-set fields are stashed in the
 * work scratch, which holds nothing between steps) and flags the edit.
 * A new basis restarts learning.  Returns cov_error. */
static int apply_settings(sb_node_t *n, int first)
{
    uint8_t *stash = (uint8_t *)(void *)&n->work;
    const size_t caller = offsetof(cov_config_t, q);
    int new_basis = first || n->cfg.m != n->set.m ||
                    memcmp(n->cfg.mu, n->set.mu, sizeof n->cfg.mu) != 0 ||
                    memcmp(n->cfg.sigma, n->set.sigma, sizeof n->cfg.sigma) != 0;
    int rc;
    memcpy(stash, &n->cfg, caller);
    config_from(&n->cfg, &n->set);
    rc = cov_config_init(&n->cfg);
    if (rc != COV_OK) {
        n->cfg_pending_bad = 1U;
        memset(&n->cfg, 0, sizeof n->cfg);
        if (first) {
            /* the defaults, built in the scratch too (the stash is not needed) */
            sb_settings_t *d = (sb_settings_t *)(void *)&n->work;
            sb_default_settings(d);
            config_from(&n->cfg, d);
        } else {
            memcpy(&n->cfg, stash, caller);
            node_statustext(&n->base, MAV_SEVERITY_WARNING,
                            "covctl: settings invalid, previous kept");
        }
        (void)cov_config_init(&n->cfg);
        if (first) {
            (void)cov_state_init(&n->st, &n->cfg);
        }
        return rc;
    }
    if (new_basis) {
        (void)cov_state_init(&n->st, &n->cfg);
        clear_neighbours(n);
    }
    n->cfg_pending_bad = 0U;
    return COV_OK;
}

/* The scratch holds a settings record (apply_settings, PREFLIGHT_STORAGE). */
typedef char sb_scratch_holds_settings[sizeof(cov_work_t) >= sizeof(sb_settings_t) ? 1 : -1];

/* ------------------------------------------------------------ neighbours */

static sb_nb_t *nb_slot(sb_node_t *n, uint8_t id)
{
    unsigned i;
    unsigned oldest = 0;
    uint64_t oldest_t = UINT64_MAX;
    for (i = 0; i < SB_MAX_NB; i++) {
        if (n->nb[i].id == id) {
            return &n->nb[i];
        }
    }
    for (i = 0; i < SB_MAX_NB; i++) {
        uint64_t t;
        if (n->nb[i].id == 0U) {
            oldest = i;
            break;
        }
        t = n->nb[i].rb_time > n->nb[i].ahat_time ? n->nb[i].rb_time : n->nb[i].ahat_time;
        if (t < oldest_t) {
            oldest_t = t;
            oldest = i;
        }
    }
    memset(&n->nb[oldest], 0, sizeof n->nb[oldest]);
    n->nb[oldest].id = id;
    return &n->nb[oldest];
}

static void nb_ahat_entry(sb_node_t *n, uint8_t sender, uint8_t epoch, unsigned idx, unsigned m,
                          fx_t value)
{
    sb_nb_t *e = nb_slot(n, sender);
    if (e->ahat_m != m) {
        e->ahat_m = (uint8_t)m;
        e->have = 0U;
    }
    if (e->have == 0U || (int8_t)(uint8_t)(epoch - e->newest) > 0) {
        e->newest = epoch;
    }
    e->a_hat[idx] = value;
    e->epoch[idx] = epoch;
    e->have = (uint16_t)(e->have | (1U << idx));
    e->ahat_time = n->base.now;
}

static uint16_t full_mask(unsigned m)
{
    return (uint16_t)((1UL << m) - 1UL);
}

static uint16_t newest_mask(const sb_nb_t *e)
{
    uint16_t mask = 0;
    unsigned k;
    for (k = 0; k < e->ahat_m; k++) {
        if (((e->have >> k) & 1U) != 0U && e->epoch[k] == e->newest) {
            mask = (uint16_t)(mask | (1U << k));
        }
    }
    return mask;
}

static int fresh(const sb_node_t *n, uint64_t t, uint32_t timeout_ms)
{
    return node_fresh(&n->base, t, timeout_ms);
}

/* Fills n->nbin from the table: the fresh neighbours, the nearest
 * COV_MAX_NEIGHBOURS of them when there are more, in order of id (the
 * telemetry reports exactly these).  Returns the count. */
NODE_NOINLINE static unsigned gather_neighbours(sb_node_t *n)
{
    uint8_t cand[SB_MAX_NB];
    unsigned nc = 0;
    unsigned cnt;
    unsigned i;
    unsigned j;
    for (i = 0; i < SB_MAX_NB; i++) {
        const sb_nb_t *e = &n->nb[i];
        if (e->id == 0U || !e->rb_valid || !fresh(n, e->rb_time, n->set.nb_timeout_ms)) {
            continue;
        }
        /* insertion by (range, id) */
        j = nc;
        /* cppcheck-suppress uninitvar ; cand[0 .. nc-1] are written, j - 1 < nc */
        while (j > 0U && (n->nb[cand[j - 1U]].range_mm > e->range_mm ||
                          (n->nb[cand[j - 1U]].range_mm == e->range_mm &&
                           n->nb[cand[j - 1U]].id > e->id))) {
            cand[j] = cand[j - 1U];
            j--;
        }
        cand[j] = (uint8_t)i;
        nc++;
    }
    cnt = nc < COV_MAX_NEIGHBOURS ? nc : COV_MAX_NEIGHBOURS;
    /* cppcheck-suppress knownConditionTrueFalse ; cnt counts the fresh neighbours, not always 0 */
    for (i = 1; i < cnt; i++) { /* the chosen ones by id */
        uint8_t c = cand[i];
        j = i;
        while (j > 0U && n->nb[cand[j - 1U]].id > n->nb[c].id) {
            cand[j] = cand[j - 1U];
            j--;
        }
        cand[j] = c;
    }
    /* cppcheck-suppress knownConditionTrueFalse ; as above: cnt is not always 0 */
    for (i = 0; i < cnt; i++) {
        const sb_nb_t *e = &n->nb[cand[i]];
        cov_neighbour_t *o = &n->nbin[i];
        fx_angle_t ang = (fx_angle_t)(n->heading + ((fx_angle_t)(uint16_t)e->bearing << 16));
        fx30_t s;
        fx30_t c;
        memset(o, 0, sizeof *o);
        n->nbin_slot[i] = cand[i];
        fx_sincos(ang, &s, &c);
        o->pos.x = fx_sat32((int64_t)n->pos.x +
                                fx_div64((int64_t)e->range_mm * c, 1000LL << 14, &n->sat),
                            &n->sat);
        o->pos.y = fx_sat32((int64_t)n->pos.y +
                                fx_div64((int64_t)e->range_mm * s, 1000LL << 14, &n->sat),
                            &n->sat);
        if (e->ahat_m == n->cfg.m && e->have == full_mask(e->ahat_m) &&
            fresh(n, e->ahat_time, n->set.nb_timeout_ms)) {
            o->has_ahat = 1U;
            memcpy(o->a_hat, e->a_hat, sizeof o->a_hat);
        }
    }
    return cnt;
}

/* ------------------------------------------------------------ control step */

NODE_NOINLINE static void send_ahat(sb_node_t *n)
{
    mavlink_covctl_ahat_t *a = nl_tx_begin(&n->base.link);
    unsigned k;
    uint8_t buf[8] = {0};
    uint8_t epoch = (uint8_t)(n->st.steps & 0xFFU);
    a->step = n->st.steps;
    a->epoch = epoch;
    a->m = (uint8_t)n->cfg.m;
    memcpy(a->a_hat, n->st.a_hat, sizeof n->st.a_hat);
    NL_SEND_BUILT(&n->base.link, COVCTL_AHAT);
    for (k = 0; k < n->cfg.m; k++) {
        struct swarmbot_ir_ir_ahat_tx_t t;
        memset(&t, 0, sizeof t);
        t.sender = n->base.sysid;
        t.epoch = epoch;
        t.index = (uint8_t)k;
        t.m_minus_1 = (uint8_t)(n->cfg.m - 1U);
        t.value = n->st.a_hat[k];
        node_can_send(&n->base, SWARMBOT_IR_IR_AHAT_TX_FRAME_ID, buf,
                      swarmbot_ir_ir_ahat_tx_pack(buf, &t, sizeof buf));
    }
}

NODE_NOINLINE static void send_step_telemetry(sb_node_t *n, unsigned nn, int rc, fx_t phi)
{
    mavlink_covctl_step_t s;
    unsigned first;
    unsigned i;
    memset(&s, 0, sizeof s);
    s.time_usec = n->base.now;
    s.step = n->st.steps;
    s.pos_x = n->pos.x;
    s.pos_y = n->pos.y;
    s.heading = fx_angle_to_rad(n->heading);
    s.phi = phi;
    s.waypoint_x = n->out.waypoint.x;
    s.waypoint_y = n->out.waypoint.y;
    s.centroid_x = n->out.centroid.x;
    s.centroid_y = n->out.centroid.y;
    s.mass = n->out.mass;
    s.cell_area = n->out.cell_area;
    s.grid_squares = n->out.grid_squares;
    s.pitch_used = n->out.pitch_used;
    s.cov_flags = n->out.flags;
    s.nu = n->out.nu;
    s.sat_step = n->out.sat_step;
    s.sat_total = n->st.sat + n->sat;
    s.bad_radio = node_bad_radio(&n->base);
    s.bad_can = n->base.can.can_bad_frame + n->base.can.can_bad_field;
    s.rc = (uint8_t)rc;
    s.n_nb = (uint8_t)nn;
    s.n_voronoi = (uint8_t)n->out.n_voronoi;
    s.epoch = (uint8_t)(n->st.steps & 0xFFU);
    s.node_flags = n->base.node_flags;
    NL_SEND(&n->base.link, COVCTL_STEP, &s);
    for (first = 0; first < nn; first += NB_PER_MSG) {
        mavlink_covctl_step_nb_t b;
        memset(&b, 0, sizeof b);
        b.step = n->st.steps;
        b.first = (uint8_t)first;
        b.total = (uint8_t)nn;
        for (i = 0; i < NB_PER_MSG && first + i < nn; i++) {
            const sb_nb_t *e = &n->nb[n->nbin_slot[first + i]];
            const cov_neighbour_t *o = &n->nbin[first + i];
            uint16_t mask = newest_mask(e);
            b.id[i] = e->id;
            b.x[i] = o->pos.x;
            b.y[i] = o->pos.y;
            b.range_mm[i] = e->range_mm;
            b.bearing[i] = e->bearing;
            b.epoch[i] = e->newest;
            b.mask[i] = mask;
            b.flags[i] = (uint8_t)((o->has_ahat ? COVCTL_NB_AHAT_USED : 0U) |
                                   (rc == COV_OK && n->out.voronoi[first + i] ? COVCTL_NB_VORONOI : 0U) |
                                   (o->has_ahat && mask != full_mask(e->ahat_m) ? COVCTL_NB_AHAT_MIXED : 0U));
        }
        b.count = (uint8_t)i;
        NL_SEND(&n->base.link, COVCTL_STEP_NB, &b);
    }
    if ((n->set.telem & 1U) != 0U) {
        for (i = 0; i < nn; i++) {
            const sb_nb_t *e = &n->nb[n->nbin_slot[i]];
            mavlink_covctl_nb_ahat_t a;
            if (!n->nbin[i].has_ahat) {
                continue;
            }
            memset(&a, 0, sizeof a);
            a.step = n->st.steps;
            a.id = e->id;
            a.epoch = e->newest;
            a.mask = newest_mask(e);
            a.m = e->ahat_m;
            memcpy(a.a_hat, n->nbin[i].a_hat, sizeof n->nbin[i].a_hat);
            NL_SEND(&n->base.link, COVCTL_NB_AHAT, &a);
        }
    }
}

NODE_NOINLINE static void send_position(sb_node_t *n)
{
    mavlink_local_position_ned_t *p;
    mavlink_position_target_local_ned_t *t;
    cov_vec_t v;
    uint32_t bx;
    uint32_t by;
    fx30_t s;
    fx30_t c;
    fx_t speed = (fx_t)fx_div64(((int64_t)n->odom_left + n->odom_right) * 65536, 2000, &n->sat);
    p = nl_tx_begin(&n->base.link);
    p->time_boot_ms = node_time_ms(&n->base);
    ned_xy_from_en(n->pos, &bx, &by);
    MAV_PUT_F32(&p->x, bx);
    MAV_PUT_F32(&p->y, by);
    fx_sincos(n->heading, &s, &c);
    v.x = fx_sat32(fx_mul64_shift(speed, c, 30U, &n->sat), &n->sat);
    v.y = fx_sat32(fx_mul64_shift(speed, s, 30U, &n->sat), &n->sat);
    ned_xy_from_en(v, &bx, &by);
    MAV_PUT_F32(&p->vx, bx);
    MAV_PUT_F32(&p->vy, by);
    NL_SEND_BUILT(&n->base.link, LOCAL_POSITION_NED);
    if (n->have_wp) {
        t = nl_tx_begin(&n->base.link);
        t->time_boot_ms = node_time_ms(&n->base);
        ned_xy_from_en(n->waypoint, &bx, &by);
        MAV_PUT_F32(&t->x, bx);
        MAV_PUT_F32(&t->y, by);
        t->type_mask = 0x0DF8U; /* position only */
        t->coordinate_frame = MAV_FRAME_LOCAL_NED;
        NL_SEND_BUILT(&n->base.link, POSITION_TARGET_LOCAL_NED);
    }
}

NODE_NOINLINE static void control_step(sb_node_t *n)
{
    unsigned nn;
    int rc;
    fx_t phi = n->phi;
    uint8_t flags = (uint8_t)((n->base.armed ? COVCTL_NODE_ARMED : 0U) |
                              (n->base.lockstep ? COVCTL_NODE_LOCKSTEP : 0U) |
                              (n->base.link.have_key ? COVCTL_NODE_KEY_LOADED : 0U) |
                              (n->override ? COVCTL_NODE_OVERRIDE : 0U));
    if (!node_pose_fresh(&n->base, n->set.pose_timeout_ms)) {
        flags |= COVCTL_NODE_POSE_STALE;
    }
    if (!n->have_phi || !fresh(n, n->phi_time, n->set.phi_timeout_ms)) {
        flags |= COVCTL_NODE_PHI_STALE;
    }
    n->base.node_flags = flags;
    if (!n->base.armed || (flags & (COVCTL_NODE_POSE_STALE | COVCTL_NODE_PHI_STALE)) != 0U) {
        return;
    }
    nn = gather_neighbours(n);
    rc = cov_step(&n->cfg, &n->st, &n->work, n->pos, phi, n->nbin, nn, &n->out);
    if (rc == COV_OK) {
        n->waypoint = n->override ? n->override_wp : n->out.waypoint;
        n->have_wp = 1U;
    } else {
        memset(&n->out, 0, sizeof n->out);
    }
    send_step_telemetry(n, nn, rc, phi);
    send_ahat(n);
    send_position(n);
}

NODE_NOINLINE static void motor_task(sb_node_t *n)
{
    struct swarmbot_motor_motor_cmd_t m;
    uint8_t buf[8] = {0};
    int go = n->base.armed && n->have_wp && node_pose_fresh(&n->base, n->set.pose_timeout_ms);
    memset(&m, 0, sizeof m);
    memset(&n->uni, 0, sizeof n->uni);
    if (go) {
        uni_control(&n->set.uni, n->pos, n->heading, n->waypoint, &n->uni, &n->sat);
        m.left_speed = n->uni.left_mm_s;
        m.right_speed = n->uni.right_mm_s;
        m.enable = 1U;
        if (n->uni.in_dead_zone) {
            n->base.node_flags |= COVCTL_NODE_IN_DEAD_ZONE;
        } else {
            n->base.node_flags = (uint8_t)(n->base.node_flags & ~COVCTL_NODE_IN_DEAD_ZONE);
        }
    }
    m.seq = n->motor_seq++;
    node_can_send(&n->base, SWARMBOT_MOTOR_MOTOR_CMD_FRAME_ID, buf,
                  swarmbot_motor_motor_cmd_pack(buf, &m, sizeof buf));
}

/* ------------------------------------------------------------ radio input */

static void handle_target(sb_node_t *n, const mavlink_message_t *msg)
{
    mavlink_set_position_target_local_ned_t t;
    uint32_t bx;
    uint32_t by;
    cov_vec_t en;
    mavlink_msg_set_position_target_local_ned_decode(msg, &t);
    if (!node_accept_command(&n->base, msg, t.target_system, t.target_component)) {
        return;
    }
    if (t.coordinate_frame != MAV_FRAME_LOCAL_NED) {
        n->base.link.cnt.bad_field++;
        return;
    }
    if ((t.type_mask & 0x3U) == 0x3U) {
        n->override = 0U; /* position ignored: back to coverage */
        return;
    }
    MAV_GET_F32(&t.x, &bx);
    MAV_GET_F32(&t.y, &by);
    if ((t.type_mask & 0x3U) != 0U || ned_xy_to_en(bx, by, &en) != 0) {
        n->base.link.cnt.bad_field++;
        return;
    }
    n->override = 1U;
    n->override_wp = en;
    n->waypoint = en;
    n->have_wp = 1U;
}

static void handle_radio_ahat(sb_node_t *n, const mavlink_message_t *msg)
{
    mavlink_covctl_ahat_t a;
    unsigned k;
    mavlink_msg_covctl_ahat_decode(msg, &a);
    if (msg->sysid == n->base.sysid || msg->sysid == 0U || msg->sysid > 250U || a.m != n->cfg.m) {
        n->base.link.cnt.bad_field++;
        return;
    }
    for (k = 0; k < a.m; k++) {
        if (a.a_hat[k] <= 0) {
            n->base.link.cnt.bad_field++;
            return;
        }
    }
    for (k = 0; k < a.m; k++) {
        nb_ahat_entry(n, msg->sysid, a.epoch, k, a.m, a.a_hat[k]);
    }
}

/* ------------------------------------------------------------ CAN input */

static void can_ir_rb(sb_node_t *n, const can_frame_t *f)
{
    struct swarmbot_ir_ir_range_bearing_t r;
    sb_nb_t *e;
    if (f->dlc != SWARMBOT_IR_IR_RANGE_BEARING_LENGTH ||
        swarmbot_ir_ir_range_bearing_unpack(&r, f->data, f->dlc) != 0 ||
        !swarmbot_ir_ir_range_bearing_sender_is_in_range(r.sender) || r.sender == n->base.sysid ||
        r.quality == 0U) {
        n->base.can.can_bad_field++;
        return;
    }
    e = nb_slot(n, r.sender);
    e->rb_valid = 1U;
    e->range_mm = r.range;
    e->bearing = r.bearing;
    e->quality = r.quality;
    e->rb_time = n->base.now;
    n->base.can.can_rx++;
}

static void can_ir_ahat(sb_node_t *n, const can_frame_t *f)
{
    struct swarmbot_ir_ir_ahat_rx_t a;
    unsigned m;
    if (f->dlc != SWARMBOT_IR_IR_AHAT_RX_LENGTH ||
        swarmbot_ir_ir_ahat_rx_unpack(&a, f->data, f->dlc) != 0 ||
        !swarmbot_ir_ir_ahat_rx_sender_is_in_range(a.sender) || a.sender == n->base.sysid ||
        !swarmbot_ir_ir_ahat_rx_reserved_is_in_range(a.reserved) || a.value <= 0) {
        n->base.can.can_bad_field++;
        return;
    }
    m = (unsigned)a.m_minus_1 + 1U;
    if (m != n->cfg.m || a.index >= m) {
        n->base.can.can_bad_field++;
        return;
    }
    nb_ahat_entry(n, a.sender, a.epoch, a.index, m, a.value);
    n->base.can.can_rx++;
}

static void can_light(sb_node_t *n, const can_frame_t *f)
{
    struct swarmbot_light_light_phi_t l;
    if (f->dlc != SWARMBOT_LIGHT_LIGHT_PHI_LENGTH ||
        swarmbot_light_light_phi_unpack(&l, f->data, f->dlc) != 0 || l.status != 0U) {
        n->base.can.can_bad_field++;
        return;
    }
    n->phi = l.phi;
    n->phi_time = n->base.now;
    n->have_phi = 1U;
    n->base.can.can_rx++;
}

static void can_odom(sb_node_t *n, const can_frame_t *f)
{
    struct swarmbot_motor_motor_odom_t o;
    if (f->dlc != SWARMBOT_MOTOR_MOTOR_ODOM_LENGTH ||
        swarmbot_motor_motor_odom_unpack(&o, f->data, f->dlc) != 0 ||
        !swarmbot_motor_motor_odom_left_speed_is_in_range(o.left_speed) ||
        !swarmbot_motor_motor_odom_right_speed_is_in_range(o.right_speed)) {
        n->base.can.can_bad_field++;
        return;
    }
    n->odom_left = o.left_speed;
    n->odom_right = o.right_speed;
    n->odom_time = n->base.now;
    n->base.can.can_rx++;
}


/* ------------------------------------------------------------ program */

static sb_node_t sb;

/* settings scratch: the step scratch, which holds nothing between steps */
const node_program_t node_program = NODE_PROGRAM("swarmbot", MAV_TYPE_GROUND_ROVER, swarmbot_params,
                                                 SWARMBOT_N_PARAMS, sb_node_t, sb,
                                                 NS_MAGIC_SETTINGS, &sb.work);

static sb_node_t *sb_of(node_t *n)
{
    return (sb_node_t *)(void *)n;
}

void prog_init(node_t *nb)
{
    sb_node_t *n = sb_of(nb);
    sb_default_settings(&n->set);
    if (ns_load(nb->io.store_read, nb->io.ctx, NS_OFF_SETTINGS, NS_MAGIC_SETTINGS, &n->work,
                (uint32_t)sizeof n->set) == 0) {
        memcpy(&n->set, &n->work, sizeof n->set);
    }
    if (apply_settings(n, 1) != COV_OK) {
        sb_default_settings(&n->set); /* a stored record the core rejects */
        (void)apply_settings(n, 1);
    }
}

void prog_run(node_t *nb)
{
    sb_node_t *n = sb_of(nb);
    if (node_periodic_due(nb, &n->next_step, n->set.period_ms)) {
        control_step(n);
    }
    if (node_periodic_due(nb, &n->next_motor, n->set.motor_ms)) {
        motor_task(n);
    }
}

uint64_t prog_next_due(const node_t *nb)
{
    const sb_node_t *n = (const sb_node_t *)(const void *)nb;
    return n->next_step < n->next_motor ? n->next_step : n->next_motor;
}

void prog_heartbeat(node_t *nb)
{
    (void)nb; /* node_flags: as the last control step and motor command left them */
}

int prog_command(node_t *nb, uint16_t command, int32_t p1, uint8_t *result)
{
    sb_node_t *n = sb_of(nb);
    if (command != MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN) {
        return 0;
    }
    if (p1 == 1) { /* restart learning */
        (void)cov_state_init(&n->st, &n->cfg);
        clear_neighbours(n);
        n->have_wp = 0U;
        n->override = 0U;
        *result = MAV_RESULT_ACCEPTED;
    }
    return 1;
}

void prog_armed(node_t *nb)
{
    (void)nb;
}

void prog_param_set(node_t *nb, unsigned idx, int32_t v)
{
    const node_param_t *p = &swarmbot_params[idx];
    node_param_store((uint8_t *)nb + p->off, p, v);
    (void)apply_settings(sb_of(nb), 0);
}

void prog_settings_defaults(void *s)
{
    sb_default_settings((sb_settings_t *)s);
}

int prog_settings_apply(node_t *nb, const void *s)
{
    sb_node_t *n = sb_of(nb);
    memcpy(&n->set, s, sizeof n->set);
    return apply_settings(n, 0) == COV_OK ? 0 : -1;
}

int prog_settings_savable(const node_t *nb)
{
    return !((const sb_node_t *)(const void *)nb)->cfg_pending_bad;
}

void prog_pose(node_t *nb, cov_vec_t en, fx_angle_t heading, int64_t z_ned)
{
    sb_node_t *n = sb_of(nb);
    (void)z_ned; /* on the ground */
    n->pos = en;
    n->heading = heading;
}

int prog_message(node_t *nb, const mavlink_message_t *msg)
{
    sb_node_t *n = sb_of(nb);
    switch (msg->msgid) {
    case MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED: handle_target(n, msg); return 1;
    case MAVLINK_MSG_ID_COVCTL_AHAT: handle_radio_ahat(n, msg); return 1;
    default: return 0;
    }
}

void prog_can_frame(node_t *nb, const can_frame_t *f)
{
    sb_node_t *n = sb_of(nb);
    switch (f->id) {
    case SWARMBOT_IR_IR_RANGE_BEARING_FRAME_ID: can_ir_rb(n, f); break;
    case SWARMBOT_IR_IR_AHAT_RX_FRAME_ID: can_ir_ahat(n, f); break;
    case SWARMBOT_LIGHT_LIGHT_PHI_FRAME_ID: can_light(n, f); break;
    case SWARMBOT_MOTOR_MOTOR_ODOM_FRAME_ID: can_odom(n, f); break;
    default: nb->can.can_unknown++; break;
    }
}
