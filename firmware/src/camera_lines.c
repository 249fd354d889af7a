/* Algorithm 2 core: lattices on lines of the camera frame, and the index
 * ranges of Q and of the neighbours' fields of view on a line.
 *
 * A line is {frame coordinate w == wv} with the lattice along the other
 * coordinate t: axis 0 is a row (points (u_k, wv)), axis 1 a column (points
 * (wv, u_k)).  Lattice positions are integers (frame units), so "u_k in a
 * closed interval [lo, hi] of reals" is "u_k in [ceil lo, floor hi]", and
 * every interval below is formed with exact integer floor and ceiling: the
 * membership of each lattice point is decided exactly for its coordinates.
 */
#include "camera_internal.h"

#define FAR ((int64_t)1 << 40) /* beyond any lattice position (< 2^30) */

/* ---------------------------------------------------------------- lattice */

int64_t cam_lat_pos(const cam_lattice_t *l, int32_t k)
{
    int64_t v = (2 * (int64_t)k + 1 - l->n) * l->num;
    if (l->den == 1) {
        return v;
    }
    return fx_div64(v, l->den, 0);
}

int32_t cam_lat_first_geq(const cam_lattice_t *l, int64_t x)
{
    int64_t est;
    int32_t k;
    if (x > FAR) {
        x = FAR;
    }
    if (x < -FAR) {
        x = -FAR;
    }
    /* u_k >= x  <=>  k >= (x den / num + n - 1) / 2, up to rounding */
    est = int_floor_div(int_floor_div(x * l->den, l->num) + l->n - 1, 2);
    if (est < 0) {
        est = 0;
    }
    if (est > l->n) {
        est = l->n;
    }
    k = (int32_t)est;
    while (k > 0 && cam_lat_pos(l, k - 1) >= x) {
        k--;
    }
    while (k < l->n && cam_lat_pos(l, k) < x) {
        k++;
    }
    return k;
}

int32_t cam_lat_last_leq(const cam_lattice_t *l, int64_t x)
{
    if (x >= FAR) {
        return l->n - 1;
    }
    return cam_lat_first_geq(l, x + 1) - 1;
}

/* ---------------------------------------------------------------- Q on a line */

typedef struct {
    cam_work_t *w;
    const cam_lattice_t *lat;
    unsigned n;
} ranges_t;

static void add_range(ranges_t *r, int64_t lo, int64_t hi)
{
    int32_t a = cam_lat_first_geq(r->lat, lo);
    int32_t b = cam_lat_last_leq(r->lat, hi);
    if (a <= b && r->n < CAM_LINE_RANGES) {
        r->w->q_lo[r->n] = a;
        r->w->q_hi[r->n] = b;
        r->n++;
    }
}

/* Crossing of edge (a, b) with the line, as floor and ceiling, inserted in
 * order of the floor. */
static void add_crossing(cam_work_t *w, unsigned *nc, int64_t at, int64_t aw, int64_t bt,
                         int64_t bw, int64_t wv)
{
    int64_t num = (wv - aw) * (bt - at);
    int64_t den = bw - aw;
    int64_t fl;
    int64_t ce;
    unsigned i;
    if (den < 0) {
        num = -num;
        den = -den;
    }
    fl = at + int_floor_div(num, den);
    ce = at + int_ceil_div(num, den);
    i = *nc;
    while (i > 0U && w->cr_lo[i - 1U] > fl) {
        w->cr_lo[i] = w->cr_lo[i - 1U];
        w->cr_hi[i] = w->cr_hi[i - 1U];
        i--;
    }
    w->cr_lo[i] = fl;
    w->cr_hi[i] = ce;
    (*nc)++;
}

static void polygon_on_line(const cam_ctx_t *ctx, ranges_t *r, unsigned p, int axis,
                            int64_t wv)
{
    cam_work_t *w = ctx->w;
    unsigned n = ctx->cfg->n_verts[p];
    unsigned base = p * CAM_MAX_POLY_VERTS;
    const int64_t *vt = (axis == 0) ? w->ex : w->ey; /* along the line */
    const int64_t *vw = (axis == 0) ? w->ey : w->ex; /* across */
    unsigned nc = 0U;
    unsigned k;
    for (k = 0; k < n; k++) {
        unsigned ia = base + k;
        unsigned ib = base + ((k + 1U == n) ? 0U : k + 1U);
        int64_t at = vt[ia];
        int64_t aw = vw[ia];
        int64_t bt = vt[ib];
        int64_t bw = vw[ib];
        if (aw == wv) {
            add_range(r, at, at); /* a vertex on the line is in Q */
            if (bw == wv) {
                /* an edge along the line */
                add_range(r, (at < bt) ? at : bt, (at < bt) ? bt : at);
                continue;
            }
        }
        if ((aw > wv) != (bw > wv)) {
            add_crossing(w, &nc, at, aw, bt, bw, wv);
        }
    }
    /* the half-open rule gives an even number of crossings; consecutive
     * pairs bound the parts inside */
    for (k = 0; k + 1U < nc; k += 2U) {
        add_range(r, w->cr_hi[k], w->cr_lo[k + 1U]);
    }
}

unsigned cam_line_env(cam_ctx_t *ctx, int axis, int64_t wv, const cam_lattice_t *lat)
{
    ranges_t r;
    unsigned p;
    r.w = ctx->w;
    r.lat = lat;
    r.n = 0U;
    for (p = 0; p < ctx->cfg->n_polys; p++) {
        polygon_on_line(ctx, &r, p, axis, wv);
    }
    return r.n;
}

/* ---------------------------------------------------------------- neighbours */

/* The integers t with |a t + b| <= h, as [*lo, *hi] (possibly +-FAR);
 * returns 0 when there are none. */
