/*
 * camera_internal.h - the interface between the camera_*.c modules of the
 * Algorithm 2 core; private to firmware/src (the API is covctl/camera.h).
 *
 *   camera_config.c    cam_config_init, cam_state_init
 *   camera_util.c      1/f~, field-of-view sizes (the integer helpers are
 *                      int_util.h's)
 *   camera_frame.c     per-step set-up: own field of view, the frame, Q and
 *                      the neighbours and Gaussian centres in it
 *   camera_lines.c     lattices on lines of the frame; the index ranges of
 *                      Q and of each neighbour on a line; breakpoints
 *   camera_point.c     point tests (in Q, covered by neighbours) and the
 *                      mixing g(S) with its memo
 *   camera_phi.c       phi at frame points and at absolute points
 *   camera_boundary.c  the boundary sums (circle points, rectangle edges)
 *   camera_area.c      the area sum (rows of squares)
 *   camera_step.c      cam_gradient, cam_step, the step rule
 *
 * Frame coordinates are int64 with F = 16 + frame_shift fractional bits,
 * |coordinate| <= 2^29 for everything that can matter (cam_config_init
 * checks the bound), so differences fit in 2^30, products in 2^60 and sums
 * of two products in 2^61.
 */
#ifndef COVCTL_CAMERA_INTERNAL_H
#define COVCTL_CAMERA_INTERNAL_H

#include <stdint.h>

#include "covctl/camera.h"
#include "covctl/fixed_trig.h"

#include "int_util.h"

#define CAM_MAGIC 0x43414D32U /* "CAM2" */

/* 2 pi and pi in Q60, 1.0 in Q32 and Q30 */
#define CAM_TWO_PI_Q60 ((int64_t)7244019458077122842LL)
#define CAM_PI_Q60 ((int64_t)3622009729038561421LL)
#define CAM_ONE_Q32 ((int64_t)1 << 32)
#define CAM_ONE_Q30 ((int64_t)1 << 30)

/* u_k = round((2k + 1 - n) num / den), k = 0..n-1: points spaced 2 num / den
 * symmetrically about 0 (a row of squares or of boundary points). */
typedef struct {
    int32_t n;
    int64_t num;
    int64_t den;
} cam_lattice_t;

/* One entry memo of g(S) (S = sum of 1/f~ of the cameras covering a point). */
typedef struct {
    int64_t s;
    int64_t v;
    int valid;
} cam_memo_t;

/* What one step works with. */
typedef struct {
    const cam_config_t *cfg;
    cam_work_t *w;
    uint32_t *sat;
    unsigned F;          /* frame fractional bits */
    unsigned s;          /* frame_shift */
    int rect;
    cov_vec_t c;         /* own centre, Q16.16 */
    fx_t z;              /* own height (clamped), Q16.16 */
    fx_angle_t psi;      /* own yaw, binary angle (0 for a circle) */
    fx30_t cs;           /* cos, sin of psi */
    fx30_t sn;
    int64_t r;           /* circle radius, F bits */
    int64_t h1;          /* rectangle half sizes, F bits */
    int64_t h2;
    int64_t r48[2];      /* the same sizes z tan(theta) in Q48 (lengths and
                            areas are formed from these, to 2^-32 relative) */
    int64_t inv_fi;      /* own 1 / f~, Q32 */
    cam_memo_t memo_g;   /* g(S + inv_fi) */
    cam_memo_t memo_d;   /* g(S + inv_fi) - g(S) */
} cam_ctx_t;

/* ------------------------------------------------------------ helpers */

/* round(2^64 / f) for f >= 2^16 (1 / f~ in Q32 from f~ in Q32). */
int64_t cam_recip_q32(int64_t f_q32);
/* 1 / f~ at height z (Q16.16), Q32. */
int64_t cam_inv_f(const cam_config_t *cfg, fx_t z, uint32_t *sat);
/* Field-of-view size at height z in F bits: radius (circle) or half sizes. */
int64_t cam_half_size(const cam_config_t *cfg, fx_t z, unsigned which, unsigned F);
/* z clamped to [z_min, z_max]; *clamped set to 1 when it was outside. */
fx_t cam_clamp_z(const cam_config_t *cfg, fx_t z, int *clamped);

