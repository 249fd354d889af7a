/*
 * covctl/halpha_adaptive.h - the adaptive gradient controller of thesis
 * Sec. 4.5, (4.29)-(4.34), on H_alpha's mixing law (covctl/halpha.h): one
 * robot learns phi(q) = K(q)^T a while it descends H_alpha.  The float
 * reference is hil/reference/halpha_adaptive.py; the step below is the same
 * discrete step.
 *
 * With f = 1/2 |q - p|^2 the gradient (3.4) is linear in a:
 *   dH/dp_i = kappa_i^T a,   kappa_i = sum_q w_i(q) K(q) (p_i - q)^T h^2  (m x 2)
 * over the H_alpha core's lattice, with its weights w_i = (f_i / g_alpha)^(alpha
 * - 1) over the robot and the neighbours within its range R (halpha.h: the
 * same code, ha_kappa_sum beside ha_mixing_sum).
 *
 * The controller, K = k I, Gamma = gain I:
 *   p-dot  = -k kappa_i^T a_i                                           (4.31)
 *   a-dot  = -gain (k kappa kappa^T a_i + gamma (Lambda_i a_i - lambda_i)
 *                   + zeta sum_j w_ij (a_i - a_j)),  a_i >= a_min
 *   Lambda_i = int omega kappa kappa^T dt,  lambda_i = int omega kappa (dH/dp_i measured) dt
 * The printed (4.32) and (4.34) are dimensionally inconsistent (lambda_i
 * there is the integral of the 2-vector dH/dp_i, added to the m-vector
 * Lambda_i a_i); this is (4.35)'s form: lambda_i = int omega kappa_i dH/dp_i
 * and the term gamma (Lambda_i a_i - lambda_i).  The measured gradient is
 * the robot's sensor (an input of each step).  w_ij binary (Remark 4.4)
 * over the neighbours within R that have an a-hat.  omega = 1 for the
 * first `window` steps (all when window = 0), then 0 (Sec. 4.7.3's square
 * wave).
 *
 * One step of dt for robot i, in this order:
 *   kappa_i            at the start of the step (the neighbours within R)
 *   grad_est           = kappa_i^T a_i (a_i of the start), output
 *   waypoint           = p_i - dt k grad_est                 (explicit Euler)
 *   Lambda, lambda     += omega kappa kappa^T, omega kappa grad_meas (count
 *                      units: the thesis's Lambda is dt times this)
 *   a_i+               solves (I (1 + c_cons d) + c_f kappa kappa^T
 *                      + c_data Lambda) a_i+ = a_i + c_data lambda + c_cons
 *                      sum_j a_j, d = sum_j w_ij, c_f = dt gain k, c_data =
 *                      dt^2 gain gamma, c_cons = dt gain zeta: backward
 *                      Euler in the robot's own terms, the neighbours' a_j
 *                      as broadcast; the matrix is >= I, so the step is
 *                      stable for any gains (one m x m LDL^T solve,
 *                      cov_spd_solve of covctl/coverage.h)
 *   a_i+               = max(a_i+, a_min)                    (4.14)
 *
 * Fixed point: kappa in Q32 (thesis units; |kappa_j| <= diam(Q) max_q w_i,
 * since sum_q K_j h^2 <= 1), grad_est and grad_meas Q31.32 (the H_alpha
 * core's gradient format), the coefficients c_* in Q32 (each rounded once
 * from the Q16.16 gains), the state's Lambda and lambda in Q40 in int64:
 * kappa is small (|kappa| ~ 0.01 in the unit square of Sec. 4.8), so
 * Algorithm 1's Q30 / Q24 (made for basis values in [0, 1]) would round a
 * sample of kappa kappa^T by 1e-3 of itself; Q40 holds entries up to 2^23
 * (saturating, counted), 10^5 steps of |kappa| <= 9 each.  a-hat Q16.16 as
 * in Algorithm 1.  The solve needs the matrix's entries below 2^26; larger
 * ones are clamped and counted as saturations.
 *
 * Memory (caller-owned): halpha_adapt_state_t 8 COV_LAMBDA_LEN + 12
 * COV_MAX_BASIS + 12 bytes; the step's stack holds the m x m matrix (8
 * COV_LAMBDA_LEN bytes) and the kappa sum's 2 m 128-bit accumulators.  The
 * H_alpha work area (halpha_work_t) is shared with halpha_step.
 *
 * Input ranges (checked): dt in (0, 1] s; k, gain, gamma, zeta >= 0;
 * a_min > 0; c_f, c_data and c_cons at most HA_ADAPT_COEF_MAX; the
 * H_alpha config of the mixing law; at most COV_MAX_NEIGHBOURS neighbours.
 * Errors leave *st and *out unchanged.  No heap, no recursion, no floating
 * point.
 */
