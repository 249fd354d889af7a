/* fuzz_radio.c - every byte sequence on the radio link (MAVLink framing,
 * signing, every message handler), with the lockstep ticks it contains
 * driving control steps. */
#include "fuzz_common.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    size_t off = 0;
    unsigned guard = 0;
    fz_boot();
    while (off < size && guard++ < 100000U) {
        off += sb_radio_bytes(&fz_node, data + off, size - off, (uint64_t)off);
        sb_run(&fz_node, 0U);
    }
    sb_radio_idle(&fz_node, (uint64_t)size + 1000000U); /* the frame timeout */
    sb_run(&fz_node, 0U);
    return 0;
}
