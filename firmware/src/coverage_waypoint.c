/* Algorithm 1 core: the estimated centroid C = L / M of the cell and the
 * waypoint, and the waypoint when there is no mass to take a centroid of. */
#include "coverage_internal.h"

#include "int_util.h"

void cov_waypoint_empty(const cov_config_t *cfg, cov_vec_t pos, cov_output_t *out,
                        uint32_t *sat)
{
    out->flags |= COV_FLAG_EMPTY_CELL;
    out->centroid = geo_closest_point(&cfg->q, pos, sat);
    out->waypoint = out->centroid;
}

void cov_waypoint_zero_mass(const cov_work_t *w, cov_output_t *out, uint32_t *sat)
{
    out->flags |= COV_FLAG_ZERO_MASS;
    out->centroid = geo_centroid(&w->cell, sat);
    out->waypoint = out->centroid;
}

void cov_waypoint_centroid(const cov_config_t *cfg, fx_t h, int64_t kmin, int64_t rlo, int64_t M,
                           int64_t LX, int64_t LY, cov_output_t *out, uint32_t *sat)
{
    /* mean column and row offsets, Q16, in [0, nc) and [0, nr) */
    int sh = int_bit_length((uint64_t)M) - 38;
    int64_t den = M;
    int64_t nx = LX;
    int64_t ny = LY;
    int64_t mx;
    int64_t my;
    if (sh > 0) {
        den = fx_rshift_round(den, (unsigned)sh);
        nx = fx_rshift_round(nx, (unsigned)sh);
        ny = fx_rshift_round(ny, (unsigned)sh);
    }
    mx = fx_div64(nx * 65536, den, sat);
    my = fx_div64(ny * 65536, den, sat);
    out->centroid.x = fx_sat32((int64_t)cov_lattice_centre(cfg->origin.x, h, kmin, sat) +
                                   fx_mul64_shift(mx, h, 16U, sat),
                               sat);
    out->centroid.y = fx_sat32((int64_t)cov_lattice_centre(cfg->origin.y, h, rlo, sat) +
                                   fx_mul64_shift(my, h, 16U, sat),
                               sat);
    out->waypoint = out->centroid;
}
