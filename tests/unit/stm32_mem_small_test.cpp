// The STM32 image's memcpy and memset (hal/stm32f303/mem_small.c) against the C library's: every
// source and destination alignment (0..7), every length 0..64, the bytes around the target kept.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>

extern "C" {
#include "../../hal/stm32f303/mem_small.c"
}

namespace {

TEST(Stm32MemSmall, MatchTheCLibrary)
{
    alignas(8) unsigned char src[96], a[96], b[96];
    for (size_t i = 0; i < sizeof(src); i++) src[i] = static_cast<unsigned char>(i * 37u + 11u);
    for (size_t so = 0; so < 8; so++) {
        for (size_t d_o = 0; d_o < 8; d_o++) {
            for (size_t n = 0; n <= 64; n++) {
                std::memset(a, 0xA5, sizeof(a));
                std::memset(b, 0xA5, sizeof(b));
                ASSERT_EQ(ibb_memcpy_small(a + d_o, src + so, n), a + d_o);
                std::memcpy(b + d_o, src + so, n);
                ASSERT_EQ(0, std::memcmp(a, b, sizeof(a))) << so << ' ' << d_o << ' ' << n;
            }
        }
        for (size_t n = 0; n <= 64; n++) {
            for (int c : {0, 0x5A, 0xFF, 0x1FF, -1}) {
                std::memcpy(a, src, sizeof(a));
                std::memcpy(b, src, sizeof(b));
                ASSERT_EQ(ibb_memset_small(a + so, c, n), a + so);
                std::memset(b + so, c, n);
                ASSERT_EQ(0, std::memcmp(a, b, sizeof(a))) << so << ' ' << n << ' ' << c;
            }
        }
    }
}

} // namespace
