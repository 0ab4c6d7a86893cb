/*
 * libm_cmp: the bit patterns of float libm results over fixed pseudo-random arguments, one line per
 * argument set. Built for the host (tools/qemu/Makefile, glibc) and for QEMU mps2-an386
 * (ibb-qemu-libm.elf, newlib); tools/ibb/bench_perf.py compares the two outputs to show how often
 * the two libms round the same function differently, the source of the ARM/host differences.
 * Both builds use -ffp-contract=off; the arguments are formed with exact float operations.
 * The last six columns are the project's firmware/util/ibb_math on the same arguments, which must
 * be bit-identical on both sides.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "util/ibb_math.h"

#define N_ARGS 50000

static uint32_t s_x = 12345u;

static uint32_t rnd(void)
{
    s_x ^= s_x << 13;
    s_x ^= s_x >> 17;
    s_x ^= s_x << 5;
    return s_x;
}

static float uniform(float half_range)
{
    return ((float)(rnd() & 0xFFFFFFu) / 16777216.0f - 0.5f) * 2.0f * half_range;
}

static unsigned long long bits_d(double d)
{
    uint64_t u;
    memcpy(&u, &d, sizeof u);
    return (unsigned long long)u;
}

static unsigned long bits(float f)
{
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    return (unsigned long)u;
}

int main(void)
{
    /* sinf cosf atan2f expf logf sqrtf asinf | ibb_sinf ibb_cosf ibb_atan2f ibb_expf ibb_sin ibb_cos */
    for (int i = 0; i < N_ARGS; i++) {
        const float a = uniform(10.0f), b = uniform(10.0f), c = uniform(1.0f);
        const float r[7] = {sinf(a), cosf(a), atan2f(a, b), expf(a * 0.25f), logf(fabsf(a) + 1e-3f),
                            sqrtf(fabsf(a)), asinf(c)};
        printf("%08lx %08lx %08lx %08lx %08lx %08lx %08lx", bits(r[0]), bits(r[1]), bits(r[2]), bits(r[3]),
               bits(r[4]), bits(r[5]), bits(r[6]));
        const double ad = (double)a * 1.2345678901234567; /* a double that is not a float */
        printf(" %08lx %08lx %08lx %08lx %016llx %016llx\n", bits(ibb_sinf(a)), bits(ibb_cosf(a)),
               bits(ibb_atan2f(a, b)), bits(ibb_expf(a * 0.25f)), bits_d(ibb_sin(ad)), bits_d(ibb_cos(ad)));
    }
    return fflush(stdout) == 0 ? 0 : 1;
}
