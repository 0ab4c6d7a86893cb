// The STM32 image's 64-bit integer -> float helpers (hal/stm32f303/int64_to_float.c, the image's
// __aeabi_ul2f / __aeabi_l2f) against the host compiler's own conversions (correctly rounded,
// round to nearest even): bit for bit.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <limits>

#include "../../hal/stm32f303/int64_to_float.c"

namespace {

uint32_t bits(float f)
{
    uint32_t u;
    std::memcpy(&u, &f, sizeof(u));
    return u;
}

uint64_t next(uint64_t &s)
{
    s ^= s << 13;
    s ^= s >> 7;
    s ^= s << 17;
    return s;
}

TEST(Stm32Int64ToFloat, UnsignedMatchesTheCompilerBitForBit)
{
    const uint64_t edges[] = {0u, 1u, 0xFFFFFFFFu, 0x100000000u, 0x1000001u, 0x1000003u, (1ull << 40) + (1ull << 16),
                              (1ull << 40) + (1ull << 16) + 1u, (1ull << 40) + (3ull << 16), 0x7FFFFFFFFFFFFFFFull,
                              0x8000000000000000ull, 0xFFFFFF8000000000ull, 0xFFFFFF7FFFFFFFFFull,
                              std::numeric_limits<uint64_t>::max()};
    for (uint64_t v : edges) EXPECT_EQ(bits(ibb_u64_to_f32(v)), bits(static_cast<float>(v))) << v;
    uint64_t s = 0x9E3779B97F4A7C15ull;
    for (int i = 0; i < 2000000; i++) {
        const uint64_t r = next(s);
        const uint64_t v = r >> (r & 63u); // every magnitude
        ASSERT_EQ(bits(ibb_u64_to_f32(v)), bits(static_cast<float>(v))) << v;
        // exact ties and their neighbours at the rounding position of this magnitude
        const uint64_t top = v | 0x100000000ull;
        const int sh = 64 - __builtin_clzll(top) - 24;
        const uint64_t tie = (top >> sh << sh) | (1ull << (sh - 1));
        for (uint64_t t : {tie - 1u, tie, tie + 1u}) ASSERT_EQ(bits(ibb_u64_to_f32(t)), bits(static_cast<float>(t))) << t;
    }
}

TEST(Stm32Int64ToFloat, SignedMatchesTheCompilerBitForBit)
{
    const int64_t edges[] = {0, -1, 1, std::numeric_limits<int64_t>::min(), std::numeric_limits<int64_t>::max(),
                             -(1ll << 40) - (1ll << 16), -16777217, 16777217, -4294967296ll};
    for (int64_t v : edges) EXPECT_EQ(bits(ibb_i64_to_f32(v)), bits(static_cast<float>(v))) << v;
    uint64_t s = 0xD1B54A32D192ED03ull;
    for (int i = 0; i < 1000000; i++) {
        const uint64_t r = next(s);
        const int64_t v = static_cast<int64_t>(r) >> (r & 63u);
        ASSERT_EQ(bits(ibb_i64_to_f32(v)), bits(static_cast<float>(v))) << v;
    }
}

} // namespace
