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

#define US_PER_MS 1000ULL
#define HB_PERIOD_US 1000000ULL
#define POS_LIMIT_FX ((int32_t)(16384 * 65536))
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
    s->gamma = 3277;   /* 0.05 */
    s->zeta = 6554;    /* 0.1 */
    s->a_min = FX_ONE; /* 1 */
    s->pitch = 1310;   /* 0.02 m (even LSB) */
    s->weighting = COV_WEIGHT_BINARY;
    s->forget_shift = 12U;
    s->integration = COV_INTEGRATE_STRIPS;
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

enum { PK_FX = 0, PK_U32 = 1 };

typedef struct {
    const char *name;
    uint8_t kind;
    uint16_t off;
    int32_t lo;
    int32_t hi;
} sb_param_t;

#define FXP(n, f, lo, hi) {n, PK_FX, (uint16_t)offsetof(sb_settings_t, f), (lo), (hi)}
#define U32P(n, f, lo, hi) {n, PK_U32, (uint16_t)offsetof(sb_settings_t, f), (lo), (hi)}

static const sb_param_t scalars[] = {
    FXP("COV_GAMMA", gamma, 0, INT32_MAX),
    FXP("COV_ZETA", zeta, 0, INT32_MAX),
    FXP("COV_AMIN", a_min, 1, INT32_MAX),
    FXP("COV_PITCH", pitch, 2, 100 * 65536),
    U32P("COV_WEIGHTING", weighting, 0, 1),
    U32P("COV_FORGET", forget_shift, 1, 20),
    U32P("COV_INTEGRATION", integration, 0, 1),
    U32P("ENV_N", n_env, 3, COV_MAX_ENV_VERTS),
    U32P("BAS_M", m, 1, COV_MAX_BASIS),
    FXP("CTL_KV", uni.k_v, 0, 100 * 65536),
    FXP("CTL_KW", uni.k_w, 0, 100 * 65536),
    FXP("CTL_VMAX", uni.v_max, 0, 65536),
    FXP("CTL_WMAX", uni.w_max, 0, 20 * 65536),
    FXP("CTL_DEADZONE", uni.dead_zone, 0, 10 * 65536),
    FXP("CTL_BASE", uni.base, 655, 2 * 65536),
    U32P("NODE_PERIOD_MS", period_ms, 10, 60000),
    U32P("NODE_MOTOR_MS", motor_ms, 10, 60000),
    U32P("NODE_POSE_TO_MS", pose_timeout_ms, 10, 600000),
    U32P("NODE_PHI_TO_MS", phi_timeout_ms, 10, 600000),
    U32P("NODE_NB_TO_MS", nb_timeout_ms, 10, 600000),
    U32P("NODE_TELEM", telem, 0, 255),
};

#define N_SCALARS ((unsigned)(sizeof scalars / sizeof scalars[0]))
#define N_ARRAYS 5U

static const struct {
    const char *prefix;
    uint8_t count;
} arrays[N_ARRAYS] = {
    {"ENV_X", COV_MAX_ENV_VERTS}, {"ENV_Y", COV_MAX_ENV_VERTS},
    {"BAS_X", COV_MAX_BASIS},     {"BAS_Y", COV_MAX_BASIS},
    {"BAS_S", COV_MAX_BASIS},
};

#define N_PARAMS (N_SCALARS + 2U * COV_MAX_ENV_VERTS + 3U * COV_MAX_BASIS)

/* Name and location of parameter idx; returns 0, 1 for a uint16_t field,
 * or -1. */
