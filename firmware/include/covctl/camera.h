/*
 * covctl/camera.h - Algorithm 2: gradient descent on the information-per-
 * pixel cost for hovering quad-rotors with downward cameras (thesis Sec. 6.3,
 * Theorems 6.1 and 6.3), one step per call for one robot.
 *
 * All state is caller-owned: a configuration shared by the swarm
 * (cam_config_t, validated once by cam_config_init), one cam_state_t per
 * robot (its step memory), and a scratch cam_work_t that may be shared
 * between robots stepped one after another.  No I/O, no heap, no recursion,
 * no floating point.  The float64 reference is hil/reference/camera*.py and
 * firmware/docs/camera-reference.md describes its equations; this core
 * computes the same discretised sums (tests/firmware/test_camera_equivalence.py).
 *
 * State p_i: centre c_i = (x, y) of the field of view and height z_i
 * (CAM_FOV_CIRCLE, Theorem 6.1), plus the yaw psi_i for CAM_FOV_RECT
 * (Theorem 6.3, half-angles theta1 along the camera's first axis, which
 * points psi counter-clockwise from East, and theta2 across it).  Metres,
 * radians, East-North frame.
 *
 * Units: prior units (camera-reference.md, "Units").  Every area per pixel
 * is divided by the prior w, so the configuration holds a~ = a / w (1/m^2)
 * and w~ = 1; f~_j = a~ (z_j - b)^2, g = (sum 1/f~_j + 1)^-1 in (0, 1],
 * and the outputs are dH/dp / w: the same directions and equilibria as in
 * SI units, with values of order one (H~ is an area in m^2).
 *
 * One step (cam_step) for robot i with pose p_i and the poses of the other
 * robots (all of them, or only those whose fields of view meet its own,
 * Remark 6.3: the result is the same):
 *
 *   boundary  Q ∩ ∂B_i as points: the circle cut into M = max(16,
 *             ceil(2 pi r / dq)) equal arcs, each rectangle edge into
 *             max(4, ceil(L / dq)) equal pieces; a point at the middle of
 *             each piece carries the piece's length.  Points outside Q are
 *             dropped.
 *   area      Q ∩ B_i as squares: circle, the lattice c_i + (k + 1/2) pitch
 *             (k = -K..K-1, K = max(1, ceil(r / pitch))) clipped to the
 *             disc by the centre test, each square's area set to
 *             pi r^2 / (number of squares in the disc); rectangle, the
 *             exact tiling by ceil(2 h1 / pitch) x ceil(2 h2 / pitch)
 *             cells aligned with the camera.  Squares whose centre is
 *             outside Q are dropped.
 *   mixing    g_q = (sum_{j in N_q} 1/f~_j + 1)^-1 (6.5), g_q,i without i
 *             (6.8); a boundary point of B_i belongs to B_i, the other
 *             fields of view are closed sets; Q is closed too.
 *   gradient  (6.9)-(6.10) and (6.19)-(6.21) with the corrected signs:
 *               dH/dc   = sum_bnd (g_q - g_q,i) phi (dq/dc . n) len
 *               dH/dz   = sum_bnd (g_q - g_q,i) phi (dq/dz . n) len - area
 *               dH/dpsi = sum_bnd (g_q - g_q,i) phi (dq/dpsi . n) len
 *               area    = sum_cells 2 g_q^2 / (a~ (b - z_i)^3) phi cell_area
 *             with dq/dc . n = n (circle) or R(psi)^T n_k (edge k),
 *             dq/dz . n = tan(theta) or tan(theta)^T |n_k| (typo 2 of
 *             camera-reference.md), dq/dpsi . n = -(q - c)^T R(psi+pi/2)^T
 *             n_k (typo 3).  area < 0 (b < z), so -area pulls down.
 *   step      the reference's StepRule with its GainState: the gain k is
 *             multiplied by adapt_up when the new gradient agrees with the
 *             previous one (dot product >= 0) and by adapt_down when it
 *             reverses, kept in [gain_min, gain_max] (fixed when both
 *             factors are 1); the translational step is min(max_step,
 *             k |grad_xyz|) along -grad_xyz, the yaw step -k dH/dpsi
 *             clipped to +-max_yaw_step; then z is clamped to
 *             [z_min, z_max] and psi wrapped to [-pi, pi].  The adaptive
 *             defaults trade strict descent for speed; gain = gain_max =
 *             0.1 is the conservative choice (see cam_config_t).
 *   waypoint  p_i + step.
 *
 * How it is computed (and why it agrees with the float reference to
 * rounding): everything happens in the robot's own camera frame (origin
 * c_i, axes rotated by psi_i; the identity for a circle) with coordinates
 * in int64 at F = 16 + frame_shift fractional bits, frame_shift chosen at
 * config time as large as the environment and field-of-view sizes allow
 * (F = 24, 6e-8 m, for the thesis arena).  The squares lie on lines (rows)
 * of that frame, and so do the rectangle's edges: on each line the parts
 * inside Q (from exact crossings with Q's edges), inside each neighbour's
 * field of view (exact integer square roots for circles, exact rational
 * bounds for rectangles) and inside B_i are index ranges, so g changes only
 * at a few breakpoints per line and each membership decision is exact for
 * the lattice points' coordinates.  The circle's boundary points are
 * tested one by one (exact integer point-in-polygon).  A membership can
 * then differ from the reference's only where a point lies within about
 * 1e-8 m of a boundary.  Cost: O(rows x (edges + neighbours) + boundary
 * points x (edges + neighbours)), plus one exp per square per Gaussian of
 * phi when phi is not constant.
 *
 * Heights: a pose below z_min or above z_max (own or neighbour) is used at
 * the clamped height (flags CAM_FLAG_Z_CLAMPED, CAM_FLAG_NEIGH_Z_CLAMPED);
 * inside the limits the formats below cannot overflow (checked by
 * cam_config_init).  Limits of the step rule and clamped inputs are
 * reported by flags; an arithmetic saturation (a value leaving its format,
 * which the checked ranges exclude) is clamped and counted in sat_step.
 *
 * Formats (firmware/docs/formats.md, "Algorithm 2"): poses, vertices,
 * lengths and parameters Q16.16 (metres, radians, 1/m^2 for a~); gradient
 * components, boundary and area integrals Q31.32 in int64 (prior units:
 * m for c and z, m^2 for psi); gains Q16.16.
 */
