/*
 * bench/bench_camera.c - cost of one Algorithm 2 step (cam_step) and of one
 * PID update (pid_update).
 *
 * A host benchmark, not firmware.  It sets up the thesis Sec. 6.5
 * configuration (the U-shaped quad10-nonconvex environment, 3.0 m x 2.4 m
 * with a 1.0 m x 1.4 m notch; a = w = 1e-6, b = 1 cm, theta = 35 deg, or a
 * 35 x 25 deg rectangle; phi = 1, or phi = 0.3 plus three Gaussians), puts
 * the robot at (0, -0.7) at z = 1.2 m (field of view radius 0.84 m, partly
 * over the notch) and n neighbours on a ring of radius 1.1 m around it at
 * z = 1.0 .. 1.3 m, so that every neighbour's field of view overlaps the
 * robot's, and calls cam_step 1 + K times with the same inputs.  Only
 * cam_step (or pid_update) is meant to be measured:
 *
 *   valgrind --tool=callgrind --toggle-collect=cam_step \
 *       build/bench/bench_camera camera 9 10 20 5
 *   valgrind --tool=callgrind --toggle-collect=pid_update \
 *       build/bench/bench_camera pid 100
 *
 * collects the instructions executed inside the function (and its callees)
 * over all its calls; divide by `calls=` from the output.
 *
 * Usage: bench_camera camera N_NEIGHBOURS DQ_MM PITCH_MM REPS [circle|rect [const|gauss]]
 *        bench_camera pid REPS
 *
 * Integer only (built with -mgeneral-regs-only like the core).
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "covctl/camera.h"
#include "covctl/fixed_trig.h"
#include "covctl/pid.h"

/* x / 1000 m in Q16.16, rounded to nearest. */
static fx_t mm(int64_t x)
{
    int64_t num = x * FX_ONE;
    return (fx_t)((num >= 0) ? (num + 500) / 1000 : -((-num + 500) / 1000));
}

static const int32_t env_mm[8][2] = {{-1500, -1200}, {1500, -1200}, {1500, 1200}, {500, 1200},
                                     {500, -200},    {-500, -200},  {-500, 1200}, {-1500, 1200}};

static int setup(cam_config_t *cfg, int rect, int gauss, int32_t dq_mm, int32_t pitch_mm)
{
    unsigned k;
    memset(cfg, 0, sizeof *cfg);
    cfg->fov = (uint8_t)(rect ? CAM_FOV_RECT : CAM_FOV_CIRCLE);
    cfg->n_polys = 1U;
    cfg->n_verts[0] = 8U;
    for (k = 0; k < 8U; k++) {
        cfg->verts[0][k].x = mm(env_mm[k][0]);
        cfg->verts[0][k].y = mm(env_mm[k][1]);
    }
    cfg->a_w = FX_ONE;
    cfg->b = mm(10);
    cfg->theta[0] = (fx_t)40030; /* 35 deg in Q16.16 rad */
    cfg->theta[1] = (fx_t)28596; /* 25 deg */
    cfg->phi_c0 = gauss ? FX_RATIO(3, 10) : FX_ONE;
    if (gauss) {
        static const int32_t mu[3][2] = {{300, -600}, {-900, 400}, {1000, 500}};
        static const int32_t sig[3] = {400, 300, 600};
        cfg->n_basis = 3U;
        for (k = 0; k < 3U; k++) {
            cfg->mu[k].x = mm(mu[k][0]);
            cfg->mu[k].y = mm(mu[k][1]);
            cfg->sigma[k] = mm(sig[k]);
            cfg->weight[k] = FX_ONE;
        }
    }
    cfg->dq = mm(dq_mm);
    cfg->pitch = mm(pitch_mm);
    cfg->gain = FX_RATIO(1, 5);
    cfg->max_step = FX_RATIO(1, 10);
    cfg->max_yaw_step = FX_RATIO(1, 10);
    cfg->z_min = FX_RATIO(3, 10);
    cfg->z_max = FX_FROM_INT(4);
    cfg->adapt_up = FX_RATIO(11, 10);
    cfg->adapt_down = FX_RATIO(1, 2);
    cfg->gain_min = FX_RATIO(1, 50);
    cfg->gain_max = FX_ONE;
    return cam_config_init(cfg);
}

