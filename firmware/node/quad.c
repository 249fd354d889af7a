/* quad.c - quad-rotor node logic (see quad.h). */
#include "quad.h"

#include <stddef.h>
#include <string.h>

#include "covctl/fixed_trig.h"
#include "f32.h"
#include "ned.h"
#include "node_store.h"
#include "quad_params.h"
#include "quadrotor_fc.h"

#define PID_HZ 33ULL
#define POS_LIMIT_FX NODE_POS_LIMIT_FX
#define PSI_LIMIT_FX 205888 /* pi, Q16.16, rounded up */
/* The quad-rotor's settings record (NS_OFF_SETTINGS, its own magic so a
 * SwarmBot record is never read as one). */
#define QD_MAGIC_SETTINGS 0x4D525051U /* "QPRM" */

/* ------------------------------------------------------------ settings */

void qd_default_settings(qd_settings_t *s)
{
    memset(s, 0, sizeof *s);
    (void)pid_config_defaults(&s->pid);
    s->cam_gain = 13107;         /* 0.2 */
    s->cam_max_step = 6554;      /* 0.1 m */
    s->cam_max_yaw_step = 6554;  /* 0.1 rad */
    s->cam_z_min = 19661;        /* 0.3 m */
    s->cam_z_max = 4 * FX_ONE;   /* 4 m */
    s->cam_adapt_up = 72090;     /* 1.1 */
    s->cam_adapt_down = 32768;   /* 0.5 */
    s->cam_gain_min = 1311;      /* 0.02 */
    s->cam_gain_max = FX_ONE;    /* 1 */
    s->cam_fov = CAM_FOV_CIRCLE;
    s->cam_theta1 = 40034;       /* 35 deg */
    s->cam_theta2 = 40034;       /* 35 deg */
    s->fc_hover = 32768;         /* 0.5 */
    s->period_ms = 1000U;
    s->pose_timeout_ms = 200U;   /* 10 Vicon periods */
    s->nb_timeout_ms = 2000U;
    s->fc_timeout_ms = 500U;
    {
        /* Sec. 6.4: the skewed rectangle of hil/reference/camera_scenarios.py
         * (QUAD3_POLYGON) */
        static const int32_t vx[4] = {-96862, 53346, 96862, -53346};
        static const int32_t vy[4] = {-72942, -46465, 72942, 46465};
        unsigned k;
        s->env.n_polys = 1U;
        s->env.n_verts[0] = 4U;
        for (k = 0; k < 4U; k++) {
            s->env.x[k] = vx[k];
            s->env.y[k] = vy[k];
        }
    }
}

int qd_camera_config(cam_config_t *c, const qd_settings_t *s)
{
    /* Sec. 6.4: a = 1e-6, b = 1e-2 m, w = 1e-6 m^2 (a~ = 1), phi = 1,
     * dq = 0.01 m, pitch = 0.02 m; the field of view and the environment of
     * s (counts beyond the limits and half-angles beyond (0, 80 deg] are
     * left for cam_config_init to refuse). */
    unsigned p;
    unsigned k;
    unsigned base = 0;
    memset(c, 0, sizeof *c);
    if (s->cam_fov != CAM_FOV_CIRCLE && s->cam_fov != CAM_FOV_RECT) {
        return CAM_ERR_FOV;
    }
    c->fov = (uint8_t)s->cam_fov;
    if (s->env.n_polys < 1U || s->env.n_polys > CAM_MAX_POLYS) {
        return CAM_ERR_POLY_COUNT;
    }
    c->n_polys = (uint8_t)s->env.n_polys;
    for (p = 0; p < s->env.n_polys; p++) {
        unsigned nv = s->env.n_verts[p];
        if (nv < 3U || nv > CAM_MAX_POLY_VERTS || base + nv > QD_ENV_VERTS) {
            return CAM_ERR_POLY_VERTS;
        }
        c->n_verts[p] = (uint8_t)nv;
        for (k = 0; k < nv; k++) {
            c->verts[p][k].x = s->env.x[base + k];
            c->verts[p][k].y = s->env.y[base + k];
        }
        base += nv;
    }
    c->a_w = FX_ONE;
    c->b = 655;
    c->theta[0] = s->cam_theta1;
    c->theta[1] = s->cam_fov == CAM_FOV_RECT ? s->cam_theta2 : 0;
    c->phi_c0 = FX_ONE;
    c->n_basis = 0U;
    c->dq = 655;
    c->pitch = 1311;
    c->gain = s->cam_gain;
    c->max_step = s->cam_max_step;
    c->max_yaw_step = s->cam_max_yaw_step;
    c->z_min = s->cam_z_min;
    c->z_max = s->cam_z_max;
    c->adapt_up = s->cam_adapt_up;
    c->adapt_down = s->cam_adapt_down;
    c->gain_min = s->cam_gain_min;
    c->gain_max = s->cam_gain_max;
    return cam_config_init(c);
}

