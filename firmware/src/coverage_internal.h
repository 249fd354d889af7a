/*
 * coverage_internal.h - the parts of the Algorithm 1 core and how they call
 * one another; private to firmware/src (the API is covctl/coverage.h).
 *
 *   coverage.c           cov_step, cov_cell, cov_phi_hat: the order of a step
 *   coverage_config.c    cov_config_init: validation and the derived fields
 *   coverage_lines.c     basis values along the lattice lines (line seeds)
 *   coverage_cell.c      V_i: the local frame, clipping by the bisectors, the
 *                        Voronoi neighbours, their weights, the cell's area
 *   coverage_rows.c      which lattice squares of V_i count, with what
 *                        weight (the strip and centre rules), row by row
 *   coverage_grid.c      the phi_hat-weighted sums M, L over those squares
 *   coverage_waypoint.c  centroid and waypoint from the sums, the fallbacks
 *   coverage_learning.c  the learning law: Lambda, lambda, the a-hat update
 *                        with consensus and projection; cov_state_init
 *   coverage_cellgrid.c  the cell grid rule (cell_grid > 0): sums at the
 *                        midpoints of the cell's bounding box
 *   coverage_continuous.c  the continuous mode of Sec. 4.8: its
 *                        configuration, the F term, the implicit a-hat step
 *                        (LDL^T solve) and the exponential waypoint
 *
 * A step (cov_step) is cov_cell_geometry, then cov_learn (which reads the
 * Voronoi neighbours and weights the geometry found), then cov_cell_sums
 * with the updated a-hat.  In the continuous mode it is
 * cov_step_continuous: cov_cell_geometry, cov_cell_sums with the a-hat of
 * the start of the step (and the cell's moments), then the data and the
 * implicit a-hat step.  Every function counts saturations in *sat (which
 * may be NULL where the public API allows it).
 */
#ifndef COVCTL_COVERAGE_INTERNAL_H
#define COVCTL_COVERAGE_INTERNAL_H

#include <stdint.h>

#include "covctl/coverage.h"

#define COV_MAGIC 0x434F5631U /* "COV1": cov_config_t and cov_state_t are initialised */

/* The cell is computed in a local frame: coordinates relative to the robot,
 * scaled up by 2^shift (Q(16+shift) metres), with shift chosen per step as
 * large as possible (at most LOCAL_SHIFT_MAX) while every environment vertex
 * stays within 2^28.  This keeps every product exact in int64 and gives
 * vertices a resolution of 2^-(16+shift) m (1.5e-8 m in a 2.44 m arena)
 * instead of Q16.16's 1.5e-5 m, so cell areas and strip ends are accurate
 * even for small cells. */
#define LOCAL_SHIFT_MAX 12
#define LOCAL_ENV_LIMIT ((int64_t)1 << 28)
#define LOCAL_NEIGH_LIMIT ((int64_t)1 << 30)

/* round(v / 2^s) for v >= 0 (fx_rshift_round's result, without the sign
 * branch), 1 <= s <= 62. */
static inline int64_t cov_shr_round_pos(int64_t v, unsigned s)
{
    return (int64_t)(((uint64_t)v + ((uint64_t)1 << (s - 1U))) >> s);
}

/* b_j = c_j a_j in Q24 phi units (the peak height of basis j).  Q24, not
 * Q16: with a small a_min and a wide basis, b_j is ~0.01 and Q16 would cost
 * 1e-3 relative. */
static inline int64_t cov_peak(const cov_config_t *cfg, const fx_t *a_hat, unsigned j,
                               uint32_t *sat)
{
    return fx_mul64_shift(cfg->basis[j].c, a_hat[j], 24U, sat);
}

/* ---------------------------------------------------------------- coverage_lines.c */

/* The line seeds of every basis on both axes of the lattice at cfg->pitch
 * (the pitch already validated; the bounding box of Q in xmin..ymax). */
void cov_seeds_init(cov_config_t *cfg, fx_t xmin, fx_t xmax, fx_t ymin, fx_t ymax);

/* g_j at the centres of lattice squares k0 .. k0 + n - 1 (pitch h) along
 * axis (0 x, 1 y) into out[0..n-1]: from the seeds at the configured pitch,
 * else by basis_line. */
void cov_grid_line(const cov_config_t *cfg, unsigned j, int axis, fx_t h, int64_t k0,
                   unsigned n, fx30_t *out, uint32_t *sat);

/* ---------------------------------------------------------------- coverage_cell.c */

/* 1 when pos lies within 2^28 LSB (4096 m) of every vertex of Q in x and y,
 * so that the local frame holds it (the step's documented input range). */