#ifndef COVCTL_HALPHA_ADAPTIVE_H
#define COVCTL_HALPHA_ADAPTIVE_H

#include <stdint.h>

#include "covctl/coverage.h"
#include "covctl/halpha.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Largest step coefficient dt gain k, dt^2 gain gamma, dt gain zeta. */
#define HA_ADAPT_COEF_MAX ((int64_t)1 << 24)

typedef struct {
    /* set by the caller */
    fx_t k;           /* K = k I of (4.31), Q16.16 */
    fx_t gain;        /* Gamma = gain I, Q16.16 */
    fx_t gamma;       /* Q16.16 */
    fx_t zeta;        /* Q16.16 */
    fx_t a_min;       /* projection floor, Q16.16 (> 0) */
    fx_t dt;          /* step length, Q16.16 s */
    uint32_t window;  /* omega = 1 for the first window steps, then 0; 0: always 1 */
    /* derived by halpha_adapt_config_init */
    int64_t dt_k;     /* dt k, Q32 */
    int64_t c_f;      /* dt gain k, Q32 */
    int64_t c_data;   /* dt^2 gain gamma, Q32 */
    int64_t c_cons;   /* dt gain zeta, Q32 */
    uint32_t magic;
} halpha_adapt_config_t;

typedef struct {
    fx_t a_hat[COV_MAX_BASIS];       /* Q16.16, thesis units */
    int64_t Lambda[COV_LAMBDA_LEN];  /* sum omega kappa kappa^T, Q40, packed upper
                                        (cov_lam_index order, as Algorithm 1's) */
    int64_t lambda[COV_MAX_BASIS];   /* sum omega kappa grad_meas, Q40 */
    uint32_t steps;                  /* steps taken (saturates) */
    uint32_t sat;                    /* saturation events, ever */
    uint32_t magic;
} halpha_adapt_state_t;

typedef struct {
    halpha_output_t step;            /* grad = kappa^T a-hat (the estimate at the
                                        start of the step), waypoint = p - dt k
                                        grad, n_points, flags, used, sat_step */
    int64_t kappa[COV_MAX_BASIS][2]; /* kappa_i, Q32 */
    uint16_t n_consensus;            /* neighbours within R with an a-hat (d) */
    fx_t omega;                      /* this step's data weight, Q16.16 */
} halpha_adapt_output_t;

/* Validates ac's caller-set fields and fills the derived ones.  HA_OK or
 * HA_ERR_NULL, HA_ERR_ADAPT. */
int halpha_adapt_config_init(halpha_adapt_config_t *ac);

/* a-hat = a_min (the first m = hc->m entries, 0 beyond), Lambda = lambda =
 * 0.  HA_OK, HA_ERR_NULL or HA_ERR_STATE (ac or hc not initialised). */
int halpha_adapt_state_init(halpha_adapt_state_t *st, const halpha_adapt_config_t *ac,
                            const halpha_config_t *hc);

/* One step (see the top of this file) for the robot at pos with the
 * measured gradient grad_meas (Q31.32) and neighbours nb[0..n_nb-1] (their
 * positions and a-hat; NULL when n_nb == 0); hc must be the mixing law's
 * config made with cov.  HA_OK or a halpha_error. */
int halpha_adapt_step(const halpha_adapt_config_t *ac, const halpha_config_t *hc,
                      const cov_config_t *cov, halpha_work_t *work, halpha_adapt_state_t *st,
                      cov_vec_t pos, const int64_t grad_meas[2], const cov_neighbour_t *nb,
                      unsigned n_nb, halpha_adapt_output_t *out);

#ifdef __cplusplus
}
#endif

#endif /* COVCTL_HALPHA_ADAPTIVE_H */
