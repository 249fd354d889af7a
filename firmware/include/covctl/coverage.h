/*
 * covctl/coverage.h - Algorithm 1: consensus-based adaptive Voronoi coverage
 * (thesis Sec. 5.2, from Ch. 4), one step per call for one robot.
 *
 * All state is caller-owned: a configuration shared by the swarm
 * (cov_config_t, validated once by cov_config_init), one cov_state_t per
 * robot, and a scratch cov_work_t that may be shared between robots stepped
 * one after another.  No I/O, no heap, no recursion, no floating point.
 *
 * One step (cov_step) for robot i at position p with measurement phi = phi(p):
 *
 *   k      = K(p)                           basis vector at the robot
 *   Lambda = beta Lambda + k k^T            (5.5), with data weighting below
 *   lambda = beta lambda + k phi            (5.4)
 *   alpha  = gamma / (c0 + tr(Lambda))      learning gain bounded by the data
 *   zeta_i = min(zeta, 1 / (2 sum_j w_ij))  consensus gain bounded by the graph
 *   a_pre  = a + alpha (lambda - Lambda a) + zeta_i sum_j w_ij (a_j - a)
 *   a      = max(a_pre, a_min)              projection (5.7)
 * with c0 = max_j c_j^2 / 2^10 (c_j the peak of K_j) and 0 <= gamma <= 1.
 * That is the default law (COV_LAW_LMS) and data weighting; cov_law and
 * cov_data_weight below list the others of Sec. 4.7.
 *   V_i    = Q clipped by the bisector half-planes of all given neighbours
 *   M, L   = sums over the grid squares of pitch h in V_i (see
 *            cov_integration for which squares, with what weight) of
 *            phi_hat(q) h^2 and q phi_hat(q) h^2, phi_hat = K(q)^T a, q the
 *            square's centre
 *   waypoint = C = L / M                    (5.1), (5.2)
 *
 * The updated Lambda, lambda (index t+1) are used in the a update, so the
 * first measurement already teaches; the centroid uses the updated a.
 *
 * Consensus weights w_ij (over the Voronoi neighbours: the neighbours whose
 * bisector contributes an edge of V_i longer than COV_EDGE_EPS):
 *   COV_WEIGHT_BINARY       w_ij = 1 (Remark 4.4; what Sec. 5.2 used)
 *   COV_WEIGHT_EDGE_LENGTH  w_ij = length of the shared edge in m (4.23)
 * A Voronoi neighbour whose a-hat is not available this step (has_ahat = 0)
 * contributes nothing.
 *
 * Long runs (why the step differs from a literal reading of Algorithm 1):
 *   The literal update a + gamma (lambda - Lambda a) with Lambda = sum k k^T
 *   diverges once gamma * lambda_max(Lambda) exceeds 2, and Lambda grows
 *   without bound.  Two remedies, both documented in firmware/docs:
 *   1. Data weighting (Sec. 4.7.3): omega = 1 for the first
 *      2^forget_shift steps (beta = 1, exactly the thesis's sums), then
 *      exponential forgetting with beta = 1 - 2^-forget_shift, so the total
 *      data weight never exceeds N_w = 2^forget_shift and Lambda, lambda stay
 *      bounded by N_w max|k|^2 and N_w max|k phi|.
 *   2. Gains bounded separately (firmware/docs/learning.md has the proof):
 *      alpha lambda_max(Lambda) <= alpha tr(Lambda) < gamma <= 1 bounds the
 *      learning term, zeta_i sum_j w_ij <= 1/2 the consensus term, and
 *      together they make the step non-expansive in the swarm's largest
 *      parameter error max_i |a_i - a| (noise-free data).  The consensus
 *      gain is not scaled down as data accumulate, so what one robot has
 *      learned keeps reaching the others (Theorem 4.2, Fig. 4-7).
 *
 * Internally the basis is split as K_j = c_j g_j with g_j in [0, 1] (see
 * covctl/basis.h); Lambda and lambda are kept for g (Q2.30 and Q24 sums in
 * int64), and a-hat is kept in the thesis's units (Q16.16).
 *
 * The continuous-time controller of Sec. 4.8 (mode = COV_MODE_CONTINUOUS):
 * u = K (C_hat - p) (4.10), K = k_gain I, and the adaptation (4.13)/(4.22)
 * with its F term (4.12) and the projection (4.14), advanced by one step of
 * dt seconds.  Per robot, in this order:
 *   V_i, w_ij    as above, from the positions (w_ij only for neighbours
 *                with an a-hat)
 *   M, L, C_hat  the sums of the cell with the a-hat at the start of the
 *                step (cell_grid below), C_hat = L / M
 *   G            = sum_q K(q) (q - p)^T dq (m x 2), F = k_gain G G^T / M
 *   Lambda, lambda  one sample, omega = 1, under data_weight and
 *                forget_shift as in the discrete step (count units: the
 *                thesis's time-weighted Lambda is dt Lambda)
 *   a_hat        (I (1 + dt zeta d) + dt F + gamma dt^2 Lambda) a_hat+
 *                  = a_hat + gamma dt^2 lambda + dt zeta sum_j w_ij a_j,
 *                d = sum_j w_ij: backward Euler in the robot's own terms,
 *                the neighbours' a_j as broadcast at the start of the step;
 *                one m x m LDL^T solve; then a_hat+ = max(a_hat+, a_min)
 *   waypoint     C_hat + (p - C_hat) exp(-k_gain dt) (the exact flow of
 *                (4.10) for a frozen C_hat); centroid = C_hat
 * The step is unconditionally stable (the matrix is >= (1 + dt zeta d) I);
 * firmware/docs/learning.md has the argument and the fixed-point scaling.
 * law must be COV_LAW_LMS; nu is reported as 0.
 *
 * cell_grid (either mode): 0 sums the cell on the pitch lattice (above);
 * n in 2..COV_CELL_GRID_MAX sums it on the n x n grid of the cell's
 * axis-aligned bounding box (Sec. 4.8: n = 7), each rectangle with the area
 * element bbox area / n^2 and phi_hat at its midpoint, weighted by the
 * integration rule: COV_INTEGRATE_STRIPS the fraction of its width inside
 * the cell along its row's centre line (continuous in the positions),
 * COV_INTEGRATE_CENTRES 1 when its midpoint lies in the cell (boundary
 * included), else 0.  pitch_used is then 0 and grid_squares counts the
 * rectangles with a weight.
 */
