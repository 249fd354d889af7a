/* H_alpha core: the sum (3.4) of the mixing law over the lattice.
 *
 * Per grid centre q, with d_j^2 = |q - p_j|^2 exact in Q32:
 *   L_j = log2 d_j^2 - log2 d_i^2 (= log2(f_j / f_i)), z_j = alpha L_j (Q32),
 *   S   = sum_j 2^z_j over i (z_i = 0) and the neighbours, as
 *         2^zmax sum_j 2^(z_j - zmax) (each term Q2.30, the sum in [1, n+1]),
 *   w_i = (f_i / g)^(alpha - 1) = S^beta, beta = (1 - alpha) / alpha,
 *       = 2^e, e = beta (zmax + log2 sum) (Q32), as mantissa M (Q2.30) and
 *         exponent k (fx_exp2_q32).
 * The term phi w (p_i - q) is (phi32 M / 2^30) dx 2^k with phi32 = phi in
 * Q(24 - s_phi), summed in 128 bits at 2^GUARD per unit of that product;
 * the sum times h^2 is rounded once to Q31.32 (halpha_acc.h).
 * Magnitudes (halpha.h's input ranges): |dx| < 2^26 LSB, d^2 < 2^53,
 * |L| < 2^38 (Q32), |phi32| < 2^31, so phi32 M < 2^61 and each (phi32 M /
 * 2^30) dx < 2^57.  w <= 1 for alpha < 0 and alpha >= 1; for 1/2 <= alpha
 * < 1, w > 1 but w |p_i - q| <= (n + 1)^((1 - alpha) / alpha) max_j d_j
 * (halpha.h), so every term stays below 2^(57 + 6 + GUARD) and the sum of
 * at most 2^16 of them below 2^127. */
#include "halpha_internal.h"

#include "covctl/fixed_log.h"
#include "coverage_internal.h"
#include "halpha_acc.h"

/* Bits kept below a unit weight: terms with w < 2^-GUARD lose precision. */
#define GUARD 32
#define Q30_LOG2 ((int64_t)30 << 32)

/* alpha L in Q32 for alpha in Q16.16 and L in Q32 (|L| < 2^38): the
 * product split so that no part leaves int64. */
static int64_t alpha_times(fx_t alpha, int64_t L)
{
    int64_t hi = L >> 32;                       /* floor(L / 2^32), |hi| <= 64 */
    int64_t lo = (int64_t)((uint64_t)L & 0xFFFFFFFFU); /* L - hi 2^32 */
    return (int64_t)alpha * hi * 65536 + fx_rshift_round((int64_t)alpha * lo, 16U);
}

/* w_i at the centre whose offsets from the robot are (dxi, dyi) = p_i - q
 * (d_i^2 = di2 > 0) and from the neighbours (dxn, dyn): returns 0 when w_i
 * is negligible (below 2^-(GUARD + 63)) or exactly 0, else 1 with the
 * mantissa *mw and exponent *kw (w = mw 2^(kw - 30)). */
static int weight(const halpha_config_t *hc, halpha_work_t *w, const int64_t *dxn,
                  const int64_t *dyn, unsigned n, int64_t di2, fx30_t *mw, int32_t *kw,
                  uint32_t *sat)
{
    int64_t li = fx_log2_u64((uint64_t)di2, sat);
    int64_t zmax = 0;
    int64_t s;
    int64_t e;
    unsigned nz = 0U;
    unsigned j;
    for (j = 0; j < n; j++) {
        int64_t dj2 = dxn[j] * dxn[j] + dyn[j] * dyn[j];
        int64_t z;
        if (dj2 == 0) {
            if (hc->alpha < 0) {
                return 0; /* g = 0: w_i = 0 */
            }
            continue;     /* f_j^alpha = 0 */
        }
        z = alpha_times(hc->alpha, fx_log2_u64((uint64_t)dj2, sat) - li);
        w->z[nz++] = z;
        zmax = (z > zmax) ? z : zmax;
    }
    /* alpha < 0: beta < 0 and log2 S >= zmax, so e <= beta zmax */
    if (hc->alpha < 0 && zmax > 0 &&
        fx_mul64_shift(hc->beta, zmax, 32U, sat) < -((int64_t)(GUARD + 63) << 32)) {
        return 0;
    }
    s = fx_exp2_neg_q32(zmax, sat);
    for (j = 0; j < nz; j++) {
        s += fx_exp2_neg_q32(zmax - w->z[j], sat);
    }
    e = fx_mul64_shift(hc->beta, zmax + fx_log2_u64((uint64_t)s, sat) - Q30_LOG2, 32U, sat);
    *mw = fx_exp2_q32(e, kw, sat);
    return 1;
}

