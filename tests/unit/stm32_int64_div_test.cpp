// The STM32 image's 64-bit division (hal/stm32f303/int64_div.c, the image's __aeabi_uldivmod and
// __aeabi_ldivmod) against the host's / and %, over every magnitude of both operands.
#include <gtest/gtest.h>

#include <cstdint>
#include <limits>

#include "../../hal/stm32f303/int64_div.c"

namespace {

uint64_t next(uint64_t &s)
{
    s ^= s << 13;
    s ^= s >> 7;
    s ^= s << 17;
    return s;
}

TEST(Stm32Int64Div, UnsignedMatchesTheCompiler)
{
    uint64_t s = 0x243F6A8885A308D3ull;
    const uint64_t edges[] = {1u, 2u, 3u, 10u, 1000000u, 0xFFFFFFFFu, 0x100000000u, 0x7FFFFFFFFFFFFFFFull,
                              0x8000000000000000ull, std::numeric_limits<uint64_t>::max()};
    for (uint64_t a : edges) {
        for (uint64_t b : edges) {
            uint64_t r;
            EXPECT_EQ(ibb_udivmod64(a, b, &r), a / b) << a << " / " << b;
            EXPECT_EQ(r, a % b) << a << " % " << b;
        }
    }
    for (int i = 0; i < 2000000; i++) {
        uint64_t a = next(s), b = next(s);
        a >>= a & 63u;
        b >>= b & 63u;
        if (b == 0u) b = 7u;
        uint64_t r;
        ASSERT_EQ(ibb_udivmod64(a, b, &r), a / b) << a << " / " << b;
        ASSERT_EQ(r, a % b) << a << " % " << b;
    }
    uint64_t r;
    EXPECT_EQ(ibb_udivmod64(5u, 0u, &r), std::numeric_limits<uint64_t>::max());
    EXPECT_EQ(r, 5u);
    EXPECT_EQ(ibb_udivmod64(0u, 0u, &r), 0u);
}

TEST(Stm32Int64Div, SignedMatchesTheCompiler)
{
    uint64_t s = 0x13198A2E03707344ull;
    const int64_t edges[] = {1, -1, 2, -3, 1000000, -4294967296ll, std::numeric_limits<int64_t>::max(),
                             std::numeric_limits<int64_t>::min() + 1};
    for (int64_t a : edges) {
        for (int64_t b : edges) {
            int64_t r;
            EXPECT_EQ(ibb_divmod64(a, b, &r), a / b) << a << " / " << b;
            EXPECT_EQ(r, a % b) << a << " % " << b;
        }
    }
    for (int i = 0; i < 1000000; i++) {
        const uint64_t x = next(s), y = next(s);
        int64_t a = static_cast<int64_t>(x) >> (x & 63u), b = static_cast<int64_t>(y) >> (y & 63u);
        if (a == std::numeric_limits<int64_t>::min()) a++;
        if (b == 0) b = -5;
        int64_t r;
        ASSERT_EQ(ibb_divmod64(a, b, &r), a / b) << a << " / " << b;
        ASSERT_EQ(r, a % b) << a << " % " << b;
    }
    int64_t r;
    EXPECT_EQ(ibb_divmod64(-5, 0, &r), std::numeric_limits<int64_t>::max());
    EXPECT_EQ(r, -5);
}

} // namespace
