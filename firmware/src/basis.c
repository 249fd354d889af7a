/* Gaussian basis shapes on points and grid lines. */
#include "covctl/basis.h"

#define INV_PI_Q32 ((int64_t)1367130551LL)
#define SUPPORT_U 44 /* support ends at d^2 = 22 * 2 sigma^2 = 44 sigma^2 */

int basis_init(cov_basis_t *b, cov_vec_t mu, fx_t sigma)
{
    int64_t s2;
    if (sigma < BASIS_SIGMA_MIN || sigma > BASIS_SIGMA_MAX) {
        return -1;
    }
    s2 = (int64_t)sigma * sigma; /* Q32 m^2 */
    b->mu = mu;
    b->sigma = sigma;
    /* 1 / (2 s2) in Q32: 2^64 / (2 s2 * 2^32) ... = 2^63 / (s2 in Q32 units) */
    b->inv2s2 = fx_div64(INT64_MAX, s2, 0);
    b->c = fx_mul64_shift(b->inv2s2, INV_PI_Q32, 32U, 0);
    b->c2 = fx_mul64_shift(b->c, b->c, 32U, 0);
    b->cut2 = (int64_t)SUPPORT_U * s2;
    /* sqrt(44) * 1000 m < 2^29 in Q16.16: fits */
    b->lim = (fx_t)((int64_t)fx_isqrt64((uint64_t)b->cut2) + 1);
    b->line_h = 0;
    b->line_c = 0;
    return 0;
}

fx30_t basis_shape_d2(const cov_basis_t *b, int64_t d2, uint32_t *sat)
{
    if (d2 >= b->cut2) {
        return 0;
    }
    return fx_exp_neg_q32(fx_mul64_shift(d2, b->inv2s2, 32U, sat), sat);
}

static int64_t sq_q32(int64_t d)
{
    return d * d; /* d in Q16 with |d| < 2^31: fits */
}

fx30_t basis_shape(const cov_basis_t *b, cov_vec_t q, uint32_t *sat)
{
    int64_t dx = (int64_t)q.x - b->mu.x;
    int64_t dy = (int64_t)q.y - b->mu.y;
    int64_t lim = b->lim;
    if (dx >= lim || -dx >= lim || dy >= lim || -dy >= lim) {
        return 0;
    }
    return basis_shape_d2(b, sq_q32(dx) + sq_q32(dy), sat);
}

/* Values along the line going outward from d in steps of `step` (+h or -h),
 * written to out[0], out[dir], out[2 dir], ... (count values), by the
 * multiplicative recurrence
 *   g(d + h) = g(d) r,  r(d + h) = r(d) c,  r = exp(-(2 d h + h^2) / 2s^2),
 *   c = exp(-h^2 / s^2),
 * with g and r recomputed exactly every RESEED_EVERY values, so rounding
 * (0.5 LSB per multiply, and r's error compounding into g) stays within
 * ~100 LSB of Q2.30 (basis.h).  Going away from the centre, every ratio is
 * <= 1: nothing grows, underflow is to 0, and |d| never decreases, so the
 * first offset outside the support ends the non-zero part (counted once,
 * in_support, instead of tested per value). */
#define RESEED_EVERY 16U

/* How many of d, d + step, d + 2 step, ... (step != 0, going outward: |d|
 * never decreases) lie inside the support (|d| < lim), at most count. */
static unsigned in_support(int64_t d, int64_t step, int64_t lim, unsigned count)
{
    int64_t h = (step < 0) ? -step : step;
    int64_t n;
    if (step < 0) {
        d = -d;
    }
    if (h == 0 || d >= lim || -d >= lim) {
        return 0U;
    }
    n = (lim - 1 - d) / h + 1; /* steps of h that keep d < lim */
    return (n < (int64_t)count) ? (unsigned)n : count;
}

static void line_outward(const cov_basis_t *b, int64_t d, int64_t step, int dir, unsigned count,
                         fx30_t *out, fx30_t c_q30, uint32_t *sat)
{
    unsigned n_in = in_support(d, step, b->lim, count);
    unsigned i;
    unsigned left = 0U; /* values before the next reseed */
    int32_t at = 0;     /* index into out: 0, dir, 2 dir, ... */
    fx30_t g = 0;
    fx30_t r = 0;

    for (i = 0; i < n_in; i++) {
        if (left == 0U) {
            g = basis_shape_d2(b, d * d, sat);
            if (i + 1U < n_in) {
                /* exponent of the ratio to the next value: ((d+step)^2 - d^2) / 2s^2 */
                int64_t arg = 2 * d * step + step * step; /* Q32, >= 0 going outward */
                r = fx_exp_neg_q32(fx_mul64_shift(arg < 0 ? 0 : arg, b->inv2s2, 32U, sat), sat);
            }
            left = RESEED_EVERY;
        } else {
            /* Q30 values in [0, 1]: 32 x 32-bit products */
            g = (fx30_t)(((int64_t)g * r + ((int64_t)1 << 29)) >> 30);
            r = (fx30_t)(((int64_t)r * c_q30 + ((int64_t)1 << 29)) >> 30);
        }
        left--;
        out[at] = g;
        at += dir;
        d += step;
    }
    /* the rest lies outside the support */
    for (; i < count; i++) {
        out[at] = 0;
        at += dir;
    }
}

/* round(num / den) for den > 0, ties away from zero (fx_div64's rounding),
 * in 32 bits when num fits (a hardware divide on Cortex-M3). */
static int64_t div_round_pos(int64_t num, int64_t den, uint32_t *sat)
{
    if (num >= -(int64_t)INT32_MAX && num <= INT32_MAX && den <= INT32_MAX) {
        uint32_t n = (uint32_t)((num < 0) ? -num : num);
        uint32_t d = (uint32_t)den;
        uint32_t q = n / d;
        uint32_t r = n - q * d;
        if (r >= d - r) {
            q++;
        }
        return (num < 0) ? -(int64_t)q : (int64_t)q;
    }
    return fx_div64(num, den, sat);
}

void basis_line(const cov_basis_t *b, int axis, fx_t x0, fx_t h, unsigned n,
                fx30_t *out, uint32_t *sat)
{
    int64_t m = (axis == 0) ? b->mu.x : b->mu.y;
    int64_t kp;
    int64_t d0;
    fx30_t c_q30;

    if (n == 0U) {
        return;
    }
    if (h <= 0) {
        /* not a line going anywhere: every value directly */
        unsigned k;
        for (k = 0; k < n; k++) {
            int64_t d = (int64_t)x0 + (int64_t)k * h - m;
            out[k] = (d >= b->lim || -d >= b->lim) ? 0 : basis_shape_d2(b, d * d, sat);
        }
        return;
    }
    /* the index nearest the centre, clamped into the line */
    kp = div_round_pos(m - x0, h, sat);
    kp = (kp < 0) ? 0 : ((kp > (int64_t)n - 1) ? (int64_t)n - 1 : kp);
    d0 = (int64_t)x0 + kp * h - m;
    /* c = exp(-h^2 / s^2) = exp(-2 h^2 / (2 s^2)) */
    if (h == b->line_h) { /* h > 0 here; line_h == 0 means no cache */
        c_q30 = b->line_c;
    } else {
        c_q30 = basis_shape_d2(b, 2 * (int64_t)h * h, sat);
    }
    line_outward(b, d0, h, 1, n - (unsigned)kp, &out[kp], c_q30, sat);
    if (kp > 0) {
        line_outward(b, d0 - h, -(int64_t)h, -1, (unsigned)kp, &out[kp - 1], c_q30, sat);
    }
}
