/* Algorithm 1 core: which lattice squares of the cell count and with what
 * weight, row by row (the strip and centre rules, cov_integration). */
#include "coverage_internal.h"

#include "int_util.h"

/* Index range of lattice centres corner + (k + 1/2) h inside [lo, hi]. */
void cov_lattice_range(fx_t corner, fx_t h, fx_t lo, fx_t hi, int64_t *klo, int64_t *khi)
{
    int64_t h2 = 2 * (int64_t)h;
    *klo = int_ceil_div(2 * ((int64_t)lo - corner) - h, h2);
    *khi = int_floor_div(2 * ((int64_t)hi - corner) - h, h2);
}

/* Index of the lattice square [corner + k h, corner + (k + 1) h) holding x. */
int64_t cov_square_of(fx_t corner, fx_t h, fx_t x)
{
    return int_floor_div((int64_t)x - corner, h);
}

fx_t cov_lattice_centre(fx_t corner, fx_t h, int64_t k, uint32_t *sat)
{
    return fx_sat32((int64_t)corner + k * h + h / 2, sat);
}

/* Division by the local pitch without a division per use: h (0 < h <
 * 2^31) with its bit length t and inv = floor((2^(31+t) - 1) / h), which lies
 * in [2^31, 2^32). */
typedef struct {
    int64_t h;
    uint64_t inv;
    unsigned t;
} pitch_recip_t;

static pitch_recip_t pitch_recip(fx_t h)
{
    pitch_recip_t p;
    p.h = h;
    p.t = (unsigned)int_bit_length((uint64_t)h);
    p.inv = ((((uint64_t)1) << (31U + p.t)) - 1U) / (uint64_t)h;
    return p;
}

/* Fraction (Q30) of length len of the pitch h, clamped to [0, 1]: for
 * 0 < len < h, round(len 2^30 / h) with ties away from zero, exactly as
 * fx_div64 rounds.  The quotient estimate (len inv) >> (t + 1) is at most
 * 1 below floor(len 2^30 / h) (len < h < 2^t); the remainder corrects it. */
static fx30_t fraction(int64_t len, const pitch_recip_t *p)
{
    uint64_t q;
    uint64_t rem;
    uint64_t num;
    if (len <= 0) {
        return 0;
    }
    if (len >= p->h) {
        return FX30_ONE;
    }
    num = (uint64_t)len << 30;
    q = ((uint64_t)len * p->inv) >> (p->t + 1U);
    rem = num - q * (uint64_t)p->h;
    while (rem >= (uint64_t)p->h) {
        rem -= (uint64_t)p->h;
        q++;
    }
    if (rem >= (uint64_t)p->h - rem) {
        q++;
    }
    return (fx30_t)q;
}

/* The sample lines of the cell's rows: row r is read at y0 + r h, clamped
 * into [ymin, ymax] when clamp is set (the strip rule). */
typedef struct {
    int64_t y0;
    int64_t h;
    int64_t ymin;
    int64_t ymax;
    unsigned nr;
    int clamp;
} row_lines_t;

static int64_t row_line_y(const row_lines_t *g, int64_t r)
{
    int64_t y = g->y0 + r * g->h;
    if (g->clamp) {
        y = (y < g->ymin) ? g->ymin : ((y > g->ymax) ? g->ymax : y);
    }
    return y;
}

/* Rows [*r0, *r1] whose line lies in [ylo, yhi] (the lines' y never
 * decreases with r); empty when *r0 > *r1. */
static void rows_between(const row_lines_t *g, int64_t ylo, int64_t yhi, int64_t *r0,
                         int64_t *r1)
{
    int64_t n = (int64_t)g->nr;
    int64_t a = -int_floor_div(g->y0 - ylo, g->h); /* ceil((ylo - y0) / h) */
    int64_t b = int_floor_div(yhi - g->y0, g->h);
    a = (a < 0) ? 0 : ((a > n) ? n : a);
    b = (b < -1) ? -1 : ((b > n - 1) ? n - 1 : b);
    /* the clamped end rows may sit off the progression */
    while (a > 0 && row_line_y(g, a - 1) >= ylo) {
        a--;
    }
    while (a < n && row_line_y(g, a) < ylo) {
        a++;
    }
    while (b + 1 < n && row_line_y(g, b + 1) <= yhi) {
        b++;
    }
    while (b >= 0 && row_line_y(g, b) > yhi) {
        b--;
    }
    *r0 = a;
    *r1 = b;
}

static void widen(int32_t *xl, int32_t *xr, int64_t r, fx_t x)
{
    xl[r] = (x < xl[r]) ? x : xl[r];
    xr[r] = (x > xr[r]) ? x : xr[r];
}

/* The x where edge a-b meets the line of every row it reaches, merged into
 * the rows' extents [xl, xr] (geo_row_span's rule, per edge instead of per
 * row).  x = a.x + round(dx (y - a.y) / dy) as geo_row_span computes it;
 * along the rows the quotient is carried as floor and remainder, so an edge
 * costs two divisions instead of one per row. */
