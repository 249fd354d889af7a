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
    b->cut2 = (int64_t)SUPPORT_U * s2;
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
    int64_t lim = (int64_t)fx_isqrt64((uint64_t)b->cut2) + 1;
    if (dx >= lim || -dx >= lim || dy >= lim || -dy >= lim) {
        return 0;
    }
    return basis_shape_d2(b, sq_q32(dx) + sq_q32(dy), sat);
}

/* Values along the line going outward from index k0 in direction dir
 * (+1 or -1) to index k1 inclusive, by the multiplicative recurrence
 *   g(d + h) = g(d) r,  r(d + h) = r(d) c,  r = exp(-(2 d h + h^2) / 2s^2),
 *   c = exp(-h^2 / s^2),
 * with g and r recomputed exactly every RESEED_EVERY values, so rounding
 * (0.5 LSB per multiply) cannot accumulate beyond a few LSB.  Going away
 * from the centre, every ratio is <= 1: nothing grows, underflow is to 0. */
#define RESEED_EVERY 16

static void line_outward(const cov_basis_t *b, int64_t d, fx_t h, int dir, unsigned count,
                         fx30_t *out, int64_t c_q30, int64_t lim, uint32_t *sat)
{
    unsigned i;
    int64_t step = (dir > 0) ? (int64_t)h : -(int64_t)h;
    int64_t g = 0;
    int64_t r = 0;

    for (i = 0; i < count; i++) {
        fx30_t *o = (dir > 0) ? &out[i] : out - i;
        if (d >= lim || -d >= lim) {
            *o = 0;
        } else if (i % RESEED_EVERY == 0U) {
            /* exponent of the ratio to the next value: ((d+step)^2 - d^2) / 2s^2 */
            int64_t arg = 2 * d * step + (int64_t)h * h; /* Q32, >= 0 going outward */
            g = basis_shape_d2(b, d * d, sat);
            r = fx_exp_neg_q32(fx_mul64_shift(arg < 0 ? 0 : arg, b->inv2s2, 32U, sat), sat);
            *o = (fx30_t)g;
        } else {
            g = (g * r + ((int64_t)1 << 29)) >> 30;
            r = (r * c_q30 + ((int64_t)1 << 29)) >> 30;
            *o = (fx30_t)g;
        }
        d += step;
    }
}

void basis_line(const cov_basis_t *b, int axis, fx_t x0, fx_t h, unsigned n,
                fx30_t *out, uint32_t *sat)
{
    int64_t m = (axis == 0) ? b->mu.x : b->mu.y;
    int64_t lim = (int64_t)fx_isqrt64((uint64_t)b->cut2) + 1;
    int64_t kp;
    int64_t d0;
    int64_t c_q30;

    if (n == 0U) {
        return;
    }
    /* the index nearest the centre, clamped into the line */
    kp = (h > 0) ? fx_div64(m - x0, h, sat) : 0;
    kp = (kp < 0) ? 0 : ((kp > (int64_t)n - 1) ? (int64_t)n - 1 : kp);
    d0 = (int64_t)x0 + kp * h - m;
    /* c = exp(-h^2 / s^2) = exp(-2 h^2 / (2 s^2)) */
    c_q30 = fx_exp_neg_q32(fx_mul64_shift(2 * (int64_t)h * h, b->inv2s2, 32U, sat), sat);
    line_outward(b, d0, h, 1, n - (unsigned)kp, &out[kp], c_q30, lim, sat);
    if (kp > 0) {
        line_outward(b, d0 - h, h, -1, (unsigned)kp, &out[kp - 1], c_q30, lim, sat);
    }
}