int cov_position_in_range(const cov_config_t *cfg, cov_vec_t pos);

/* V_i: Q clipped by the bisector of every neighbour, in the local frame
 * (w->local, w->shift), and in absolute Q16.16 (w->cell).  Fills the flags,
 * edge lengths, Voronoi neighbours, weights and the cell area in out. */
void cov_cell_geometry(const cov_config_t *cfg, cov_work_t *w, cov_vec_t pos,
                       const cov_neighbour_t *nb, unsigned n_nb, cov_output_t *out,
                       uint32_t *sat);

/* ---------------------------------------------------------------- coverage_rows.c */

/* Index range [*klo, *khi] of lattice centres corner + (k + 1/2) h inside
 * [lo, hi]. */
void cov_lattice_range(fx_t corner, fx_t h, fx_t lo, fx_t hi, int64_t *klo, int64_t *khi);

/* Index of the lattice square [corner + k h, corner + (k + 1) h) holding x. */
int64_t cov_square_of(fx_t corner, fx_t h, fx_t x);

/* corner + (k + 1/2) h, saturated to Q16.16. */
fx_t cov_lattice_centre(fx_t corner, fx_t h, int64_t k, uint32_t *sat);

/* The row tables of w (col_lo, col_hi, frac_lo, frac_hi, frac_y) for the
 * cell w->local's rows rlo .. rlo + nr - 1 of the lattice of pitch h at
 * corner (local frame), by cfg->integration's rule; returns the number of
 * squares with non-zero weight, *kmin, *kmax the column range. */
uint32_t cov_row_spans(const cov_config_t *cfg, cov_work_t *w, cov_vec_t corner, fx_t h,
                       int64_t rlo, unsigned nr, fx_t ymin, fx_t ymax, int64_t *kmin,
                       int64_t *kmax, uint32_t *sat);

/* ---------------------------------------------------------------- coverage_grid.c */

/* The cell's moments per basis in g units, over the points the cell sums
 * use, each with its weight f_q (strip fractions; 1 for the cell grid) and
 * area element dq:
 *   s[j]  = sum_q f_q g_j(q) dq             Q32 m^2
 *   gx[j] = sum_q f_q g_j(q) (q_x - p_x) dq  Q32 m^3 (gy[j] likewise)
 * (the thesis's G_j = c_j (gx[j], gy[j])).  All 0 for an empty cell or one
 * with no points; not meaningful when the step flags zero mass (the
 * continuous step then has no F term). */
typedef struct {
    int64_t s[COV_MAX_BASIS];
    int64_t gx[COV_MAX_BASIS];
    int64_t gy[COV_MAX_BASIS];
} cov_moments_t;

/* out->mass, centroid, waypoint, grid_squares, pitch_used from the cell in
 * w (cov_cell_geometry's) and a_hat, by the pitch lattice or, when
 * cfg->cell_grid > 0, the cell grid; with mom non-NULL, also the moments. */
void cov_cell_sums(const cov_config_t *cfg, cov_work_t *w, cov_vec_t pos, const fx_t *a_hat,
                   cov_output_t *out, cov_moments_t *mom, uint32_t *sat);

/* ---------------------------------------------------------------- coverage_cellgrid.c */

#if COV_WITH_CONTINUOUS
/* cov_cell_sums by the cell grid rule (cfg->cell_grid = n >= 2): the cell
 * w->local is not empty. */
void cov_cell_grid_sums(const cov_config_t *cfg, cov_work_t *w, cov_vec_t pos,
                        const fx_t *a_hat, cov_output_t *out, cov_moments_t *mom,
                        uint32_t *sat);
#endif

/* ---------------------------------------------------------------- coverage_waypoint.c */

/* V_i is empty: flag COV_FLAG_EMPTY_CELL, waypoint = the point of Q
 * closest to pos. */
void cov_waypoint_empty(const cov_config_t *cfg, cov_vec_t pos, cov_output_t *out,
                        uint32_t *sat);

/* No grid mass: flag COV_FLAG_ZERO_MASS, waypoint = the area centroid of
 * V_i (w->cell). */
void cov_waypoint_zero_mass(const cov_work_t *w, cov_output_t *out, uint32_t *sat);

/* Centroid and waypoint L / M from the sums over the lattice of pitch h:
 * M > 0 (Q24 phi per square), LX, LY its moments in column and row offsets
 * from the square (kmin, rlo) (Q24 phi x squares). */
