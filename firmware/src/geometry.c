/* Convex polygon clipping, area, centroid and grid-row spans in Q16.16. */
#include "covctl/geometry.h"

#include "int_util.h"

static int64_t cross3(cov_vec_t o, cov_vec_t a, cov_vec_t b)
{
    int64_t ax = (int64_t)a.x - o.x;
    int64_t ay = (int64_t)a.y - o.y;
    int64_t bx = (int64_t)b.x - o.x;
    int64_t by = (int64_t)b.y - o.y;
    return ax * by - ay * bx;
}

int64_t geo_cross(cov_vec_t o, cov_vec_t a, cov_vec_t b)
{
    return cross3(o, a, b);
}

/* Number of sign changes, cyclically, of an edge-direction component
 * (x when axis == 0, else y), skipping edges where it is zero. */
static unsigned direction_flips(const cov_vec_t *v, unsigned n, int axis)
{
    unsigned k;
    unsigned flips = 0;
    int first = 0;
    int prev = 0;

    for (k = 0; k < n; k++) {
        cov_vec_t a = v[k];
        cov_vec_t b = v[(k + 1U) % n];
        int64_t d = (axis == 0) ? (int64_t)b.x - a.x : (int64_t)b.y - a.y;
        int s = (d > 0) ? 1 : ((d < 0) ? -1 : 0);
        if (s == 0) {
            continue;
        }
        if (prev == 0) {
            first = s;
        } else if (s != prev) {
            flips++;
        }
        prev = s;
    }
    if (prev != 0 && first != prev) {
        flips++;
    }
    return flips;
}

int geo_convexity(const cov_vec_t *v, unsigned n)
{
    unsigned k;
    int sign = 0;
    int64_t area2 = 0;

    if (v == 0 || n < 3U) {
        return 0;
    }
    for (k = 0; k < n; k++) {
        cov_vec_t a = v[k];
        cov_vec_t b = v[(k + 1U) % n];
        cov_vec_t c = v[(k + 2U) % n];
        int64_t cr;
        if (a.x == b.x && a.y == b.y) {
            return 0;
        }
        cr = cross3(a, b, c);
        if (cr != 0) {
            int s = (cr > 0) ? 1 : -1;
            if (sign != 0 && s != sign) {
                return 0;
            }
            sign = s;
        }
        area2 += (int64_t)a.x * b.y - (int64_t)b.x * a.y;
    }
    if (sign == 0 || area2 == 0 || (area2 > 0) != (sign > 0)) {
        return 0;
    }
    /* Turning the same way at every vertex is not enough: a star polygon
     * does too, but winds more than once.  A simple convex polygon's edge
     * directions change sign at most twice in x and twice in y. */
    if (direction_flips(v, n, 0) > 2U || direction_flips(v, n, 1) > 2U) {
        return 0;
    }
    return sign;
}

static int64_t dot_q32(cov_vec_t d, cov_vec_t q)
{
    return (int64_t)d.x * q.x + (int64_t)d.y * q.y;
}

/* Point a + t (b - a) where t = fa / (fa - fb), fa and fb of opposite
 * signs (or fb == 0). */
static cov_vec_t edge_point(cov_vec_t a, cov_vec_t b, int64_t fa, int64_t fb,
                            uint32_t *sat)
{
    int64_t num = fa;
    int64_t den = fa - fb;
    int64_t t;
    int64_t dx;
    int64_t dy;
    cov_vec_t r;
    int sh;

    if (den < 0) {
        num = -num;
        den = -den;
    }
    if (num < 0) {
        num = 0;
    }
    if (num > den) {
        num = den;
    }
    sh = int_bit_length((uint64_t)den) - 32;
    if (sh > 0) {
        num >>= sh;
        den >>= sh;
        if (den == 0) {
            den = 1;
        }
    }
    t = fx_div64(num * ((int64_t)1 << 30), den, sat); /* Q30 in [0, 1] */
    dx = (int64_t)b.x - a.x;
    dy = (int64_t)b.y - a.y;
    r.x = fx_sat32((int64_t)a.x + fx_rshift_round(dx * t, 30U), sat);
    r.y = fx_sat32((int64_t)a.y + fx_rshift_round(dy * t, 30U), sat);
    return r;
}

