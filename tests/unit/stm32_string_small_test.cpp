// The STM32 image's strlen, strchr, strcpy and strncmp (hal/stm32f303/string_small.c) against the
// host C library's, on every pair of short strings over a small alphabet (with bytes >= 0x80).
#include <gtest/gtest.h>

#include <cstring>
#include <string>
#include <vector>

extern "C" {
#include "../../hal/stm32f303/string_small.c"
}

namespace {

int sign(int v)
{
    return (v > 0) - (v < 0);
}

std::vector<std::string> words()
{
    const char alpha[] = {'a', 'b', '\x80', '\xff'};
    std::vector<std::string> w{""};
    for (size_t len = 1; len <= 4; len++) {
        const size_t start = w.size();
        for (size_t i = 0; i < start; i++) {
            if (w[i].size() != len - 1) continue;
            for (char c : alpha) w.push_back(w[i] + c);
        }
    }
    return w;
}

TEST(Stm32StringSmall, MatchTheCLibrary)
{
    const std::vector<std::string> w = words();
    ASSERT_GT(w.size(), 300u);
    for (const std::string &a : w) {
        const char *s = a.c_str();
        EXPECT_EQ(ibb_strlen_small(s), std::strlen(s));
        for (int c : {0, int('a'), int('b'), 0x80, 0xff, -1, int('z'), 0x161}) {
            EXPECT_EQ(ibb_strchr_small(s, c), std::strchr(s, c)) << a << ' ' << c;
        }
        char d1[8], d2[8];
        std::memset(d1, 0x55, sizeof(d1));
        std::memset(d2, 0x55, sizeof(d2));
        EXPECT_EQ(ibb_strcpy_small(d1, s), d1);
        std::strcpy(d2, s);
        EXPECT_EQ(0, std::memcmp(d1, d2, sizeof(d1)));
        for (const std::string &b : w) {
            for (size_t n = 0; n <= 5; n++) {
                ASSERT_EQ(sign(ibb_strncmp_small(s, b.c_str(), n)), sign(std::strncmp(s, b.c_str(), n)))
                    << '"' << a << "\" \"" << b << "\" " << n;
            }
        }
    }
}

} // namespace