#ifndef COVCTL_COVERAGE_H
#define COVCTL_COVERAGE_H

#include <stdint.h>

#include "covctl/basis.h"
#include "covctl/fixed.h"
#include "covctl/geometry.h"

#ifdef __cplusplus
extern "C" {
#endif

#ifndef COV_MAX_BASIS
#define COV_MAX_BASIS 16
#endif
#ifndef COV_MAX_NEIGHBOURS
#define COV_MAX_NEIGHBOURS 32
#endif
#ifndef COV_MAX_ENV_VERTS
#define COV_MAX_ENV_VERTS 16
#endif
/* Largest number of grid columns (rows) one cell may span; a cell that
 * spans more at pitch h is summed at pitch 2h, 4h, ... on the lattice
 * anchored at the same corner (flag COV_FLAG_GRID_COARSENED). */
#ifndef COV_GRID_MAX
#define COV_GRID_MAX 256
#endif

/* Seeds kept per basis and axis for the basis values along grid lines at
 * the configured pitch (cov_line_seeds_t); 18 cover an environment 256
 * lattice points wide.  Lines beyond the table compute their seeds as they
 * go (slower, same values). */
#ifndef COV_LINE_SEEDS
#define COV_LINE_SEEDS 18
#endif

#define COV_LAMBDA_LEN ((COV_MAX_BASIS * (COV_MAX_BASIS + 1)) / 2)

/* Edges of a cell shorter than this do not make a Voronoi neighbour (1 mm):
 * fixed-point and float rounding would otherwise disagree about cells that
 * only touch at a corner. */
#define COV_EDGE_EPS ((fx_t)66)

/* How the cell's mass and moments are summed over the lattice of pitch h
 * anchored at Q's lower-left bounding corner:
 *   COV_INTEGRATE_STRIPS   each lattice row (a strip of height h) contributes
 *                          the squares the cell covers along the strip's
 *                          centre line, the two end squares with the fraction
 *                          of them covered; the strips at the cell's top and
 *                          bottom count with the fraction of their height
 *                          inside the cell's y-extent (their line clamped into
 *                          it).  phi_hat is taken at square centres.  The sums
 *                          are continuous in the robots' positions, so two
 *                          implementations that differ by rounding stay
 *                          together in closed loop; the area of a rectangle
 *                          is exact.
 *                          The default.
 *   COV_INTEGRATE_CENTRES  the thesis's literal rule (Algorithm 1): whole
 *                          squares whose centres lie in V_i (boundary
 *                          included).  Jumps whenever an edge crosses a
 *                          centre (the "jagged trajectories" of Sec. 4.8.1). */
enum cov_integration {
    COV_INTEGRATE_STRIPS = 0,
    COV_INTEGRATE_CENTRES = 1
};

enum cov_weighting {
    COV_WEIGHT_BINARY = 0,
    COV_WEIGHT_EDGE_LENGTH = 1
};

/* The learning law (thesis Sec. 4.3, 4.7; firmware/docs/learning.md has the
 * discrete forms and why none of them can diverge).  g is the basis at the
 * robot, r = phi - K(p)^T a the prediction error of this step's sample,
 * omega its data weight (cov_data_weight):
 *   COV_LAW_LMS            (4.13), (4.22): the integral gradient law,
 *                          a += alpha (lambda - Lambda a),
 *                          alpha = gamma / (c0 + tr Lambda).  The default.
 *   COV_LAW_GRADIENT       (4.46): the integral and the instantaneous
 *                          gradient combined, a += alpha' (lambda - Lambda a
 *                          + omega K r), alpha' = gamma / (c0 + tr Lambda
 *                          + omega |K|^2)
 *   COV_LAW_LEAST_SQUARES  (4.55) with a regularised P: a += gamma P
 *                          (lambda - Lambda a + omega K r / 2),
 *                          P = (Lambda + omega K K^T / 2 + eps C^2)^-1,
 *                          C = diag(c_j), eps = 2^-COV_LS_EPS_SHIFT, solved
 *                          by an LDL^T factorisation each step (compiled in
 *                          when COV_WITH_LEAST_SQUARES is 1)
 *   COV_LAW_INSTANT        (4.45): the instantaneous gradient alone,
 *                          a += gamma omega K r / (c0 + omega |K|^2)
 * The consensus term and the projection are the same for every law. */
enum cov_law {
    COV_LAW_LMS = 0,
    COV_LAW_GRADIENT = 1,
    COV_LAW_LEAST_SQUARES = 2,
    COV_LAW_INSTANT = 3
};

/* Data weighting omega (Sec. 4.7.3), N_w = 2^forget_shift:
 *   COV_DATA_UNIFORM_FORGET  omega = 1 for the first N_w steps, then
 *                            forgetting beta = 1 - 1/N_w.  The default.
 *   COV_DATA_WINDOW          the square wave: omega = 1 for the first N_w
 *                            steps, 0 after (Lambda, lambda then stay fixed)
 *   COV_DATA_EXPONENTIAL     omega(t, tau) = beta^(t - tau) from the first
 *                            step (the forgetting factor of Sec. 4.7.3)
 *   COV_DATA_SPEED           omega = |p-dot|^2 "up to some fixed time, after
 *                            which it is zero": omega = min(1, |p - p_prev|^2
 *                            / s^2) for steps 1 .. N_w - 1 (0 at the first
 *                            step, which has no p_prev, and from step N_w
 *                            on), s the pitch in discrete mode and dt x 1 m/s
 *                            in continuous mode (there omega = min(1,
 *                            |p-dot|^2) with p-dot in m/s).  Capped at 1 so
 *                            a sample never weighs more than in the other
 *                            weightings (the bounds of learning.md hold). */
enum cov_data_weight {
    COV_DATA_UNIFORM_FORGET = 0,
    COV_DATA_WINDOW = 1,
    COV_DATA_EXPONENTIAL = 2,
    COV_DATA_SPEED = 3
};

/* The least-squares law factorises an m x m matrix on the stack of cov_step
 * (about 4 n (n + 1) + 20 n bytes, n = COV_MAX_BASIS: 540 for n = 9); a
 * build without it (0) refuses the law (COV_ERR_LAW). */
#ifndef COV_WITH_LEAST_SQUARES
#define COV_WITH_LEAST_SQUARES 1
#endif
/* The continuous mode and the cell grid (cell_grid > 0) are compiled in when
 * COV_WITH_CONTINUOUS is 1; a build without them (the SwarmBot node,
 * mk/node.mk) refuses the mode (COV_ERR_MODE) and a cell grid
 * (COV_ERR_CELL_GRID), and its cov_config_t has no dt, k_gain or derived
 * continuous-mode fields (mode and cell_grid remain, in what was padding). */
#ifndef COV_WITH_CONTINUOUS
#define COV_WITH_CONTINUOUS 1
#endif

/* Step modes (cov_config_t.mode). */
enum cov_mode {
    COV_MODE_DISCRETE = 0,   /* Algorithm 1 as above (the default) */
    COV_MODE_CONTINUOUS = 1  /* the controller of Sec. 4.8, one step of dt */
};

/* Largest cell grid (cell_grid = n: n x n points per cell). */
#define COV_CELL_GRID_MAX 16
/* Continuous mode: largest gamma (Q16.16), dt (Q16.16 s) and k_gain
 * (Q16.16 1/s). */
#define COV_CONT_GAMMA_MAX FX_FROM_INT(4096)
#define COV_CONT_DT_MAX FX_ONE
#define COV_CONT_K_MAX FX_FROM_INT(256)
/* Continuous mode or a cell grid: Q's bounding box at most this wide and
 * high (Q16.16 m), so that the cell moments fit their formats. */
#define COV_CONT_ENV_MAX FX_FROM_INT(256)

/* eps = 2^-COV_LS_EPS_SHIFT: the regularisation of the least-squares law in
 * units of one sample at a basis function's peak. */
#define COV_LS_EPS_SHIFT 4

/* Errors from cov_config_init and cov_step (the step changes nothing when it
 * returns an error). */
enum cov_error {
    COV_OK = 0,
    COV_ERR_NULL = 1,            /* a required pointer is NULL */
    COV_ERR_ENV_VERTS = 2,       /* n_env outside 3..COV_MAX_ENV_VERTS */
    COV_ERR_ENV_NOT_CONVEX = 3,  /* environment not convex, or zero area */
    COV_ERR_ENV_RANGE = 4,       /* a vertex beyond +/-8192 m */
    COV_ERR_BASIS_COUNT = 5,     /* m outside 1..COV_MAX_BASIS */
    COV_ERR_SIGMA = 6,           /* a sigma outside basis.h's range */
    COV_ERR_PITCH = 7,           /* pitch <= 0 or larger than Q */
    COV_ERR_GAIN = 8,            /* gamma outside [0, 1], or zeta < 0 */
    COV_ERR_AMIN = 9,            /* a_min <= 0 */
    COV_ERR_FORGET = 10,         /* forget_shift outside 1..20 */
    COV_ERR_WEIGHTING = 11,      /* unknown weighting */
    COV_ERR_NEIGHBOURS = 12,     /* more than COV_MAX_NEIGHBOURS given */
    COV_ERR_STATE = 13,          /* state not initialised for this config */
    COV_ERR_INTEGRATION = 14,    /* unknown integration rule */
    COV_ERR_POSITION = 15,       /* the robot is more than 4096 m from a vertex of Q
                                    (in x or y): outside the step's input range */
    COV_ERR_LAW = 16,            /* unknown law, or not compiled in */
    COV_ERR_DATA_WEIGHT = 17,    /* unknown data weighting */
    COV_ERR_MODE = 18,           /* unknown mode, or the continuous mode not compiled in */
    COV_ERR_DT = 19,             /* continuous mode: dt outside (0, COV_CONT_DT_MAX] */
    COV_ERR_K_GAIN = 20,         /* continuous mode: k_gain outside (0, COV_CONT_K_MAX] */
    COV_ERR_CELL_GRID = 21,      /* cell_grid not 0 or 2..COV_CELL_GRID_MAX, or a cell
                                    grid not compiled in */
    COV_ERR_CONT_RANGE = 22      /* continuous mode or a cell grid: Q wider or higher
                                    than COV_CONT_ENV_MAX; continuous mode: gamma dt^2,
                                    dt k_gain or dt zeta beyond the step's fixed-point
                                    range (firmware/docs/learning.md) */
};

/* Step flags (cov_output_t.flags): what happened, for telemetry. */
#define COV_FLAG_NO_NEIGHBOURS    (1U << 0)  /* no neighbours given */
#define COV_FLAG_NEIGH_COINCIDENT (1U << 1)  /* a neighbour at our position, ignored */
#define COV_FLAG_NEIGH_OUTSIDE    (1U << 2)  /* a neighbour outside Q (still used) */
#define COV_FLAG_OUTSIDE_ENV      (1U << 3)  /* the robot is outside Q */
#define COV_FLAG_EMPTY_CELL       (1U << 4)  /* V_i is empty: waypoint = closest point of Q */
#define COV_FLAG_ZERO_MASS        (1U << 5)  /* no grid mass: waypoint = area centroid of V_i */
#define COV_FLAG_GRID_COARSENED   (1U << 6)  /* cell summed at a multiple of the pitch */
#define COV_FLAG_NORMALISED       (1U << 7)  /* zeta sum w > 1/2: consensus gain capped */
#define COV_FLAG_SATURATED        (1U << 8)  /* a saturation occurred in this step */
#define COV_FLAG_POLY_OVERFLOW    (1U << 9)  /* cell exceeded GEO_MAX_VERTS (cannot
                                               happen with the default limits) */

