// The STM32 image's fminf, fmaxf, floorf and memcmp (hal/stm32f303/libm_small.c) against the
// host's: the same bits (signed zeros and NaN operands included; memcmp: the same sign).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>

extern "C" {
#include "../../hal/stm32f303/libm_small.c"
}

namespace {

uint32_t bits(float f)
{
    uint32_t u;
    std::memcpy(&u, &f, sizeof(u));
    return u;
}

int sign(int v)
{
    return (v > 0) - (v < 0);
}

TEST(Stm32LibmSmall, MatchTheHost)
{
    const float inf = std::numeric_limits<float>::infinity(), nan = std::nanf("");
    const float special[] = {0.0f, -0.0f, 0.5f, -0.5f, 1.0f, -1.0f, 2.5f, -2.5f, 8388607.5f, -8388607.5f,
                             8388608.0f, -8388609.0f, 1e30f, -1e30f, inf, -inf, 1e-45f, -1e-45f};
    for (float x : special) {
        EXPECT_EQ(bits(ibb_floorf_small(x)), bits(std::floor(x))) << x;
        for (float y : special) {
            EXPECT_EQ(bits(ibb_fminf_small(x, y)), bits(x < y ? x : y)) << x << ' ' << y; // newlib's definition
            EXPECT_EQ(bits(ibb_fmaxf_small(x, y)), bits(x > y ? x : y)) << x << ' ' << y;
        }
        EXPECT_EQ(bits(ibb_fminf_small(x, nan)), bits(x));
        EXPECT_EQ(bits(ibb_fminf_small(nan, x)), bits(x));
        EXPECT_EQ(bits(ibb_fmaxf_small(x, nan)), bits(x));
        EXPECT_EQ(bits(ibb_fmaxf_small(nan, x)), bits(x));
    }
    EXPECT_TRUE(std::isnan(ibb_floorf_small(nan)));
    EXPECT_TRUE(std::isnan(ibb_fminf_small(nan, nan)));
    uint32_t s = 7;
    for (int i = 0; i < 3000000; i++) {
        s = s * 1664525u + 1013904223u;
        float x;
        std::memcpy(&x, &s, sizeof(x));
        if (std::isnan(x)) continue;
        ASSERT_EQ(bits(ibb_floorf_small(x)), bits(std::floor(x))) << x;
        const float y = static_cast<float>(static_cast<int32_t>(s)) / 1024.0f; // every fraction
        ASSERT_EQ(bits(ibb_floorf_small(y)), bits(std::floor(y))) << y;
        if (x != y) { // fmin of +0 and -0 may give either zero; otherwise the host's fmin / fmax
            ASSERT_EQ(bits(ibb_fminf_small(x, y)), bits(std::fmin(x, y))) << x << ' ' << y;
            ASSERT_EQ(bits(ibb_fmaxf_small(x, y)), bits(std::fmax(x, y))) << x << ' ' << y;
        }
    }
    const unsigned char a[] = {1, 2, 0x80, 0xFF, 0}, b[] = {1, 2, 0x7F, 0xFF, 1};
    for (size_t n = 0; n <= sizeof(a); n++) {
        EXPECT_EQ(sign(ibb_memcmp_small(a, b, n)), sign(std::memcmp(a, b, n))) << n;
        EXPECT_EQ(sign(ibb_memcmp_small(b, a, n)), sign(std::memcmp(b, a, n))) << n;
        EXPECT_EQ(ibb_memcmp_small(a, a, n), 0);
    }
}

} // namespace
