/*
 * halpha_internal.h - the parts of the H_alpha core (covctl/halpha.h);
 * private to firmware/src.
 *
 *   halpha_config.c     halpha_config_init: validation, the lattice rows
 *   halpha.c            halpha_step: checks, the neighbours within range,
 *                       the law, the waypoint
 *   halpha_mixing.c     the sum (3.4) over the lattice
 *   halpha_potential.c  the potential-field law (3.16)
 *   halpha_adaptive.c   the adaptive controller of Sec. 4.5 on the mixing
 *                       law (covctl/halpha_adaptive.h)
 *   halpha_acc.h        the 128-bit accumulator both laws sum into
 */
#ifndef COVCTL_HALPHA_INTERNAL_H
#define COVCTL_HALPHA_INTERNAL_H

#include <stdint.h>

#include "covctl/halpha.h"

#define HA_MAGIC 0x48414C31U /* "HAL1": halpha_config_t is initialised */

/* The mixing law's inputs agree with the config: cov (non-NULL,
 * initialised) is the coverage config hc was made with, a is non-NULL and
 * pos lies within HA_ENV_MAX of the lattice's box.  HA_OK or the error. */
int ha_mixing_inputs(const halpha_config_t *hc, const cov_config_t *cov, cov_vec_t pos,
                     const fx_t *a);

/* The neighbours nb[0..n_nb-1] within range R of pos into w->nb (the test
 * exact in int64; the potential law leaves out one at pos), o->used per
 * input and HA_FLAG_NEIGH_COINCIDENT; returns how many. */
unsigned ha_in_range(const halpha_config_t *hc, halpha_work_t *w, cov_vec_t pos,
                     const cov_vec_t *nb, unsigned n_nb, halpha_output_t *o);

/* u_i (Q31.32, x and y) of the mixing law (3.4) for the robot at pos with
 * the n neighbours w->nb[0..n-1] (within range) and parameters a; also
 * out->n_points and HA_FLAG_ZERO_PHI.  u_i = -dH/dp_i. */
void ha_mixing_sum(const halpha_config_t *hc, const cov_config_t *cov, halpha_work_t *w,
                   cov_vec_t pos, const fx_t *a, unsigned n, int64_t u[2],
                   halpha_output_t *out, uint32_t *sat);

/* kappa_i (4.29) of the mixing law for the robot at pos with the n
 * neighbours w->nb[0..n-1]: kappa[j] = sum_q w_i(q) K_j(q) (p_i - q) h^2
 * (x, y; Q32, thesis units), the same lattice, weights and accumulators
 * as ha_mixing_sum, so that kappa^T a is its gradient; *n_points the
 * centres with a term. */
void ha_kappa_sum(const halpha_config_t *hc, const cov_config_t *cov, halpha_work_t *w,
                  cov_vec_t pos, unsigned n, int64_t kappa[][2], uint32_t *n_points,
                  uint32_t *sat);

/* u_i (Q31.32) of the potential-field law (3.16) over the n neighbours
 * w->nb[0..n-1] (within range, none at pos). */
void ha_potential_sum(const halpha_work_t *w, cov_vec_t pos, unsigned n, int64_t u[2],
                      uint32_t *sat);

#endif /* COVCTL_HALPHA_INTERNAL_H */
