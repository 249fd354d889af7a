/* Algorithm 2 core: per-step set-up of the camera frame.
 *
 * The frame has its origin at the robot's centre c_i and its axes along
 * the camera's (rotated by psi_i: frame = R(psi_i) (P - c_i), eq. (6.17));
 * coordinates are int64 with F = 16 + frame_shift fractional bits.  For a
 * circle psi is not used and the frame is the East-North frame shifted to
 * c_i, so every transformed coordinate is exact.
 */
#include "camera_internal.h"

/* Half extent of a field of view's bounding box at height z, Q16.16 m,
 * rounded up (a circle's radius; a rectangle's h1 + h2 >= its extent in
 * any direction). */
static int64_t box_ext(const cam_config_t *cfg, fx_t z)
{
    return fx_rshift_round((int64_t)z * cfg->ext_tan_q32, 32U) + 1;
}

/* P - c in the frame (P, c in Q16.16). */
static void to_frame(const cam_ctx_t *ctx, cov_vec_t p, int64_t *x, int64_t *y)
{
    int64_t dx = (int64_t)p.x - ctx->c.x;
    int64_t dy = (int64_t)p.y - ctx->c.y;
    int64_t scale = (int64_t)1 << ctx->s;
    if (!ctx->rect) {
        *x = dx * scale;
        *y = dy * scale;
        return;
    }
    /* Q16 times Q30 is Q46; to F bits: shift by 30 - frame_shift */
    *x = fx_rshift_round(ctx->cs * dx + ctx->sn * dy, 30U - ctx->s);
    *y = fx_rshift_round(ctx->cs * dy - ctx->sn * dx, 30U - ctx->s);
}

static int boxes_apart(cov_vec_t c, int64_t e, cov_vec_t lo, cov_vec_t hi)
{
    return (int64_t)c.x + e < lo.x || (int64_t)c.x - e > hi.x || (int64_t)c.y + e < lo.y ||
           (int64_t)c.y - e > hi.y;
}

static void setup_neighbour(cam_ctx_t *ctx, const cam_pose_t *p, fx_t z)
{
    const cam_config_t *cfg = ctx->cfg;
    cam_work_t *w = ctx->w;
    cam_nb_frame_t *n = &w->nb[w->n_nb];
    to_frame(ctx, p->c, &n->dx, &n->dy);
    n->inv_f = cam_inv_f(cfg, z, ctx->sat);
    if (!ctx->rect) {
        n->r = cam_half_size(cfg, z, 0U, ctx->F);
        n->r2 = n->r * n->r;
        n->h1 = 0;
        n->h2 = 0;
        n->cs = FX30_ONE;
        n->sn = 0;
    } else {
        fx_angle_t rel = fx_angle_from_rad(p->psi) - ctx->psi; /* modulo a turn */
        n->r = 0;
        n->r2 = 0;
        n->h1 = cam_half_size(cfg, z, 0U, ctx->F) * CAM_ONE_Q30;
        n->h2 = cam_half_size(cfg, z, 1U, ctx->F) * CAM_ONE_Q30;
        fx_sincos(rel, &n->sn, &n->cs);
    }
    w->n_nb++;
}

int cam_frame_setup(cam_ctx_t *ctx, const cam_pose_t *own, const cam_pose_t *nb,
                    unsigned n_nb, cam_output_t *out)
{
    const cam_config_t *cfg = ctx->cfg;
    cam_work_t *w = ctx->w;
    int clamped = 0;
    int64_t ext;
    unsigned p;
    unsigned k;
    unsigned j;

    ctx->s = cfg->frame_shift;
    ctx->F = 16U + ctx->s;
    ctx->rect = (cfg->fov == CAM_FOV_RECT);
    ctx->c = own->c;
    ctx->z = cam_clamp_z(cfg, own->z, &clamped);
    if (clamped) {
        out->flags |= CAM_FLAG_Z_CLAMPED;
    }
    ctx->psi = ctx->rect ? fx_angle_from_rad(own->psi) : 0U;
    fx_sincos(ctx->psi, &ctx->sn, &ctx->cs);
    ctx->r = cam_half_size(cfg, ctx->z, 0U, ctx->F);
    ctx->h1 = ctx->r;
    ctx->h2 = cam_half_size(cfg, ctx->z, 1U, ctx->F);
    ctx->r48[0] = (int64_t)ctx->z * cfg->tan_q32[0];
    ctx->r48[1] = (int64_t)ctx->z * cfg->tan_q32[1];
    ctx->inv_fi = cam_inv_f(cfg, ctx->z, ctx->sat);
    ctx->memo_g.valid = 0;
    ctx->memo_d.valid = 0;
    w->n_nb = 0U;

    ext = box_ext(cfg, ctx->z);
    if (boxes_apart(ctx->c, ext, cfg->bb_lo, cfg->bb_hi)) {
        return 0;
    }
    for (p = 0; p < cfg->n_polys; p++) {
        for (k = 0; k < cfg->n_verts[p]; k++) {
            unsigned i = p * CAM_MAX_POLY_VERTS + k;
            to_frame(ctx, cfg->verts[p][k], &w->ex[i], &w->ey[i]);
        }
    }
    for (j = 0; j < cfg->n_basis; j++) {
        to_frame(ctx, cfg->mu[j], &w->mx[j], &w->my[j]);
    }
    for (j = 0; j < n_nb; j++) {
        int nc = 0;
        fx_t zj = cam_clamp_z(cfg, nb[j].z, &nc);
        int64_t e = ext + box_ext(cfg, zj);
        if (nc) {
            out->flags |= CAM_FLAG_NEIGH_Z_CLAMPED;
        }
        if (int_abs64((int64_t)nb[j].c.x - ctx->c.x) > e ||
            int_abs64((int64_t)nb[j].c.y - ctx->c.y) > e) {
            out->flags |= CAM_FLAG_NEIGH_IGNORED;
            continue;
        }
        setup_neighbour(ctx, &nb[j], zj);
    }
    out->n_used = w->n_nb;
    return 1;
}
