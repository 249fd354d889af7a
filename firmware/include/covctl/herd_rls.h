/*
 * covctl/herd_rls.h - Algorithm 4 (thesis Sec. 7.3, (7.18)-(7.20)) on the
 * cow sensor box: recursive least squares with forgetting for one animal,
 * one update per GPS sample, the regressor built on board from positions.
 *
 * The model (herd/model.py, herd/regressors.py): for a step tau with the
 * animal's positions p^tau, p^tau+1, p^tau+2 and its k = m - 1 neighbours'
 * positions p_j^tau, v^tau = (p^tau+1 - p^tau) / dt, y = v^tau+1, and the
 * 2 x p regressor phi (u row East, v row North) with the columns
 *     0                a           v^tau (East / North component)
 *     1 .. k           theta1_j    n_j / k,         n_j = (p_j - p) / |p_j - p|
 *     k+1 .. 2k        theta2_j    -n_j / |p_j - p| / k
 *     2k+1 .. 2k+n     theta_u     g_c(p^tau) in the u row, 0 in the v row
 *     2k+n+1 .. 2k+2n  theta_v     0 in the u row, g_c(p^tau) in the v row
 * with g_c(p) = exp(-|p - gamma_c|^2 / (2 sigma_c^2)): the Gaussians of
 * (7.5) times 2 pi sigma_c^2 (peak 1), the scaled units of
 * herd/identify_rls.py, so that theta here is that module's parameters
 * divided by column_units (multiply by 2 pi sigma_c^2 for (7.5)'s).
 *
 * The update, (7.18)-(7.20) with S = lambda I_2 + phi P phi^T, is done as
 * two scalar updates, the u row with forgetting then the v row without:
 *     m = P phi_r^T,  s = l_r + phi_r m,  k = m / s,
 *     theta += k (y_r - phi_r theta),  P = (P - m k^T) / l_r,
 * l_u = lambda, l_v = 1.  In exact arithmetic this is the block update
 * (both give P^-1 <- lambda P^-1 + phi^T phi and the same theta), and it
 * needs no 2 x 2 inverse.  Initialisation: theta = 0, P = delta I
 * (herd/identify_rls.py's init="prior").
 *
 * Formats (firmware/docs/formats.md, "Herd box"):
 *   positions, basis centres, sigma      Q16.16 m (within +-8192 m)
 *   dt                                    Q16.16 s
 *   regressor rows phi, y                 Q40 (int64; |entry| < 16): the
 *                                         velocity exact, the social columns
 *                                         rounded once, the Gaussians
 *                                         fx_exp_neg_q32's Q2.30 exactly
 *   theta, innovations                    Q40 (int64; |.| < 2^23)
 *   P (packed upper triangle, row-major)  Q40 (int64; |.| < 2^23)
 *   m = P phi^T, s                        Q36 (int64)
 *   k = m / s                             Q40, through a 62-bit reciprocal
 *   lambda                                Q30 (int32) in [0.5, 1]; 1/lambda Q60
 *   1/(2 sigma^2)                         Q48 per m^2 (int64)
 *   exp argument                          Q32, fx_exp_neg_q32 -> Q2.30
 * Products are formed exactly in 128 bits and rounded once; a value that
 * leaves its format saturates and counts (state sat, output sat_step).
 *
 * Inputs are validated: a position outside +-8192 m, a neighbour closer
 * than HERD_MIN_DIST_Q16 (1/8 m: the theta2 column is then below 8 / k),
 * or a velocity (or any regressor entry) of 16 or more refuses the
 * update (state untouched, counted in rejected).
 *
 * Memory: P has p(p+1)/2 int64 of the p = 1 + 2(m - 1) + 2n parameters
 * (packed, symmetric: half of the p^2 the issue counts), beside theta, the
 * last rows and two scratch vectors (5p int64).  The build limits
 * HERD_MAX_AGENTS (m) and HERD_MAX_BASIS (n) size every array:
 * herd_rls_state_t is 8 (p(p+1)/2 + 5p) + 16 bytes, for m = 10 and n = 16
 * (p = 51, the default) 12,664 B of the LPC2148's 40 KB (P alone 10,608 B;
 * full p x p storage 20,808 B); n = 24 (p = 67) 20,920 B; n = 29 (p = 77)
 * 27,424 B, leaving 12 KB for the rest of the node.  The synthetic herds
 * keep 8 to 12 Gaussians per animal (herd/basis.py's 100 m grid).  The
 * config is 24 n + 24 bytes.  Stack (-fstack-usage, ARM7TDMI): frames
 * herd_rls_update 288 B, scalar_update 96 B, muldiv, fx_mul64_shift 64 B,
 * acc_mac 56 B, int_mul_u64_arm 32 B; the deepest path is below 0.6 KB.
 *
 * Cost on ARM7TDMI (Thumb, QEMU versatilepb/ti925t -icount,
 * bench/arm7/herd_cases.c; `make bench`): 0.51e6 instructions per update
 * for p = 29 (3 animals, 12 Gaussians), 1.19e6 for p = 43 (10, 12),
 * 1.56e6 for p = 51 (10, 16): 0.9, 2.0, 2.6 % of a 60 MHz LPC2148 at one
 * update a second, counting one instruction a cycle.
 *
 * No floating point, no heap, no recursion; all state caller-owned.
 */
