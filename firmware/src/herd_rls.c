/* Algorithm 4 on the herd box (covctl/herd_rls.h). */
#include "covctl/herd_rls.h"

#include <string.h>

#include "int_util.h"

#define CFG_MAGIC 0x48524C43U /* "HRLC" */
#define ST_MAGIC 0x48524C53U  /* "HRLS" */

/* ---------------------------------------------------------------- 128 bits
 * A signed 128-bit accumulator in two's complement. */
typedef struct {
    uint64_t hi;
    uint64_t lo;
} acc128_t;

/* (hi, lo) = -(hi, lo) in two's complement: ~(hi, lo) + 1, the carry into
 * hi when lo is 0. */
static void neg128(uint64_t *hi, uint64_t *lo)
{
    *hi = ~*hi + ((*lo == 0U) ? 1U : 0U);
    *lo = 0U - *lo;
}

static void acc_add_u(acc128_t *a, uint64_t hi, uint64_t lo, int negative)
{
    if (negative) {
        neg128(&hi, &lo);
    }
    a->lo += lo;
    a->hi += hi + ((a->lo < lo) ? 1U : 0U);
}

/* acc += a b (exact). */
static void acc_mac(acc128_t *acc, int64_t a, int64_t b)
{
    int_u128_t p;
    if (a == 0 || b == 0) {
        return;
    }
    p = int_mul_u64(int_mag64(a), int_mag64(b));
    acc_add_u(acc, p.hi, p.lo, (a < 0) != (b < 0));
}

/* round(acc / 2^s) (ties away from zero), saturated to int64; s in 1..100. */
static int64_t acc_round(acc128_t acc, unsigned s, uint32_t *sat)
{
    int negative = (acc.hi >> 63) != 0U;
    uint64_t hi = acc.hi;
    uint64_t lo = acc.lo;
    uint64_t rlo;
    uint64_t rhi;
    if (negative) {
        neg128(&hi, &lo);
    }
    /* + 2^(s-1) */
    if (s - 1U >= 64U) {
        hi += (uint64_t)1 << (s - 1U - 64U);
    } else {
        uint64_t h = (uint64_t)1 << (s - 1U);
        lo += h;
        if (lo < h) {
            hi++;
        }
    }
    if (s >= 64U) {
        rlo = hi >> (s - 64U);
        rhi = 0U;
    } else {
        rlo = (lo >> s) | (hi << (64U - s));
        rhi = hi >> s;
    }
    if (rhi != 0U || rlo > (uint64_t)INT64_MAX + (negative ? 1U : 0U)) {
        (*sat)++;
        return negative ? INT64_MIN : INT64_MAX;
    }
    return negative ? (int64_t)(0U - rlo) : (int64_t)rlo;
}

/* floor((hi 2^64 + lo) / d) for hi < d (so the quotient fits); *rem the
 * remainder. */
static uint64_t divu128(uint64_t hi, uint64_t lo, uint64_t d, uint64_t *rem)
{
    uint64_t q = 0U;
    unsigned i;
    for (i = 0U; i < 64U; i++) {
        uint64_t top = hi >> 63;
        hi = (hi << 1) | (lo >> 63);
        lo <<= 1;
        q <<= 1;
        if (top != 0U || hi >= d) {
            hi -= d;
            q |= 1U;
        }
    }
    *rem = hi;
    return q;
}

/* round(a b / c) for c > 0 (ties away from zero), saturated. */
static int64_t muldiv(int64_t a, int64_t b, int64_t c, uint32_t *sat)
{
    int negative = (a < 0) != (b < 0);
    int_u128_t p = int_mul_u64(int_mag64(a), int_mag64(b));
    uint64_t uc = (uint64_t)c;
    uint64_t rem;
    uint64_t q;
    if (a == 0 || b == 0) {
        return 0;
    }
    if (p.hi >= uc) {
        (*sat)++;
        return negative ? INT64_MIN : INT64_MAX;
    }
    q = divu128(p.hi, p.lo, uc, &rem);
    if (rem >= uc - rem) {
        q++;
    }
    if (q > (uint64_t)INT64_MAX + (negative ? 1U : 0U)) {
        (*sat)++;
        return negative ? INT64_MIN : INT64_MAX;
    }
    return negative ? (int64_t)(0U - q) : (int64_t)q;
}

/* ---------------------------------------------------------------- config */
uint32_t herd_rls_struct_size(uint32_t which)
{
    switch (which) {
    case 0U:
        return (uint32_t)sizeof(herd_rls_config_t);
    case 1U:
        return (uint32_t)sizeof(herd_rls_state_t);
    case 2U:
        return (uint32_t)sizeof(herd_rls_output_t);
    case 3U:
        return (uint32_t)sizeof(herd_pos_t);
    default:
        return 0U;
    }
}

