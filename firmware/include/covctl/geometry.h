/*
 * covctl/geometry.h - convex polygons in Q16.16 metres.
 *
 * What it promises:
 *   - Points are Q16.16 metres (cov_vec_t).  Cross and dot products are
 *     exact in int64 (Q32.32) while |x| and |y| stay below 8192 m; callers
 *     keep coordinates small by working relative to the robot (the coverage
 *     step does).
 *   - Polygons are stored counter-clockwise with at most GEO_MAX_VERTS
 *     vertices.  Every edge carries a label (the edge from v[k] to v[k+1]
 *     has label[k]): GEO_LABEL_ENV for an edge of the environment, or the
 *     index of the neighbour whose bisector made it.  Labels survive
 *     clipping, so a Voronoi cell knows which neighbour each edge faces.
 *   - Clipping a convex polygon with a half-plane gives a convex polygon (or
 *     an empty one); it never writes past GEO_MAX_VERTS: a polygon that
 *     would exceed it is reported with GEO_ERR_TOO_MANY.
 *   - Intersection points are rounded to the nearest LSB; the parameter t
 *     along an edge is computed with at least 31 significant bits.
 */
#ifndef COVCTL_GEOMETRY_H
#define COVCTL_GEOMETRY_H

#include <stdint.h>

#include "covctl/fixed.h"

#ifdef __cplusplus
extern "C" {
#endif

#ifndef GEO_MAX_VERTS
#define GEO_MAX_VERTS 56
#endif

#define GEO_LABEL_ENV ((int16_t)-1)

typedef struct {
    fx_t x;
    fx_t y;
} cov_vec_t;

typedef struct {
    uint16_t n;
    cov_vec_t v[GEO_MAX_VERTS];
    int16_t label[GEO_MAX_VERTS];
} geo_poly_t;

enum {
    GEO_OK = 0,
    GEO_ERR_TOO_MANY = 1
};

/* Orientation of a polygon given as n vertices:
 * +1 strictly convex-or-collinear and counter-clockwise with positive area,
 * -1 the same but clockwise, 0 not convex, self-intersecting or zero area.
 * Repeated consecutive vertices make it 0. */
int geo_convexity(const cov_vec_t *v, unsigned n);

/* (a - o) x (b - o) in Q32.32. */
int64_t geo_cross(cov_vec_t o, cov_vec_t a, cov_vec_t b);

/* Keeps the part of convex polygon in where d.q <= off (d in Q16.16,
 * off in Q32.32), writing it to out (out != in).  New edges along the line
 * get label `label`.  Returns GEO_OK or GEO_ERR_TOO_MANY (out then empty). */
int geo_clip(const geo_poly_t *in, geo_poly_t *out, cov_vec_t d, int64_t off,
             int16_t label, uint32_t *sat);

/* Twice the signed area in Q32.32 (positive for counter-clockwise). */
int64_t geo_area2(const geo_poly_t *p);

/* Area centroid.  For a polygon of zero area, the mean of its vertices
 * (and (0, 0) for an empty polygon). */
cov_vec_t geo_centroid(const geo_poly_t *p, uint32_t *sat);

/* Intersection of the horizontal line y with convex polygon p: returns 1
 * and [xl, xr] when the line meets it (boundary included), else 0. */
int geo_row_span(const geo_poly_t *p, fx_t y, fx_t *xl, fx_t *xr,
                 uint32_t *sat);

/* 1 when q is inside or on the boundary of convex CCW polygon p. */
int geo_contains(const geo_poly_t *p, cov_vec_t q);

/* The point of convex CCW polygon p closest to q (q itself when inside). */
cov_vec_t geo_closest_point(const geo_poly_t *p, cov_vec_t q, uint32_t *sat);

/* Length of edge k (from v[k] to v[k+1 mod n]) in Q16.16. */
fx_t geo_edge_length(const geo_poly_t *p, unsigned k);

#ifdef __cplusplus
}
#endif

#endif /* COVCTL_GEOMETRY_H */