static int emit(geo_poly_t *out, cov_vec_t v, int16_t label)
{
    if (out->n > 0U) {
        cov_vec_t last = out->v[out->n - 1U];
        if (last.x == v.x && last.y == v.y) {
            /* Coincident vertex (clip line through a vertex): keep the
             * label of the later edge. */
            out->label[out->n - 1U] = label;
            return GEO_OK;
        }
    }
    if (out->n >= GEO_MAX_VERTS) {
        return GEO_ERR_TOO_MANY;
    }
    out->v[out->n] = v;
    out->label[out->n] = label;
    out->n++;
    return GEO_OK;
}

int geo_clip(const geo_poly_t *in, geo_poly_t *out, cov_vec_t d, int64_t off,
             int16_t label, uint32_t *sat)
{
    unsigned k;
    unsigned n = in->n;
    int rc = GEO_OK;
    int64_t f0;
    int64_t fa;

    out->n = 0;
    f0 = (n > 0U) ? dot_q32(d, in->v[0]) - off : 0;
    fa = f0;
    for (k = 0; k < n && rc == GEO_OK; k++) {
        /* each vertex's side of the line is evaluated once */
        unsigned kb = (k + 1U == n) ? 0U : k + 1U;
        cov_vec_t a = in->v[k];
        cov_vec_t b = in->v[kb];
        int16_t la = in->label[k];
        int64_t fb = (kb == 0U) ? f0 : dot_q32(d, b) - off;
        if (fa <= 0) {
            rc = emit(out, a, la);
            if (rc == GEO_OK && fb > 0 && fa < 0) {
                rc = emit(out, edge_point(a, b, fa, fb, sat), label);
            } else if (rc == GEO_OK && fb > 0 && fa == 0) {
                /* leaving exactly at a: the edge from a runs along the clip
                 * line only if the next kept vertex is on it; label a's
                 * outgoing edge as the clip edge. */
                out->label[out->n - 1U] = label;
            }
        } else if (fb < 0) {
            rc = emit(out, edge_point(a, b, fa, fb, sat), la);
        }
        fa = fb;
    }
    if (rc != GEO_OK) {
        out->n = 0;
        return rc;
    }
    /* Close: a duplicate of the first vertex at the end collapses. */
    while (out->n > 1U && out->v[0].x == out->v[out->n - 1U].x &&
           out->v[0].y == out->v[out->n - 1U].y) {
        out->n--;
    }
    if (out->n < 3U || geo_area2(out) <= 0) {
        out->n = 0;
    }
    return GEO_OK;
}

int64_t geo_area2(const geo_poly_t *p)
{
    unsigned k;
    int64_t s = 0;
    cov_vec_t o;

    if (p->n < 3U) {
        return 0;
    }
    o = p->v[0];
    for (k = 1; k + 1U < p->n; k++) {
        s += cross3(o, p->v[k], p->v[k + 1U]);
    }
    return s;
}

cov_vec_t geo_centroid(const geo_poly_t *p, uint32_t *sat)
{
    cov_vec_t c = {0, 0};
    cov_vec_t o;
    unsigned k;
    int64_t a2 = 0;
    int64_t sx = 0;
    int64_t sy = 0;

    if (p->n == 0U) {
        return c;
    }
    o = p->v[0];
    for (k = 1; k + 1U < p->n; k++) {
        int64_t cr = cross3(o, p->v[k], p->v[k + 1U]);
        /* triangle centroid offset * 3 = (v_k - o) + (v_k+1 - o) */
        int64_t tx = (int64_t)p->v[k].x - o.x + ((int64_t)p->v[k + 1U].x - o.x);
        int64_t ty = (int64_t)p->v[k].y - o.y + ((int64_t)p->v[k + 1U].y - o.y);
        a2 += cr;
        /* cr is Q32 (< 2^62 for small polygons); scale to keep the products
         * in range: cr >> 16 is Q16. */
        sx += fx_rshift_round(cr, 16U) * tx;
        sy += fx_rshift_round(cr, 16U) * ty;
    }
    if (a2 == 0) {
        int64_t mx = 0;
        int64_t my = 0;
        for (k = 0; k < p->n; k++) {
            mx += p->v[k].x;
            my += p->v[k].y;
        }
        c.x = (fx_t)(mx / (int64_t)p->n);
        c.y = (fx_t)(my / (int64_t)p->n);
        return c;
    }
    /* centroid - o = sum(cr * t) / (3 * a2); sx is Q32 (Q16 * Q16), a2 Q32 */
    c.x = fx_sat32((int64_t)o.x + fx_div64(sx, 3 * fx_rshift_round(a2, 16U), sat), sat);
    c.y = fx_sat32((int64_t)o.y + fx_div64(sy, 3 * fx_rshift_round(a2, 16U), sat), sat);
    return c;
}