static int coord_ok(herd_pos_t p)
{
    return p.e >= -HERD_MAX_COORD_Q16 && p.e <= HERD_MAX_COORD_Q16 && p.n >= -HERD_MAX_COORD_Q16
           && p.n <= HERD_MAX_COORD_Q16;
}

int herd_rls_config_init(herd_rls_config_t *cfg)
{
    uint64_t rem;
    unsigned c;
    if (cfg == 0) {
        return HERD_ERR_NULL;
    }
    cfg->magic = 0U;
    if (cfg->n_nb > HERD_MAX_NB || cfg->n_basis > HERD_MAX_BASIS) {
        return HERD_ERR_SIZE;
    }
    if (cfg->lambda < (1 << (HERD_Q_LAMBDA - 1)) || cfg->lambda > (1 << HERD_Q_LAMBDA)) {
        return HERD_ERR_LAMBDA;
    }
    if (cfg->delta <= 0 || cfg->dt <= 0) {
        return HERD_ERR_PARAM;
    }
    for (c = 0U; c < cfg->n_basis; c++) {
        int64_t s2;
        if (cfg->sigma[c] < FX_ONE / 16 || cfg->sigma[c] > 4096 * FX_ONE || !coord_ok(cfg->center[c])) {
            return HERD_ERR_PARAM;
        }
        /* 1/(2 sigma^2) in Q48 = 2^80 / (2 sigma_q16^2) */
        s2 = (int64_t)cfg->sigma[c] * cfg->sigma[c];
        cfg->inv2s2[c] = (int64_t)divu128((uint64_t)1 << 15, 0U, (uint64_t)s2, &rem);
        if (rem >= (uint64_t)s2 - rem) {
            cfg->inv2s2[c]++;
        }
    }
    /* 1/lambda in Q60 = 2^90 / lambda_q30 */
    cfg->inv_lambda = (int64_t)divu128((uint64_t)1 << 26, 0U, (uint64_t)cfg->lambda, &rem);
    if (rem >= (uint64_t)cfg->lambda - rem) {
        cfg->inv_lambda++;
    }
    cfg->n_params = (uint8_t)(1U + 2U * cfg->n_nb + 2U * cfg->n_basis);
    cfg->magic = CFG_MAGIC;
    return HERD_OK;
}

static unsigned packed(unsigned p, unsigned i, unsigned j)
{
    /* row i starts after rows 0..i-1 of lengths p, p-1, ... */
    return i * p - (i * (i - 1U)) / 2U + (j - i);
}

int herd_rls_state_init(herd_rls_state_t *st, const herd_rls_config_t *cfg)
{
    unsigned i;
    unsigned p;
    if (st == 0 || cfg == 0) {
        return HERD_ERR_NULL;
    }
    if (cfg->magic != CFG_MAGIC) {
        return HERD_ERR_INIT;
    }
    memset(st, 0, sizeof *st);
    p = cfg->n_params;
    for (i = 0U; i < p; i++) {
        st->P[packed(p, i, i)] = (int64_t)cfg->delta << (HERD_Q_P - 16);
    }
    st->magic = ST_MAGIC;
    return HERD_OK;
}

/* ---------------------------------------------------------------- rows */

/* (a - b) / dt in Q40. */
static int64_t rate(fx_t a, fx_t b, fx_t dt, uint32_t *sat)
{
    return muldiv((int64_t)a - b, (int64_t)1 << HERD_Q_PHI, dt, sat);
}

/* The social columns of neighbour j: u = d / r / k and -d / r^2 / k in Q40
 * for both axes, from d = p_j - p in Q16 (|d| <= 2^30 LSB).  r is taken
 * as R 2^-(16 + h), R = isqrt(r2 4^h) in [2^30, 2^31.5), relative error
 * below 2^-30. */
