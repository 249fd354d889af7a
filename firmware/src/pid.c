/* Quad-rotor position PID (covctl/pid.h): desired acceleration with
 * conditional-integration anti-windup, converted to roll, pitch, thrust
 * and yaw rate for a stabilised flight controller. */
#include "covctl/pid.h"

#include "covctl/fixed_trig.h"

#define PID_MAGIC 0x50494431U            /* "PID1" */
#define TILT_LIMIT ((fx_t)91750)         /* 1.4 rad */
#define U_BIG ((int64_t)1 << 26)         /* 1024 m/s^2: pre-limit clamp */

int pid_config_init(pid_config_t *cfg)
{
    if (cfg == 0) {
        return PID_ERR_NULL;
    }
    cfg->magic = 0U;
    if (cfg->dt <= 0 || cfg->dt > FX_ONE || cfg->g <= 0) {
        return PID_ERR_PERIOD;
    }
    if (cfg->kp_xy < 0 || cfg->ki_xy < 0 || cfg->kd_xy < 0 || cfg->kp_z < 0 ||
        cfg->ki_z < 0 || cfg->kd_z < 0 || cfg->k_yaw < 0) {
        return PID_ERR_GAIN;
    }
    if (cfg->i_max_xy < 0 || cfg->i_max_z < 0 || cfg->i_zone_xy < 0 || cfg->i_zone_z < 0 ||
        cfg->i_vel_zone < 0 ||
        cfg->a_xy_max <= 0 || cfg->a_up_max <= 0 ||
        cfg->a_down_max <= 0 || cfg->a_down_max >= cfg->g || cfg->tilt_max <= 0 ||
        cfg->tilt_max > TILT_LIMIT || cfg->thrust_min < 0 || cfg->thrust_min >= FX_ONE ||
        cfg->thrust_max <= FX_ONE || cfg->yaw_rate_max <= 0) {
        return PID_ERR_LIMIT;
    }
    if (cfg->vel_alpha <= 0 || cfg->vel_alpha > FX_ONE) {
        return PID_ERR_FILTER;
    }
    cfg->magic = PID_MAGIC;
    return PID_OK;
}

int pid_config_defaults(pid_config_t *cfg)
{
    if (cfg == 0) {
        return PID_ERR_NULL;
    }
    cfg->dt = FX_RATIO(1, 33);
    cfg->g = FX_RATIO(980665, 100000);
    cfg->kp_xy = FX_RATIO(5, 2);
    cfg->ki_xy = FX_RATIO(3, 10);
    cfg->kd_xy = FX_RATIO(12, 5);
    cfg->kp_z = FX_FROM_INT(4);
    cfg->ki_z = FX_RATIO(4, 5);
    cfg->kd_z = FX_RATIO(16, 5);
    cfg->i_max_xy = FX_RATIO(1, 2);
    cfg->i_max_z = FX_FROM_INT(2);
    cfg->i_zone_xy = FX_RATIO(1, 5);
    cfg->i_zone_z = FX_RATIO(1, 5);
    cfg->i_vel_zone = FX_RATIO(1, 50);
    cfg->a_xy_max = FX_FROM_INT(3);
    cfg->a_up_max = FX_FROM_INT(3);
    cfg->a_down_max = FX_FROM_INT(3);
    cfg->tilt_max = FX_RATIO(35, 100);
    cfg->thrust_min = FX_RATIO(3, 10);
    cfg->thrust_max = FX_RATIO(8, 5);
    cfg->k_yaw = FX_RATIO(3, 2);
    cfg->yaw_rate_max = FX_ONE;
    cfg->vel_alpha = FX_RATIO(1, 2);
    return pid_config_init(cfg);
}

int pid_state_init(pid_state_t *st, const pid_config_t *cfg)
{
    unsigned k;
    if (st == 0 || cfg == 0) {
        return PID_ERR_NULL;
    }
    if (cfg->magic != PID_MAGIC) {
        return PID_ERR_STATE;
    }
    for (k = 0; k < 3U; k++) {
        st->integ[k] = 0;
        st->prev[k] = 0;
        st->vel[k] = 0;
    }
    st->primed = 0U;
    st->updates = 0U;
    st->sat = 0U;
    st->magic = PID_MAGIC;
    return PID_OK;
}