/* Exact starting values of the recurrence that gives one basis's values
 * along one axis of the lattice at the configured pitch (see basis_line):
 * g = exp(-d^2 / 2 sigma^2) at lattice index p and the ratio r to the value
 * one step further out, for the points p = kc + 16 i (going up) and
 * p = kc - 1 - 16 i (going down) inside Q's lattice, kc the index nearest
 * the centre.  Filled by cov_config_init. */
typedef struct {
    int32_t n_lat;                 /* lattice indices 0..n_lat-1 cover Q */
    int32_t kc;                    /* lattice index nearest the centre */
    int32_t k_lo;                  /* support within 0..n_lat-1: k_lo..k_hi */
    int32_t k_hi;
    int32_t up0;                   /* first tabled i going up */
    int32_t down0;                 /* first tabled i going down */
    uint8_t n_up;                  /* tabled seeds going up (at [0, n_up)) */
    uint8_t n_down;                /* going down (at [n_up, n_up + n_down)) */
    fx30_t g[COV_LINE_SEEDS];      /* Q2.30 */
    fx30_t r[COV_LINE_SEEDS];      /* Q2.30 */
} cov_line_seeds_t;

typedef struct {
    /* set by the caller */
    uint16_t n_env;
    cov_vec_t env[COV_MAX_ENV_VERTS]; /* convex, either orientation */
    uint16_t m;
    cov_vec_t mu[COV_MAX_BASIS];
    fx_t sigma[COV_MAX_BASIS];
    fx_t gamma;          /* learning gain, Q16.16 ([0, 1]; continuous mode
                            [0, COV_CONT_GAMMA_MAX]) */
    fx_t zeta;           /* consensus gain, Q16.16 */
    fx_t a_min;          /* projection floor, Q16.16 (> 0) */
    fx_t pitch;          /* grid pitch h, Q16.16 m */
    uint8_t weighting;   /* enum cov_weighting */
    uint8_t forget_shift; /* N_w = 2^forget_shift steps of data weight */
    uint8_t integration;  /* enum cov_integration */
    uint8_t law;          /* enum cov_law */
    uint8_t data_weight;  /* enum cov_data_weight */
    uint8_t mode;         /* enum cov_mode */
    uint8_t cell_grid;    /* 0: the pitch lattice; n in 2..16: n x n points per cell */
#if COV_WITH_CONTINUOUS
    fx_t dt;              /* continuous mode: step length, Q16.16 s */
    fx_t k_gain;          /* continuous mode: K = k_gain I of (4.10), Q16.16 1/s */
#endif
    /* derived by cov_config_init */
    geo_poly_t q;        /* the environment, CCW, labels GEO_LABEL_ENV */
    cov_basis_t basis[COV_MAX_BASIS];
    cov_vec_t origin;    /* lattice corner: min x, min y of Q */
    /* The order in which the grid sums visit the bases: bases with the same
     * mu.x and sigma (the same values along the columns) are adjacent, and
     * new_x[i] is 1 when sum_order[i] starts such a group, so the column
     * work is done once per group. */
    uint8_t sum_order[COV_MAX_BASIS];
    uint8_t new_x[COV_MAX_BASIS];
    cov_line_seeds_t seeds[COV_MAX_BASIS][2]; /* [basis][axis: 0 x, 1 y] */
#if COV_WITH_CONTINUOUS
    /* continuous mode (0 in discrete mode): exact products of the gains */
    int64_t dt_k;        /* dt k_gain, Q32 */
    int64_t dt_zeta;     /* dt zeta, Q32 (1/m with edge-length weights) */
    int64_t gamma_dt2;   /* gamma dt^2, Q48 */
    fx30_t exp_kdt;      /* exp(-k_gain dt), Q2.30 */
#endif
    uint32_t magic;
} cov_config_t;

