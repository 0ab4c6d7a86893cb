/* CLOCK_MONOTONIC microsecond clock (see linux_clock.h). */
#define _POSIX_C_SOURCE 200809L

#include "hal_linux/linux_clock.h"

#include <time.h>

uint64_t linux_monotonic_us(void)
{
    struct timespec ts;
    /* CLOCK_MONOTONIC cannot fail on Linux with a valid pointer; 0 is returned if it ever did. */
    if (clock_gettime(CLOCK_MONOTONIC, &ts) != 0) {
        return 0;
    }
    return (uint64_t)ts.tv_sec * 1000000u + (uint64_t)ts.tv_nsec / 1000u;
}

void linux_clock_init(linux_clock_t *c)
{
    c->base_us = linux_monotonic_us();
}

uint64_t linux_clock_now_us(void *ctx)
{
    const linux_clock_t *c = ctx;
    uint64_t now = linux_monotonic_us();
    return now >= c->base_us ? now - c->base_us : 0;
}

void linux_clock_bind(linux_clock_t *c, hal_clock_t *hal)
{
    hal->now_us = linux_clock_now_us;
    hal->ctx = c;
}