/* The basis values along the lattice's columns and rows. */
static void lines_setup(const halpha_config_t *hc, const cov_config_t *cov, halpha_work_t *w,
                        uint32_t *sat)
{
    unsigned j;
    for (j = 0; j < hc->m; j++) {
        if (hc->cols > 0U) {
            cov_grid_line(cov, j, 0, cov->pitch, 0, hc->cols, w->gx[j], sat);
        }
        if (hc->rows > 0U) {
            cov_grid_line(cov, j, 1, cov->pitch, 0, hc->rows, w->gy[j], sat);
        }
    }
}

/* Per step: b_j = c_j a_j (Q24), the shift that holds phi in 31 bits, and
 * the basis values along the lattice's columns and rows. */
static unsigned phi_setup(const halpha_config_t *hc, const cov_config_t *cov, halpha_work_t *w,
                          const fx_t *a, int64_t *b, uint32_t *sat)
{
    int64_t bound = 0;
    unsigned j;
    int len;
    for (j = 0; j < hc->m; j++) {
        b[j] = cov_peak(cov, a, j, sat);
        bound += (b[j] < 0) ? -b[j] : b[j];
    }
    lines_setup(hc, cov, w, sat);
    len = int_bit_length((uint64_t)bound);
    return (len > 30) ? (unsigned)(len - 30) : 0U;
}

/* phi on the columns lo..hi of row r, in Q(24 - sh): t_j = b_j gy_j(r)
 * (sum_j |t_j| < 2^30 + m), phi = sum_j t_j gx_j (below 2^61). */
static void phi_row(const halpha_config_t *hc, halpha_work_t *w, const int64_t *b, unsigned sh,
                    unsigned r, int32_t lo, int32_t hi, uint32_t *sat)
{
    int64_t t[COV_MAX_BASIS];
    unsigned j;
    int32_t c;
    for (j = 0; j < hc->m; j++) {
        t[j] = fx_mul64_shift(b[j], w->gy[j][r], 30U + sh, sat);
    }
    for (c = lo; c <= hi; c++) {
        int64_t acc = 0;
        for (j = 0; j < hc->m; j++) {
            acc += t[j] * w->gx[j][c];
        }
        w->phi_row[c] = fx_sat32(fx_rshift_round(acc, 30U), sat);
    }
}

/* What the sum weighs at the centre (c, r): phi (b non-NULL: phi_row) or,
 * per basis, t_j = g_j = gx_j gy_j in Q30.  0 when it is zero there. */
static int centre_values(const halpha_config_t *hc, const halpha_work_t *w, const int64_t *b,
                         int32_t c, unsigned r, int64_t *t)
{
    unsigned j;
    int nonzero = 0;
    if (b != 0) {
        return w->phi_row[c] != 0;
    }
    for (j = 0; j < hc->m; j++) {
        t[j] = fx_rshift_round((int64_t)w->gx[j][c] * w->gy[j][r], 30U);
        nonzero |= t[j] != 0;
    }
    return nonzero;
}

/* acc += v w (p_i - q) for the centre's values (centre_values), w = mw
 * 2^(kw - 30), (dxi, dyi) = p_i - q. */
static void add_terms(const halpha_config_t *hc, const halpha_work_t *w, const int64_t *b,
                      int32_t c, const int64_t *t, fx30_t mw, int32_t kw, int64_t dxi,
                      int64_t dyi, ha_acc_t *acc)
{
    unsigned j;
    if (b != 0) {
        int64_t p = fx_rshift_round((int64_t)w->phi_row[c] * mw, 30U);
        ha_acc_add(&acc[0], p * dxi, kw + GUARD);
        ha_acc_add(&acc[1], p * dyi, kw + GUARD);
        return;
    }
    for (j = 0; j < hc->m; j++, acc += 2) {
        int64_t p;
        if (t[j] == 0) {
            continue;
        }
        p = fx_rshift_round(t[j] * mw, 30U);
        ha_acc_add(&acc[0], p * dxi, kw + GUARD);
        ha_acc_add(&acc[1], p * dyi, kw + GUARD);
    }
}

/* The lattice loop of both sums.  With b (phi's peak heights, shift sh):
 * acc[0], acc[1] = sum_q phi w (p_i - q) in units of 2^-(40 - sh + GUARD)
 * (x, y).  With b NULL, per basis j: acc[2j], acc[2j + 1] = sum_q g_j w
 * (p_i - q) in units of 2^-(46 + GUARD) (g_j = gx_j gy_j in Q30, w's
 * mantissa Q30, the offset Q16).  Returns the centres with a term; *any is
 * 1 when phi (or some g_j) is non-zero at a centre. */
