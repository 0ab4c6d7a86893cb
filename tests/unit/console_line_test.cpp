// The console's line formatter (firmware/console/console_line.h) with the conversions the STM32F303
// board's own lines use (hal/stm32f303/main.c: %T time, %L degrees, %x hex), written out and against
// references built with the C library's snprintf on random values. (The board had a formatter of
// its own, hal/stm32f303/fmt.c, until the image kept only this one.)
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <random>
#include <string>

extern "C" {
#include "console/console_line.h"
}

namespace {

std::string text(const con_line_t &l)
{
    return std::string(l.buf, l.n);
}

// seconds.milliseconds of a microsecond count
std::string ref_time(uint64_t t_us)
{
    char b[40];
    std::snprintf(b, sizeof(b), "%u.%03u", (unsigned)(t_us / 1000000u), (unsigned)((t_us / 1000u) % 1000u));
    return b;
}

// degrees to 1e-7 degrees rounded half away from zero, 0 outside +-180, printed with 7 decimals
std::string ref_deg(double deg)
{
    const double e7 = (deg >= -180.0 && deg <= 180.0) ? deg * 1e7 : 0.0;
    const long long q = std::llround(e7);
    char b[40];
    std::snprintf(b, sizeof(b), "%s%lld.%07lld", q < 0 ? "-" : "", std::llabs(q) / 10000000, std::llabs(q) % 10000000);
    return b;
}

TEST(ConsoleLineFormat, WrittenOutBoardLines)
{
    con_line_t l;
    cl_init(&l);
    const uint64_t t = 12345678u;
    const double lat = 48.1234567, lon = -11.5;
    const float h = 512.34f, v = 13.889f, nanv = NAN;
    cl_fmt(&l, "N t=%T %s lat=%L lon=%L h=%1 v=%2 n=%3 u=%u x=%x %% %q", &t, "GNSS", &lat, &lon, &h, &v, &nanv,
           4294967295u, 0x00ABCDEFu);
    EXPECT_EQ(text(l), "N t=12.345 GNSS lat=48.1234567 lon=-11.5000000 h=512.3 v=13.89 n=nan u=4294967295 "
                       "x=0x00abcdef % q");

    cl_init(&l);
    const double out = 181.0, nand = NAN, south = -0.00000004, tiny = 0.00000005;
    const uint64_t t0 = 999u, tbig = 4294967295999999ull;
    cl_fmt(&l, "%L|%L|%L|%L|%T|%T|%x", &out, &nand, &south, &tiny, &t0, &tbig, 0u);
    EXPECT_EQ(text(l), "0.0000000|0.0000000|0.0000000|0.0000001|0.000|4294967295.999|0x00000000");

    cl_init(&l); // a trailing lone % ends the text
    cl_fmt(&l, "a%");
    EXPECT_EQ(text(l), "a");
}

TEST(ConsoleLineFormat, TimeDegreesHexAgainstTheCLibrary)
{
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> deg(-200.0, 200.0);
    std::uniform_int_distribution<uint64_t> us(0u, 1ull << 40);
    std::uniform_int_distribution<uint32_t> u32;
    for (int k = 0; k < 20000; k++) {
        const uint64_t t = us(rng);
        const double lat = k % 10 == 0 ? std::round(deg(rng) * 1e7) / 1e7 + 0.5e-7 : deg(rng), lon = deg(rng);
        const uint32_t n = u32(rng);
        char hex[16];
        std::snprintf(hex, sizeof(hex), "0x%08x", (unsigned)n);
        const std::string want = "EV " + std::to_string(n) + " t0=" + ref_time(t) + " lat=" + ref_deg(lat) +
                                 " lon=" + ref_deg(lon) + " x=" + hex;
        con_line_t got;
        cl_init(&got);
        cl_fmt(&got, "EV %u t0=%T lat=%L lon=%L x=%x", (unsigned)n, &t, &lat, &lon, (unsigned)n);
        ASSERT_EQ(text(got), want) << k;
    }
}

TEST(ConsoleLineFormat, LongLineCutAndMarked)
{
    con_line_t l;
    cl_init(&l);
    const std::string s(300, 'x');
    cl_fmt(&l, "%s", s.c_str());
    EXPECT_TRUE(l.cut);
    EXPECT_EQ(l.n, CONSOLE_OUT_LINE - 1u);
    EXPECT_EQ(text(l), std::string(CONSOLE_OUT_LINE - 2u, 'x') + "~");
}

} // namespace
