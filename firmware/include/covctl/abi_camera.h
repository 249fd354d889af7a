/*
 * covctl/abi_camera.h - sizes of the Algorithm 2 and PID structs, so that a
 * binding in another language (hil/bindings/camera_core.py, hil/bindings/pid_core.py) can
 * check its mirror of them (covctl/abi.h does the same for Algorithm 1).
 */
#ifndef COVCTL_ABI_CAMERA_H
#define COVCTL_ABI_CAMERA_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

enum {
    CAMERA_ABI_CONFIG = 1,    /* cam_config_t */
    CAMERA_ABI_STATE = 2,     /* cam_state_t */
    CAMERA_ABI_POSE = 3,      /* cam_pose_t */
    CAMERA_ABI_WORK = 4,      /* cam_work_t */
    CAMERA_ABI_OUTPUT = 5,    /* cam_output_t */
    CAMERA_ABI_NB_FRAME = 6,  /* cam_nb_frame_t */
    CAMERA_ABI_PID_CONFIG = 7, /* pid_config_t */
    CAMERA_ABI_PID_STATE = 8,  /* pid_state_t */
    CAMERA_ABI_PID_OUTPUT = 9  /* pid_output_t */
};

/* sizeof the struct named by `which`, or 0 for an unknown one. */
uint32_t camera_struct_size(uint32_t which);

#ifdef __cplusplus
}
#endif

#endif /* COVCTL_ABI_CAMERA_H */