static int param_at(sb_settings_t *s, unsigned idx, char name[17], int32_t **val,
                    uint8_t *kind, int32_t *lo, int32_t *hi)
{
    unsigned a;
    unsigned k;
    size_t len;
    memset(name, 0, 17);
    if (idx < N_SCALARS) {
        const sb_param_t *p = &scalars[idx];
        len = strlen(p->name);
        memcpy(name, p->name, len);
        *val = (int32_t *)(void *)((uint8_t *)s + p->off);
        *kind = p->kind;
        *lo = p->lo;
        *hi = p->hi;
        if (p->off == offsetof(sb_settings_t, n_env) || p->off == offsetof(sb_settings_t, m)) {
            return 1;
        }
        return 0;
    }
    if (idx >= N_PARAMS) {
        return -1;
    }
    k = idx - N_SCALARS;
    for (a = 0; a + 1U < N_ARRAYS && k >= arrays[a].count; a++) { /* idx < N_PARAMS */
        k -= arrays[a].count;
    }
    len = strlen(arrays[a].prefix);
    memcpy(name, arrays[a].prefix, len);
    if (k >= 10U) {
        name[len++] = '1';
    }
    name[len] = (char)('0' + (char)(k % 10U));
    *kind = PK_FX;
    *lo = -POS_LIMIT_FX;
    *hi = POS_LIMIT_FX;
    switch (a) {
    case 0: *val = &s->env[k].x; break;
    case 1: *val = &s->env[k].y; break;
    case 2: *val = &s->mu[k].x; break;
    case 3: *val = &s->mu[k].y; break;
    default:
        *val = &s->sigma[k];
        *lo = BASIS_SIGMA_MIN;
        *hi = BASIS_SIGMA_MAX;
        break;
    }
    return 0;
}

static int32_t param_get(sb_settings_t *s, unsigned idx, char name[17], uint8_t *kind)
{
    int32_t *v = NULL;
    int32_t lo;
    int32_t hi;
    int r = param_at(s, idx, name, &v, kind, &lo, &hi);
    if (r == 1) {
        return (int32_t)(*(uint16_t *)(void *)v);
    }
    return r == 0 ? *v : 0;
}

/* ------------------------------------------------------------ output helpers */

static void can_send(sb_node_t *n, uint32_t id, const uint8_t *data, int len)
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

static void statustext(sb_node_t *n, uint8_t severity, const char *text)
{
    mavlink_statustext_t s;
    size_t len = strlen(text);
    memset(&s, 0, sizeof s);
    s.severity = severity;
    memcpy(s.text, text, len < sizeof s.text ? len : sizeof s.text);
    NL_SEND(&n->link, STATUSTEXT, &s);
}

static void send_param(sb_node_t *n, unsigned idx)
{
    mavlink_param_value_t p;
    char name[17];
    uint8_t kind = PK_FX;
    int32_t v = param_get(&n->set, idx, name, &kind);
    memset(&p, 0, sizeof p);
    memcpy(p.param_id, name, 16);
    MAV_PUT_F32(&p.param_value, f32_from_fixed(v, kind == PK_FX ? 16U : 0U));
    p.param_type = MAV_PARAM_TYPE_REAL32;
    p.param_count = (uint16_t)N_PARAMS;
    p.param_index = (uint16_t)idx;
    NL_SEND(&n->link, PARAM_VALUE, &p);
}

static uint32_t time_ms(const sb_node_t *n)
{
    return (uint32_t)(n->now / US_PER_MS);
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
            sb_settings_t d;
            sb_default_settings(&d);
            config_from(&n->cfg, &d);
        } else {
            memcpy(&n->cfg, stash, caller);
            statustext(n, MAV_SEVERITY_WARNING, "covctl: settings invalid, previous kept");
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

static void persist_signing(sb_node_t *n)
{
    uint64_t ts = nl_signing_timestamp(&n->link);
    if (ns_save(n->io.store_write, n->io.ctx, NS_OFF_SIGNING, NS_MAGIC_SIGNING, &ts,
                (uint32_t)sizeof ts) != 0) {
        n->can.storage_errors++;
    }
}

void sb_init(sb_node_t *n, const sb_io_t *io, uint8_t sysid, int lockstep, int armed,
             int insecure, const uint8_t *key, uint64_t mono_us)
{
    uint64_t ts = 0;
    sb_settings_t stored;
    memset(n, 0, sizeof *n);
    n->io = *io;
    n->sysid = sysid;
    n->lockstep = (uint8_t)(lockstep != 0);
    n->armed = (uint8_t)(armed != 0);
    n->boot_mono = mono_us;
    n->time_valid = (uint8_t)(lockstep == 0);
    nl_init(&n->link, sysid, (uint8_t)SB_COMPID, io->radio_write, io->ctx);
    nl_set_key(&n->link, key, key != NULL, insecure);
    if (ns_load(io->store_read, io->ctx, NS_OFF_SIGNING, NS_MAGIC_SIGNING, &ts,
                (uint32_t)sizeof ts) == 0) {
        nl_restore_timestamp(&n->link, ts);
    }
    sb_default_settings(&n->set);
    if (ns_load(io->store_read, io->ctx, NS_OFF_SETTINGS, NS_MAGIC_SETTINGS, &stored,
                (uint32_t)sizeof stored) == 0) {
        n->set = stored;
    }
    if (apply_settings(n, 1) != COV_OK) {
        sb_default_settings(&n->set); /* a stored record the core rejects */
        (void)apply_settings(n, 1);
    }
    statustext(n, MAV_SEVERITY_INFO,
               key != NULL ? "covctl swarmbot up, commands must be signed"
                           : (insecure ? "covctl swarmbot up, INSECURE: no key"
                                       : "covctl swarmbot up, no key: commands refused"));
}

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
    e->ahat_time = n->now;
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
    return n->now >= t && n->now - t <= (uint64_t)timeout_ms * US_PER_MS;
}