#ifndef COVCTL_CAMERA_H
#define COVCTL_CAMERA_H

#include <stdint.h>

#include "covctl/fixed.h"
#include "covctl/geometry.h"

#ifdef __cplusplus
extern "C" {
#endif

#ifndef CAM_MAX_POLYS
#define CAM_MAX_POLYS 4
#endif
#ifndef CAM_MAX_POLY_VERTS
#define CAM_MAX_POLY_VERTS 16
#endif
#define CAM_MAX_ENV_VERTS (CAM_MAX_POLYS * CAM_MAX_POLY_VERTS)
#ifndef CAM_MAX_NEIGHBOURS
#define CAM_MAX_NEIGHBOURS 32
#endif
#ifndef CAM_MAX_BASIS
#define CAM_MAX_BASIS 8
#endif
/* Largest number of rows (and of squares per row) of B_i at z_max:
 * 2K (circle) or ceil(2 h / pitch) (rectangle). */
#ifndef CAM_MAX_LINE_CELLS
#define CAM_MAX_LINE_CELLS 1024
#endif
/* Largest number of boundary points of B_i at z_max (all edges). */
#ifndef CAM_MAX_BOUNDARY
#define CAM_MAX_BOUNDARY 16384
#endif
/* Index ranges of Q on one line: per polygon at most V/2 crossing
 * intervals, V edges lying on the line and V vertices on it. */
#define CAM_LINE_RANGES (CAM_MAX_POLYS * (CAM_MAX_POLY_VERTS / 2 + 2 * CAM_MAX_POLY_VERTS))
#define CAM_LINE_BREAKS (2 * (CAM_LINE_RANGES + CAM_MAX_NEIGHBOURS) + 2)

/* Largest phi (constant plus the peaks of the Gaussians), 1/m^2 units of
 * the caller's choosing: keeps (g_q - g_q,i) phi below 2^12 in Q30 sums. */
#define CAM_PHI_MAX FX_FROM_INT(4096)

enum cam_fov {
    CAM_FOV_CIRCLE = 0,
    CAM_FOV_RECT = 1
};

/* Errors from cam_config_init, cam_state_init and cam_step (a failed step
 * changes neither the state nor the output). */
enum cam_error {
    CAM_OK = 0,
    CAM_ERR_NULL = 1,          /* a required pointer is NULL */
    CAM_ERR_FOV = 2,           /* unknown field-of-view type */
    CAM_ERR_POLY_COUNT = 3,    /* n_polys outside 1..CAM_MAX_POLYS */
    CAM_ERR_POLY_VERTS = 4,    /* a polygon with fewer than 3 or more than
                                  CAM_MAX_POLY_VERTS vertices */
    CAM_ERR_POLY_RANGE = 5,    /* a vertex beyond +-16384 m */
    CAM_ERR_POLY_NOT_SIMPLE = 6, /* a polygon self-intersects, repeats a
                                    vertex or has zero area */
    CAM_ERR_CAMERA = 7,        /* a_w <= 0 or b < 0 */
    CAM_ERR_THETA = 8,         /* a half-angle outside (0, 80 deg] */
    CAM_ERR_HEIGHTS = 9,       /* need b < z_min < z_max */
    CAM_ERR_AREA_RANGE = 10,   /* f~ = a~ (z - b)^2 leaves [2^-16, 2^20]
                                  on [z_min, z_max] */
    CAM_ERR_PHI = 11,          /* phi: c0 < 0, a weight < 0, a centre
                                  beyond +-16384 m, phi == 0,
                                  n_basis > CAM_MAX_BASIS or the peak sum
                                  above CAM_PHI_MAX */
    CAM_ERR_SIGMA = 12,        /* a sigma outside [CAM_SIGMA_MIN, CAM_SIGMA_MAX] */
    CAM_ERR_DISC = 13,         /* dq or pitch <= 0, or too many points or
                                  squares at z_max (CAM_MAX_BOUNDARY,
                                  CAM_MAX_LINE_CELLS) */
    CAM_ERR_RULE = 14,         /* step rule: gain < 0, max_step <= 0,
                                  max_yaw_step outside (0, pi], adapt_down outside
                                  (0, 1], adapt_up < 1, gain bounds not
                                  0 < gain_min <= gain_max */
    CAM_ERR_FRAME = 15,        /* environment plus fields of view too large
                                  for the camera frame (~8 km) */
    CAM_ERR_NEIGHBOURS = 16,   /* more than CAM_MAX_NEIGHBOURS given */
    CAM_ERR_STATE = 17         /* config or state not initialised */
};

/* Step flags (cam_output_t.flags). */
#define CAM_FLAG_NO_NEIGHBOURS    (1U << 0)  /* no neighbour given */
#define CAM_FLAG_NEIGH_IGNORED    (1U << 1)  /* a neighbour's field of view is
                                               far from ours: no effect */
#define CAM_FLAG_Z_CLAMPED        (1U << 2)  /* own height outside the limits,
                                               used clamped */
#define CAM_FLAG_NEIGH_Z_CLAMPED  (1U << 3)  /* a neighbour's height clamped */
#define CAM_FLAG_OUTSIDE_Q        (1U << 4)  /* Q ∩ B_i empty: zero gradient */
#define CAM_FLAG_STEP_LIMITED     (1U << 5)  /* k |grad| > max_step */
#define CAM_FLAG_YAW_LIMITED      (1U << 6)  /* yaw step clipped */
#define CAM_FLAG_Z_LIMITED        (1U << 7)  /* waypoint height clamped */
#define CAM_FLAG_GAIN_UP          (1U << 8)  /* gain multiplied by adapt_up */
#define CAM_FLAG_GAIN_DOWN        (1U << 9)  /* gain multiplied by adapt_down */
#define CAM_FLAG_EMPTY_LATTICE    (1U << 10) /* no square centre in the disc:
                                               one square at c_i (reference rule) */
#define CAM_FLAG_SATURATED        (1U << 11) /* a saturation in this step */

/* Smallest and largest sigma of a Gaussian of phi (Q16.16 m): 2 mm .. 1000 m
 * (the range of covctl/basis.h). */
#define CAM_SIGMA_MIN ((fx_t)131)
#define CAM_SIGMA_MAX FX_FROM_INT(1000)

/* One Gaussian of phi as the core evaluates it: w_j K_j(q) =
 * peak exp(-|q - mu_j|^2 inv2s2), zero where |q - mu_j|^2 >= cut2 (22 times
 * 2 sigma^2, where exp is below half an LSB of Q2.30, as in basis.h). */
typedef struct {
    int64_t inv2s2;                   /* 1 / (2 sigma^2), Q32 per m^2 */
    int64_t cut2;                     /* 44 sigma^2, Q32 m^2 */
    int64_t cut_lin;                  /* floor(sqrt(cut2)) + 1, Q16.16 m */
    int64_t peak;                     /* w_j / (2 pi sigma_j^2), Q24 */
    int64_t inv_sigma;                /* 1 / sigma per frame unit, Q(59 - F + F)
                                         = 2^59 / (sigma 2^F): d / sigma in Q28
                                         is (d_frame inv_sigma) >> 31 */
} cam_gauss_t;

/* A robot's pose: c (Q16.16 m), z (Q16.16 m), psi (Q16.16 rad, any value;
 * ignored for a circular field of view). */
typedef struct {
    cov_vec_t c;
    fx_t z;
    fx_t psi;
} cam_pose_t;

typedef struct {
    /* ---- set by the caller */
    uint8_t fov;                      /* enum cam_fov */
    uint8_t n_polys;                  /* 1..CAM_MAX_POLYS simple polygons,
                                         Q is their union (nonconvex and
                                         disconnected allowed) */
    uint8_t n_verts[CAM_MAX_POLYS];   /* 3..CAM_MAX_POLY_VERTS each */
    cov_vec_t verts[CAM_MAX_POLYS][CAM_MAX_POLY_VERTS]; /* Q16.16 m, either
                                                           orientation */
    fx_t a_w;                         /* a~ = a / w, 1/m^2 (thesis: 1) */
    fx_t b;                           /* focal length, m (thesis: 0.01) */
    fx_t theta[2];                    /* half-angles, rad; circle: theta[0] */
    fx_t phi_c0;                      /* phi = c0 + sum_j w_j K_j(q) (4.57) */
    uint8_t n_basis;                  /* 0..CAM_MAX_BASIS Gaussians */
    cov_vec_t mu[CAM_MAX_BASIS];      /* centres, Q16.16 m */
    fx_t sigma[CAM_MAX_BASIS];        /* widths, Q16.16 m */
    fx_t weight[CAM_MAX_BASIS];       /* w_j >= 0, Q16.16 */
    fx_t dq;                          /* boundary spacing, m (0.01) */
    fx_t pitch;                       /* square side, m (0.02); rounded down
                                         to an even number of LSB */
    /* Step rule (the reference's StepRule; see "step" above).  The
     * recommended defaults, gain 0.2 adapted x1.1 / x0.5 within [0.02, 1],
     * are fast but do not guarantee descent: robots stepping together with
     * grown gains can overshoot the joint minimum (bounded, followed by a
     * gain decrease; once on the thesis's Sec. 6.4 run, +2.4e-4 of
     * H~ ~ 2.4).  The conservative rule gain = gain_max = 0.1 (same factors)
     * keeps every rise of H within the discretisation bound gain_max e^2
     * (e the gradient's discretisation error, <= 2 dq) on the Sec. 6.4
     * runs, measured, not proven, at the price of a slower first stage
     * (~123 instead of ~35 updates).  Fixed gains (adapt_up = adapt_down =
     * 1) down to 0.05 oscillate where a field of view is tangent to Q's
     * edge and exceed that bound.  camera-reference.md, "Which step rule
     * guarantees descent", has the measurements. */
    fx_t gain;                        /* initial k, m per m of gradient */
    fx_t max_step;                    /* m per update */
    fx_t max_yaw_step;                /* rad per update, <= pi */
    fx_t z_min;                       /* m */
    fx_t z_max;                       /* m */
    fx_t adapt_up;                    /* >= 1 */
    fx_t adapt_down;                  /* in (0, 1] */
    fx_t gain_min;                    /* > 0 */
    fx_t gain_max;                    /* >= gain_min */
    /* ---- derived by cam_config_init */
    uint8_t frame_shift;              /* F = 16 + frame_shift */
    uint8_t phi_constant;             /* 1 when n_basis == 0 */
    uint8_t adaptive;                 /* 0 when adapt_up == adapt_down == 1 */
    int64_t tan_q32[2];               /* tan(theta), Q31.32 */
    int64_t ext_tan_q32;              /* half extent of the field of view's
                                         bounding box per metre of height */
    cov_vec_t bb_lo;                  /* bounding box of Q, Q16.16 */
    cov_vec_t bb_hi;
    cam_gauss_t gauss[CAM_MAX_BASIS];
    uint32_t magic;
} cam_config_t;

typedef struct {
    fx_t gain;                        /* current gain k (GainState.gain) */
    uint8_t has_last;                 /* 1 once a gradient is stored */
    int64_t last_grad[4];             /* previous gradient (GainState.last_grad),
                                         Q31.32 prior units */
    uint32_t steps;                   /* steps taken (saturates) */
    uint32_t sat;                     /* saturation events, ever */
    uint32_t magic;
} cam_state_t;

/* A neighbour as seen from robot i in its camera frame (filled per step). */
typedef struct {
    int64_t dx;                       /* centre, frame units */
    int64_t dy;
    int64_t r2;                       /* circle: radius^2, 2F bits */
    int64_t r;                        /* circle: radius, F bits */
    int64_t h1;                       /* rectangle: half sizes << 30 (F+30 bits) */
    int64_t h2;
    fx30_t cs;                        /* rectangle: cos, sin of psi_j - psi_i */
    fx30_t sn;
    int64_t inv_f;                    /* 1 / f~_j, Q32 */
} cam_nb_frame_t;

typedef struct {
    int64_t ex[CAM_MAX_ENV_VERTS];    /* Q's vertices in the frame */
    int64_t ey[CAM_MAX_ENV_VERTS];
    int64_t mx[CAM_MAX_BASIS];        /* Gaussian centres in the frame */
    int64_t my[CAM_MAX_BASIS];
    cam_nb_frame_t nb[CAM_MAX_NEIGHBOURS];
    uint16_t n_nb;                    /* neighbours that can matter */
    /* per line */
    int64_t cr_lo[CAM_MAX_POLY_VERTS]; /* crossings: floor and ceil */
    int64_t cr_hi[CAM_MAX_POLY_VERTS];
    int32_t q_lo[CAM_LINE_RANGES];    /* index ranges inside Q */
    int32_t q_hi[CAM_LINE_RANGES];
    int32_t n_lo[CAM_MAX_NEIGHBOURS]; /* index ranges inside neighbours */
    int32_t n_hi[CAM_MAX_NEIGHBOURS];
    uint8_t n_idx[CAM_MAX_NEIGHBOURS]; /* which neighbour each range is */
    int32_t brk[CAM_LINE_BREAKS];     /* breakpoints */
} cam_work_t;

typedef struct {
    int64_t grad[4];                  /* dH~/dp_i: x, y, z (m), psi (m^2), Q31.32 */
    int64_t boundary[4];              /* the boundary sums of the four rows */
    int64_t area;                     /* the area sum (< 0), enters grad[2]
                                         with a minus sign, Q31.32 m */
    cam_pose_t waypoint;              /* the next pose (Algorithm 2) */
    fx_t gain_used;                   /* k applied this step */
    fx_t step_len;                    /* translational step length, m */
    uint32_t n_boundary;              /* boundary points of B_i */
    uint32_t n_boundary_in;           /* of those, in Q */
    uint32_t n_cells;                 /* squares of B_i */
    uint32_t n_cells_in;              /* of those, with the centre in Q */
    uint16_t n_used;                  /* neighbours that can matter */
    uint32_t flags;                   /* CAM_FLAG_* */
    uint32_t sat_step;                /* saturations in this step */
} cam_output_t;

/* Validates the caller-set fields and fills the derived ones.  Returns
 * CAM_OK or the first cam_error found; a config that failed must not be
 * used (cam_step rejects it with CAM_ERR_STATE). */
int cam_config_init(cam_config_t *cfg);

/* The state before the first update (GainState.initial): gain = cfg gain,
 * no stored gradient. */
int cam_state_init(cam_state_t *st, const cam_config_t *cfg);

/* The gradient of robot `own` given the other robots' poses, without the
 * step: fills grad, boundary, area, the counts, n_used, flags (those of the
 * gradient) and sat_step of out; waypoint, gain_used and step_len are set
 * to the pose unchanged and 0.  nb may be NULL when n_nb == 0. */
int cam_gradient(const cam_config_t *cfg, cam_work_t *work, const cam_pose_t *own,
                 const cam_pose_t *nb, unsigned n_nb, cam_output_t *out);

/* One step of Algorithm 2 for one robot: cam_gradient, then the gain
 * adaptation and the step rule (see the top of this file).  Returns CAM_OK
 * or a cam_error, in which case st and out are unchanged. */
int cam_step(const cam_config_t *cfg, cam_state_t *st, cam_work_t *work,
             const cam_pose_t *own, const cam_pose_t *nb, unsigned n_nb,
             cam_output_t *out);

/* phi(q) at a point (Q16.16 m), in Q16.16: for telemetry and tests. */
fx_t cam_phi(const cam_config_t *cfg, cov_vec_t q, uint32_t *sat);

#ifdef __cplusplus
}
#endif

#endif /* COVCTL_CAMERA_H */
