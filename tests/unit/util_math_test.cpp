// firmware/util/ibb_math: accuracy against the host's long double libm (x86-64: 64-bit mantissa),
// an independent reference, on dense grids; the bounds asserted are the ones ibb_math.h states.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>

extern "C" {
#include "util/ibb_math.h"
}

namespace {

// Error of got in units of the last place of the float nearest to the reference (the ulp of the
// smallest normal below it, so subnormal results are measured in subnormal steps).
double ulps(float got, long double ref)
{
    const float r = static_cast<float>(ref);
    float a = std::fabs(r);
    if (a < std::numeric_limits<float>::min()) a = std::numeric_limits<float>::min();
    const long double ulp = static_cast<long double>(std::nextafter(a, INFINITY) - a);
    return static_cast<double>(std::fabs(static_cast<long double>(got) - ref) / ulp);
}

uint32_t bits(float f)
{
    uint32_t u;
    std::memcpy(&u, &f, 4);
    return u;
}

TEST(IbbMath, SinCosFloatWithinBounds)
{
    double max_ulp = 0, max_abs = 0;
    for (int64_t i = -4000000; i <= 4000000; i++) {
        const float x = static_cast<float>(i) * 2.048e-3f;  // +-8192 rad
        const long double rs = sinl(static_cast<long double>(x)), rc = cosl(static_cast<long double>(x));
        const float s = ibb_sinf(x), c = ibb_cosf(x);
        if (std::fabs(rs) > 1e-3L) max_ulp = std::max(max_ulp, ulps(s, rs));
        if (std::fabs(rc) > 1e-3L) max_ulp = std::max(max_ulp, ulps(c, rc));
        max_abs = std::max(max_abs, static_cast<double>(std::fabs(s - rs)));
        max_abs = std::max(max_abs, static_cast<double>(std::fabs(c - rc)));
        float s2, c2;
        ibb_sincosf(x, &s2, &c2);
        ASSERT_EQ(bits(s2), bits(s)) << x;
        ASSERT_EQ(bits(c2), bits(c)) << x;
    }
    // Small arguments, where sin(x) ~ x: relative accuracy all the way down.
    for (float x = 1e-30f; x < 1.0f; x *= 1.0001f) {
        max_ulp = std::max(max_ulp, ulps(ibb_sinf(x), sinl(static_cast<long double>(x))));
        max_ulp = std::max(max_ulp, ulps(ibb_cosf(x), cosl(static_cast<long double>(x))));
    }
    RecordProperty("sinf_cosf_max_ulp", std::to_string(max_ulp));
    std::printf("ibb_sinf/ibb_cosf |x| <= 8192: max %.3f ulp (|result| > 1e-3), max abs error %.3g\n", max_ulp,
                max_abs);
    EXPECT_LE(max_ulp, 1.6);
    EXPECT_LE(max_abs, 1.0e-7);
    // Large arguments (reduced in double), up to 2^20.
    double max_abs_large = 0;
    for (float x = 8192.0f; x < 1048576.0f; x *= 1.00001f) {
        max_abs_large = std::max(max_abs_large, static_cast<double>(std::fabs(ibb_sinf(x) - sinl(static_cast<long double>(x)))));
        max_abs_large = std::max(max_abs_large, static_cast<double>(std::fabs(ibb_cosf(-x) - cosl(static_cast<long double>(x)))));
    }
    std::printf("ibb_sinf/ibb_cosf 8192 < |x| < 2^20: max abs error %.3g\n", max_abs_large);
    EXPECT_LE(max_abs_large, 1.0e-7);
    // Odd / even, signed zero, non-finite.
    EXPECT_EQ(bits(ibb_sinf(-0.0f)), bits(-0.0f));
    EXPECT_EQ(ibb_cosf(0.0f), 1.0f);
    EXPECT_EQ(bits(ibb_sinf(-1.25f)), bits(-ibb_sinf(1.25f)));
    EXPECT_EQ(bits(ibb_cosf(-1.25f)), bits(ibb_cosf(1.25f)));
    EXPECT_TRUE(std::isnan(ibb_sinf(INFINITY)));
    EXPECT_TRUE(std::isnan(ibb_cosf(-INFINITY)));
    EXPECT_TRUE(std::isnan(ibb_sinf(NAN)));
}

TEST(IbbMath, ExpFloatWithinOneUlp)
{
    double max_ulp = 0;
    for (int64_t i = -10397000; i <= 8872000; i += 3) {
        const float x = static_cast<float>(i) * 1e-5f;
        max_ulp = std::max(max_ulp, ulps(ibb_expf(x), expl(static_cast<long double>(x))));
    }
    std::printf("ibb_expf -103.97 .. 88.72: max %.3f ulp\n", max_ulp);
    EXPECT_LE(max_ulp, 1.0);
    EXPECT_EQ(ibb_expf(0.0f), 1.0f);
    EXPECT_EQ(ibb_expf(89.0f), INFINITY);
    EXPECT_EQ(ibb_expf(-104.0f), 0.0f);
    EXPECT_TRUE(std::isnan(ibb_expf(NAN)));
    EXPECT_GT(ibb_expf(88.72f), 3.39e38f);  // e^88.72 = 3.3932e38
}

TEST(IbbMath, Atan2FloatWithinBounds)
{
    double max_ulp = 0, max_abs = 0;
    for (int i = -1500; i <= 1500; i++) {
        for (int j = -1500; j <= 1500; j++) {
            const float y = static_cast<float>(i) * 0.37f, x = static_cast<float>(j) * 0.41f;
            const long double r = atan2l(static_cast<long double>(y), static_cast<long double>(x));
            const float a = ibb_atan2f(y, x);
            if (r != 0.0L) max_ulp = std::max(max_ulp, ulps(a, r));
            max_abs = std::max(max_abs, static_cast<double>(std::fabs(a - r)));
        }
    }
    for (float t = 1e-20f; t < 1e20f; t *= 1.001f) {  // the ratio range, first octant and beyond
        max_ulp = std::max(max_ulp, ulps(ibb_atan2f(t, 1.0f), atan2l(static_cast<long double>(t), 1.0L)));
    }
    std::printf("ibb_atan2f: max %.3f ulp, max abs error %.3g rad\n", max_ulp, max_abs);
    EXPECT_LE(max_ulp, 2.6);
    EXPECT_LE(max_abs, 3.0e-7);
    // The signed zeros and infinities of C's atan2.
    EXPECT_EQ(bits(ibb_atan2f(0.0f, 1.0f)), bits(0.0f));
    EXPECT_EQ(bits(ibb_atan2f(-0.0f, 1.0f)), bits(-0.0f));
    EXPECT_NEAR(ibb_atan2f(0.0f, -0.0f), 3.14159265f, 1e-7f);
    EXPECT_NEAR(ibb_atan2f(-0.0f, -1.0f), -3.14159265f, 1e-7f);
    EXPECT_NEAR(ibb_atan2f(INFINITY, INFINITY), 0.78539816f, 1e-7f);
    EXPECT_NEAR(ibb_atan2f(-INFINITY, -INFINITY), -2.35619449f, 3e-7f);
    EXPECT_NEAR(ibb_atan2f(1.0f, 0.0f), 1.57079633f, 1e-7f);
    EXPECT_EQ(ibb_atan2f(1.0f, INFINITY), 0.0f);
    EXPECT_TRUE(std::isnan(ibb_atan2f(NAN, 1.0f)));
}

TEST(IbbMath, SinCosDoubleWithinBounds)
{
    double max_rel = 0, max_abs = 0;
    for (int64_t i = -2000000; i <= 2000000; i++) {
        const double x = static_cast<double>(i) * 0.0500001;  // +-1e5 rad
        const long double rs = sinl(static_cast<long double>(x)), rc = cosl(static_cast<long double>(x));
        const double s = ibb_sin(x), c = ibb_cos(x);
        if (std::fabs(rs) > 1e-3L) max_rel = std::max(max_rel, static_cast<double>(std::fabs((s - rs) / rs)));
        if (std::fabs(rc) > 1e-3L) max_rel = std::max(max_rel, static_cast<double>(std::fabs((c - rc) / rc)));
        max_abs = std::max(max_abs, static_cast<double>(std::fabs(s - rs)));
        max_abs = std::max(max_abs, static_cast<double>(std::fabs(c - rc)));
    }
    // Latitudes, finely: the geodetic use.
    for (double lat = -1.5707963; lat <= 1.5707963; lat += 1e-6) {
        const long double rs = sinl(static_cast<long double>(lat));
        if (std::fabs(rs) > 1e-3L) max_rel = std::max(max_rel, static_cast<double>(std::fabs((ibb_sin(lat) - rs) / rs)));
    }
    std::printf("ibb_sin/ibb_cos |x| <= 1e5: max relative error %.3g, max abs %.3g\n", max_rel, max_abs);
    EXPECT_LE(max_rel, 4e-16);
    EXPECT_LE(max_abs, 4e-16);
    EXPECT_TRUE(std::isnan(ibb_sin(INFINITY)));
    EXPECT_EQ(ibb_cos(0.0), 1.0);
}

// The rounding helpers against C's lround / lroundf, halfway cases and their neighbours included.
TEST(IbbMath, RoundingMatchesLround)
{
    uint32_t st = 99;
    for (int i = 0; i < 400000; i++) {
        st = st * 1664525u + 1013904223u;
        const double base = std::ldexp(static_cast<double>(st), -static_cast<int>(st % 31u)) - 1e9 * ((st >> 7) & 1u);
        for (double x : {base, std::floor(base) + 0.5, std::nextafter(std::floor(base) + 0.5, 0.0),
                         std::nextafter(std::floor(base) + 0.5, 3e9), -std::floor(base) - 0.5}) {
            if (std::fabs(x) < 2147483646.0) {
                ASSERT_EQ(ibb_lround_i32(x), static_cast<int32_t>(std::lround(x))) << x;
            }
        }
        const float f = std::ldexp(static_cast<float>(st >> 8), -static_cast<int>(st % 23u));
        for (float x : {f, std::floor(f) + 0.5f, std::nextafter(std::floor(f) + 0.5f, 0.0f),
                        std::nextafter(std::floor(f) + 0.5f, 1e30f)}) {
            ASSERT_EQ(ibb_lroundf_u32(x), static_cast<uint32_t>(std::lroundf(x))) << x;
        }
    }
    EXPECT_EQ(ibb_lround_i32(-0.49999999999999994), 0);
    EXPECT_EQ(ibb_lround_i32(0.49999999999999994), 0);
    EXPECT_EQ(ibb_lround_i32(-2.5), -3);
    EXPECT_EQ(ibb_lroundf_u32(0.49999997f), 0u);
    EXPECT_EQ(ibb_lroundf_u32(-1.0f), 0u);
    EXPECT_EQ(ibb_lroundf_u32(1e30f), UINT32_MAX);
    EXPECT_EQ(ibb_lroundf_u32(4294967040.0f), 4294967040u);
}

}  // namespace