void cov_waypoint_centroid(const cov_config_t *cfg, fx_t h, int64_t kmin, int64_t rlo, int64_t M,
                           int64_t LX, int64_t LY, cov_output_t *out, uint32_t *sat);

/* ---------------------------------------------------------------- coverage_learning.c */

/* One step of the learning law (see covctl/coverage.h) for the robot at pos
 * with measurement phi: data weighting, Lambda and lambda, the gain
 * normalisation nu, the a-hat update with the consensus term over the
 * Voronoi neighbours that have an a-hat, the projection onto a_min.
 * Reads out->voronoi and out->weight (cov_cell_geometry's); writes st,
 * out->nu and COV_FLAG_NORMALISED in out->flags. */
void cov_learn(const cov_config_t *cfg, cov_state_t *st, cov_vec_t pos, fx_t phi,
               const cov_neighbour_t *nb, unsigned n_nb, cov_output_t *out, uint32_t *sat);

#if COV_WITH_CONTINUOUS
/* The data part of a step: forgetting and this sample g (the basis shapes at
 * the robot pos) with measurement phi into Lambda, lambda, by
 * cfg->data_weight; pos becomes st->prev_pos.  Returns omega, the sample's
 * weight in Q16.16 (0 .. FX_ONE).  Does not count the step.  (Private to
 * coverage_learning.c in a build without the continuous mode.) */
fx_t cov_learn_data(const cov_config_t *cfg, cov_state_t *st, cov_vec_t pos, const fx30_t *g,
                    fx_t phi, uint32_t *sat);
#endif

/* A sample's product p (g_j g_k or g_j phi) weighted by omega (Q16.16, 0 ..
 * FX_ONE) in p's format: p itself at omega = 1 (the unweighted sums exactly
 * as before the speed weighting), else round(p omega / 2^16) in 128 bits. */
static inline int64_t cov_weighted(int64_t p, fx_t omega, uint32_t *sat)
{
    return (omega == FX_ONE) ? p : fx_mul64_shift(p, omega, 16U, sat);
}

/* 1 when cov_learn_data forgets before adding this step's sample: from the
 * first step (exponential weighting), or once N_w = 2^forget_shift steps are
 * in (uniform, then forgetting). */
static inline int cov_data_forgets(const cov_config_t *cfg, const cov_state_t *st)
{
    int in_window = st->steps < ((uint32_t)1 << cfg->forget_shift);
    return (cfg->data_weight == COV_DATA_EXPONENTIAL) ||
           (cfg->data_weight == COV_DATA_UNIFORM_FORGET && !in_window);
}

/* The axis-aligned bounding box of a polygon with n >= 1 vertices. */
static inline void cov_bounds(const geo_poly_t *c, cov_vec_t *lo, cov_vec_t *hi)
{
    unsigned k;
    *lo = c->v[0];
    *hi = c->v[0];
    for (k = 1; k < c->n; k++) {
        lo->x = (c->v[k].x < lo->x) ? c->v[k].x : lo->x;
        hi->x = (c->v[k].x > hi->x) ? c->v[k].x : hi->x;
        lo->y = (c->v[k].y < lo->y) ? c->v[k].y : lo->y;
        hi->y = (c->v[k].y > hi->y) ? c->v[k].y : hi->y;
    }
}

/* Packed upper-triangle index of (j, k), j <= k, for m bases. */
static inline unsigned cov_lam_index(unsigned m, unsigned j, unsigned k)
{
    return j * (2U * m - j + 1U) / 2U + (k - j);
}

/* 2^62 / round(v / 2^sh) for v > 0, sh = max(0, bitlen(v) - 31): the
 * normalised reciprocal, 1 / v = result 2^-(62 + sh) with >= 31 significant
 * bits. */
int64_t cov_norm_recip(int64_t v, unsigned *sh, uint32_t *sat);

/* ---------------------------------------------------------------- coverage_continuous.c */

/* The continuous mode's and the cell grid's fields of cfg (the rest already
 * validated, the bases initialised): validates them and fills the derived
 * ones.  Returns COV_OK or the first cov_error found. */
int cov_continuous_config(cov_config_t *cfg, fx_t width, fx_t height);

#if COV_WITH_CONTINUOUS
/* One step of the continuous mode (inputs already checked; see
 * covctl/coverage.h). */
void cov_step_continuous(const cov_config_t *cfg, cov_state_t *st, cov_work_t *work,
                         cov_vec_t pos, fx_t phi, const cov_neighbour_t *nb, unsigned n_nb,
                         cov_output_t *out, uint32_t *sat);
#endif

#endif /* COVCTL_COVERAGE_INTERNAL_H */
