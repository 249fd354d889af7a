/* fuzz_can_stream.c - the CAN-over-stream decoder on arbitrary bytes, fed
 * in chunks whose sizes come from the input, with every decoded frame
 * checked against a re-encoding and passed to the node. */
#include <stdlib.h>

#include "can_stream.h"
#include "fuzz_common.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    can_stream_rx_t rx;
    size_t off = 1;
    size_t chunk;
    if (size == 0U) {
        return 0;
    }
    chunk = (size_t)(data[0] % 17U) + 1U;
    fz_boot();
    can_stream_init(&rx);
    while (off < size) {
        can_frame_t out[3];
        size_t used = 0;
        size_t take = size - off < chunk ? size - off : chunk;
        size_t n = can_stream_feed(&rx, data + off, take, out, 3U, &used);
        size_t i;
        for (i = 0; i < n; i++) {
            uint8_t buf[CAN_STREAM_MAX];
            size_t len = can_stream_encode(&out[i], buf);
            if (len != 8U + out[i].dlc) {
                abort(); /* a decoded frame must re-encode */
            }
            node_can_frame(&fz_node->base, &out[i]);
        }
        if (used > take) {
            abort();
        }
        off += used;
    }
    return 0;
}