static int solve_abs(int64_t a, int64_t b, int64_t h, int64_t *lo, int64_t *hi)
{
    if (a == 0) {
        *lo = -FAR;
        *hi = FAR;
        return int_abs64(b) <= h;
    }
    if (a > 0) {
        *lo = int_ceil_div(-h - b, a);
        *hi = int_floor_div(h - b, a);
    } else {
        *lo = int_ceil_div(h - b, a);
        *hi = int_floor_div(-h - b, a);
    }
    return *lo <= *hi;
}

int cam_line_nb(const cam_ctx_t *ctx, unsigned j, int axis, int64_t wv,
                const cam_lattice_t *lat, int32_t *lo, int32_t *hi)
{
    const cam_nb_frame_t *n = &ctx->w->nb[j];
    int64_t tlo;
    int64_t thi;
    if (!ctx->rect) {
        int64_t dt = (axis == 0) ? n->dx : n->dy;
        int64_t dw = (axis == 0) ? n->dy : n->dx;
        int64_t e = wv - dw;
        int64_t r2 = n->r2 - e * e;
        int64_t half;
        if (int_abs64(e) > n->r || r2 < 0) {
            return 0;
        }
        /* (t - dt)^2 <= r2 for integer t  <=>  |t - dt| <= floor(sqrt(r2)) */
        half = (int64_t)fx_isqrt64((uint64_t)r2);
        tlo = dt - half;
        thi = dt + half;
    } else {
        /* neighbour frame: u' = cs X + sn Y, v' = -sn X + cs Y with
         * (X, Y) the point relative to its centre; each is a t + b */
        int64_t au;
        int64_t bu;
        int64_t av;
        int64_t bv;
        int64_t l2;
        int64_t h2;
        if (axis == 0) {
            int64_t y = wv - n->dy;
            au = n->cs;
            bu = (int64_t)n->sn * y - (int64_t)n->cs * n->dx;
            av = -(int64_t)n->sn;
            bv = (int64_t)n->cs * y + (int64_t)n->sn * n->dx;
        } else {
            int64_t x = wv - n->dx;
            au = n->sn;
            bu = (int64_t)n->cs * x - (int64_t)n->sn * n->dy;
            av = n->cs;
            bv = -(int64_t)n->sn * x - (int64_t)n->cs * n->dy;
        }
        if (!solve_abs(au, bu, n->h1, &tlo, &thi) || !solve_abs(av, bv, n->h2, &l2, &h2)) {
            return 0;
        }
        tlo = (l2 > tlo) ? l2 : tlo;
        thi = (h2 < thi) ? h2 : thi;
        if (tlo > thi) {
            return 0;
        }
    }
    *lo = cam_lat_first_geq(lat, tlo);
    *hi = cam_lat_last_leq(lat, thi);
    return *lo <= *hi;
}

/* ---------------------------------------------------------------- runs */

static unsigned add_break(int32_t *brk, unsigned nb, int32_t v, int32_t k0, int32_t k1)
{
    unsigned i;
    if (v < k0) {
        v = k0;
    }
    if (v > k1 + 1) {
        v = k1 + 1;
    }
    i = nb;
    while (i > 0U && brk[i - 1U] > v) {
        brk[i] = brk[i - 1U];
        i--;
    }
    brk[i] = v;
    return nb + 1U;
}

static int in_q(const cam_work_t *w, unsigned nq, int32_t k)
{
    unsigned i;
    for (i = 0; i < nq; i++) {
        if (w->q_lo[i] <= k && k <= w->q_hi[i]) {
            return 1;
        }
    }
    return 0;
}

uint32_t cam_line_runs(cam_ctx_t *ctx, int axis, int64_t wv, const cam_lattice_t *lat,
                       int32_t k0, int32_t k1, cam_run_fn fn, void *acc)
{
    cam_work_t *w = ctx->w;
    unsigned nq = cam_line_env(ctx, axis, wv, lat);
    unsigned nn = 0U;
    unsigned nb = 0U;
    unsigned i;
    unsigned j;
    uint32_t count = 0U;

    if (nq == 0U) {
        return 0U;
    }
    for (j = 0; j < w->n_nb; j++) {
        int32_t lo;
        int32_t hi;
        if (cam_line_nb(ctx, j, axis, wv, lat, &lo, &hi) && hi >= k0 && lo <= k1) {
            w->n_lo[nn] = lo;
            w->n_hi[nn] = hi;
            w->n_idx[nn] = (uint8_t)j;
            nn++;
        }
    }
    nb = add_break(w->brk, nb, k0, k0, k1);
    nb = add_break(w->brk, nb, k1 + 1, k0, k1);
    for (i = 0; i < nq; i++) {
        nb = add_break(w->brk, nb, w->q_lo[i], k0, k1);
        nb = add_break(w->brk, nb, w->q_hi[i] + 1, k0, k1);
    }
    for (i = 0; i < nn; i++) {
        nb = add_break(w->brk, nb, w->n_lo[i], k0, k1);
        nb = add_break(w->brk, nb, w->n_hi[i] + 1, k0, k1);
    }
    for (i = 0; i + 1U < nb; i++) {
        int32_t a = w->brk[i];
        int32_t b = w->brk[i + 1U] - 1;
        int64_t s = 0;
        if (a > b || !in_q(w, nq, a)) {
            continue;
        }
        for (j = 0; j < nn; j++) {
            if (w->n_lo[j] <= a && a <= w->n_hi[j]) {
                s += w->nb[w->n_idx[j]].inv_f;
            }
        }
        fn(ctx, acc, a, b, s);
        count += (uint32_t)(b - a + 1);
    }
    return count;
}
