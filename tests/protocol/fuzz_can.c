/* fuzz_can.c - CAN frames into the node: the input is a sequence of
 * records [id_lo, id_hi | ext << 7, dlc, 8 data bytes]; every 16th record
 * advances lockstep time by 100 ms so steps run on the fuzzed inputs. */
#include "fuzz_common.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    size_t off;
    unsigned rec = 0;
    fz_boot();
    fz_node->base.time_valid = 1U;
    for (off = 0; off + 11U <= size; off += 11U) {
        can_frame_t f;
        memset(&f, 0, sizeof f);
        f.id = (uint32_t)data[off] | ((uint32_t)(data[off + 1] & 0x7FU) << 8);
        f.ext = (uint8_t)(data[off + 1] >> 7);
        f.dlc = data[off + 2];
        memcpy(f.data, &data[off + 3], 8);
        node_can_frame(&fz_node->base, &f);
        if ((++rec & 15U) == 0U) {
            fz_node->base.now += 100000U;
            fz_node->base.have_pose = 1U;
            fz_node->base.pose_time = fz_node->base.now;
            node_run(&fz_node->base, 0U);
        }
    }
    return 0;
}