/* Fills n->nbin from the table: the fresh neighbours, the nearest
 * COV_MAX_NEIGHBOURS of them when there are more, in order of id (the
 * telemetry reports exactly these).  Returns the count. */
static unsigned gather_neighbours(sb_node_t *n)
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

static void send_ahat(sb_node_t *n)
{
    mavlink_covctl_ahat_t a;
    unsigned k;
    uint8_t buf[8] = {0};
    memset(&a, 0, sizeof a);
    a.step = n->st.steps;
    a.epoch = (uint8_t)(n->st.steps & 0xFFU);
    a.m = (uint8_t)n->cfg.m;
    memcpy(a.a_hat, n->st.a_hat, sizeof n->st.a_hat);
    NL_SEND(&n->link, COVCTL_AHAT, &a);
    for (k = 0; k < n->cfg.m; k++) {
        struct swarmbot_ir_ir_ahat_tx_t t;
        memset(&t, 0, sizeof t);
        t.sender = n->sysid;
        t.epoch = a.epoch;
        t.index = (uint8_t)k;
        t.m_minus_1 = (uint8_t)(n->cfg.m - 1U);
        t.value = n->st.a_hat[k];
        can_send(n, SWARMBOT_IR_IR_AHAT_TX_FRAME_ID, buf,
                 swarmbot_ir_ir_ahat_tx_pack(buf, &t, sizeof buf));
    }
}

static uint32_t bad_radio(const sb_node_t *n)
{
    const nl_counters_t *c = &n->link.cnt;
    return c->bad_crc + c->bad_field + c->unsigned_cmd + c->bad_sig + c->replay;
}

static void send_step_telemetry(sb_node_t *n, unsigned nn, int rc, fx_t phi)
{
    mavlink_covctl_step_t s;
    unsigned first;
    unsigned i;
    memset(&s, 0, sizeof s);
    s.time_usec = n->now;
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
    s.bad_radio = bad_radio(n);
    s.bad_can = n->can.can_bad_frame + n->can.can_bad_field;
    s.rc = (uint8_t)rc;
    s.n_nb = (uint8_t)nn;
    s.n_voronoi = (uint8_t)n->out.n_voronoi;
    s.epoch = (uint8_t)(n->st.steps & 0xFFU);
    s.node_flags = n->node_flags;
    NL_SEND(&n->link, COVCTL_STEP, &s);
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
        NL_SEND(&n->link, COVCTL_STEP_NB, &b);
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
            NL_SEND(&n->link, COVCTL_NB_AHAT, &a);
        }
    }
}

