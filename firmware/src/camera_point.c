/* Algorithm 2 core: point tests in the camera frame and the mixing g.
 *
 * Point in Q: crossing number per polygon with exact int64 cross products
 * (coordinates below 2^29, see camera_internal.h), points on an edge or a
 * vertex inside (Q is closed); Q is the union of its polygons.
 *
 * Mixing (6.5) in prior units: g(S) = 1 / (1 + S), S the sum of 1/f~ of
 * the cameras that see the point, in Q32; g in Q30, rounded to nearest.
 * Along a line g changes only where the set of cameras changes, and the
 * circle's boundary points mostly see no other camera, so a one-entry memo
 * on S saves almost every division.
 */
#include "camera_internal.h"

static int in_polygon(const cam_ctx_t *ctx, unsigned p, int64_t x, int64_t y)
{
    const cam_work_t *w = ctx->w;
    unsigned n = ctx->cfg->n_verts[p];
    unsigned base = p * CAM_MAX_POLY_VERTS;
    unsigned k;
    int inside = 0;
    for (k = 0; k < n; k++) {
        unsigned ib = base + ((k + 1U == n) ? 0U : k + 1U);
        int64_t ax = w->ex[base + k];
        int64_t ay = w->ey[base + k];
        int64_t bx = w->ex[ib];
        int64_t by = w->ey[ib];
        int64_t cross;
        if ((y < ay && y < by) || (y > ay && y > by)) {
            continue;
        }
        cross = (bx - ax) * (y - ay) - (by - ay) * (x - ax);
        if (cross == 0 && x >= ((ax < bx) ? ax : bx) && x <= ((ax < bx) ? bx : ax)) {
            return 1; /* on the boundary */
        }
        if ((ay > y) != (by > y)) {
            /* the edge crosses the horizontal through the point: to its
             * right when the point is left of the directed edge */
            if ((by > ay) ? (cross > 0) : (cross < 0)) {
                inside = !inside;
            }
        }
    }
    return inside;
}

int cam_point_in_env(const cam_ctx_t *ctx, int64_t x, int64_t y)
{
    unsigned p;
    for (p = 0; p < ctx->cfg->n_polys; p++) {
        if (in_polygon(ctx, p, x, y)) {
            return 1;
        }
    }
    return 0;
}

int64_t cam_point_nb_sum(const cam_ctx_t *ctx, int64_t x, int64_t y)
{
    const cam_work_t *w = ctx->w;
    unsigned j;
    int64_t s = 0;
    for (j = 0; j < w->n_nb; j++) {
        const cam_nb_frame_t *n = &w->nb[j];
        int64_t dx = x - n->dx;
        int64_t dy = y - n->dy;
        if (int_abs64(dx) > n->r || int_abs64(dy) > n->r) {
            continue;
        }
        if (dx * dx + dy * dy <= n->r2) {
            s += n->inv_f;
        }
    }
    return s;
}

static int64_t mix(int64_t s, uint32_t *sat)
{
    return fx_div64((int64_t)1 << 62, CAM_ONE_Q32 + s, sat);
}

int64_t cam_g_own(cam_ctx_t *ctx, int64_t s)
{
    if (!ctx->memo_g.valid || ctx->memo_g.s != s) {
        ctx->memo_g.s = s;
        ctx->memo_g.v = mix(s + ctx->inv_fi, ctx->sat);
        ctx->memo_g.valid = 1;
    }
    return ctx->memo_g.v;
}

int64_t cam_g_diff(cam_ctx_t *ctx, int64_t s)
{
    if (!ctx->memo_d.valid || ctx->memo_d.s != s) {
        ctx->memo_d.s = s;
        ctx->memo_d.v = mix(s + ctx->inv_fi, ctx->sat) - mix(s, ctx->sat);
        ctx->memo_d.valid = 1;
    }
    return ctx->memo_d.v;
}
