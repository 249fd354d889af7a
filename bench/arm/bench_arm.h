/* bench/arm/bench_arm.h - shared between startup.c and main.c. */
#ifndef BENCH_ARM_H
#define BENCH_ARM_H

#define BENCH_STACK_PAINT 0xDEADBEEFU

int bench_main(void);
void bench_semihost_write0(const char *s);
void bench_semihost_exit(int code) __attribute__((noreturn));

#endif
