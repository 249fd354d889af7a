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

void basis_line(const cov_basis_t *b, int axis, fx_t x0, fx_t h, unsigned n,
                fx30_t *out, uint32_t *sat)
{
    unsigned k;
    int64_t m = (axis == 0) ? b->mu.x : b->mu.y;
    int64_t lim = (int64_t)fx_isqrt64((uint64_t)b->cut2) + 1;
    int64_t d = (int64_t)x0 - m;

    for (k = 0; k < n; k++) {
        if (d >= lim || -d >= lim) {
            out[k] = 0;
        } else {
            out[k] = basis_shape_d2(b, sq_q32(d), sat);
        }
        d += h;
    }
}
