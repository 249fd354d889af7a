/*
 * bench/arm/main_halpha.c - bench/bench_halpha.c's steps as the bare-metal
 * Cortex-M3 image: bench/arm/main.c's measurement (SysTick under QEMU
 * -icount shift=0, calibrated on a loop of known length) with the set-up and
 * the measured step of bench_halpha.c.  Arguments as main.c's, the third
 * (RULE there) being bench_halpha.c's KIND.
 */
#define BENCH_NO_HA_MAIN
#include "../bench_halpha.c"

#define bench_setup bench_ha_setup
#define bench_step bench_ha_step
#include "main.c"
