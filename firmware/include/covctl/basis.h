/*
 * covctl/basis.h - Gaussian basis functions on a grid.
 *
 * The thesis's basis is K_j(q) = 1/(2 pi sigma_j^2) exp(-|q - mu_j|^2 /
 * (2 sigma_j^2)) (eq. 4.57).  Here each basis is stored as its peak height
 * c_j = 1/(2 pi sigma_j^2) and the normalised shape
 * g_j(q) = exp(-|q - mu_j|^2 / (2 sigma_j^2)) in [0, 1] (Q2.30), so that
 * the fixed-point range does not depend on sigma: K_j = c_j g_j.
 *
 * Support: g_j is taken as exactly 0 where |q - mu_j|^2 / (2 sigma_j^2)
 * >= 22 (|q - mu_j| >= 6.63 sigma_j), where exp(-22) = 2.8e-10 is below half
 * an LSB of Q2.30.  The float reference truncates at the same place, so both
 * see the same (compact) support.
 *
 * The shape is separable: g_j(x, y) = gx_j(x) gy_j(y).  basis_line() fills
 * gx_j (or gy_j) at the centres of n consecutive grid columns (rows), which
 * is what the Voronoi-cell sums need.
 *
 * Accuracy: basis_shape and basis_shape_d2 are within 1 LSB of Q2.30 of
 * exp(-u) evaluated at the exact u of the Q16.16 inputs, plus the error of u
 * itself (computed in Q32 from Q16.16 inputs, relative error < 2^-31).
 * basis_line carries the values by a multiplicative recurrence reseeded
 * exactly every 16 values (basis.c): rounding accumulates between seeds, to
 * at most ~100 LSB of Q2.30 (1e-7; measured max 101 LSB, mean 2.7 LSB, over
 * random sigmas, pitches and offsets); the Voronoi-cell sums (coverage_lines.c)
 * use the same recurrence with the seeds at the configured pitch tabled at
 * configuration (measured max 74 LSB, mean 2.7 LSB).
 */
#ifndef COVCTL_BASIS_H
#define COVCTL_BASIS_H

#include <stdint.h>

#include "covctl/fixed.h"
#include "covctl/geometry.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
    cov_vec_t mu;    /* centre, Q16.16 m */
    fx_t sigma;      /* Q16.16 m */
    int64_t inv2s2;  /* 1 / (2 sigma^2), Q32 per m^2 */
    int64_t cut2;    /* squared distance (Q32 m^2) where the support ends */
    int64_t c;       /* peak height 1 / (2 pi sigma^2), Q32 per m^2 */
    int64_t c2;      /* c^2 rounded, Q32 per m^4 (fx_mul64_shift(c, c, 32)) */
    fx_t lim;        /* floor(sqrt(cut2)) + 1, Q16.16 m: a 1-D offset with
                        |d| >= lim is outside the support */
    /* Optional cache for basis_line, cleared by basis_init: when line_h is
     * non-zero, line_c must be basis_shape_d2(b, 2 line_h^2), the ratio
     * exp(-h^2 / sigma^2) of the line recurrence at pitch line_h.
     * cov_config_init fills it for the configured pitch. */
    fx_t line_h;     /* Q16.16 m, 0 when there is no cache */
    fx30_t line_c;   /* Q2.30 */
} cov_basis_t;

/* Smallest and largest sigma accepted (Q16.16 m): 2 mm .. 1000 m. */
#define BASIS_SIGMA_MIN ((fx_t)131)
#define BASIS_SIGMA_MAX FX_FROM_INT(1000)

/* Fills b for a Gaussian at mu with width sigma.  Returns 0 on success, -1
 * when sigma is outside [BASIS_SIGMA_MIN, BASIS_SIGMA_MAX]. */
int basis_init(cov_basis_t *b, cov_vec_t mu, fx_t sigma);

/* exp(-d^2 / (2 sigma^2)) for a 1-D offset d2 = d^2 given in Q32 m^2. */
fx30_t basis_shape_d2(const cov_basis_t *b, int64_t d2, uint32_t *sat);

/* g_j(q) = exp(-|q - mu|^2 / (2 sigma^2)) in Q2.30. */
fx30_t basis_shape(const cov_basis_t *b, cov_vec_t q, uint32_t *sat);

/* out[k] = exp(-(x0 + k h - m)^2 / (2 sigma^2)) for k = 0..n-1, where m is
 * mu.x (axis 0) or mu.y (axis 1).  h > 0 uses the recurrence (see Accuracy
 * above); h <= 0 evaluates every value directly. */
void basis_line(const cov_basis_t *b, int axis, fx_t x0, fx_t h, unsigned n,
                fx30_t *out, uint32_t *sat);

#ifdef __cplusplus
}
#endif

#endif /* COVCTL_BASIS_H */