static int bench_camera(int argc, char **argv)
{
    static cam_config_t cfg;
    static cam_state_t st;
    static cam_work_t work;
    cam_output_t out;
    cam_pose_t own;
    cam_pose_t nb[CAM_MAX_NEIGHBOURS];
    unsigned n_nb;
    unsigned k;
    unsigned reps;
    int rect;
    int gauss;
    int rc;

    if (argc < 6) {
        return 2;
    }
    n_nb = (unsigned)strtoul(argv[2], 0, 10);
    reps = (unsigned)strtoul(argv[5], 0, 10);
    rect = (argc > 6 && strcmp(argv[6], "rect") == 0);
    gauss = (argc > 7 && strcmp(argv[7], "gauss") == 0);
    if (n_nb > CAM_MAX_NEIGHBOURS) {
        return 2;
    }
    rc = setup(&cfg, rect, gauss, (int32_t)strtol(argv[3], 0, 10), (int32_t)strtol(argv[4], 0, 10));
    if (rc != CAM_OK || cam_state_init(&st, &cfg) != CAM_OK) {
        printf("config_error=%d\n", rc);
        return 1;
    }
    own.c.x = 0;
    own.c.y = mm(-700);
    own.z = mm(1200);
    own.psi = mm(300);
    for (k = 0; k < n_nb; k++) {
        /* ring of radius 1.1 m, evenly spaced, heights 1.0 .. 1.3 m */
        fx_angle_t a = (fx_angle_t)(((uint64_t)k << 32) / n_nb + 0x10000000U);
        fx30_t s;
        fx30_t c;
        fx_sincos(a, &s, &c);
        nb[k].c.x = own.c.x + (fx_t)(((int64_t)mm(1100) * c) >> 30);
        nb[k].c.y = own.c.y + (fx_t)(((int64_t)mm(1100) * s) >> 30);
        nb[k].z = mm(1000 + (int64_t)(k % 4U) * 100);
        nb[k].psi = (fx_t)((int32_t)k * 20000);
    }
    for (k = 0; k <= reps; k++) {
        rc = cam_step(&cfg, &st, &work, &own, nb, n_nb, &out);
        if (rc != CAM_OK) {
            printf("step_error=%d\n", rc);
            return 1;
        }
    }
    printf("calls=%u\n", reps + 1U);
    printf("n_boundary=%u\nn_boundary_in=%u\nn_cells=%u\nn_cells_in=%u\nn_used=%u\n",
           out.n_boundary, out.n_boundary_in, out.n_cells, out.n_cells_in, (unsigned)out.n_used);
    printf("flags=%u\nsat=%u\nframe_shift=%u\n", out.flags, out.sat_step, (unsigned)cfg.frame_shift);
    return 0;
}

static int bench_pid(int argc, char **argv)
{
    static pid_config_t cfg;
    static pid_state_t st;
    pid_output_t out;
    pid_pose_t target = {FX_ONE, -FX_ONE, FX_RATIO(3, 2), FX_RATIO(1, 2)};
    pid_pose_t pose = {0, 0, FX_ONE, 0};
    unsigned reps;
    unsigned k;
    if (argc < 3) {
        return 2;
    }
    reps = (unsigned)strtoul(argv[2], 0, 10);
    if (pid_config_defaults(&cfg) != PID_OK || pid_state_init(&st, &cfg) != PID_OK) {
        return 1;
    }
    for (k = 0; k <= reps; k++) {
        /* a vehicle creeping towards the target: the estimate has work to do */
        pose.x += 300;
        pose.y -= 300;
        pose.z += 100;
        if (pid_update(&cfg, &st, &target, &pose, &out) != PID_OK) {
            return 1;
        }
    }
    printf("calls=%u\nflags=%u\n", reps + 1U, out.flags);
    return 0;
}

int main(int argc, char **argv)
{
    if (argc > 1 && strcmp(argv[1], "camera") == 0) {
        return bench_camera(argc, argv);
    }
    if (argc > 1 && strcmp(argv[1], "pid") == 0) {
        return bench_pid(argc, argv);
    }
    printf("usage: bench_camera camera N DQ_MM PITCH_MM REPS [circle|rect [const|gauss]]\n"
           "       bench_camera pid REPS\n");
    return 2;
}
