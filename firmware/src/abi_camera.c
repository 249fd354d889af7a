/* Struct sizes of the Algorithm 2 and PID cores for foreign-function
 * bindings (hil/bindings/camera_core.py and hil/bindings/pid_core.py check their ctypes
 * mirrors against these at load time). */
#include "covctl/abi_camera.h"

#include "covctl/camera.h"
#include "covctl/pid.h"

uint32_t camera_struct_size(uint32_t which)
{
    switch (which) {
    case CAMERA_ABI_CONFIG:
        return (uint32_t)sizeof(cam_config_t);
    case CAMERA_ABI_STATE:
        return (uint32_t)sizeof(cam_state_t);
    case CAMERA_ABI_POSE:
        return (uint32_t)sizeof(cam_pose_t);
    case CAMERA_ABI_WORK:
        return (uint32_t)sizeof(cam_work_t);
    case CAMERA_ABI_OUTPUT:
        return (uint32_t)sizeof(cam_output_t);
    case CAMERA_ABI_NB_FRAME:
        return (uint32_t)sizeof(cam_nb_frame_t);
    case CAMERA_ABI_PID_CONFIG:
        return (uint32_t)sizeof(pid_config_t);
    case CAMERA_ABI_PID_STATE:
        return (uint32_t)sizeof(pid_state_t);
    case CAMERA_ABI_PID_OUTPUT:
        return (uint32_t)sizeof(pid_output_t);
    default:
        return 0U;
    }
}
