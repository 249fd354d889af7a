/*
 * log_sweep.c - runs one function of covctl/fixed_log.h over inputs read
 * from stdin, for tests/firmware/test_fixed_log.py (which makes the inputs
 * and the float64 reference with numpy).
 *
 * Host test program.  Usage: log_sweep log2|exp2|exp2_neg
 * stdin: little-endian int64 inputs (uint64 for log2); stdout: per input
 * three int64: the result, the exponent (exp2; else 0) and the number of
 * saturations the call counted.
 */
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "covctl/fixed_log.h"

#define CHUNK 4096

int main(int argc, char **argv)
{
    int64_t in[CHUNK];
    int64_t out[3 * CHUNK];
    size_t n;
    int which;

    if (argc != 2) {
        fprintf(stderr, "usage: log_sweep log2|exp2|exp2_neg\n");
        return 2;
    }
    which = strcmp(argv[1], "log2") == 0 ? 0 : strcmp(argv[1], "exp2") == 0 ? 1
          : strcmp(argv[1], "exp2_neg") == 0 ? 2 : -1;
    if (which < 0) {
        fprintf(stderr, "unknown function %s\n", argv[1]);
        return 2;
    }
    while ((n = fread(in, sizeof in[0], CHUNK, stdin)) > 0) {
        size_t i;
        for (i = 0; i < n; i++) {
            uint32_t sat = 0;
            int32_t e = 0;
            int64_t r;
            if (which == 0) {
                r = fx_log2_u64((uint64_t)in[i], &sat);
            } else if (which == 1) {
                r = fx_exp2_q32(in[i], &e, &sat);
            } else {
                r = fx_exp2_neg_q32(in[i], &sat);
            }
            out[3 * i] = r;
            out[3 * i + 1] = e;
            out[3 * i + 2] = (int64_t)sat;
        }
        if (fwrite(out, sizeof out[0], 3 * n, stdout) != 3 * n) {
            return 1;
        }
    }
    return 0;
}