#ifndef COVCTL_HERD_RLS_H
#define COVCTL_HERD_RLS_H

#include <stdint.h>

#include "covctl/fixed.h"

#ifdef __cplusplus
extern "C" {
#endif

#ifndef HERD_MAX_AGENTS
#define HERD_MAX_AGENTS 10
#endif
#ifndef HERD_MAX_BASIS
#define HERD_MAX_BASIS 16
#endif
#define HERD_MAX_NB (HERD_MAX_AGENTS - 1)
#define HERD_MAX_PARAMS (1 + 2 * HERD_MAX_NB + 2 * HERD_MAX_BASIS)
#define HERD_P_PACKED (HERD_MAX_PARAMS * (HERD_MAX_PARAMS + 1) / 2)

#define HERD_Q_PHI 40
#define HERD_Q_THETA 40
#define HERD_Q_P 40
#define HERD_Q_LAMBDA 30
#define HERD_MIN_DIST_Q16 8192    /* 1/8 m */
#define HERD_MAX_COORD_Q16 (1 << 29) /* 8192 m */
#define HERD_ROW_MAX ((int64_t)16 << HERD_Q_PHI) /* |regressor entry| and |y| below */

enum herd_rls_error {
    HERD_OK = 0,
    HERD_ERR_NULL = 1,       /* a required pointer is NULL */
    HERD_ERR_SIZE = 2,       /* n_nb or n_basis beyond the build limits */
    HERD_ERR_LAMBDA = 3,     /* lambda outside [0.5, 1] */
    HERD_ERR_PARAM = 4,      /* delta, dt, sigma or a centre out of range */
    HERD_ERR_INIT = 5,       /* config or state not initialised */
    HERD_ERR_POSITION = 6,   /* an input position outside +-8192 m */
    HERD_ERR_COINCIDENT = 7, /* a neighbour within HERD_MIN_DIST_Q16 */
    HERD_ERR_RANGE = 8       /* a regressor entry or y of 16 or more */
};

typedef struct {
    fx_t e; /* East, Q16.16 m */
    fx_t n; /* North */
} herd_pos_t;

typedef struct {
    /* set by the caller */
    herd_pos_t center[HERD_MAX_BASIS];
    fx_t sigma[HERD_MAX_BASIS];    /* Q16.16 m, in [1/16, 4096] */
    int32_t lambda;                /* Q30 forgetting factor */
    fx_t delta;                    /* P0 = delta I, Q16.16, > 0 */
    fx_t dt;                       /* Q16.16 s, > 0 */
    uint8_t n_nb;                  /* neighbours k = m - 1 */
    uint8_t n_basis;               /* Gaussians n */
    /* derived by herd_rls_config_init */
    uint8_t n_params;
    int64_t inv2s2[HERD_MAX_BASIS]; /* 1/(2 sigma^2), Q48 per m^2 */
    int64_t inv_lambda;             /* Q60 */
    uint32_t magic;
} herd_rls_config_t;

typedef struct {
    int64_t theta[HERD_MAX_PARAMS]; /* Q40, scaled units (see above) */
    int64_t P[HERD_P_PACKED];       /* Q40, row i holds P[i][i..p-1] */
    int64_t phi[2][HERD_MAX_PARAMS]; /* the last update's rows (Q40) */
    int64_t m[HERD_MAX_PARAMS];     /* scratch of the update */
    int64_t k[HERD_MAX_PARAMS];
    uint32_t updates;               /* updates done */
    uint32_t rejected;              /* updates refused (bad input) */
    uint32_t sat;                   /* saturations, total */
    uint32_t magic;
} herd_rls_state_t;

typedef struct {
    int64_t y[2];                    /* Q40 */
    int64_t innov[2];                /* a-priori y - phi theta, Q40 */
    uint32_t sat_step;
} herd_rls_output_t;

/* Checks the caller's fields and derives the rest. */
int herd_rls_config_init(herd_rls_config_t *cfg);

/* theta = 0, P = delta I. */
int herd_rls_state_init(herd_rls_state_t *st, const herd_rls_config_t *cfg);

/* One step: self[0..2] the animal's positions at tau, tau+1, tau+2, nb[0..n_nb-1]
 * its neighbours' at tau (the order of the theta1/theta2 columns).  out may
 * be NULL.  On an error the state is unchanged (and rejected counts it for
 * the input errors). */
int herd_rls_update(const herd_rls_config_t *cfg, herd_rls_state_t *st, const herd_pos_t self[3],
                    const herd_pos_t *nb, herd_rls_output_t *out);

/* Struct sizes for foreign bindings: 0 config, 1 state, 2 output, 3
 * herd_pos_t; 0 for anything else. */
uint32_t herd_rls_struct_size(uint32_t which);

#ifdef __cplusplus
}
#endif

#endif /* COVCTL_HERD_RLS_H */
