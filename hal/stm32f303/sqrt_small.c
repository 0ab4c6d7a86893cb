/*
 * Double sqrt for the STM32F303 image (no double-precision FPU): newlib's is its errno wrapper and
 * fdlibm's bit-by-bit e_sqrt on 32-bit halves, 524 B of flash; this is the same digit-by-digit
 * method on 64-bit integers, 344 B. Correctly rounded, as IEEE 754 requires of sqrt (so the same
 * bits as newlib's in the QEMU image and glibc's on the host): the 54-bit integer root of the
 * significand scaled by 2^54, then rounded to 53 bits (an exact halfway root cannot occur).
 * Compiled everywhere as ibb_sqrt_small (tests/unit/stm32_sqrt_small_test.cpp checks it against
 * the host's sqrt bit for bit; once under QEMU mps2-an386 too, 100,000 arguments); in the STM32
 * image it is also `sqrt`, which takes precedence over libm's (-296 B of flash measured).
 */
#include <stdint.h>
#include <string.h>

double ibb_sqrt_small(double x);

double ibb_sqrt_small(double x)
{
    uint64_t u;
    memcpy(&u, &x, sizeof(u));
    int32_t e = (int32_t)((u >> 52) & 0x7FFu);
    uint64_t m = u & 0xFFFFFFFFFFFFFull;
    if (x != x) {
        return x + x; /* NaN (quiet) */
    }
    if ((u << 1) == 0u || u == 0x7FF0000000000000ull) {
        return x; /* +-0, +inf */
    }
    if ((u >> 63) != 0u) {
        return (x - x) / (x - x); /* negative: NaN, as fdlibm computes it */
    }
    if (e == 0) { /* subnormal: normalise */
        while ((m >> 52) == 0u) {
            m <<= 1;
            e--;
        }
        e++;
    } else {
        m |= 1ull << 52;
    }
    int32_t ex = e - 1075; /* x = m 2^ex, 2^52 <= m < 2^53 */
    if (ex & 1) {
        m <<= 1;
        ex--;
    }
    /* root = floor(sqrt(m 2^54)), 2^53 <= root < 2^54: the radicand's bit pairs from the top,
     * 27 of m and then 27 zero pairs */
    uint64_t rem = 0u, root = 0u;
    for (int32_t i = 52; i >= -54; i -= 2) {
        rem = (rem << 2) | (i >= 0 ? (m >> i) & 3u : 0u);
        root <<= 1;
        const uint64_t cand = (root << 1) | 1u;
        if (rem >= cand) {
            rem -= cand;
            root |= 1u;
        }
    }
    const uint64_t mant = (root + 1u) >> 1; /* 2^52 .. 2^53: a carry moves into the exponent */
    const uint64_t bits = ((uint64_t)(ex / 2 + 1049 - 1) << 52) + mant;
    double r;
    memcpy(&r, &bits, sizeof(r));
    return r;
}

#ifdef IBB_SQRT_SMALL_IS_SQRT
double sqrt(double x) __attribute__((alias("ibb_sqrt_small")));
#endif
