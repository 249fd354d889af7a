/* quad.c - quad-rotor node logic (see quad.h). */
#include "quad.h"

#include <stddef.h>
#include <string.h>

#include "covctl/fixed_trig.h"
#include "f32.h"
#include "ned.h"
#include "node_store.h"
#include "quadrotor_fc.h"

#define US_PER_MS 1000ULL
#define HB_PERIOD_US 1000000ULL
#define PID_HZ 33ULL
#define POS_LIMIT_FX ((int32_t)(16384 * 65536))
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
    /* Sec. 6.4: a = 1e-6, b = 1e-2 m, w = 1e-6 m^2 (a~ = 1), theta = 35 deg,
     * phi = 1, dq = 0.01 m, pitch = 0.02 m; the environment of s (counts
     * beyond the limits are left for cam_config_init to refuse). */
    unsigned p;
    unsigned k;
    unsigned base = 0;
    memset(c, 0, sizeof *c);
    c->fov = CAM_FOV_CIRCLE;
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
    c->theta[0] = 40034;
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

enum { PK_FX = 0, PK_U32 = 1 };

typedef struct {
    const char *name;
    uint8_t kind;
    uint16_t off;
    int32_t lo;
    int32_t hi;
} qd_param_t;

#define FXP(n, f, lo, hi) {n, PK_FX, (uint16_t)offsetof(qd_settings_t, f), (lo), (hi)}
#define U32P(n, f, lo, hi) {n, PK_U32, (uint16_t)offsetof(qd_settings_t, f), (lo), (hi)}
#define FX100 (100 * 65536)

static const qd_param_t params[] = {
    FXP("PID_KP_XY", pid.kp_xy, 0, FX100),
    FXP("PID_KI_XY", pid.ki_xy, 0, FX100),
    FXP("PID_KD_XY", pid.kd_xy, 0, FX100),
    FXP("PID_KP_Z", pid.kp_z, 0, FX100),
    FXP("PID_KI_Z", pid.ki_z, 0, FX100),
    FXP("PID_KD_Z", pid.kd_z, 0, FX100),
    FXP("PID_IMAX_XY", pid.i_max_xy, 0, FX100),
    FXP("PID_IMAX_Z", pid.i_max_z, 0, FX100),
    FXP("PID_IZONE_XY", pid.i_zone_xy, 0, FX100),
    FXP("PID_IZONE_Z", pid.i_zone_z, 0, FX100),
    FXP("PID_IVEL_ZONE", pid.i_vel_zone, 0, FX100),
    FXP("PID_AXY_MAX", pid.a_xy_max, 1, FX100),
    FXP("PID_AUP_MAX", pid.a_up_max, 1, FX100),
    FXP("PID_ADOWN_MAX", pid.a_down_max, 1, FX100),
    FXP("PID_TILT_MAX", pid.tilt_max, 1, 91750),
    FXP("PID_THR_MIN", pid.thrust_min, 0, 65535),
    FXP("PID_THR_MAX", pid.thrust_max, 65537, 4 * 65536),
    FXP("PID_K_YAW", pid.k_yaw, 0, FX100),
    FXP("PID_YAWR_MAX", pid.yaw_rate_max, 1, 32 * 65536),
    FXP("PID_VEL_ALPHA", pid.vel_alpha, 1, 65536),
    FXP("CAM_GAIN", cam_gain, 0, FX100),
    FXP("CAM_MAX_STEP", cam_max_step, 1, 10 * 65536),
    FXP("CAM_MAX_YAW", cam_max_yaw_step, 1, 205887),
    FXP("CAM_Z_MIN", cam_z_min, 1, 100 * 65536),
    FXP("CAM_Z_MAX", cam_z_max, 1, 100 * 65536),
    FXP("CAM_ADAPT_UP", cam_adapt_up, 65536, 10 * 65536),
    FXP("CAM_ADAPT_DN", cam_adapt_down, 1, 65536),
    FXP("CAM_GAIN_MIN", cam_gain_min, 1, FX100),
    FXP("CAM_GAIN_MAX", cam_gain_max, 1, FX100),
    FXP("FC_HOVER", fc_hover, 6554, 65536),
    U32P("NODE_PERIOD_MS", period_ms, 100, 60000),
    U32P("NODE_POSE_TO_MS", pose_timeout_ms, 10, 600000),
    U32P("NODE_NB_TO_MS", nb_timeout_ms, 10, 600000),
    U32P("NODE_FC_TO_MS", fc_timeout_ms, 10, 600000),
};

