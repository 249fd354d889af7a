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
        off += node_radio_bytes(&fz_node->base, data + off, size - off, (uint64_t)off);
        node_run(&fz_node->base, 0U);
    }
    node_radio_idle(&fz_node->base, (uint64_t)size + 1000000U); /* the frame timeout */
    node_run(&fz_node->base, 0U);
    return 0;
}
