/*
 * covctl/abi.h - sizes of the public structs, so that a binding in another
 * language (the HIL harness uses ctypes) can check its mirror of them.
 */
#ifndef COVCTL_ABI_H
#define COVCTL_ABI_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

enum {
    COVCTL_ABI_CONFIG = 1,
    COVCTL_ABI_STATE = 2,
    COVCTL_ABI_NEIGHBOUR = 3,
    COVCTL_ABI_WORK = 4,
    COVCTL_ABI_OUTPUT = 5,
    COVCTL_ABI_HALPHA_CONFIG = 6, /* covctl/halpha.h */
    COVCTL_ABI_HALPHA_WORK = 7,
    COVCTL_ABI_HALPHA_OUTPUT = 8,
    COVCTL_ABI_HALPHA_ADAPT_CONFIG = 9, /* covctl/halpha_adaptive.h */
    COVCTL_ABI_HALPHA_ADAPT_STATE = 10,
    COVCTL_ABI_HALPHA_ADAPT_OUTPUT = 11
};

/* sizeof the struct named by `which`, or 0 for an unknown one. */
uint32_t covctl_struct_size(uint32_t which);

#ifdef __cplusplus
}
#endif

#endif /* COVCTL_ABI_H */