static fx_t clamp_fx(int64_t v, fx_t lo, fx_t hi, int *hit)
{
    if (v < lo) {
        *hit = 1;
        return lo;
    }
    if (v > hi) {
        *hit = 1;
        return hi;
    }
    return (fx_t)v;
}

/* Velocity estimate from successive poses. */
static void estimate_velocity(const pid_config_t *cfg, pid_state_t *st, const fx_t *p,
                              pid_output_t *o, uint32_t *sat)
{
    unsigned k;
    if (!st->primed) {
        for (k = 0; k < 3U; k++) {
            st->prev[k] = p[k];
            st->vel[k] = 0;
        }
        st->primed = 1U;
        o->flags |= PID_FLAG_FIRST;
        return;
    }
    for (k = 0; k < 3U; k++) {
        fx_t raw = fx_div(fx_sub(p[k], st->prev[k], sat), cfg->dt, sat);
        st->vel[k] = fx_add(st->vel[k], fx_mul(cfg->vel_alpha, fx_sub(raw, st->vel[k], sat), sat),
                            sat);
        st->prev[k] = p[k];
    }
}

/* Integrator update of one axis with conditional integration. */
static void integrate(const pid_config_t *cfg, pid_state_t *st, unsigned k, fx_t e,
                      int64_t u_raw, int limited, pid_output_t *o, uint32_t *sat)
{
    fx_t ki = (k < 2U) ? cfg->ki_xy : cfg->ki_z;
    fx_t zone = (k < 2U) ? cfg->i_zone_xy : cfg->i_zone_z;
    int64_t lim = (int64_t)((k < 2U) ? cfg->i_max_xy : cfg->i_max_z) * 65536; /* Q32 */
    fx_t v = st->vel[k];
    if ((limited && (((int64_t)e > 0 && u_raw > 0) || ((int64_t)e < 0 && u_raw < 0))) ||
        e > zone || e < -zone || v > cfg->i_vel_zone || v < -cfg->i_vel_zone) {
        o->flags |= PID_FLAG_I_FROZEN;
        return;
    }
    st->integ[k] += fx_mul64_shift((int64_t)ki * e, cfg->dt, 16U, sat);
    if (st->integ[k] > lim || st->integ[k] < -lim) {
        st->integ[k] = (st->integ[k] > 0) ? lim : -lim;
        o->flags |= PID_FLAG_I_CLAMPED;
    }
}

/* Attitude and thrust from the limited acceleration command (Q16). */
static void attitude(const pid_config_t *cfg, const fx_t *u, fx_t yaw, pid_output_t *o,
                     uint32_t *sat)
{
    fx30_t s;
    fx30_t c;
    int64_t af;
    int64_t al;
    int64_t up = (int64_t)cfg->g + u[2]; /* > 0: a_down_max < g */
    int64_t hyp;
    int64_t mag;
    int hit = 0;
    fx_sincos(fx_angle_from_rad(yaw), &s, &c);
    af = fx_rshift_round((int64_t)c * u[0] + (int64_t)s * u[1], 30U);
    al = fx_rshift_round((int64_t)c * u[1] - (int64_t)s * u[0], 30U);
    hyp = (int64_t)fx_isqrt64((uint64_t)(af * af + up * up));
    mag = (int64_t)fx_isqrt64((uint64_t)(af * af + al * al + up * up));
    o->pitch = clamp_fx(-(int64_t)fx_angle_to_rad(fx_atan2(af, up)), -cfg->tilt_max,
                        cfg->tilt_max, &hit);
    o->roll = clamp_fx(fx_angle_to_rad(fx_atan2(-al, hyp)), -cfg->tilt_max, cfg->tilt_max, &hit);
    if (hit) {
        o->flags |= PID_FLAG_TILT_LIMITED;
    }
    hit = 0;
    o->thrust = clamp_fx(fx_div(fx_sat32(mag, sat), cfg->g, sat), cfg->thrust_min,
                         cfg->thrust_max, &hit);
    if (hit) {
        o->flags |= PID_FLAG_THRUST_LIMITED;
    }
}

