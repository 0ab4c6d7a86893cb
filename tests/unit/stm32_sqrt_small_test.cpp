// The STM32 image's double sqrt (hal/stm32f303/sqrt_small.c) against the host's correctly rounded
// sqrt, bit for bit, over every exponent (subnormals included) and the special values.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>

#include "../../hal/stm32f303/sqrt_small.c"

namespace {

uint64_t bits(double d)
{
    uint64_t u;
    std::memcpy(&u, &d, sizeof(u));
    return u;
}

TEST(Stm32SqrtSmall, MatchesTheHostBitForBit)
{
    const double inf = std::numeric_limits<double>::infinity();
    EXPECT_EQ(bits(ibb_sqrt_small(0.0)), bits(0.0));
    EXPECT_EQ(bits(ibb_sqrt_small(-0.0)), bits(-0.0));
    EXPECT_EQ(ibb_sqrt_small(inf), inf);
    EXPECT_TRUE(std::isnan(ibb_sqrt_small(-inf)));
    EXPECT_TRUE(std::isnan(ibb_sqrt_small(-1.0)));
    EXPECT_TRUE(std::isnan(ibb_sqrt_small(std::nan(""))));
    for (double x : {1.0, 2.0, 4.0, 0.25, 5e-324, 2.2250738585072009e-308, 2.2250738585072014e-308,
                     std::numeric_limits<double>::max(), 9.8, 1.0 - 1e-16}) {
        EXPECT_EQ(bits(ibb_sqrt_small(x)), bits(std::sqrt(x))) << x;
    }
    uint64_t s = 88172645463325252ull;
    for (int i = 0; i < 3000000; i++) {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        const uint64_t u = s >> 1; // positive, every exponent
        double x;
        std::memcpy(&x, &u, sizeof(x));
        if (!std::isfinite(x)) continue;
        ASSERT_EQ(bits(ibb_sqrt_small(x)), bits(std::sqrt(x))) << x;
        const double sq = std::sqrt(x) * std::sqrt(x); // near perfect squares
        ASSERT_EQ(bits(ibb_sqrt_small(sq)), bits(std::sqrt(sq))) << sq;
    }
}

} // namespace
