/*
 * covctl/halpha.h - Chapter 3's unified coverage controller: one robot's
 * gradient step on H_alpha (3.3) with the mixing function g_alpha (3.2), and
 * the potential-field law (3.16).  Beside covctl/coverage.h (Algorithm 1),
 * with the same environment, lattice and sensory function.
 *
 * The law (halpha_config_t.law):
 *   HA_LAW_MIXING     with f(p, q) = 1/2 |q - p|^2 (3.5),
 *                       dH/dp_i = sum_q w_i(q) (p_i - q) phi(q) h^2,
 *                       w_i(q)  = (f_i / g_alpha(f_i, f_j: j in N_i))^(alpha - 1)  (3.4)
 *                     over the lattice squares of pitch h (the coverage
 *                     config's pitch, anchored at the lower-left corner of
 *                     Q's bounding box) that lie whole within the bounding
 *                     box and whose centres q lie strictly inside Q: the
 *                     whole environment, no Voronoi cell.  alpha -> -inf is
 *                     the Voronoi controller (2.19) (alpha = -20 is already
 *                     close), alpha = -1 minimum variance (3.10), alpha = 1
 *                     the sum of independent costs (w = 1: no neighbour
 *                     matters, computed without powers), alpha > 1 consensus
 *                     (Theorem 3.3).  Accepted: -HA_ALPHA_MAX <= alpha < 0
 *                     and 1/2 <= alpha <= HA_ALPHA_MAX (Q16.16).  0 < alpha
 *                     < 1/2 is refused: there w_i (p_i - q) grows like
 *                     |q - p_i|^(2 alpha - 1) as a grid centre nears p_i, so
 *                     no fixed format holds the integrand (the thesis uses
 *                     none of these).
 *   HA_LAW_POTENTIAL  phi the sum of delta functions at the robots (3.13),
 *                     alpha = 1, pair cost (3.15):
 *                       u_i = sum_{j in N_i} (d^-2 - d^-3 / 3) (p_j - p_i) / d,
 *                       d = |p_j - p_i|                                   (3.16)
 *                     and dH_pot/dp_i = -2 u_i ((3.14) counts every pair
 *                     twice).  Needs no environment or phi (cov may be NULL).
 *
 * phi is the coverage core's sensory function (covctl/basis.h): phi(q) =
 * K(q)^T a = sum_j a_j c_j g_j(q) with the coverage config's bases and a
 * parameter vector a (Q16.16, thesis units) given to each step, so that the
 * adaptive controller can pass its estimate a-hat.  The basis values along
 * the lattice come from the same line recurrence as Algorithm 1's sums.
 *
 * The step and the gain convention: u_i = -dH/dp_i (mixing) or (3.16)'s sum
 * (potential), and
 *   waypoint = p_i + k u_i
 * one Euler step of p-dot = k u_i of length 1 (fold dt into k).  Both the
 * gradient (Q31.32: near an equilibrium it is ~1e-3, which Q16.16 would hold
 * to 1 %) and the waypoint (Q16.16 m, the coverage.h position format) are
 * output.
 *
 * The communication range (Remark 3.2's first approximation).  Exactly, (3.4)
 * needs every robot's position.  The node has only the robots it hears, so
 * robot i evaluates g_alpha over itself and the neighbours N_i within
 * range R of it (|p_j - p_i| <= R, the comparison exact in int64); a
 * neighbour given beyond R is left out (out->used says which were used).
 * What it means: the robots beyond R are treated as absent.  For alpha < 0,
 * g over fewer robots is larger, so w_i is too large wherever an absent
 * robot is the closer one: robot i pulls towards ground that robots it
 * cannot hear serve better.  The weights fall off like (d_i / d_j)^(2(1 -
 * alpha)) away from the robot's own (soft) cell, so with R a few
 * neighbour spacings the error is small, and smaller the more negative
 * alpha (the Voronoi limit is exact once R covers twice the distance to
 * the cell's farthest vertex).  For alpha > 1 (consensus) the farthest robot
 * dominates g and the approximation is poor; at alpha = 1 it is exact (no
 * neighbour matters).  For the potential field, the robots beyond R exert no
 * force (their pull is d^-2, weak but what holds the group together).
 * tests/firmware/test_halpha_equivalence.py measures the difference against
 * the full sum.  What it costs: the mixing step is O(|N_i| n_grid) (one
 * log2 per neighbour and grid point, one 2^x per neighbour in g, one log2
 * and one 2^x for w), against Algorithm 1's cell (O(n)) and its
 * prefix-summed cell sums; `make bench` has the instruction counts.
 *
 * Fixed point (firmware/docs/formats.md, "H_alpha"): per grid centre
 * f_j = d_j^2 / 2 enters only through ratios, as L_j = log2(d_j^2) -
 * log2(d_i^2) (Q32, covctl/fixed_log.h; d^2 exact in Q32), z_j = alpha L_j,
 * the sum S = sum_j 2^z_j (z_i = 0) in log-sum-exp form (2^(z_j - max z),
 * Q2.30), and w_i = S^((1 - alpha) / alpha) = 2^(beta log2 S) as a mantissa
 * and an exponent, so |alpha| in the thousands is as safe as alpha = -1.
 * phi is held with 31 significant bits of its bound sum_j |c_j a_j| per step;
 * the terms phi w (p_i - q) are summed in 128 bits with 32 guard bits below
 * a unit weight, and the sum times h^2 is rounded once to Q31.32.  A
 * neighbour on a grid centre (d_j = 0) makes w_i = 0 there for alpha < 0
 * and drops out of g for alpha > 0, as in the limit.
 *
 * Memory (caller-owned): halpha_config_t 1.1 KB (the lattice's row spans),
 * halpha_work_t 8 COV_MAX_BASIS COV_GRID_MAX + 4 COV_GRID_MAX + 16
 * COV_MAX_NEIGHBOURS bytes (34 KB with the default limits, 10 KB with the
 * SwarmBot node's 9 bases and 128 columns); on Cortex-M3 the step's stack is
 * about 1.2 KB (halpha_step 208 + ha_mixing_sum 952 bytes, -Os, default
 * limits).  Code: 5.1 KB on Cortex-M3 with fixed_log.c's 1.5 KB.
 *
 * Input ranges (checked): Q's bounding box at most HA_ENV_MAX wide and high,
 * at most COV_GRID_MAX lattice columns and rows; the robot within HA_ENV_MAX
 * of the bounding box (mixing law); R in (0, HA_RANGE_MAX]; k >= 0; at most
 * COV_MAX_NEIGHBOURS neighbours (any int32 positions: those beyond R are
 * dropped first).  Errors leave *out unchanged.  No heap, no recursion, no
 * floating point; all state is the caller's.
 */