typedef struct {
    fx_t a_hat[COV_MAX_BASIS];        /* Q16.16, thesis units */
    int64_t Lambda[COV_LAMBDA_LEN];   /* sum omega g g^T, Q30, packed upper */
    int64_t lambda[COV_MAX_BASIS];    /* sum omega g phi, Q24 (a stopped robot's
                                         repeated sample must not accumulate
                                         a Q16 rounding: firmware/docs) */
    uint32_t steps;                   /* steps taken (saturates) */
    uint32_t sat;                     /* saturation events, ever */
    cov_vec_t prev_pos;               /* position at the last step (COV_DATA_SPEED) */
    uint32_t magic;
} cov_state_t;

typedef struct {
    cov_vec_t pos;                    /* Q16.16 m, as sensed */
    uint8_t has_ahat;                 /* 1 when a_hat below is valid */
    fx_t a_hat[COV_MAX_BASIS];        /* neighbour's estimate, Q16.16 */
} cov_neighbour_t;

typedef struct {
    geo_poly_t cell;                  /* V_i (absolute coordinates) */
    geo_poly_t local;                 /* V_i relative to the robot, scaled by 2^shift */
    uint32_t shift;                   /* local frame scale of this step */
    int32_t col_lo[COV_GRID_MAX];     /* per grid row: first column */
    int32_t col_hi[COV_GRID_MAX];     /* per grid row: last column */
    fx30_t frac_lo[COV_GRID_MAX];     /* per grid row: weight of the first square */
    fx30_t frac_hi[COV_GRID_MAX];     /* per grid row: weight of the last square */
    fx30_t frac_y[COV_GRID_MAX];      /* per grid row: covered fraction of the strip */
    int64_t pre[COV_GRID_MAX + 1];    /* prefix sums of g over columns */
    int64_t prex[COV_GRID_MAX + 1];   /* prefix sums of k g over columns */
    fx30_t gx[COV_GRID_MAX];          /* basis values along the columns */
    fx30_t gy[COV_GRID_MAX];          /* basis values along the rows */
    int32_t rs[COV_GRID_MAX];         /* per grid row: sum f_k g_k (Q30) >> 8 */
    int32_t rsx[COV_GRID_MAX];        /* per grid row: sum f_k k g_k (Q30) >> 16 */
    geo_poly_t tmp;
} cov_work_t;