#define N_SCALARS ((unsigned)(sizeof params / sizeof params[0]))
/* then ENV_NP, ENV_NV<p> (p < CAM_MAX_POLYS), ENV_X<k>, ENV_Y<k> (k < QD_ENV_VERTS) */
#define IDX_ENV_NP N_SCALARS
#define IDX_ENV_NV (IDX_ENV_NP + 1U)
#define IDX_ENV_X (IDX_ENV_NV + CAM_MAX_POLYS)
#define IDX_ENV_Y (IDX_ENV_X + QD_ENV_VERTS)
#define N_PARAMS (IDX_ENV_Y + QD_ENV_VERTS)

enum { PC_SETTING = 0, PC_ENV_COUNT = 1, PC_ENV_VERTEX = 2 };

typedef struct {
    char name[17];
    uint8_t kind;
    uint8_t cls;
    int32_t lo;
    int32_t hi;
} qd_param_info_t;

static void indexed_name(char name[17], const char *prefix, unsigned k)
{
    size_t len;
    /* at most 12 characters of the prefix: room for two digits and the terminator */
    memset(name, 0, 17U);
    (void)strncpy(name, prefix, 12U);
    len = strlen(name);
    if (k >= 10U) {
        name[len++] = (char)('0' + (char)(k / 10U));
    }
    name[len] = (char)('0' + (char)(k % 10U));
}

/* Name, kind, class and range of parameter idx < N_PARAMS. */
static void param_info(unsigned idx, qd_param_info_t *pi)
{
    memset(pi, 0, sizeof *pi);
    if (idx < N_SCALARS) {
        memcpy(pi->name, params[idx].name, strlen(params[idx].name));
        pi->kind = params[idx].kind;
        pi->cls = PC_SETTING;
        pi->lo = params[idx].lo;
        pi->hi = params[idx].hi;
    } else if (idx < IDX_ENV_X) {
        pi->kind = PK_U32;
        pi->cls = PC_ENV_COUNT;
        if (idx == IDX_ENV_NP) {
            memcpy(pi->name, "ENV_NP", 6);
            pi->lo = 1;
            pi->hi = (int32_t)CAM_MAX_POLYS;
        } else {
            indexed_name(pi->name, "ENV_NV", idx - IDX_ENV_NV);
            pi->lo = 3;
            pi->hi = (int32_t)CAM_MAX_POLY_VERTS;
        }
    } else {
        indexed_name(pi->name, idx < IDX_ENV_Y ? "ENV_X" : "ENV_Y",
                     idx < IDX_ENV_Y ? idx - IDX_ENV_X : idx - IDX_ENV_Y);
        pi->kind = PK_FX;
        pi->cls = PC_ENV_VERTEX;
        pi->lo = -POS_LIMIT_FX;
        pi->hi = POS_LIMIT_FX;
    }
}

/* Where parameter idx lives: a setting in s, an environment field in e. */
static int32_t *param_ptr(qd_settings_t *s, qd_env_t *e, unsigned idx)
{
    if (idx < N_SCALARS) {
        return (int32_t *)(void *)((uint8_t *)s + params[idx].off);
    }
    if (idx == IDX_ENV_NP) {
        return (int32_t *)(void *)&e->n_polys;
    }
    if (idx < IDX_ENV_X) {
        return (int32_t *)(void *)&e->n_verts[idx - IDX_ENV_NV];
    }
    return idx < IDX_ENV_Y ? &e->x[idx - IDX_ENV_X] : &e->y[idx - IDX_ENV_Y];
}

/* ------------------------------------------------------------ helpers */

static uint32_t time_ms(const qd_node_t *n)
{
    return (uint32_t)(n->now / US_PER_MS);
}

