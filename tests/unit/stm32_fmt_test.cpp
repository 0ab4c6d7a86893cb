// The STM32 image's line formatter (hal/stm32f303/fmt.c): fmt_f against written-out text and
// against the chains of fmt_str / fmt_u32 / fmt_fix / fmt_scaled calls the board's lines were
// built with before (the same text, value for value).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <random>
#include <string>

extern "C" {
#include "../../hal/stm32f303/fmt.c"
}

namespace {

std::string text(const fmt_line_t &l)
{
    return std::string(l.buf, l.n);
}

// The chain the board used for a time: seconds, '.', three digits of milliseconds.
void chain_time(fmt_line_t *l, uint64_t t_us)
{
    fmt_u32(l, (uint32_t)(t_us / 1000000u));
    fmt_char(l, '.');
    const uint32_t ms = (uint32_t)((t_us / 1000u) % 1000u);
    fmt_char(l, (char)('0' + ms / 100u));
    fmt_char(l, (char)('0' + (ms / 10u) % 10u));
    fmt_char(l, (char)('0' + ms % 10u));
}

int32_t chain_deg_e7(double deg)
{
    if (!(deg >= -180.0 && deg <= 180.0)) return 0;
    const double s = deg * 1e7;
    return (int32_t)(s < 0.0 ? s - 0.5 : s + 0.5);
}

TEST(Stm32Fmt, WrittenOutLines)
{
    fmt_line_t l;
    fmt_init(&l);
    const uint64_t t = 12345678u;
    const double lat = 48.1234567, lon = -11.5;
    const float h = 512.34f, v = 13.889f, nanv = NAN, big = 3e9f;
    fmt_f(&l, "N t=%T %s lat=%L lon=%L h=%1 v=%2 n=%3 b=%0 u=%u x=%x %% %q", &t, "GNSS", &lat, &lon, &h, &v, &nanv,
          &big, 4294967295u, 0x00ABCDEFu);
    EXPECT_EQ(text(l), "N t=12.345 GNSS lat=48.1234567 lon=-11.5000000 h=512.3 v=13.89 n=nan b=ovf u=4294967295 "
                       "x=0x00abcdef % q");

    fmt_init(&l);
    const double out = 181.0;
    fmt_f(&l, "E %s %s|%L|", "timeout", static_cast<const char *>(nullptr), &out);
    EXPECT_EQ(text(l), "E timeout |0.0000000|");

    fmt_init(&l); // a trailing lone % ends the text
    fmt_f(&l, "a%");
    EXPECT_EQ(text(l), "a");
}

TEST(Stm32Fmt, LongLineCutAndMarked)
{
    fmt_line_t l;
    fmt_init(&l);
    const std::string s(300, 'x');
    fmt_f(&l, "%s", s.c_str());
    fmt_end(&l);
    EXPECT_EQ(l.n, FMT_LINE_MAX);
    EXPECT_TRUE(l.truncated);
    EXPECT_EQ(text(l).substr(FMT_LINE_MAX - 3u), "~\r\n");
}

TEST(Stm32Fmt, SameAsTheCallChains)
{
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> deg(-200.0, 200.0);
    std::uniform_real_distribution<float> val(-3000.0f, 3000.0f);
    std::uniform_int_distribution<uint64_t> us(0u, 1ull << 40);
    std::uniform_int_distribution<uint32_t> u32;
    for (int k = 0; k < 20000; k++) {
        const uint64_t t = us(rng);
        const double lat = deg(rng), lon = deg(rng);
        const float a = val(rng), b = val(rng) * 1e-3f, c = k % 97 == 0 ? NAN : val(rng) * 1e4f;
        const uint32_t n = u32(rng);
        fmt_line_t want;
        fmt_init(&want);
        fmt_str(&want, "EV ");
        fmt_u32(&want, n);
        fmt_str(&want, " t0=");
        chain_time(&want, t);
        fmt_str(&want, " a=");
        fmt_fix(&want, a, 2u);
        fmt_str(&want, " b=");
        fmt_fix(&want, b, 6u);
        fmt_str(&want, " c=");
        fmt_fix(&want, c, 0u);
        fmt_str(&want, " lat=");
        fmt_scaled(&want, chain_deg_e7(lat), 7u);
        fmt_str(&want, " lon=");
        fmt_scaled(&want, chain_deg_e7(lon), 7u);
        fmt_str(&want, " x=");
        fmt_hex(&want, n, 8u);
        fmt_line_t got;
        fmt_init(&got);
        fmt_f(&got, "EV %u t0=%T a=%2 b=%6 c=%0 lat=%L lon=%L x=%x", n, &t, &a, &b, &c, &lat, &lon, n);
        ASSERT_EQ(text(got), text(want)) << k;
    }
}

} // namespace