typedef struct {
    cov_vec_t waypoint;               /* where to drive: the estimated centroid */
    cov_vec_t centroid;               /* L / M (equals waypoint unless a flag
                                         says otherwise) */
    int64_t mass;                     /* M in phi-units * m^2, Q32 (int64) */
    int64_t cell_area;                /* area of V_i, Q32 m^2 (int64) */
    uint32_t grid_squares;            /* grid centres inside V_i */
    fx_t pitch_used;                  /* pitch the sums used, Q16.16 m */
    uint32_t flags;                   /* COV_FLAG_* */
    uint16_t n_voronoi;               /* Voronoi neighbours among the inputs */
    uint8_t voronoi[COV_MAX_NEIGHBOURS]; /* 1 when input j is a Voronoi neighbour */
    fx_t weight[COV_MAX_NEIGHBOURS];  /* w_ij used for input j, Q16.16 */
    fx_t edge_len[COV_MAX_NEIGHBOURS]; /* shared edge length with input j, Q16.16 m */
    fx_t nu;                          /* tr/(c0 + tr) = alpha tr(Lambda) / gamma, Q16.16 (< 1);
                                         with the gradient laws tr includes omega |K|^2 */
    uint32_t sat_step;                /* saturations in this step */
} cov_output_t;

/* Validates the caller-set fields and fills the derived ones.  Returns
 * COV_OK or the first cov_error found; a config that failed must not be
 * used (cov_step rejects it with COV_ERR_STATE). */