static void social(int64_t de, int64_t dn, unsigned k, int64_t out[4], uint32_t *sat)
{
    uint64_t r2 = (uint64_t)(de * de + dn * dn); /* Q32, < 2^61 */
    unsigned h = (unsigned)(62 - int_bit_length(r2)) / 2U;
    int64_t R = (int64_t)fx_isqrt64(r2 << (2U * h));
    int64_t Rk = R * (int64_t)k;
    /* d/r = d 2^h / R; in Q40: d 2^h 2^40 / R */
    int64_t ue = muldiv(de * ((int64_t)1 << h), (int64_t)1 << 40, R, sat);
    int64_t un = muldiv(dn * ((int64_t)1 << h), (int64_t)1 << 40, R, sat);
    /* u / k in Q40 */
    out[0] = muldiv(ue, 1, (int64_t)k, sat);
    out[1] = muldiv(un, 1, (int64_t)k, sat);
    /* u / r / k in Q40: u_q40 2^(16 + h) / R (R r = 2^(16 + h) m) */
    out[2] = -muldiv(ue, (int64_t)1 << (h + 16U), Rk, sat);
    out[3] = -muldiv(un, (int64_t)1 << (h + 16U), Rk, sat);
}

static int fits_row(int64_t v)
{
    return v > -HERD_ROW_MAX && v < HERD_ROW_MAX;
}

/* Both rows and y; HERD_OK or an input error. */
static int build_rows(const herd_rls_config_t *cfg, const herd_pos_t self[3], const herd_pos_t *nb,
                      int64_t phi[2][HERD_MAX_PARAMS], int64_t y[2], uint32_t *sat)
{
    unsigned kn = cfg->n_nb;
    unsigned nbas = cfg->n_basis;
    unsigned j;
    int64_t v[4];
    for (j = 0U; j < 3U; j++) {
        if (!coord_ok(self[j])) {
            return HERD_ERR_POSITION;
        }
    }
    for (j = 0U; j < kn; j++) {
        if (!coord_ok(nb[j])) {
            return HERD_ERR_POSITION;
        }
    }
    v[0] = rate(self[1].e, self[0].e, cfg->dt, sat);
    v[1] = rate(self[1].n, self[0].n, cfg->dt, sat);
    v[2] = rate(self[2].e, self[1].e, cfg->dt, sat);
    v[3] = rate(self[2].n, self[1].n, cfg->dt, sat);
    for (j = 0U; j < 4U; j++) {
        if (!fits_row(v[j])) {
            return HERD_ERR_RANGE;
        }
    }
    memset(phi, 0, sizeof(int64_t) * 2U * HERD_MAX_PARAMS);
    phi[0][0] = v[0];
    phi[1][0] = v[1];
    y[0] = v[2];
    y[1] = v[3];
    for (j = 0U; j < kn; j++) {
        int64_t de = (int64_t)nb[j].e - self[0].e;
        int64_t dn = (int64_t)nb[j].n - self[0].n;
        int64_t s[4];
        unsigned q;
        if (de * de + dn * dn < (int64_t)HERD_MIN_DIST_Q16 * HERD_MIN_DIST_Q16) {
            return HERD_ERR_COINCIDENT;
        }
        social(de, dn, kn, s, sat);
        for (q = 0U; q < 4U; q++) {
            if (!fits_row(s[q])) {
                return HERD_ERR_RANGE;
            }
        }
        phi[0][1U + j] = s[0];
        phi[1][1U + j] = s[1];
        phi[0][1U + kn + j] = s[2];
        phi[1][1U + kn + j] = s[3];
    }
    for (j = 0U; j < nbas; j++) {
        int64_t de = (int64_t)self[0].e - cfg->center[j].e;
        int64_t dn = (int64_t)self[0].n - cfg->center[j].n;
        int64_t d2 = de * de + dn * dn; /* Q32 m^2 */
        int64_t u = fx_mul64_shift(d2, cfg->inv2s2[j], 48U, sat); /* Q32 */
        int64_t g = (int64_t)fx_exp_neg_q32(u, sat) << (HERD_Q_PHI - 30); /* exact */
        phi[0][1U + 2U * kn + j] = g;
        phi[1][1U + 2U * kn + nbas + j] = g;
    }
    return HERD_OK;
}

/* ---------------------------------------------------------------- update */

/* 1 / s for s > 0: s normalised to s 2^sh in [2^62, 2^63) and
 * r = round(2^124 / (s 2^sh)) in (2^61, 2^62], so 1/s = r 2^(sh - 124). */
static int64_t recip(int64_t s, unsigned *sh)
{
    unsigned b = (unsigned)int_bit_length((uint64_t)s);
    uint64_t sn;
    uint64_t rem;
    uint64_t r;
    *sh = 63U - b;
    sn = (uint64_t)s << *sh;
    r = divu128((uint64_t)1 << 60, 0U, sn, &rem);
    if (rem >= sn - rem) {
        r++;
    }
    return (int64_t)r;
}

/* One scalar update with row phi (Q40), target y (Q40), forgetting when
 * forget is set. */