static void send_position(sb_node_t *n)
{
    mavlink_local_position_ned_t p;
    mavlink_position_target_local_ned_t t;
    cov_vec_t v;
    uint32_t bx;
    uint32_t by;
    fx30_t s;
    fx30_t c;
    fx_t speed = (fx_t)fx_div64(((int64_t)n->odom_left + n->odom_right) * 65536, 2000, &n->sat);
    memset(&p, 0, sizeof p);
    p.time_boot_ms = time_ms(n);
    ned_xy_from_en(n->pos, &bx, &by);
    MAV_PUT_F32(&p.x, bx);
    MAV_PUT_F32(&p.y, by);
    fx_sincos(n->heading, &s, &c);
    v.x = fx_sat32(fx_mul64_shift(speed, c, 30U, &n->sat), &n->sat);
    v.y = fx_sat32(fx_mul64_shift(speed, s, 30U, &n->sat), &n->sat);
    ned_xy_from_en(v, &bx, &by);
    MAV_PUT_F32(&p.vx, bx);
    MAV_PUT_F32(&p.vy, by);
    NL_SEND(&n->link, LOCAL_POSITION_NED, &p);
    if (n->have_wp) {
        memset(&t, 0, sizeof t);
        t.time_boot_ms = time_ms(n);
        ned_xy_from_en(n->waypoint, &bx, &by);
        MAV_PUT_F32(&t.x, bx);
        MAV_PUT_F32(&t.y, by);
        t.type_mask = 0x0DF8U; /* position only */
        t.coordinate_frame = MAV_FRAME_LOCAL_NED;
        NL_SEND(&n->link, POSITION_TARGET_LOCAL_NED, &t);
    }
}

