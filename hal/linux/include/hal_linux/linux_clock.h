/*
 * Monotonic microsecond clock on Linux: clock_gettime(CLOCK_MONOTONIC) minus the time of
 * linux_clock_init(), so a run's timestamps start near 0 (like the board's, which start at reset).
 * Portable part of hal/linux.
 */
#ifndef IBB_HAL_LINUX_CLOCK_H
#define IBB_HAL_LINUX_CLOCK_H

#include <stdint.h>

#include "hal/hal.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct linux_clock {
    uint64_t base_us; /* CLOCK_MONOTONIC at init */
} linux_clock_t;

/* Absolute CLOCK_MONOTONIC in microseconds. */
uint64_t linux_monotonic_us(void);

void linux_clock_init(linux_clock_t *c);
void linux_clock_bind(linux_clock_t *c, hal_clock_t *hal);
uint64_t linux_clock_now_us(void *ctx);

#ifdef __cplusplus
}
#endif
#endif