static void scalar_update(const herd_rls_config_t *cfg, herd_rls_state_t *st, const int64_t *phi,
                          int64_t y, int forget, uint32_t *sat)
{
    unsigned p = cfg->n_params;
    unsigned i;
    unsigned j;
    acc128_t a;
    int64_t s;
    int64_t l;
    int64_t e;
    int64_t r;
    unsigned sh;
    int scale = forget && cfg->lambda != (1 << HERD_Q_LAMBDA);
    /* m = P phi (Q40 x Q40 -> Q36); P[j][i] for j < i from row j */
    for (i = 0U; i < p; i++) {
        unsigned off = 0U; /* start of row j */
        a.hi = 0U;
        a.lo = 0U;
        for (j = 0U; j < i; j++) {
            if (phi[j] != 0) {
                acc_mac(&a, st->P[off + (i - j)], phi[j]);
            }
            off += p - j;
        }
        for (j = i; j < p; j++) {
            if (phi[j] != 0) {
                acc_mac(&a, st->P[off + (j - i)], phi[j]);
            }
        }
        st->m[i] = acc_round(a, HERD_Q_P + HERD_Q_PHI - 36U, sat);
    }
    /* s = l + phi m (Q36), e = y - phi theta (Q40) */
    a.hi = 0U;
    a.lo = 0U;
    for (j = 0U; j < p; j++) {
        acc_mac(&a, st->m[j], phi[j]);
    }
    l = forget ? (int64_t)cfg->lambda << (36 - HERD_Q_LAMBDA) : (int64_t)1 << 36;
    s = acc_round(a, HERD_Q_PHI, sat) + l; /* Q36 x Q40 -> Q36 */
    if (s < l) {
        /* phi P phi^T < 0: P has lost its definiteness to rounding */
        (*sat)++;
        s = l;
    }
    a.hi = 0U;
    a.lo = 0U;
    for (j = 0U; j < p; j++) {
        acc_mac(&a, st->theta[j], phi[j]);
    }
    e = y - acc_round(a, HERD_Q_PHI, sat); /* Q_THETA = Q_PHI */
    /* k = m / s in Q40: m_q36 / s_q36 = m r 2^sh / 2^124, times 2^40 */
    r = recip(s, &sh);
    for (i = 0U; i < p; i++) {
        st->k[i] = fx_mul64_shift(st->m[i], r, 84U - sh, sat);
    }
    for (i = 0U; i < p; i++) {
        int64_t t = st->theta[i] + fx_mul64_shift(st->k[i], e, HERD_Q_THETA, sat);
        st->theta[i] = t;
    }
    /* P = (P - m k^T) / l */
    for (i = 0U; i < p; i++) {
        int64_t *row = &st->P[packed(p, i, i)];
        for (j = i; j < p; j++) {
            int64_t d = row[j - i] - fx_mul64_shift(st->m[i], st->k[j], 36U, sat);
            row[j - i] = scale ? fx_mul64_shift(d, cfg->inv_lambda, 60U, sat) : d;
        }
    }
}

int herd_rls_update(const herd_rls_config_t *cfg, herd_rls_state_t *st, const herd_pos_t self[3],
                    const herd_pos_t *nb, herd_rls_output_t *out)
{
    int64_t y[2];
    uint32_t sat = 0U;
    int rc;
    if (cfg == 0 || st == 0 || self == 0 || (nb == 0 && cfg->n_nb > 0U)) {
        return HERD_ERR_NULL;
    }
    if (cfg->magic != CFG_MAGIC || st->magic != ST_MAGIC) {
        return HERD_ERR_INIT;
    }
    rc = build_rows(cfg, self, nb, st->phi, y, &sat);
    if (rc != HERD_OK) {
        if (st->rejected < UINT32_MAX) {
            st->rejected++;
        }
        return rc;
    }
    if (out != 0) {
        unsigned r;
        for (r = 0U; r < 2U; r++) {
            acc128_t a = {0U, 0U};
            unsigned j;
            for (j = 0U; j < cfg->n_params; j++) {
                acc_mac(&a, st->theta[j], st->phi[r][j]);
            }
            out->y[r] = y[r];
            out->innov[r] = y[r] - acc_round(a, HERD_Q_PHI, &sat);
        }
    }
    scalar_update(cfg, st, st->phi[0], y[0], 1, &sat);
    scalar_update(cfg, st, st->phi[1], y[1], 0, &sat);
    st->updates++;
    st->sat += sat;
    if (out != 0) {
        out->sat_step = sat;
    }
    return HERD_OK;
}