int cov_config_init(cov_config_t *cfg);

/* Initial state (Algorithm 1): Lambda = 0, lambda = 0, a_hat = a_min. */
int cov_state_init(cov_state_t *st, const cov_config_t *cfg);

/* One step of Algorithm 1 for one robot; see the top of this file.
 * nb may be NULL when n_nb == 0.  Returns COV_OK or a cov_error, in which
 * case st and out are unchanged. */
int cov_step(const cov_config_t *cfg, cov_state_t *st, cov_work_t *work,
             cov_vec_t pos, fx_t phi, const cov_neighbour_t *nb, unsigned n_nb,
             cov_output_t *out);

/* The Voronoi cell and its estimated mass and centroid for a given a_hat,
 * without learning (used by cov_step; exposed for tests and telemetry). */
int cov_cell(const cov_config_t *cfg, cov_work_t *work, cov_vec_t pos,
             const fx_t *a_hat, const cov_neighbour_t *nb, unsigned n_nb,
             cov_output_t *out, uint32_t *sat);

/* phi_hat(q) = K(q)^T a_hat in Q16.16. */
fx_t cov_phi_hat(const cov_config_t *cfg, const fx_t *a_hat, cov_vec_t q,
                 uint32_t *sat);

#if COV_WITH_CONTINUOUS
/* The continuous step's linear solve (exposed for tests): A x = b for a
 * symmetric m x m matrix A >= I (packed upper triangle, row by row, Q32 in
 * int64, entries below 2^58) and b in Q16 (int64), x written over b in Q16,
 * by an L D L^T factorisation written over A.  Returns COV_OK,
 * COV_ERR_NULL or COV_ERR_BASIS_COUNT (m outside 1..COV_MAX_BASIS). */
int cov_spd_solve(unsigned m, int64_t *A, int64_t *x, uint32_t *sat);
#endif

#ifdef __cplusplus
}
#endif

#endif /* COVCTL_COVERAGE_H */
