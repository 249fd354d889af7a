/* bench/arm7/arm7.h - shared between startup.c and main.c. */
#ifndef BENCH_ARM7_H
#define BENCH_ARM7_H

#include <stdint.h>

int arm7_main(void);
void arm7_start(void) __attribute__((noreturn));
void arm7_fault(uint32_t kind, uint32_t lr) __attribute__((noreturn));
void arm7_semihost_write0(const char *s);
void arm7_semihost_exit(int code) __attribute__((noreturn));

#endif