/* ------------------------------------------------------------ helpers */

/* round(v / d), halves away from zero (d > 0). */
static int64_t div_round(int64_t v, int64_t d)
{
    return v >= 0 ? (v + d / 2) / d : -((-v + d / 2) / d);
}

static int64_t clamp64(int64_t v, int64_t lo, int64_t hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

/* Puts s in force: PID and camera configurations, fresh states.  0, or -1
 * (nothing changed) when either core rejects it. */
static int apply_settings(qd_node_t *n, const qd_settings_t *s)
{
    pid_config_t pc = s->pid;
    pc.dt = FX_RATIO(1, 33);
    pc.g = FX_RATIO(980665, 100000);
    if (s->cam_z_min >= s->cam_z_max || pid_config_init(&pc) != PID_OK ||
        qd_camera_config(&n->cfg, s) != CAM_OK) {
        (void)qd_camera_config(&n->cfg, &n->set); /* the settings in force were valid */
        return -1;
    }
    n->set = *s;
    n->set.pid = pc;
    n->env_stage = s->env;
    n->pid_cfg = pc;
    (void)pid_state_init(&n->pid_st, &n->pid_cfg);
    (void)cam_state_init(&n->st, &n->cfg);
    n->pid_running = 0U;
    return 0;
}

/* ------------------------------------------------------------ tasks */

static uint8_t qd_flags(const qd_node_t *n)
{
    uint8_t f = (uint8_t)((n->base.armed ? COVCTL_NODE_ARMED : 0U) |
                          (n->base.lockstep ? COVCTL_NODE_LOCKSTEP : 0U) |
                          (n->base.link.have_key ? COVCTL_NODE_KEY_LOADED : 0U));
    if (!node_pose_fresh(&n->base, n->set.pose_timeout_ms)) {
        f |= COVCTL_NODE_POSE_STALE;
    }
    if (n->fc_status != 0U || !node_fresh(&n->base, n->fc_time, n->set.fc_timeout_ms)) {
        f |= COVCTL_NODE_FC_FAULT;
    }
    return f;
}

/* The fresh neighbours, in slot order (at most QD_MAX_NB). */
static unsigned gather_neighbours(qd_node_t *n)
{
    unsigned k;
    unsigned c = 0;
    for (k = 0; k < QD_MAX_NB; k++) {
        const qd_nb_t *e = &n->nb[k];
        if (e->id != 0U && node_fresh(&n->base, e->time, n->set.nb_timeout_ms)) {
            n->nbin[c] = e->pose;
            n->nbin_id[c] = e->id;
            c++;
        }
    }
    return c;
}

NODE_NOINLINE static void coverage_step(qd_node_t *n)
{
    static mavlink_covctl_cam_step_t s; /* 240 bytes: off the stack */
    cam_pose_t own = n->pose;
    unsigned nn;
    unsigned k;
    int rc;
    n->base.node_flags = qd_flags(n);
    if (!n->base.armed || n->landing || (n->base.node_flags & COVCTL_NODE_POSE_STALE) != 0U) {
        return;
    }
    nn = gather_neighbours(n);
    n->n_in = (uint8_t)nn;
    rc = cam_step(&n->cfg, &n->st, &n->work, &own, n->nbin, nn, &n->out);
    if (rc == CAM_OK) {
        n->waypoint = n->out.waypoint;
        n->have_wp = 1U;
    } else {
        memset(&n->out, 0, sizeof n->out);
    }
    memset(&s, 0, sizeof s);
    s.time_usec = n->base.now;
    for (k = 0; k < 4U; k++) {
        s.grad[k] = n->out.grad[k];
    }
    s.step = n->st.steps;
    s.pose[0] = own.c.x;
    s.pose[1] = own.c.y;
    s.pose[2] = own.z;
    s.pose[3] = own.psi;
    s.waypoint[0] = n->out.waypoint.c.x;
    s.waypoint[1] = n->out.waypoint.c.y;
    s.waypoint[2] = n->out.waypoint.z;
    s.waypoint[3] = n->out.waypoint.psi;
    s.gain_used = n->out.gain_used;
    s.step_len = n->out.step_len;
    s.cam_flags = n->out.flags;
    s.sat_step = n->out.sat_step;
    s.bad_radio = node_bad_radio(&n->base);
    s.bad_can = n->base.can.can_bad_frame + n->base.can.can_bad_field;
    for (k = 0; k < nn; k++) {
        s.nb_x[k] = n->nbin[k].c.x;
        s.nb_y[k] = n->nbin[k].c.y;
        s.nb_z[k] = n->nbin[k].z;
        s.nb_psi[k] = n->nbin[k].psi;
        s.nb_id[k] = n->nbin_id[k];
    }
    s.n_nb = (uint8_t)nn;
    s.rc = (uint8_t)rc;
    s.node_flags = n->base.node_flags;
    s.fc_status = n->fc_status;
    NL_SEND(&n->base.link, COVCTL_CAM_STEP, &s);
}

/* One PID period of a landing: touchdown disarms; otherwise the target's z
 * descends by QD_LAND_RATE / 33 Hz towards 0 (x, y and yaw held). */
static void land_task(qd_node_t *n)
{
    fx_t dz = (fx_t)(QD_LAND_RATE_FX / (int32_t)PID_HZ);
    if (n->base.have_pose && n->pose.z <= QD_TOUCHDOWN_Z_FX && n->waypoint.z <= QD_TOUCHDOWN_Z_FX) {
        n->base.armed = 0U;
        n->landing = 0U;
        node_statustext(&n->base, MAV_SEVERITY_INFO, "landed, disarmed");
        return;
    }
    n->waypoint.z = n->waypoint.z > dz ? n->waypoint.z - dz : 0;
}

NODE_NOINLINE static void pid_task(qd_node_t *n)
{
    struct quadrotor_fc_fc_att_cmd_t m;
    uint8_t buf[8] = {0};
    int go;
    if (n->landing) {
        land_task(n);
    }
    go = n->base.armed && n->have_wp && node_pose_fresh(&n->base, n->set.pose_timeout_ms);
    memset(&m, 0, sizeof m);
    if (go) {
        pid_pose_t target;
        pid_pose_t pose;
        target.x = n->waypoint.c.x;
        target.y = n->waypoint.c.y;
        target.z = n->waypoint.z;
        target.yaw = n->waypoint.psi;
        pose.x = n->pose.c.x;
        pose.y = n->pose.c.y;
        pose.z = n->pose.z;
        pose.yaw = n->pose.psi;
        if (pid_update(&n->pid_cfg, &n->pid_st, &target, &pose, &n->pid_out) != PID_OK) {
            go = 0;
        }
    }
    if (go) {
        const pid_output_t *o = &n->pid_out;
        int64_t thr = div_round((int64_t)o->thrust * n->set.fc_hover * 4000, 1LL << 32);
        m.roll = (int16_t)clamp64(div_round((int64_t)o->roll * 10000, 65536), -15708, 15708);
        m.pitch = (int16_t)clamp64(div_round((int64_t)o->pitch * 10000, 65536), -15708, 15708);
        m.yaw_rate = (int16_t)clamp64(div_round((int64_t)o->yaw_rate * 1000, 65536), -32768,
                                      32767);
        m.thrust = (uint16_t)clamp64(thr, 0, 4000);
        m.arm = 1U;
        n->pid_running = 1U;
    } else if (n->pid_running) {
        (void)pid_state_init(&n->pid_st, &n->pid_cfg);
        n->pid_running = 0U;
    }
    m.seq = (uint8_t)(n->cmd_seq++ & 7U);
    node_can_send(&n->base, QUADROTOR_FC_FC_ATT_CMD_FRAME_ID, buf,
                  quadrotor_fc_fc_att_cmd_pack(buf, &m, sizeof buf));
}

/* The first PID instant ceil(k 10^6 / 33) after now. */
static uint64_t next_pid_time(uint64_t now)
{
    uint64_t k = (now * PID_HZ) / 1000000ULL + 1U;
    uint64_t t = (k * 1000000ULL + PID_HZ - 1U) / PID_HZ;
    if (t <= now) {
        t = ((k + 1U) * 1000000ULL + PID_HZ - 1U) / PID_HZ;
    }
    return t;
}

/* ------------------------------------------------------------ radio input */

static void handle_nb_pose(qd_node_t *n, const mavlink_message_t *msg)
{
    mavlink_covctl_nb_pose_t p;
    unsigned k;
    unsigned slot = QD_MAX_NB;
    mavlink_msg_covctl_nb_pose_decode(msg, &p);
    if (p.id == 0U || p.id > 250U || p.id == n->base.sysid || p.x < -POS_LIMIT_FX ||
        p.x > POS_LIMIT_FX || p.y < -POS_LIMIT_FX || p.y > POS_LIMIT_FX ||
        p.z < -POS_LIMIT_FX || p.z > POS_LIMIT_FX || p.psi < -PSI_LIMIT_FX ||
        p.psi > PSI_LIMIT_FX) {
        n->base.link.cnt.bad_field++;
        return;
    }
    for (k = 0; k < QD_MAX_NB; k++) {
        if (n->nb[k].id == p.id) {
            slot = k;
            break;
        }
    }
    if (slot == QD_MAX_NB) {
        unsigned oldest = 0;
        for (k = 0; k < QD_MAX_NB; k++) {
            if (n->nb[k].id == 0U) {
                slot = k;
                break;
            }
            if (n->nb[k].time < n->nb[oldest].time) {
                oldest = k;
            }
        }
        if (slot == QD_MAX_NB) {
            slot = oldest; /* full: replace the stalest */
        }
    }
    n->nb[slot].id = p.id;
    n->nb[slot].pose.c.x = p.x;
    n->nb[slot].pose.c.y = p.y;
    n->nb[slot].pose.z = p.z;
    n->nb[slot].pose.psi = p.psi;
    n->nb[slot].time = n->base.now;
}

/* ------------------------------------------------------------ CAN input */

static void can_state_att(qd_node_t *n, const can_frame_t *f)
{
    struct quadrotor_fc_fc_state_att_t a;
    if (f->dlc != QUADROTOR_FC_FC_STATE_ATT_LENGTH ||
        quadrotor_fc_fc_state_att_unpack(&a, f->data, f->dlc) != 0 ||
        !quadrotor_fc_fc_state_att_roll_is_in_range(a.roll) ||
        !quadrotor_fc_fc_state_att_pitch_is_in_range(a.pitch) ||
        !quadrotor_fc_fc_state_att_yaw_is_in_range(a.yaw)) {
        n->base.can.can_bad_field++;
        return;
    }
    n->fc_att[0] = a.roll;
    n->fc_att[1] = a.pitch;
    n->fc_att[2] = a.yaw;
    n->fc_status = a.status;
    n->fc_time = n->base.now;
    n->base.can.can_rx++;
}

static void can_state_rate(qd_node_t *n, const can_frame_t *f)
{
    struct quadrotor_fc_fc_state_rate_t r;
    if (f->dlc != QUADROTOR_FC_FC_STATE_RATE_LENGTH ||
        quadrotor_fc_fc_state_rate_unpack(&r, f->data, f->dlc) != 0) {
        n->base.can.can_bad_field++;
        return;
    }
    n->fc_battery = r.battery;
    n->base.can.can_rx++;
}


/* ------------------------------------------------------------ program */

static qd_node_t qd;
static qd_settings_t scratch; /* settings being edited or loaded: off the stack */
static qd_env_t stage_keep;

const node_program_t node_program = NODE_PROGRAM("quad", MAV_TYPE_QUADROTOR, quad_params,
                                                 QUAD_N_PARAMS, qd_node_t, qd,
                                                 QD_MAGIC_SETTINGS, &scratch);

static qd_node_t *qd_of(node_t *n)
{
    return (qd_node_t *)(void *)n;
}

void prog_init(node_t *nb)
{
    qd_node_t *n = qd_of(nb);
    n->fc_status = QD_FC_STATUS_NONE;
    qd_default_settings(&scratch);
    n->set = scratch;
    (void)apply_settings(n, &scratch);
    if (ns_load(nb->io.store_read, nb->io.ctx, NS_OFF_SETTINGS, QD_MAGIC_SETTINGS, &scratch,
                (uint32_t)sizeof scratch) == 0) {
        (void)apply_settings(n, &scratch); /* a stored record the cores reject is ignored */
    }
}

void prog_run(node_t *nb)
{
    qd_node_t *n = qd_of(nb);
    if (node_periodic_due(nb, &n->next_step, n->set.period_ms)) {
        coverage_step(n);
    }
    if (nb->now >= n->next_pid) {
        pid_task(n);
        n->next_pid = next_pid_time(nb->now);
    }
}

uint64_t prog_next_due(const node_t *nb)
{
    const qd_node_t *n = (const qd_node_t *)(const void *)nb;
    return n->next_step < n->next_pid ? n->next_step : n->next_pid;
}

void prog_heartbeat(node_t *nb)
{
    nb->node_flags = qd_flags(qd_of(nb));
}

int prog_command(node_t *nb, uint16_t command, int32_t p1, uint8_t *result)
{
    qd_node_t *n = qd_of(nb);
    (void)p1;
    if (command != MAV_CMD_NAV_LAND) {
        return 0;
    }
    if (!nb->armed) {
        *result = MAV_RESULT_DENIED;
        node_statustext(nb, MAV_SEVERITY_WARNING, "land refused: not armed");
    } else if (!node_pose_fresh(nb, n->set.pose_timeout_ms)) {
        *result = MAV_RESULT_TEMPORARILY_REJECTED;
        node_statustext(nb, MAV_SEVERITY_WARNING, "land refused: no fresh Vicon pose");
    } else {
        if (!n->landing) {
            n->landing = 1U;
            n->waypoint.c = n->pose.c;
            n->waypoint.z = n->pose.z;
            n->waypoint.psi = n->pose.psi;
            n->have_wp = 1U;
        }
        *result = MAV_RESULT_ACCEPTED;
    }
    return 1;
}

void prog_armed(node_t *nb)
{
    qd_of(nb)->landing = 0U;
}

/* Vertices are staged (nothing changes in flight); a count commits the
 * staged polygons; a setting is applied with the staged vertices kept. */
void prog_param_set(node_t *nb, unsigned idx, int32_t v)
{
    qd_node_t *n = qd_of(nb);
    const node_param_t *p = &quad_params[idx];
    int rc;
    if (p->cls == QUAD_PC_ENV_VERTEX) {
        node_param_store((uint8_t *)nb + p->off, p, v); /* staged */
        return;
    }
    scratch = n->set;
    if (p->cls == QUAD_PC_ENV_COUNT) {
        node_param_store((uint8_t *)nb + p->off, p, v);
        scratch.env = n->env_stage;
    } else {
        node_param_store((uint8_t *)&scratch + (p->off - offsetof(qd_node_t, set)), p, v);
        stage_keep = n->env_stage; /* staged vertex edits survive a setting's change */
    }
    rc = apply_settings(n, &scratch);
    if (p->cls == QUAD_PC_SETTING) {
        n->env_stage = stage_keep;
    }
    if (rc != 0) {
        nb->link.cnt.bad_field++;
        if (p->cls == QUAD_PC_ENV_COUNT) {
            /* the staged vertices stay staged; the counts in force stand */
            n->env_stage.n_polys = n->set.env.n_polys;
            memcpy(n->env_stage.n_verts, n->set.env.n_verts, sizeof n->env_stage.n_verts);
            node_statustext(nb, MAV_SEVERITY_WARNING,
                            "env rejected: polygons not simple or too large");
        } else {
            node_statustext(nb, MAV_SEVERITY_WARNING, "param rejected: invalid configuration");
        }
    }
}

void prog_settings_defaults(void *s)
{
    qd_default_settings((qd_settings_t *)s);
}

int prog_settings_apply(node_t *nb, const void *s)
{
    return apply_settings(qd_of(nb), (const qd_settings_t *)s);
}

int prog_settings_savable(const node_t *nb)
{
    (void)nb;
    return 1;
}

void prog_pose(node_t *nb, cov_vec_t en, fx_angle_t heading, int64_t z_ned)
{
    qd_node_t *n = qd_of(nb);
    n->pose.c = en;
    n->pose.z = (fx_t)-z_ned; /* NED down -> up */
    n->pose.psi = fx_angle_to_rad(heading);
}

int prog_message(node_t *nb, const mavlink_message_t *msg)
{
    if (msg->msgid != MAVLINK_MSG_ID_COVCTL_NB_POSE) {
        return 0;
    }
    handle_nb_pose(qd_of(nb), msg);
    return 1;
}

void prog_can_frame(node_t *nb, const can_frame_t *f)
{
    qd_node_t *n = qd_of(nb);
    switch (f->id) {
    case QUADROTOR_FC_FC_STATE_ATT_FRAME_ID: can_state_att(n, f); break;
    case QUADROTOR_FC_FC_STATE_RATE_FRAME_ID: can_state_rate(n, f); break;
    default: nb->can.can_unknown++; break;
    }
}