#ifndef COVCTL_HALPHA_H
#define COVCTL_HALPHA_H

#include <stdint.h>

#include "covctl/coverage.h"
#include "covctl/fixed.h"
#include "covctl/geometry.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Largest |alpha| (Q16.16). */
#define HA_ALPHA_MAX FX_FROM_INT(4096)
/* Smallest positive alpha of the mixing law (Q16.16): 1/2. */
#define HA_ALPHA_POS_MIN FX_RATIO(1, 2)
/* Largest communication range (Q16.16 m). */
#define HA_RANGE_MAX FX_FROM_INT(256)
/* Largest width or height of Q's bounding box, and the farthest the robot
 * may be from it (Q16.16 m), so that every squared distance is exact in
 * Q32 below 2^53. */
#define HA_ENV_MAX FX_FROM_INT(256)

enum halpha_law {
    HA_LAW_MIXING = 0,    /* (3.4) with g_alpha over the lattice */
    HA_LAW_POTENTIAL = 1  /* (3.16) */
};

/* Errors of halpha_config_init and halpha_step. */
enum halpha_error {
    HA_OK = 0,
    HA_ERR_NULL = 1,        /* a required pointer is NULL (cov and a for the mixing law) */
    HA_ERR_COV_CONFIG = 2,  /* the coverage config is not initialised (cov_config_init) */
    HA_ERR_LAW = 3,         /* unknown law */
    HA_ERR_ALPHA = 4,       /* mixing law: alpha = 0, 0 < alpha < 1/2 or |alpha| > HA_ALPHA_MAX */
    HA_ERR_GAIN = 5,        /* gain k < 0 */
    HA_ERR_RANGE = 6,       /* range outside (0, HA_RANGE_MAX] */
    HA_ERR_ENV = 7,         /* mixing law: Q's bounding box wider or higher than HA_ENV_MAX */
    HA_ERR_GRID = 8,        /* mixing law: more than COV_GRID_MAX lattice columns or rows */
    HA_ERR_STATE = 9,       /* config not initialised, or initialised with another
                               coverage config (pitch, corner or bases differ) */
    HA_ERR_NEIGHBOURS = 10, /* more than COV_MAX_NEIGHBOURS neighbours */
    HA_ERR_POSITION = 11,   /* mixing law: the robot beyond HA_ENV_MAX of Q's bounding box */
    HA_ERR_ADAPT = 12       /* adaptive step (covctl/halpha_adaptive.h): dt outside
                               (0, 1], a gain < 0, a_min <= 0, a step coefficient
                               beyond HA_ADAPT_COEF_MAX, or built without
                               COV_WITH_CONTINUOUS */
};