static int fresh(const qd_node_t *n, uint64_t t, uint32_t timeout_ms)
{
    return n->now >= t && n->now - t <= (uint64_t)timeout_ms * US_PER_MS;
}

/* round(v / d), halves away from zero (d > 0). */
static int64_t div_round(int64_t v, int64_t d)
{
    return v >= 0 ? (v + d / 2) / d : -((-v + d / 2) / d);
}

static int64_t clamp64(int64_t v, int64_t lo, int64_t hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

static void can_send(qd_node_t *n, uint32_t id, const uint8_t *data, int len)
{
    can_frame_t f;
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

static void statustext(qd_node_t *n, uint8_t severity, const char *text)
{
    mavlink_statustext_t s;
    size_t len = strlen(text);
    memset(&s, 0, sizeof s);
    s.severity = severity;
    memcpy(s.text, text, len < sizeof s.text ? len : sizeof s.text);
    NL_SEND(&n->link, STATUSTEXT, &s);
}

static void send_param(qd_node_t *n, unsigned idx)
{
    mavlink_param_value_t p;
    qd_param_info_t pi;
    int32_t v = *param_ptr(&n->set, &n->env_stage, idx);
    param_info(idx, &pi);
    memset(&p, 0, sizeof p);
    memcpy(p.param_id, pi.name, 16);
    MAV_PUT_F32(&p.param_value, f32_from_fixed(v, pi.kind == PK_FX ? 16U : 0U));
    p.param_type = MAV_PARAM_TYPE_REAL32;
    p.param_count = (uint16_t)N_PARAMS;
    p.param_index = (uint16_t)idx;
    NL_SEND(&n->link, PARAM_VALUE, &p);
}

static void persist_signing(qd_node_t *n)
{
    uint64_t ts = nl_signing_timestamp(&n->link);
    if (ns_save(n->io.store_write, n->io.ctx, NS_OFF_SIGNING, NS_MAGIC_SIGNING, &ts,
                (uint32_t)sizeof ts) != 0) {
        n->can.storage_errors++;
    }
}

/* Puts s in force: PID and camera configurations, fresh states.  0, or -1
 * (nothing changed) when either core rejects it. */
static int apply_settings(qd_node_t *n, const qd_settings_t *s)
{
    pid_config_t pc = s->pid;
    qd_settings_t keep = n->set;
    pc.dt = FX_RATIO(1, 33);
    pc.g = FX_RATIO(980665, 100000);
    if (s->cam_z_min >= s->cam_z_max || pid_config_init(&pc) != PID_OK ||
        qd_camera_config(&n->cfg, s) != CAM_OK) {
        (void)qd_camera_config(&n->cfg, &keep); /* the settings in force were valid */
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

void qd_init(qd_node_t *n, const qd_io_t *io, uint8_t sysid, int lockstep, int armed,
             int insecure, const uint8_t *key, uint64_t mono_us)
{
    uint64_t ts = 0;
    qd_settings_t s;
    memset(n, 0, sizeof *n);
    n->io = *io;
    n->sysid = sysid;
    n->lockstep = (uint8_t)(lockstep != 0);
    n->armed = (uint8_t)(armed != 0);
    n->boot_mono = mono_us;
    n->time_valid = (uint8_t)(lockstep == 0);
    n->fc_status = QD_FC_STATUS_NONE;
    nl_init(&n->link, sysid, (uint8_t)QD_COMPID, io->radio_write, io->ctx);
    nl_set_key(&n->link, key, key != NULL, insecure);
    if (ns_load(io->store_read, io->ctx, NS_OFF_SIGNING, NS_MAGIC_SIGNING, &ts,
                (uint32_t)sizeof ts) == 0) {
        nl_restore_timestamp(&n->link, ts);
    }
    qd_default_settings(&s);
    n->set = s;
    (void)apply_settings(n, &s);
    if (ns_load(io->store_read, io->ctx, NS_OFF_SETTINGS, QD_MAGIC_SETTINGS, &s,
                (uint32_t)sizeof s) == 0) {
        (void)apply_settings(n, &s); /* a stored record the cores reject is ignored */
    }
    statustext(n, MAV_SEVERITY_INFO,
               key != NULL ? "covctl quad up, commands must be signed"
                           : (insecure ? "covctl quad up, INSECURE: no key"
                                       : "covctl quad up, no key: commands refused"));
}

/* ------------------------------------------------------------ tasks */

static uint8_t node_flags(const qd_node_t *n)
{
    uint8_t f = (uint8_t)((n->armed ? COVCTL_NODE_ARMED : 0U) |
                          (n->lockstep ? COVCTL_NODE_LOCKSTEP : 0U) |
                          (n->link.have_key ? COVCTL_NODE_KEY_LOADED : 0U));
    if (!n->have_pose || !fresh(n, n->pose_time, n->set.pose_timeout_ms)) {
        f |= COVCTL_NODE_POSE_STALE;
    }
    if (n->fc_status != 0U || !fresh(n, n->fc_time, n->set.fc_timeout_ms)) {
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
        if (e->id != 0U && fresh(n, e->time, n->set.nb_timeout_ms)) {
            n->nbin[c] = e->pose;
            n->nbin_id[c] = e->id;
            c++;
        }
    }
    return c;
}

static uint32_t bad_radio(const qd_node_t *n)
{
    const nl_counters_t *c = &n->link.cnt;
    return c->bad_crc + c->bad_field + c->unsigned_cmd + c->bad_sig + c->replay;
}

static void coverage_step(qd_node_t *n)
{
    static mavlink_covctl_cam_step_t s; /* 240 bytes: off the stack */
    cam_pose_t own = n->pose;
    unsigned nn;
    unsigned k;
    int rc;
    n->node_flags = node_flags(n);
    if (!n->armed || n->landing || (n->node_flags & COVCTL_NODE_POSE_STALE) != 0U) {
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
    s.time_usec = n->now;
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
    s.bad_radio = bad_radio(n);
    s.bad_can = n->can.can_bad_frame + n->can.can_bad_field;
    for (k = 0; k < nn; k++) {
        s.nb_x[k] = n->nbin[k].c.x;
        s.nb_y[k] = n->nbin[k].c.y;
        s.nb_z[k] = n->nbin[k].z;
        s.nb_psi[k] = n->nbin[k].psi;
        s.nb_id[k] = n->nbin_id[k];
    }
    s.n_nb = (uint8_t)nn;
    s.rc = (uint8_t)rc;
    s.node_flags = n->node_flags;
    s.fc_status = n->fc_status;
    NL_SEND(&n->link, COVCTL_CAM_STEP, &s);
}

/* One PID period of a landing: touchdown disarms; otherwise the target's z
 * descends by QD_LAND_RATE / 33 Hz towards 0 (x, y and yaw held). */
static void land_task(qd_node_t *n)
{
    fx_t dz = (fx_t)(QD_LAND_RATE_FX / (int32_t)PID_HZ);
    if (n->have_pose && n->pose.z <= QD_TOUCHDOWN_Z_FX && n->waypoint.z <= QD_TOUCHDOWN_Z_FX) {
        n->armed = 0U;
        n->landing = 0U;
        statustext(n, MAV_SEVERITY_INFO, "landed, disarmed");
        return;
    }
    n->waypoint.z = n->waypoint.z > dz ? n->waypoint.z - dz : 0;
}

static void pid_task(qd_node_t *n)
{
    struct quadrotor_fc_fc_att_cmd_t m;
    uint8_t buf[8] = {0};
    int go;
    if (n->landing) {
        land_task(n);
    }
    go = n->armed && n->have_wp && n->have_pose &&
         fresh(n, n->pose_time, n->set.pose_timeout_ms);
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
    can_send(n, QUADROTOR_FC_FC_ATT_CMD_FRAME_ID, buf,
             quadrotor_fc_fc_att_cmd_pack(buf, &m, sizeof buf));
}

static void heartbeat(qd_node_t *n)
{
    mavlink_heartbeat_t h;
    static mavlink_covctl_link_stats_t s;
    const nl_counters_t *c = &n->link.cnt;
    n->node_flags = node_flags(n);
    memset(&h, 0, sizeof h);
    h.type = MAV_TYPE_QUADROTOR;
    h.autopilot = MAV_AUTOPILOT_GENERIC;
    h.base_mode = (uint8_t)(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED |
                            (n->armed ? MAV_MODE_FLAG_SAFETY_ARMED : 0));
    h.custom_mode = n->node_flags;
    h.system_status = n->armed ? MAV_STATE_ACTIVE : MAV_STATE_STANDBY;
    h.mavlink_version = 3U;
    NL_SEND(&n->link, HEARTBEAT, &h);
    memset(&s, 0, sizeof s);
    s.time_usec = n->now;
    s.radio_rx = c->rx;
    s.radio_bad_crc = c->bad_crc;
    s.radio_bad_field = c->bad_field;
    s.radio_unsigned = c->unsigned_cmd;
    s.radio_bad_sig = c->bad_sig;
    s.radio_replay = c->replay;
    s.radio_ignored = c->ignored;
    s.can_rx = n->can.can_rx;
    s.can_bad_frame = n->can.can_bad_frame;
    s.can_bad_field = n->can.can_bad_field;
    s.can_unknown = n->can.can_unknown;
    s.tx_dropped = c->tx_dropped + n->can.can_tx_dropped;
    s.storage_errors = n->can.storage_errors;
    NL_SEND(&n->link, COVCTL_LINK_STATS, &s);
}

static uint64_t next_multiple(uint64_t now, uint64_t period)
{
    return (now / period + 1U) * period;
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

void qd_run(qd_node_t *n, uint64_t mono_us)
{
    if (!n->lockstep) {
        n->now = mono_us >= n->boot_mono ? mono_us - n->boot_mono : 0U;
    }
    if (n->time_valid) {
        if (n->now >= n->next_step) {
            coverage_step(n);
            n->next_step = next_multiple(n->now, (uint64_t)n->set.period_ms * US_PER_MS);
        }
        if (n->now >= n->next_pid) {
            pid_task(n);
            n->next_pid = next_pid_time(n->now);
        }
        if (n->now >= n->next_hb) {
            heartbeat(n);
            n->next_hb = next_multiple(n->now, HB_PERIOD_US);
        }
    }
    if (n->tick_pending) {
        mavlink_system_time_t t;
        memset(&t, 0, sizeof t);
        t.time_boot_ms = time_ms(n);
        NL_SEND(&n->link, SYSTEM_TIME, &t);
        n->tick_pending = 0U;
    }
}

uint32_t qd_idle_us(const qd_node_t *n, uint64_t mono_us)
{
    uint64_t now = mono_us >= n->boot_mono ? mono_us - n->boot_mono : 0U;
    uint64_t next = n->next_step < n->next_pid ? n->next_step : n->next_pid;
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

static int for_us(const qd_node_t *n, uint8_t sys, uint8_t comp)
{
    return sys == n->sysid && (comp == 0U || comp == QD_COMPID);
}

static int find_param(const char *id)
{
    unsigned idx;
    qd_param_info_t pi;
    for (idx = 0; idx < N_PARAMS; idx++) {
        param_info(idx, &pi);
        if (strncmp(pi.name, id, 16) == 0) {
            return (int)idx;
        }
    }
    return -1;
}

static void handle_param_set(qd_node_t *n, const mavlink_message_t *msg)
{
    mavlink_param_set_t p;
    static qd_settings_t s; /* 300 bytes: off the stack */
    qd_param_info_t pi;
    int idx;
    uint32_t bits;
    int64_t val;
    int32_t iv;
    int32_t *slot;
    int rc;
    static qd_env_t stage;
    mavlink_msg_param_set_decode(msg, &p);
    if (!for_us(n, p.target_system, p.target_component)) {
        n->link.cnt.ignored++;
        return;
    }
    if (!nl_authorise(&n->link, msg)) {
        return;
    }
    persist_signing(n);
    idx = find_param(p.param_id);
    if (idx < 0) {
        n->link.cnt.ignored++;
        return;
    }
    param_info((unsigned)idx, &pi);
    MAV_GET_F32(&p.param_value, &bits);
    if (pi.kind == PK_FX) {
        if (f32_to_fixed(bits, 16U, pi.lo, pi.hi, &val) != 0) {
            n->link.cnt.bad_field++;
            send_param(n, (unsigned)idx);
            return;
        }
        iv = (int32_t)val;
    } else if (f32_to_int(bits, pi.lo, pi.hi, &iv) != 0) {
        n->link.cnt.bad_field++;
        send_param(n, (unsigned)idx);
        return;
    }
    if (pi.cls == PC_ENV_VERTEX) {
        *param_ptr(&n->set, &n->env_stage, (unsigned)idx) = iv; /* staged */
        send_param(n, (unsigned)idx);
        return;
    }
    s = n->set;
    if (pi.cls == PC_ENV_COUNT) {
        s.env = n->env_stage;
        slot = param_ptr(&s, &s.env, (unsigned)idx);
    } else {
        slot = param_ptr(&s, &s.env, (unsigned)idx);
        stage = n->env_stage; /* staged vertex edits survive a setting's change */
    }
    *slot = iv;
    rc = apply_settings(n, &s);
    if (pi.cls == PC_SETTING) {
        n->env_stage = stage;
    }
    if (rc != 0) {
        n->link.cnt.bad_field++;
        if (pi.cls == PC_ENV_COUNT) {
            /* the staged vertices stay staged; the counts in force stand */
            n->env_stage.n_polys = n->set.env.n_polys;
            memcpy(n->env_stage.n_verts, n->set.env.n_verts, sizeof n->env_stage.n_verts);
            statustext(n, MAV_SEVERITY_WARNING, "env rejected: polygons not simple or too large");
        } else {
            statustext(n, MAV_SEVERITY_WARNING, "param rejected: invalid configuration");
        }
    }
    send_param(n, (unsigned)idx); /* the value in force */
}

static void handle_param_read(qd_node_t *n, const mavlink_message_t *msg)
{
    mavlink_param_request_read_t p;
    int idx;
    mavlink_msg_param_request_read_decode(msg, &p);
    if (!for_us(n, p.target_system, p.target_component)) {
        n->link.cnt.ignored++;
        return;
    }
    if (p.param_index >= 0) {
        if ((unsigned)p.param_index < N_PARAMS) {
            send_param(n, (unsigned)p.param_index);
        } else {
            n->link.cnt.bad_field++;
        }
        return;
    }
    idx = find_param(p.param_id);
    if (idx >= 0) {
        send_param(n, (unsigned)idx);
    } else {
        n->link.cnt.ignored++;
    }
}

static void command_ack(qd_node_t *n, const mavlink_message_t *msg, uint16_t cmd, uint8_t result)
{
    mavlink_command_ack_t a;
    memset(&a, 0, sizeof a);
    a.command = cmd;
    a.result = result;
    a.target_system = msg->sysid;
    a.target_component = msg->compid;
    NL_SEND(&n->link, COMMAND_ACK, &a);
}

static void handle_command(qd_node_t *n, const mavlink_message_t *msg)
{
    mavlink_command_long_t c;
    uint32_t bits;
    int32_t p1;
    uint8_t result = MAV_RESULT_UNSUPPORTED;
    mavlink_msg_command_long_decode(msg, &c);
    if (!for_us(n, c.target_system, c.target_component)) {
        n->link.cnt.ignored++;
        return;
    }
    if (!nl_authorise(&n->link, msg)) {
        return;
    }
    persist_signing(n);
    MAV_GET_F32(&c.param1, &bits);
    if (f32_to_int(bits, -1000000, 1000000, &p1) != 0) {
        n->link.cnt.bad_field++;
        command_ack(n, msg, c.command, MAV_RESULT_DENIED);
        return;
    }
    switch (c.command) {
    case MAV_CMD_COMPONENT_ARM_DISARM:
        if (p1 == 0 || p1 == 1) {
            n->armed = (uint8_t)p1;
            n->landing = 0U;
            result = MAV_RESULT_ACCEPTED;
        } else {
            result = MAV_RESULT_DENIED;
        }
        break;
    case MAV_CMD_NAV_LAND:
        if (!n->armed) {
            result = MAV_RESULT_DENIED;
            statustext(n, MAV_SEVERITY_WARNING, "land refused: not armed");
        } else if (!n->have_pose || !fresh(n, n->pose_time, n->set.pose_timeout_ms)) {
            result = MAV_RESULT_TEMPORARILY_REJECTED;
            statustext(n, MAV_SEVERITY_WARNING, "land refused: no fresh Vicon pose");
        } else {
            if (!n->landing) {
                n->landing = 1U;
                n->waypoint.c = n->pose.c;
                n->waypoint.z = n->pose.z;
                n->waypoint.psi = n->pose.psi;
                n->have_wp = 1U;
            }
            result = MAV_RESULT_ACCEPTED;
        }
        break;
    case MAV_CMD_PREFLIGHT_STORAGE:
        result = MAV_RESULT_ACCEPTED;
        if (p1 == 1) {
            if (ns_save(n->io.store_write, n->io.ctx, NS_OFF_SETTINGS, QD_MAGIC_SETTINGS,
                        &n->set, (uint32_t)sizeof n->set) != 0) {
                n->can.storage_errors++;
                result = MAV_RESULT_FAILED;
            }
        } else if (p1 == 0) {
            qd_settings_t s;
            if (ns_load(n->io.store_read, n->io.ctx, NS_OFF_SETTINGS, QD_MAGIC_SETTINGS, &s,
                        (uint32_t)sizeof s) != 0 || apply_settings(n, &s) != 0) {
                result = MAV_RESULT_FAILED;
            }
        } else if (p1 == 2) {
            qd_settings_t s;
            qd_default_settings(&s);
            (void)apply_settings(n, &s);
        } else {
            result = MAV_RESULT_DENIED;
        }
        break;
    default:
        break;
    }
    command_ack(n, msg, c.command, result);
}

static void handle_pose(qd_node_t *n, const mavlink_message_t *msg)
{
    mavlink_att_pos_mocap_t p;
    uint32_t q[4];
    uint32_t bx;
    uint32_t by;
    uint32_t bz;
    int64_t z;
    cov_vec_t en;
    fx_angle_t h;
    unsigned k;
    mavlink_msg_att_pos_mocap_decode(msg, &p);
    for (k = 0; k < 4U; k++) {
        MAV_GET_F32(&p.q[k], &q[k]);
    }
    MAV_GET_F32(&p.x, &bx);
    MAV_GET_F32(&p.y, &by);
    MAV_GET_F32(&p.z, &bz);
    if (ned_xy_to_en(bx, by, &en) != 0 || ned_heading_from_quat(q, &h) != 0 ||
        f32_to_fixed(bz, 16U, -(int64_t)POS_LIMIT_FX, (int64_t)POS_LIMIT_FX, &z) != 0) {
        n->link.cnt.bad_field++;
        return;
    }
    n->pose.c = en;
    n->pose.z = (fx_t)-z; /* NED down -> up */
    n->pose.psi = fx_angle_to_rad(h);
    n->pose_time = n->now;
    n->have_pose = 1U;
}

static void handle_nb_pose(qd_node_t *n, const mavlink_message_t *msg)
{
    mavlink_covctl_nb_pose_t p;
    unsigned k;
    unsigned slot = QD_MAX_NB;
    mavlink_msg_covctl_nb_pose_decode(msg, &p);
    if (p.id == 0U || p.id > 250U || p.id == n->sysid || p.x < -POS_LIMIT_FX ||
        p.x > POS_LIMIT_FX || p.y < -POS_LIMIT_FX || p.y > POS_LIMIT_FX ||
        p.z < -POS_LIMIT_FX || p.z > POS_LIMIT_FX || p.psi < -PSI_LIMIT_FX ||
        p.psi > PSI_LIMIT_FX) {
        n->link.cnt.bad_field++;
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
    n->nb[slot].time = n->now;
}

static int handle_system_time(qd_node_t *n, const mavlink_message_t *msg)
{
    mavlink_system_time_t t;
    uint64_t us;
    if (!n->lockstep) {
        n->link.cnt.ignored++;
        return 0;
    }
    mavlink_msg_system_time_decode(msg, &t);
    us = (uint64_t)t.time_boot_ms * US_PER_MS;
    if (n->time_valid && us < n->now) {
        n->link.cnt.bad_field++; /* time never runs backwards */
        return 0;
    }
    n->now = us;
    n->time_valid = 1U;
    n->tick_pending = 1U;
    return 1;
}

static void handle_timesync(qd_node_t *n, const mavlink_message_t *msg)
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
    qd_node_t *n = (qd_node_t *)ctx;
    if (!nl_len_ok(msg)) {
        n->link.cnt.bad_field++;
        return 0;
    }
    switch (msg->msgid) {
    case MAVLINK_MSG_ID_ATT_POS_MOCAP: handle_pose(n, msg); break;
    case MAVLINK_MSG_ID_COVCTL_NB_POSE: handle_nb_pose(n, msg); break;
    case MAVLINK_MSG_ID_SYSTEM_TIME: return handle_system_time(n, msg);
    case MAVLINK_MSG_ID_TIMESYNC: handle_timesync(n, msg); break;
    case MAVLINK_MSG_ID_PARAM_REQUEST_LIST: {
        mavlink_param_request_list_t r;
        unsigned i;
        mavlink_msg_param_request_list_decode(msg, &r);
        if (!for_us(n, r.target_system, r.target_component)) {
            n->link.cnt.ignored++;
            break;
        }
        for (i = 0; i < N_PARAMS; i++) {
            send_param(n, i);
        }
        break;
    }
    case MAVLINK_MSG_ID_PARAM_REQUEST_READ: handle_param_read(n, msg); break;
    case MAVLINK_MSG_ID_PARAM_SET: handle_param_set(n, msg); break;
    case MAVLINK_MSG_ID_COMMAND_LONG: handle_command(n, msg); break;
    default: n->link.cnt.ignored++; break;
    }
    return 0;
}

size_t qd_radio_bytes(qd_node_t *n, const uint8_t *buf, size_t len, uint64_t mono_us)
{
    return nl_feed(&n->link, buf, len, mono_us, on_message, n);
}

void qd_radio_idle(qd_node_t *n, uint64_t mono_us)
{
    (void)nl_expire(&n->link, mono_us, on_message, n);
}

/* ------------------------------------------------------------ CAN input */

void qd_can_transport_errors(qd_node_t *n, uint32_t errors)
{
    n->can.can_bad_frame = errors;
}

static void can_state_att(qd_node_t *n, const can_frame_t *f)
{
    struct quadrotor_fc_fc_state_att_t a;
    if (f->dlc != QUADROTOR_FC_FC_STATE_ATT_LENGTH ||
        quadrotor_fc_fc_state_att_unpack(&a, f->data, f->dlc) != 0 ||
        !quadrotor_fc_fc_state_att_roll_is_in_range(a.roll) ||
        !quadrotor_fc_fc_state_att_pitch_is_in_range(a.pitch) ||
        !quadrotor_fc_fc_state_att_yaw_is_in_range(a.yaw)) {
        n->can.can_bad_field++;
        return;
    }
    n->fc_att[0] = a.roll;
    n->fc_att[1] = a.pitch;
    n->fc_att[2] = a.yaw;
    n->fc_status = a.status;
    n->fc_time = n->now;
    n->can.can_rx++;
}

static void can_state_rate(qd_node_t *n, const can_frame_t *f)
{
    struct quadrotor_fc_fc_state_rate_t r;
    if (f->dlc != QUADROTOR_FC_FC_STATE_RATE_LENGTH ||
        quadrotor_fc_fc_state_rate_unpack(&r, f->data, f->dlc) != 0) {
        n->can.can_bad_field++;
        return;
    }
    n->fc_battery = r.battery;
    n->can.can_rx++;
}

void qd_can_frame(qd_node_t *n, const can_frame_t *f)
{
    if (f->ext != 0U || f->dlc > 8U) {
        n->can.can_unknown++;
        return;
    }
    switch (f->id) {
    case QUADROTOR_FC_FC_STATE_ATT_FRAME_ID: can_state_att(n, f); break;
    case QUADROTOR_FC_FC_STATE_RATE_FRAME_ID: can_state_rate(n, f); break;
    default: n->can.can_unknown++; break;
    }
}
