/*
 * fminf, fmaxf, floorf and memcmp for the STM32F303 image, in a few bytes each (newlib's with the
 * __fpclassifyf they call: 420 B of flash). fminf / fmaxf are newlib's own definitions (a NaN
 * operand gives the other one; otherwise x < y ? x : y and x > y ? x : y), so the board computes
 * what the QEMU image and newlib compute; floorf is exact (the truncation of |x| < 2^23 is exact,
 * one step down for negative non-integers; zeros, integers beyond 2^23, infinities and NaN as they
 * are). memcmp: the difference of the first differing bytes as unsigned char. Compiled everywhere
 * as ibb_*_small (tests/unit/stm32_libm_small_test.cpp checks them against the host's); in the
 * STM32 image they also carry the C library's names.
 */
#include <stddef.h>
#include <stdint.h>

float ibb_fminf_small(float x, float y);
float ibb_fmaxf_small(float x, float y);
float ibb_floorf_small(float x);
int ibb_memcmp_small(const void *a, const void *b, size_t n);

float ibb_fminf_small(float x, float y)
{
    if (x != x) {
        return y;
    }
    if (y != y) {
        return x;
    }
    return x < y ? x : y;
}

float ibb_fmaxf_small(float x, float y)
{
    if (x != x) {
        return y;
    }
    if (y != y) {
        return x;
    }
    return x > y ? x : y;
}

float ibb_floorf_small(float x)
{
    if (x != x) {
        return x + x;
    }
    if (!(x > -8388608.0f && x < 8388608.0f) || x == 0.0f) {
        return x; /* already an integer (or infinite), or a signed zero */
    }
    float t = (float)(int32_t)x; /* toward zero, exact */
    if (t > x) {
        t -= 1.0f;
    }
    return (t == 0.0f && x < 0.0f) ? -0.0f : t;
}

int ibb_memcmp_small(const void *a, const void *b, size_t n)
{
    const unsigned char *p = (const unsigned char *)a, *q = (const unsigned char *)b;
    for (; n != 0u; n--, p++, q++) {
        if (*p != *q) {
            return (int)*p - (int)*q;
        }
    }
    return 0;
}

#ifdef IBB_LIBM_SMALL_IS_LIBM
float fminf(float x, float y) __attribute__((alias("ibb_fminf_small")));
float fmaxf(float x, float y) __attribute__((alias("ibb_fmaxf_small")));
float floorf(float x) __attribute__((alias("ibb_floorf_small")));
int memcmp(const void *a, const void *b, size_t n) __attribute__((alias("ibb_memcmp_small")));
#endif