static void edge_rows(cov_vec_t a, cov_vec_t b, const row_lines_t *g, int32_t *xl, int32_t *xr,
                      uint32_t *sat)
{
    int64_t ylo = (a.y < b.y) ? a.y : b.y;
    int64_t yhi = (a.y < b.y) ? b.y : a.y;
    int64_t r0;
    int64_t r1;
    int64_t r;
    int64_t den;
    int64_t sdx;
    int64_t num = 0;
    int64_t fq = 0;
    int64_t rem = 0;
    int64_t step_q = 0;
    int64_t step_r = 0;
    int64_t yprev = 0;
    int have = 0;
    int have_step = 0;

    rows_between(g, ylo, yhi, &r0, &r1);
    if (a.y == b.y) {
        /* horizontal edge on the line: both ends count */
        for (r = r0; r <= r1; r++) {
            widen(xl, xr, r, a.x);
            widen(xl, xr, r, b.x);
        }
        return;
    }
    den = (b.y > a.y) ? (int64_t)b.y - a.y : (int64_t)a.y - b.y;
    sdx = (b.y > a.y) ? (int64_t)b.x - a.x : (int64_t)a.x - b.x;
    for (r = r0; r <= r1; r++) {
        int64_t y = row_line_y(g, r);
        int64_t q;
        if (have && y - yprev == g->h) {
            if (!have_step) {
                int64_t step = sdx * g->h;
                step_q = int_floor_div(step, den);
                step_r = step - step_q * den;
                have_step = 1;
            }
            num += sdx * g->h;
            fq += step_q;
            rem += step_r;
            if (rem >= den) {
                rem -= den;
                fq++;
            }
        } else {
            num = sdx * (y - a.y);
            fq = int_floor_div(num, den);
            rem = num - fq * den;
            have = 1;
        }
        yprev = y;
        /* round half away from zero (fx_div64) from floor and remainder */
        q = fq + ((num >= 0) ? (rem >= den - rem) : (rem > den - rem));
        widen(xl, xr, r, fx_sat32((int64_t)a.x + q, sat));
    }
}

/* Per grid row r: the squares col_lo..col_hi carry weight 1, except the end
 * squares, which carry frac_lo / frac_hi (Q30) of a square.  Fills the row
 * tables for the cell's rows rlo..rlo+nr-1 and returns the number of squares
 * with non-zero weight; *kmin, *kmax get the column range.  Each row's
 * extent is where its line (the strip's centre line, clamped into the
 * cell, or the row of centres) meets the cell, exactly as geo_row_span
 * finds it; the extents are gathered edge by edge into col_lo / col_hi
 * first, then turned into columns. */
uint32_t cov_row_spans(const cov_config_t *cfg, cov_work_t *w, cov_vec_t corner, fx_t h,
                       int64_t rlo, unsigned nr, fx_t ymin, fx_t ymax, int64_t *kmin,
                       int64_t *kmax, uint32_t *sat)
{
    const geo_poly_t *c = &w->local;
    uint32_t squares = 0U;
    unsigned r;
    unsigned k;
    row_lines_t lines;
    pitch_recip_t rc = pitch_recip(h);

    *kmin = INT64_MAX;
    *kmax = INT64_MIN;
    lines.y0 = cov_lattice_centre(corner.y, h, rlo, sat);
    lines.h = h;
    lines.ymin = ymin;
    lines.ymax = ymax;
    lines.nr = nr;
    lines.clamp = (cfg->integration == COV_INTEGRATE_STRIPS);
    for (r = 0; r < nr; r++) {
        w->col_lo[r] = FX_MAX;
        w->col_hi[r] = FX_MIN;
    }
    for (k = 0; k < c->n; k++) {
        edge_rows(c->v[k], c->v[(k + 1U) % c->n], &lines, w->col_lo, w->col_hi, sat);
    }
    for (r = 0; r < nr; r++) {
        fx_t y = cov_lattice_centre(corner.y, h, rlo + (int64_t)r, sat);
        fx_t xl = w->col_lo[r];
        fx_t xr = w->col_hi[r];
        int64_t a;
        int64_t b;
        w->col_lo[r] = 1;
        w->col_hi[r] = 0;
        w->frac_lo[r] = 0;
        w->frac_hi[r] = 0;
        w->frac_y[r] = FX30_ONE;
        if (cfg->integration == COV_INTEGRATE_STRIPS) {
            /* the strip [y - h/2, y + h/2] counts with the fraction of it
             * inside [ymin, ymax]; its span is read on the centre line,
             * clamped into the cell */
            int64_t lo = (int64_t)y - h / 2;
            int64_t hi = (int64_t)y + h / 2;
            lo = (lo < ymin) ? ymin : lo;
            hi = (hi > ymax) ? ymax : hi;
            w->frac_y[r] = fraction(hi - lo, &rc);
            if (w->frac_y[r] == 0) {
                continue;
            }
        }
        if (xl > xr) {
            continue; /* the line misses the cell */
        }
        if (cfg->integration == COV_INTEGRATE_CENTRES) {
            cov_lattice_range(corner.x, h, xl, xr, &a, &b);
            if (a > b) {
                continue;
            }
            w->frac_lo[r] = FX30_ONE;
            w->frac_hi[r] = FX30_ONE;
        } else {
            int64_t left_end;
            int64_t right_start;
            if (xr <= xl) {
                continue;
            }
            a = cov_square_of(corner.x, h, xl);
            b = cov_square_of(corner.x, h, xr);
            left_end = (int64_t)corner.x + (a + 1) * h;
            right_start = (int64_t)corner.x + b * h;
            if (a == b) {
                w->frac_lo[r] = fraction((int64_t)xr - xl, &rc);
                w->frac_hi[r] = w->frac_lo[r];
            } else {
                w->frac_lo[r] = fraction(left_end - xl, &rc);
                w->frac_hi[r] = fraction((int64_t)xr - right_start, &rc);
            }
        }
        w->col_lo[r] = (int32_t)a;
        w->col_hi[r] = (int32_t)b;
        *kmin = (a < *kmin) ? a : *kmin;
        *kmax = (b > *kmax) ? b : *kmax;
        squares += (uint32_t)(b - a + 1);
    }
    return squares;
}