int geo_row_span(const geo_poly_t *p, fx_t y, fx_t *xl, fx_t *xr, uint32_t *sat)
{
    unsigned k;
    int found = 0;
    fx_t lo = FX_MAX;
    fx_t hi = FX_MIN;

    for (k = 0; k < p->n; k++) {
        cov_vec_t a = p->v[k];
        cov_vec_t b = p->v[(k + 1U) % p->n];
        fx_t x;
        if ((a.y > y && b.y > y) || (a.y < y && b.y < y)) {
            continue;
        }
        if (a.y == b.y) {
            /* horizontal edge on the line: both ends count */
            if (a.x < lo) {
                lo = a.x;
            }
            if (a.x > hi) {
                hi = a.x;
            }
            if (b.x < lo) {
                lo = b.x;
            }
            if (b.x > hi) {
                hi = b.x;
            }
            found = 1;
            continue;
        }
        x = fx_sat32((int64_t)a.x + fx_div64(((int64_t)b.x - a.x) * ((int64_t)y - a.y),
                                             (int64_t)b.y - a.y, sat),
                     sat);
        if (x < lo) {
            lo = x;
        }
        if (x > hi) {
            hi = x;
        }
        found = 1;
    }
    if (found) {
        *xl = lo;
        *xr = hi;
    }
    return found;
}

int geo_contains(const geo_poly_t *p, cov_vec_t q)
{
    unsigned k;
    if (p->n < 3U) {
        return 0;
    }
    for (k = 0; k < p->n; k++) {
        if (cross3(p->v[k], p->v[(k + 1U == p->n) ? 0U : k + 1U], q) < 0) {
            return 0;
        }
    }
    return 1;
}

cov_vec_t geo_closest_point(const geo_poly_t *p, cov_vec_t q, uint32_t *sat)
{
    unsigned k;
    cov_vec_t best = q;
    uint64_t best_d2 = UINT64_MAX;

    if (p->n == 0U || geo_contains(p, q)) {
        return q;
    }
    for (k = 0; k < p->n; k++) {
        cov_vec_t a = p->v[k];
        cov_vec_t b = p->v[(k + 1U) % p->n];
        int64_t ex = (int64_t)b.x - a.x;
        int64_t ey = (int64_t)b.y - a.y;
        int64_t wx = (int64_t)q.x - a.x;
        int64_t wy = (int64_t)q.y - a.y;
        int64_t len2 = ex * ex + ey * ey;
        int64_t proj = ex * wx + ey * wy;
        cov_vec_t c;
        int64_t dx;
        int64_t dy;
        uint64_t d2;
        if (len2 == 0 || proj <= 0) {
            c = a;
        } else if (proj >= len2) {
            c = b;
        } else {
            c = edge_point(a, b, proj, proj - len2, sat);
        }
        dx = (int64_t)q.x - c.x;
        dy = (int64_t)q.y - c.y;
        d2 = (uint64_t)(dx * dx) + (uint64_t)(dy * dy);
        if (d2 < best_d2) {
            best_d2 = d2;
            best = c;
        }
    }
    return best;
}

fx_t geo_edge_length(const geo_poly_t *p, unsigned k)
{
    cov_vec_t a = p->v[k];
    cov_vec_t b = p->v[(k + 1U) % p->n];
    int64_t dx = (int64_t)b.x - a.x;
    int64_t dy = (int64_t)b.y - a.y;
    uint64_t d2 = (uint64_t)(dx * dx) + (uint64_t)(dy * dy);
    uint64_t r = fx_isqrt64(d2);
    if (d2 - r * r > r) {
        r++;
    }
    return (r > (uint64_t)INT32_MAX) ? FX_MAX : (fx_t)r;
}