/* Step flags (halpha_output_t.flags). */
#define HA_FLAG_NO_NEIGHBOURS    (1U << 0) /* no neighbour within range */
#define HA_FLAG_NEIGH_COINCIDENT (1U << 1) /* potential law: a neighbour at our position, ignored */
#define HA_FLAG_SATURATED        (1U << 2) /* a saturation occurred in this step */
#define HA_FLAG_ZERO_PHI         (1U << 3) /* mixing law: phi is 0 on every grid centre */
#define HA_FLAG_PROJECTED        (1U << 4) /* adaptive step: a parameter held at a_min */

typedef struct {
    /* set by the caller */
    uint8_t law;        /* enum halpha_law */
    fx_t alpha;         /* Q16.16 (mixing law) */
    fx_t gain;          /* k, Q16.16 (m per unit of u) */
    fx_t range;         /* R, Q16.16 m */
    /* derived by halpha_config_init */
    int64_t beta;       /* (1 - alpha) / alpha, Q32 */
    int64_t h2;         /* pitch^2, Q32 m^2 */
    fx_t pitch;         /* the coverage config's (checked by each step) */
    cov_vec_t origin;   /* lattice corner */
    uint16_t m;         /* number of bases */
    uint16_t cols;      /* lattice columns, rows within the bounding box */
    uint16_t rows;
    int16_t col_lo[COV_GRID_MAX]; /* per row: first and last column whose */
    int16_t col_hi[COV_GRID_MAX]; /* centre is strictly inside Q (lo > hi: none) */
    uint32_t n_grid;    /* grid centres inside Q */
    uint32_t magic;
} halpha_config_t;

typedef struct {
    fx30_t gx[COV_MAX_BASIS][COV_GRID_MAX]; /* g_j along the lattice columns */
    fx30_t gy[COV_MAX_BASIS][COV_GRID_MAX]; /* g_j along the lattice rows */
    int32_t phi_row[COV_GRID_MAX];          /* phi on one row, 2^-phi_shift Q24 */
    cov_vec_t nb[COV_MAX_NEIGHBOURS];       /* the neighbours within range */
    int64_t z[COV_MAX_NEIGHBOURS];          /* per centre: alpha log2(f_j / f_i), Q32 */
} halpha_work_t;

typedef struct {
    int64_t grad[2];      /* dH/dp_i, Q31.32 (mixing: phi m^3; potential: 1/m^2) */
    cov_vec_t waypoint;   /* p_i + k u_i, Q16.16 m */
    uint32_t n_points;    /* mixing law: grid centres with a term (phi != 0, d_i != 0) */
    uint32_t flags;       /* HA_FLAG_* */
    uint16_t n_used;      /* neighbours within range (and used) */
    uint8_t used[COV_MAX_NEIGHBOURS]; /* 1 when input j was used */
    uint32_t sat_step;    /* saturations in this step */
} halpha_output_t;

/* Validates hc's caller-set fields against the coverage config cov (which
 * must have passed cov_config_init; NULL is allowed for the potential law)
 * and fills the derived ones.  Returns HA_OK or the first halpha_error. */
int halpha_config_init(halpha_config_t *hc, const cov_config_t *cov);

/* One step for the robot at pos with neighbours nb[0..n_nb-1] (NULL when
 * n_nb == 0) and parameters a[0..m-1] (Q16.16; mixing law only, may be NULL
 * for the potential law).  Returns HA_OK or a halpha_error (then *out is
 * unchanged). */
int halpha_step(const halpha_config_t *hc, const cov_config_t *cov, halpha_work_t *work,
                cov_vec_t pos, const fx_t *a, const cov_vec_t *nb, unsigned n_nb,
                halpha_output_t *out);

#ifdef __cplusplus
}
#endif

#endif /* COVCTL_HALPHA_H */
