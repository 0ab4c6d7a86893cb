// host_sim/fmt_fixed.h: ibb-sim's "%.Nf" formatter must print exactly what snprintf prints (the
// reference: the C library's printf) for every value, so that track.csv, track.geojson and track.kml
// stay byte-identical. Random doubles and floats over the output ranges and beyond, exact ties,
// rounding carries, signed zeros and tiny negatives, the fallback's values (large, NaN, infinities,
// other precisions) and truncation.
#include <gtest/gtest.h>

#include <cfloat>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <random>
#include <string>

#include "../../host_sim/fmt_fixed.h"

namespace {

const double kInf = std::numeric_limits<double>::infinity();

std::string ref(double v, int decimals)
{
    char b[FMT_FIXED_MAX_LEN + 8];
    const int n = snprintf(b, sizeof b, "%.*f", decimals, v);
    EXPECT_GE(n, 0);
    return std::string(b);
}

// Failures name the value by its bits (%a) so that a mismatch can be reproduced.
::testing::AssertionResult same(double v, int decimals)
{
    char b[FMT_FIXED_MAX_LEN + 8];
    memset(b, 'x', sizeof b);
    const int n = fmt_fixed(b, sizeof b, v, decimals);
    const std::string want = ref(v, decimals);
    if (n == (int)want.size() && want == b) return ::testing::AssertionSuccess();
    char hex[64];
    snprintf(hex, sizeof hex, "%a", v);
    return ::testing::AssertionFailure() << "v = " << hex << " decimals " << decimals << ": got \"" << b << "\" (" << n
                                         << "), printf \"" << want << "\"";
}

std::string fmt(double v, int decimals)
{
    char b[FMT_FIXED_MAX_LEN + 8];
    fmt_fixed(b, sizeof b, v, decimals);
    return std::string(b);
}

double from_bits(uint64_t u)
{
    double d;
    memcpy(&d, &u, sizeof d);
    return d;
}

TEST(HostSimFmt, RandomBitPatternsAllPrecisions)
{
    // exponents around the fast path's range and its 1e9 limit, mantissas and signs at random
    std::mt19937_64 rng(20261214u);
    std::uniform_int_distribution<int> bexp(1023 - 60, 1023 + 34), dec(0, 9);
    for (int k = 0; k < 200000; k++) {
        const uint64_t u = (rng() & ((UINT64_C(1) << 52) - 1u)) | ((uint64_t)bexp(rng) << 52) | (rng() & (UINT64_C(1) << 63));
        ASSERT_TRUE(same(from_bits(u), dec(rng)));
    }
}

TEST(HostSimFmt, RandomOutputValues)
{
    // what the writers print: lat/lon with 9 decimals, time with 6, floats (promoted) with 3 and 2
    std::mt19937_64 rng(7u);
    std::uniform_real_distribution<double> lat(-90.0, 90.0), lon(-180.0, 180.0), t(0.0, 1.0e6), x(-5.0e4, 5.0e4);
    for (int k = 0; k < 100000; k++) {
        ASSERT_TRUE(same(lat(rng), 9));
        ASSERT_TRUE(same(lon(rng), 9));
        ASSERT_TRUE(same((double)(uint64_t)t(rng) * 1e-6 * 1e3, 6));
        ASSERT_TRUE(same((double)(float)x(rng), 3));
        ASSERT_TRUE(same((double)(float)x(rng), 2));
    }
    // every time stamp of a 200 Hz log, as track.csv prints it ((double)t_us * 1e-6)
    for (uint64_t t_us = 0; t_us < 20000000u; t_us += 4999u) ASSERT_TRUE(same((double)t_us * 1e-6, 6));
}

TEST(HostSimFmt, RandomFloatBitPatterns)
{
    std::mt19937 rng(99u);
    for (int k = 0; k < 100000; k++) {
        uint32_t u = rng();
        float f;
        memcpy(&f, &u, sizeof f);
        ASSERT_TRUE(same((double)f, 3));
        ASSERT_TRUE(same((double)f, 2));
    }
}

TEST(HostSimFmt, ExactTiesRoundToEven)
{
    // v * 10^d = n + 1/2 exactly for v = odd / 2^(d+1): printf rounds those to even
    EXPECT_EQ(ref(0.125, 2), "0.12"); // the reference itself: round half to even
    EXPECT_EQ(ref(0.375, 2), "0.38");
    std::mt19937_64 rng(3u);
    for (int d = 0; d <= 9; d++) {
        const double den = std::ldexp(1.0, d + 1);
        for (int64_t odd = -4001; odd <= 4001; odd += 2) {
            ASSERT_TRUE(same((double)odd / den, d));
        }
        std::uniform_int_distribution<int64_t> big(0, (INT64_C(1) << 40));
        for (int k = 0; k < 2000; k++) {
            const double v = (double)(2 * big(rng) + 1) / den;
            ASSERT_TRUE(same(v, d));
            ASSERT_TRUE(same(-v, d));
        }
    }
    for (double v : { 0.5, 1.5, 2.5, 3.5, -0.5, -1.5, -2.5, 1e8 + 0.5, 999999998.5, 999999999.5 }) ASSERT_TRUE(same(v, 0));
}

TEST(HostSimFmt, CarriesZerosAndTinyValues)
{
    const double vals[] = { 0.0, -0.0, 0.9995, 0.99949999, 9.9999999995, 99.9995, -99.9995, 0.0005, -0.0005,
                            0.00049999, -0.0001, -1e-10, 1e-10, 5e-10, -5e-10, 4.9999999999e-10, 1e-300, -1e-300,
                            4.9406564584124654e-324, -4.9406564584124654e-324, DBL_MIN, -DBL_MIN,
                            999999999.9995, 999999999.99999, -999999999.99999, 123456789.123456789,
                            47.123456789012345, -122.98765432109876, 1.0, -1.0, 10.0, 100.0, 1e8 };
    for (double v : vals) {
        for (int d = 0; d <= 9; d++) ASSERT_TRUE(same(v, d));
        ASSERT_TRUE(same(std::nextafter(v, kInf), 3));
        ASSERT_TRUE(same(std::nextafter(v, -kInf), 3));
    }
    EXPECT_EQ(fmt(-0.0, 3), "-0.000");
    EXPECT_EQ(fmt(-0.0004, 3), "-0.000");
    EXPECT_EQ(fmt(999999999.9999, 3), "1000000000.000");
    EXPECT_EQ(fmt(0.125, 2), "0.12");
}

TEST(HostSimFmt, FallbackValuesAndPrecisions)
{
    const double big[] = { 1e9, -1e9, std::nextafter(1e9, 0.0), std::nextafter(-1e9, 0.0), 1e15, 4.5e15, 1e22,
                           1e300, DBL_MAX, -DBL_MAX, kInf, -kInf,
                           std::numeric_limits<double>::quiet_NaN(), -std::numeric_limits<double>::quiet_NaN() };
    for (double v : big) {
        for (int d = 0; d <= 9; d++) ASSERT_TRUE(same(v, d));
    }
    for (int d : { -1, 10, 12, 17 }) { // other precisions (negative: as if omitted) go to snprintf
        ASSERT_TRUE(same(3.14159265358979, d));
        ASSERT_TRUE(same(-0.0, d));
    }
}

TEST(HostSimFmt, TruncatesAsSnprintf)
{
    for (size_t cap : { (size_t)0, (size_t)1, (size_t)5, (size_t)12, (size_t)13, (size_t)21, (size_t)22 }) {
        for (double v : { 47.123456789012345, -122.98765432109876, 999999999.99999 }) {
            char got[32], want[32];
            memset(got, 'x', sizeof got);
            memset(want, 'x', sizeof want);
            const int n = fmt_fixed(got, cap, v, 9);
            const int m = snprintf(want, cap, "%.*f", 9, v);
            EXPECT_EQ(n, m) << cap;
            EXPECT_EQ(0, memcmp(got, want, sizeof got)) << cap;
        }
    }
}

} // namespace