/* ------------------------------------------------------------ frame */

/* Per-step set-up of ctx from the own pose and the neighbours (fills
 * ctx and w: Q, neighbours and Gaussian centres in the frame).  Returns 0
 * when the field of view's bounding box misses Q's (nothing to do). */
int cam_frame_setup(cam_ctx_t *ctx, const cam_pose_t *own, const cam_pose_t *nb,
                    unsigned n_nb, cam_output_t *out);

/* ------------------------------------------------------------ lines */

int64_t cam_lat_pos(const cam_lattice_t *l, int32_t k);
/* Smallest k in [0, n] with u_k >= x (n: none). */
int32_t cam_lat_first_geq(const cam_lattice_t *l, int64_t x);
/* Largest k in [-1, n - 1] with u_k <= x (-1: none). */
int32_t cam_lat_last_leq(const cam_lattice_t *l, int64_t x);

/* Index ranges of the lattice points of the line {frame coordinate
 * `axis ^ 1` == wv} (axis 0: points (u_k, wv); axis 1: (wv, u_k)) that lie
 * in Q, into w->q_lo / q_hi; returns their number. */
unsigned cam_line_env(cam_ctx_t *ctx, int axis, int64_t wv, const cam_lattice_t *lat);

/* Index range of the lattice points of that line inside neighbour j's field
 * of view: 1 and [*lo, *hi] when non-empty, else 0. */
int cam_line_nb(const cam_ctx_t *ctx, unsigned j, int axis, int64_t wv,
                const cam_lattice_t *lat, int32_t *lo, int32_t *hi);

/* Calls fn for every maximal run [k_a, k_b] of lattice indices within
 * [k0, k1] that lies in Q and is covered by one set of neighbours, with S =
 * the sum of their 1/f~ (Q32).  Returns the number of indices in Q. */
typedef void (*cam_run_fn)(cam_ctx_t *ctx, void *acc, int32_t k_a, int32_t k_b, int64_t s);
uint32_t cam_line_runs(cam_ctx_t *ctx, int axis, int64_t wv, const cam_lattice_t *lat,
                       int32_t k0, int32_t k1, cam_run_fn fn, void *acc);

/* ------------------------------------------------------------ points */

/* 1 when frame point (x, y) lies in Q (closed). */
int cam_point_in_env(const cam_ctx_t *ctx, int64_t x, int64_t y);
/* Sum of 1/f~ (Q32) over the neighbours whose (closed) circle contains
 * (x, y).  Only for circular fields of view. */
int64_t cam_point_nb_sum(const cam_ctx_t *ctx, int64_t x, int64_t y);
/* g(S + inv_fi) in Q30 (memoised). */
int64_t cam_g_own(cam_ctx_t *ctx, int64_t s);
/* g(S + inv_fi) - g(S) in Q30, <= 0 (memoised). */
int64_t cam_g_diff(cam_ctx_t *ctx, int64_t s);

/* ------------------------------------------------------------ phi */

/* phi at frame point (x, y), Q24. */
int64_t cam_phi_frame(const cam_ctx_t *ctx, int64_t x, int64_t y);
/* round(a b / 2^shift) for 0 <= a < 2^36, 0 <= b < 2^31, 16 <= shift <= 46,
 * in 64-bit arithmetic (b split in two 15-bit halves). */
int64_t cam_mul_pos(int64_t a, int64_t b, unsigned shift);
/* phi at an absolute point (Q16.16 m), Q24. */
int64_t cam_phi_abs(const cam_config_t *cfg, cov_vec_t q, uint32_t *sat);

/* ------------------------------------------------------------ sums */

/* The boundary sums into out->boundary (Q32) and the boundary counts. */
void cam_boundary_sums(cam_ctx_t *ctx, cam_output_t *out);
/* The area sum into out->area (Q32, < 0) and the square counts. */
void cam_area_sum(cam_ctx_t *ctx, cam_output_t *out);

#endif /* COVCTL_CAMERA_INTERNAL_H */