static uint32_t lattice_sum(const halpha_config_t *hc, halpha_work_t *w, cov_vec_t pos,
                            unsigned n, const int64_t *b, unsigned sh, ha_acc_t *acc,
                            int *any, uint32_t *sat)
{
    int64_t dxn[COV_MAX_NEIGHBOURS];
    int64_t dyn[COV_MAX_NEIGHBOURS];
    int64_t t[COV_MAX_BASIS];
    unsigned r;
    unsigned j;
    uint32_t points = 0U;

    for (r = 0; r < hc->rows; r++) {
        int32_t lo = hc->col_lo[r];
        int32_t hi = hc->col_hi[r];
        fx_t qy = cov_lattice_centre(hc->origin.y, hc->pitch, (int64_t)r, sat);
        int64_t dyi = (int64_t)pos.y - qy;
        int32_t c;
        if (lo > hi) {
            continue;
        }
        if (b != 0) {
            phi_row(hc, w, b, sh, r, lo, hi, sat);
        }
        for (j = 0; j < n; j++) {
            dyn[j] = (int64_t)w->nb[j].y - qy;
        }
        for (c = lo; c <= hi; c++) {
            fx_t qx;
            int64_t dxi;
            int64_t di2;
            fx30_t mw = FX30_ONE;
            int32_t kw = 0;
            if (!centre_values(hc, w, b, c, r, t)) {
                continue;
            }
            *any = 1;
            qx = cov_lattice_centre(hc->origin.x, hc->pitch, c, sat);
            dxi = (int64_t)pos.x - qx;
            di2 = dxi * dxi + dyi * dyi;
            if (di2 == 0) {
                continue; /* p_i - q = 0 */
            }
            if (hc->alpha != FX_ONE) { /* alpha = 1: w = 1 */
                for (j = 0; j < n; j++) {
                    dxn[j] = (int64_t)w->nb[j].x - qx;
                }
                if (!weight(hc, w, dxn, dyn, n, di2, &mw, &kw, sat)) {
                    continue;
                }
            }
            add_terms(hc, w, b, c, t, mw, kw, dxi, dyi, acc);
            points++;
        }
    }
    return points;
}

void ha_mixing_sum(const halpha_config_t *hc, const cov_config_t *cov, halpha_work_t *w,
                   cov_vec_t pos, const fx_t *a, unsigned n, int64_t u[2],
                   halpha_output_t *out, uint32_t *sat)
{
    int64_t b[COV_MAX_BASIS];
    ha_acc_t acc[2];
    unsigned sh = phi_setup(hc, cov, w, a, b, sat);
    int any_phi = 0;

    ha_acc_zero(&acc[0]);
    ha_acc_zero(&acc[1]);
    out->n_points = lattice_sum(hc, w, pos, n, b, sh, acc, &any_phi, sat);
    /* grad = sum * 2^(sh - 40 - GUARD) h^2 (see the top of this file) */
    u[0] = -ha_acc_scale(&acc[0], hc->h2, 40 + GUARD - (int)sh, sat);
    u[1] = -ha_acc_scale(&acc[1], hc->h2, 40 + GUARD - (int)sh, sat);
    if (!any_phi) {
        out->flags |= HA_FLAG_ZERO_PHI;
    }
}

void ha_kappa_sum(const halpha_config_t *hc, const cov_config_t *cov, halpha_work_t *w,
                  cov_vec_t pos, unsigned n, int64_t kappa[][2], uint32_t *n_points,
                  uint32_t *sat)
{
    ha_acc_t acc[2U * COV_MAX_BASIS];
    ha_acc_t *a = acc;
    unsigned j;
    int any = 0;

    lines_setup(hc, cov, w, sat);
    for (j = 0; j < hc->m; j++, a += 2) {
        ha_acc_zero(&a[0]);
        ha_acc_zero(&a[1]);
    }
    *n_points = lattice_sum(hc, w, pos, n, 0, 0U, acc, &any, sat);
    /* kappa_j = c_j sum g_j w (p - q) h^2: the sum in g units to Q32 (Q46
     * at 2^GUARD times h^2 in Q32), then times c_j (Q32) */
    for (j = 0, a = acc; j < hc->m; j++, a += 2) {
        kappa[j][0] = fx_mul64_shift(cov->basis[j].c, ha_acc_scale(&a[0], hc->h2, 46 + GUARD, sat),
                                     32U, sat);
        kappa[j][1] = fx_mul64_shift(cov->basis[j].c, ha_acc_scale(&a[1], hc->h2, 46 + GUARD, sat),
                                     32U, sat);
    }
}