static int check(const pid_config_t *cfg, const pid_state_t *st, const pid_pose_t *target,
                 const pid_pose_t *pose, const pid_output_t *out)
{
    if (cfg == 0 || st == 0 || target == 0 || pose == 0 || out == 0) {
        return PID_ERR_NULL;
    }
    if (cfg->magic != PID_MAGIC || st->magic != PID_MAGIC) {
        return PID_ERR_STATE;
    }
    return PID_OK;
}

int pid_update(const pid_config_t *cfg, pid_state_t *st, const pid_pose_t *target,
               const pid_pose_t *pose, pid_output_t *out)
{
    pid_output_t o = {0, 0, 0, 0, {0, 0, 0}, {0, 0, 0}, 0U, 0U};
    uint32_t sat = 0U;
    fx_t p[3];
    fx_t t[3];
    fx_t e[3];
    int64_t raw[3];
    fx_t u[3];
    int64_t mag;
    int xy_hit = 0;
    int z_hit = 0;
    unsigned k;
    int rc = check(cfg, st, target, pose, out);
    if (rc != PID_OK) {
        return rc;
    }
    p[0] = pose->x;
    p[1] = pose->y;
    p[2] = pose->z;
    t[0] = target->x;
    t[1] = target->y;
    t[2] = target->z;
    estimate_velocity(cfg, st, p, &o, &sat);
    for (k = 0; k < 3U; k++) {
        fx_t kp = (k < 2U) ? cfg->kp_xy : cfg->kp_z;
        fx_t kd = (k < 2U) ? cfg->kd_xy : cfg->kd_z;
        e[k] = fx_sub(t[k], p[k], &sat);
        /* Q32: kp e + I - kd v */
        raw[k] = (int64_t)kp * e[k] + st->integ[k] - (int64_t)kd * st->vel[k];
        o.vel[k] = st->vel[k];
    }
    for (k = 0; k < 3U; k++) {
        int64_t v = fx_rshift_round(raw[k], 16U);
        u[k] = (fx_t)((v > U_BIG) ? U_BIG : ((v < -U_BIG) ? -U_BIG : v));
    }
    mag = (int64_t)fx_isqrt64((uint64_t)((int64_t)u[0] * u[0] + (int64_t)u[1] * u[1]));
    if (mag > cfg->a_xy_max) {
        u[0] = (fx_t)fx_div64((int64_t)u[0] * cfg->a_xy_max, mag, &sat);
        u[1] = (fx_t)fx_div64((int64_t)u[1] * cfg->a_xy_max, mag, &sat);
        xy_hit = 1;
        o.flags |= PID_FLAG_XY_LIMITED;
    }
    u[2] = clamp_fx(u[2], -cfg->a_down_max, cfg->a_up_max, &z_hit);
    if (z_hit) {
        o.flags |= PID_FLAG_Z_LIMITED;
    }
    attitude(cfg, u, pose->yaw, &o, &sat);
    /* a limited tilt or thrust limits every axis it shapes */
    xy_hit = xy_hit || (o.flags & PID_FLAG_TILT_LIMITED) != 0U;
    z_hit = z_hit || (o.flags & PID_FLAG_THRUST_LIMITED) != 0U;
    integrate(cfg, st, 0U, e[0], raw[0], xy_hit, &o, &sat);
    integrate(cfg, st, 1U, e[1], raw[1], xy_hit, &o, &sat);
    integrate(cfg, st, 2U, e[2], raw[2], z_hit, &o, &sat);
    {
        int hit = 0;
        fx_t err = fx_angle_to_rad(fx_angle_from_rad(target->yaw) - fx_angle_from_rad(pose->yaw));
        o.yaw_rate = clamp_fx(fx_rshift_round((int64_t)cfg->k_yaw * err, 16U),
                              -cfg->yaw_rate_max, cfg->yaw_rate_max, &hit);
        if (hit) {
            o.flags |= PID_FLAG_YAW_LIMITED;
        }
    }
    for (k = 0; k < 3U; k++) {
        o.acc[k] = u[k];
    }
    o.sat_step = sat;
    if (sat != 0U) {
        o.flags |= PID_FLAG_SATURATED;
    }
    st->sat += sat;
    if (st->updates != UINT32_MAX) {
        st->updates++;
    }
    *out = o;
    return PID_OK;
}
