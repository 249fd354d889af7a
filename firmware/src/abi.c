/* Struct sizes for foreign-function bindings (the HIL's ctypes mirror checks
 * its layout against these at load time). */
#include "covctl/abi.h"

#include "covctl/coverage.h"
#include "covctl/halpha.h"
#include "covctl/halpha_adaptive.h"

uint32_t covctl_struct_size(uint32_t which)
{
    switch (which) {
    case COVCTL_ABI_CONFIG:
        return (uint32_t)sizeof(cov_config_t);
    case COVCTL_ABI_STATE:
        return (uint32_t)sizeof(cov_state_t);
    case COVCTL_ABI_NEIGHBOUR:
        return (uint32_t)sizeof(cov_neighbour_t);
    case COVCTL_ABI_WORK:
        return (uint32_t)sizeof(cov_work_t);
    case COVCTL_ABI_OUTPUT:
        return (uint32_t)sizeof(cov_output_t);
    case COVCTL_ABI_HALPHA_CONFIG:
        return (uint32_t)sizeof(halpha_config_t);
    case COVCTL_ABI_HALPHA_WORK:
        return (uint32_t)sizeof(halpha_work_t);
    case COVCTL_ABI_HALPHA_OUTPUT:
        return (uint32_t)sizeof(halpha_output_t);
    case COVCTL_ABI_HALPHA_ADAPT_CONFIG:
        return (uint32_t)sizeof(halpha_adapt_config_t);
    case COVCTL_ABI_HALPHA_ADAPT_STATE:
        return (uint32_t)sizeof(halpha_adapt_state_t);
    case COVCTL_ABI_HALPHA_ADAPT_OUTPUT:
        return (uint32_t)sizeof(halpha_adapt_output_t);
    default:
        return 0U;
    }
}