static void control_step(sb_node_t *n)
{
    unsigned nn;
    int rc;
    fx_t phi = n->phi;
    uint8_t flags = (uint8_t)((n->armed ? COVCTL_NODE_ARMED : 0U) |
                              (n->lockstep ? COVCTL_NODE_LOCKSTEP : 0U) |
                              (n->link.have_key ? COVCTL_NODE_KEY_LOADED : 0U) |
                              (n->override ? COVCTL_NODE_OVERRIDE : 0U));
    if (!n->have_pose || !fresh(n, n->pose_time, n->set.pose_timeout_ms)) {
        flags |= COVCTL_NODE_POSE_STALE;
    }
    if (!n->have_phi || !fresh(n, n->phi_time, n->set.phi_timeout_ms)) {
        flags |= COVCTL_NODE_PHI_STALE;
    }
    n->node_flags = flags;
    if (!n->armed || (flags & (COVCTL_NODE_POSE_STALE | COVCTL_NODE_PHI_STALE)) != 0U) {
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

static void motor_task(sb_node_t *n)
{
    struct swarmbot_motor_motor_cmd_t m;
    uint8_t buf[8] = {0};
    int go = n->armed && n->have_wp && n->have_pose &&
             fresh(n, n->pose_time, n->set.pose_timeout_ms);
    memset(&m, 0, sizeof m);
    memset(&n->uni, 0, sizeof n->uni);
    if (go) {
        uni_control(&n->set.uni, n->pos, n->heading, n->waypoint, &n->uni, &n->sat);
        m.left_speed = n->uni.left_mm_s;
        m.right_speed = n->uni.right_mm_s;
        m.enable = 1U;
        if (n->uni.in_dead_zone) {
            n->node_flags |= COVCTL_NODE_IN_DEAD_ZONE;
        } else {
            n->node_flags = (uint8_t)(n->node_flags & ~COVCTL_NODE_IN_DEAD_ZONE);
        }
    }
    m.seq = n->motor_seq++;
    can_send(n, SWARMBOT_MOTOR_MOTOR_CMD_FRAME_ID, buf,
             swarmbot_motor_motor_cmd_pack(buf, &m, sizeof buf));
}

static void heartbeat(sb_node_t *n)
{
    mavlink_heartbeat_t h;
    mavlink_covctl_link_stats_t s;
    const nl_counters_t *c = &n->link.cnt;
    memset(&h, 0, sizeof h);
    h.type = MAV_TYPE_GROUND_ROVER;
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

void sb_run(sb_node_t *n, uint64_t mono_us)
{
    if (!n->lockstep) {
        n->now = mono_us >= n->boot_mono ? mono_us - n->boot_mono : 0U;
    }
    if (n->time_valid) {
        uint64_t period = (uint64_t)n->set.period_ms * US_PER_MS;
        uint64_t motor = (uint64_t)n->set.motor_ms * US_PER_MS;
        if (n->now >= n->next_step) {
            control_step(n);
            n->next_step = next_multiple(n->now, period);
        }
        if (n->now >= n->next_motor) {
            motor_task(n);
            n->next_motor = next_multiple(n->now, motor);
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

uint32_t sb_idle_us(const sb_node_t *n, uint64_t mono_us)
{
    uint64_t now = mono_us >= n->boot_mono ? mono_us - n->boot_mono : 0U;
    uint64_t next = n->next_step < n->next_motor ? n->next_step : n->next_motor;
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

static int for_us(const sb_node_t *n, uint8_t sys, uint8_t comp)
{
    return sys == n->sysid && (comp == 0U || comp == SB_COMPID);
}

static void handle_param_set(sb_node_t *n, const mavlink_message_t *msg)
{
    mavlink_param_set_t p;
    unsigned idx;
    char name[17];
    mavlink_msg_param_set_decode(msg, &p);
    if (!for_us(n, p.target_system, p.target_component)) {
        n->link.cnt.ignored++;
        return;
    }
    if (!nl_authorise(&n->link, msg)) {
        return;
    }
    persist_signing(n);
    for (idx = 0; idx < N_PARAMS; idx++) {
        int32_t *v = NULL;
        uint8_t kind = PK_FX;
        int32_t lo;
        int32_t hi;
        int r = param_at(&n->set, idx, name, &v, &kind, &lo, &hi);
        uint32_t bits;
        int64_t val;
        int32_t iv;
        if (strncmp(name, p.param_id, 16) != 0) {
            continue;
        }
        MAV_GET_F32(&p.param_value, &bits);
        if (kind == PK_FX) {
            if (f32_to_fixed(bits, 16U, lo, hi, &val) != 0) {
                n->link.cnt.bad_field++;
                send_param(n, idx);
                return;
            }
            *v = (int32_t)val;
        } else {
            if (f32_to_int(bits, lo, hi, &iv) != 0) {
                n->link.cnt.bad_field++;
                send_param(n, idx);
                return;
            }
            if (r == 1) {
                *(uint16_t *)(void *)v = (uint16_t)iv;
            } else {
                *v = iv;
            }
        }
        (void)apply_settings(n, 0);
        send_param(n, idx);
        return;
    }
    n->link.cnt.ignored++;
}

static void handle_param_read(sb_node_t *n, const mavlink_message_t *msg)
{
    mavlink_param_request_read_t p;
    unsigned idx;
    char name[17];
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
    for (idx = 0; idx < N_PARAMS; idx++) {
        uint8_t kind;
        (void)param_get(&n->set, idx, name, &kind);
        if (strncmp(name, p.param_id, 16) == 0) {
            send_param(n, idx);
            return;
        }
    }
    n->link.cnt.ignored++;
}

static void command_ack(sb_node_t *n, const mavlink_message_t *msg, uint16_t cmd, uint8_t result)
{
    mavlink_command_ack_t a;
    memset(&a, 0, sizeof a);
    a.command = cmd;
    a.result = result;
    a.target_system = msg->sysid;
    a.target_component = msg->compid;
    NL_SEND(&n->link, COMMAND_ACK, &a);
}

static void handle_command(sb_node_t *n, const mavlink_message_t *msg)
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
            result = MAV_RESULT_ACCEPTED;
        } else {
            result = MAV_RESULT_DENIED;
        }
        break;
    case MAV_CMD_PREFLIGHT_STORAGE:
        result = MAV_RESULT_ACCEPTED;
        if (p1 == 1) {
            if (n->cfg_pending_bad) {
                result = MAV_RESULT_DENIED; /* the edited settings are not in force */
            } else if (ns_save(n->io.store_write, n->io.ctx, NS_OFF_SETTINGS,
                               NS_MAGIC_SETTINGS, &n->set, (uint32_t)sizeof n->set) != 0) {
                n->can.storage_errors++;
                result = MAV_RESULT_FAILED;
            }
        } else if (p1 == 0) {
            sb_settings_t s;
            if (ns_load(n->io.store_read, n->io.ctx, NS_OFF_SETTINGS, NS_MAGIC_SETTINGS, &s,
                        (uint32_t)sizeof s) == 0) {
                n->set = s;
                result = apply_settings(n, 0) == COV_OK ? MAV_RESULT_ACCEPTED : MAV_RESULT_FAILED;
            } else {
                result = MAV_RESULT_FAILED;
            }
        } else if (p1 == 2) {
            sb_default_settings(&n->set);
            (void)apply_settings(n, 0);
        } else {
            result = MAV_RESULT_DENIED;
        }
        break;
    case MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN:
        if (p1 == 1) {
            (void)cov_state_init(&n->st, &n->cfg);
            clear_neighbours(n);
            n->have_wp = 0U;
            n->override = 0U;
            result = MAV_RESULT_ACCEPTED;
        }
        break;
    default:
        break;
    }
    command_ack(n, msg, c.command, result);
}

static void handle_target(sb_node_t *n, const mavlink_message_t *msg)
{
    mavlink_set_position_target_local_ned_t t;
    uint32_t bx;
    uint32_t by;
    cov_vec_t en;
    mavlink_msg_set_position_target_local_ned_decode(msg, &t);
    if (!for_us(n, t.target_system, t.target_component)) {
        n->link.cnt.ignored++;
        return;
    }
    if (!nl_authorise(&n->link, msg)) {
        return;
    }
    persist_signing(n);
    if (t.coordinate_frame != MAV_FRAME_LOCAL_NED) {
        n->link.cnt.bad_field++;
        return;
    }
    if ((t.type_mask & 0x3U) == 0x3U) {
        n->override = 0U; /* position ignored: back to coverage */
        return;
    }
    MAV_GET_F32(&t.x, &bx);
    MAV_GET_F32(&t.y, &by);
    if ((t.type_mask & 0x3U) != 0U || ned_xy_to_en(bx, by, &en) != 0) {
        n->link.cnt.bad_field++;
        return;
    }
    n->override = 1U;
    n->override_wp = en;
    n->waypoint = en;
    n->have_wp = 1U;
}

static void handle_pose(sb_node_t *n, const mavlink_message_t *msg)
{
    mavlink_att_pos_mocap_t p;
    uint32_t q[4];
    uint32_t bx;
    uint32_t by;
    uint32_t bz;
    int64_t z;
    cov_vec_t en;
    fx_angle_t h;
    mavlink_msg_att_pos_mocap_decode(msg, &p);
    MAV_GET_F32(&p.q[0], &q[0]);
    MAV_GET_F32(&p.q[1], &q[1]);
    MAV_GET_F32(&p.q[2], &q[2]);
    MAV_GET_F32(&p.q[3], &q[3]);
    MAV_GET_F32(&p.x, &bx);
    MAV_GET_F32(&p.y, &by);
    MAV_GET_F32(&p.z, &bz);
    if (ned_xy_to_en(bx, by, &en) != 0 || ned_heading_from_quat(q, &h) != 0 ||
        f32_to_fixed(bz, 16U, -(1LL << 30), 1LL << 30, &z) != 0) {
        n->link.cnt.bad_field++;
        return;
    }
    n->pos = en;
    n->heading = h;
    n->pose_time = n->now;
    n->have_pose = 1U;
}

static int handle_system_time(sb_node_t *n, const mavlink_message_t *msg)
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

static void handle_timesync(sb_node_t *n, const mavlink_message_t *msg)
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

static void handle_radio_ahat(sb_node_t *n, const mavlink_message_t *msg)
{
    mavlink_covctl_ahat_t a;
    unsigned k;
    mavlink_msg_covctl_ahat_decode(msg, &a);
    if (msg->sysid == n->sysid || msg->sysid == 0U || msg->sysid > 250U || a.m != n->cfg.m) {
        n->link.cnt.bad_field++;
        return;
    }
    for (k = 0; k < a.m; k++) {
        if (a.a_hat[k] <= 0) {
            n->link.cnt.bad_field++;
            return;
        }
    }
    for (k = 0; k < a.m; k++) {
        nb_ahat_entry(n, msg->sysid, a.epoch, k, a.m, a.a_hat[k]);
    }
}

static int on_message(void *ctx, const mavlink_message_t *msg)
{
    sb_node_t *n = (sb_node_t *)ctx;
    if (!nl_len_ok(msg)) {
        n->link.cnt.bad_field++;
        return 0;
    }
    switch (msg->msgid) {
    case MAVLINK_MSG_ID_ATT_POS_MOCAP: handle_pose(n, msg); break;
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
    case MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED: handle_target(n, msg); break;
    case MAVLINK_MSG_ID_COVCTL_AHAT: handle_radio_ahat(n, msg); break;
    default: n->link.cnt.ignored++; break;
    }
    return 0;
}

size_t sb_radio_bytes(sb_node_t *n, const uint8_t *buf, size_t len, uint64_t mono_us)
{
    return nl_feed(&n->link, buf, len, mono_us, on_message, n);
}

void sb_radio_idle(sb_node_t *n, uint64_t mono_us)
{
    (void)nl_expire(&n->link, mono_us, on_message, n);
}

/* ------------------------------------------------------------ CAN input */

void sb_can_transport_errors(sb_node_t *n, uint32_t errors)
{
    n->can.can_bad_frame = errors;
}

static void can_ir_rb(sb_node_t *n, const can_frame_t *f)
{
    struct swarmbot_ir_ir_range_bearing_t r;
    sb_nb_t *e;
    if (f->dlc != SWARMBOT_IR_IR_RANGE_BEARING_LENGTH ||
        swarmbot_ir_ir_range_bearing_unpack(&r, f->data, f->dlc) != 0 ||
        !swarmbot_ir_ir_range_bearing_sender_is_in_range(r.sender) || r.sender == n->sysid ||
        r.quality == 0U) {
        n->can.can_bad_field++;
        return;
    }
    e = nb_slot(n, r.sender);
    e->rb_valid = 1U;
    e->range_mm = r.range;
    e->bearing = r.bearing;
    e->quality = r.quality;
    e->rb_time = n->now;
    n->can.can_rx++;
}

static void can_ir_ahat(sb_node_t *n, const can_frame_t *f)
{
    struct swarmbot_ir_ir_ahat_rx_t a;
    unsigned m;
    if (f->dlc != SWARMBOT_IR_IR_AHAT_RX_LENGTH ||
        swarmbot_ir_ir_ahat_rx_unpack(&a, f->data, f->dlc) != 0 ||
        !swarmbot_ir_ir_ahat_rx_sender_is_in_range(a.sender) || a.sender == n->sysid ||
        !swarmbot_ir_ir_ahat_rx_reserved_is_in_range(a.reserved) || a.value <= 0) {
        n->can.can_bad_field++;
        return;
    }
    m = (unsigned)a.m_minus_1 + 1U;
    if (m != n->cfg.m || a.index >= m) {
        n->can.can_bad_field++;
        return;
    }
    nb_ahat_entry(n, a.sender, a.epoch, a.index, m, a.value);
    n->can.can_rx++;
}

static void can_light(sb_node_t *n, const can_frame_t *f)
{
    struct swarmbot_light_light_phi_t l;
    if (f->dlc != SWARMBOT_LIGHT_LIGHT_PHI_LENGTH ||
        swarmbot_light_light_phi_unpack(&l, f->data, f->dlc) != 0 || l.status != 0U) {
        n->can.can_bad_field++;
        return;
    }
    n->phi = l.phi;
    n->phi_time = n->now;
    n->have_phi = 1U;
    n->can.can_rx++;
}

static void can_odom(sb_node_t *n, const can_frame_t *f)
{
    struct swarmbot_motor_motor_odom_t o;
    if (f->dlc != SWARMBOT_MOTOR_MOTOR_ODOM_LENGTH ||
        swarmbot_motor_motor_odom_unpack(&o, f->data, f->dlc) != 0 ||
        !swarmbot_motor_motor_odom_left_speed_is_in_range(o.left_speed) ||
        !swarmbot_motor_motor_odom_right_speed_is_in_range(o.right_speed)) {
        n->can.can_bad_field++;
        return;
    }
    n->odom_left = o.left_speed;
    n->odom_right = o.right_speed;
    n->odom_time = n->now;
    n->can.can_rx++;
}

void sb_can_frame(sb_node_t *n, const can_frame_t *f)
{
    if (f->ext != 0U || f->dlc > 8U) {
        n->can.can_unknown++;
        return;
    }
    switch (f->id) {
    case SWARMBOT_IR_IR_RANGE_BEARING_FRAME_ID: can_ir_rb(n, f); break;
    case SWARMBOT_IR_IR_AHAT_RX_FRAME_ID: can_ir_ahat(n, f); break;
    case SWARMBOT_LIGHT_LIGHT_PHI_FRAME_ID: can_light(n, f); break;
    case SWARMBOT_MOTOR_MOTOR_ODOM_FRAME_ID: can_odom(n, f); break;
    default: n->can.can_unknown++; break;
    }
}
