// NMEA encoder specification (drivers/nmea_emit.h).
//
// Expected sentences were written field by field from the sentence definitions (NMEA 0183 GGA,
// RMC, GST) and the inputs below, not copied from the encoder's output. Checksums: the published
// "$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47" example checks the XOR;
// "$GNGST,,,,,,,,*49" was computed by hand: G^N^G^S^T = 0x47^0x4E^0x47^0x53^0x54 = 0x49 and the
// eight commas cancel in pairs; the others were computed with an independent XOR (Python
// functools.reduce over the characters between '$' and '*').
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <string>

extern "C" {
#include "drivers/nmea.h"
#include "drivers/nmea_emit.h"
#include "hal/err.h"
}

namespace {

constexpr double kKnotMps = 1852.0 / 3600.0;

// 1994-03-23 12:35:19 UTC, 48 deg 07.038' N, 11 deg 31.000' E, the classic GGA/RMC example values.
nmea_emit_fix_t example_fix()
{
    nmea_emit_fix_t f;
    std::memset(&f, 0, sizeof(f));
    f.mode = NMEA_EMIT_GNSS;
    f.time_valid = true;
    f.tod_ms = (12u * 3600u + 35u * 60u + 19u) * 1000u;
    f.date_valid = true;
    f.year = 1994;
    f.month = 3;
    f.day = 23;
    f.lat_deg = 48.0 + 7.038 / 60.0;
    f.lon_deg = 11.0 + 31.0 / 60.0;
    f.alt_valid = true;
    f.alt_msl_m = 545.4f;
    f.geoid_valid = true;
    f.geoid_sep_m = 46.9f;
    f.num_sv = 8;
    f.hdop_valid = true;
    f.hdop = 0.9f;
    f.speed_valid = true;
    f.speed_mps = static_cast<float>(22.4 * kKnotMps);
    f.course_valid = true;
    f.course_deg = 84.4f;
    f.sigma_valid = true;
    f.sigma_n_m = 1.2f;
    f.sigma_e_m = 0.8f;
    f.sigma_d_m = 2.5f;
    return f;
}

// Santiago de Chile (33.4489 S, 70.6693 W): both negative hemispheres; 23:59:59.5 on 2023-12-31.
nmea_emit_fix_t south_west_fix(nmea_emit_mode_t mode)
{
    nmea_emit_fix_t f;
    std::memset(&f, 0, sizeof(f));
    f.mode = mode;
    f.time_valid = true;
    f.tod_ms = 86399500u;
    f.date_valid = true;
    f.year = 2023;
    f.month = 12;
    f.day = 31;
    f.lat_deg = -33.4489; // 33 deg 26.934'
    f.lon_deg = -70.6693; // 70 deg 40.158'
    f.alt_valid = true;
    f.alt_msl_m = -12.34f;
    f.geoid_valid = true;
    f.geoid_sep_m = -0.5f;
    f.num_sv = 0;
    f.speed_valid = true;
    f.speed_mps = 0.0f;
    f.course_valid = true;
    f.course_deg = -10.0f; // wraps to 350
    return f;
}

std::string gga(const nmea_emit_fix_t &f)
{
    char buf[NMEA_EMIT_BUF_LEN];
    const int n = nmea_emit_gga(&f, buf, sizeof(buf));
    EXPECT_GT(n, 0);
    return n > 0 ? std::string(buf, static_cast<size_t>(n)) : std::string();
}

std::string rmc(const nmea_emit_fix_t &f)
{
    char buf[NMEA_EMIT_BUF_LEN];
    const int n = nmea_emit_rmc(&f, buf, sizeof(buf));
    EXPECT_GT(n, 0);
    return n > 0 ? std::string(buf, static_cast<size_t>(n)) : std::string();
}

std::string gst(const nmea_emit_fix_t &f)
{
    char buf[NMEA_EMIT_BUF_LEN];
    const int n = nmea_emit_gst(&f, buf, sizeof(buf));
    EXPECT_GT(n, 0);
    return n > 0 ? std::string(buf, static_cast<size_t>(n)) : std::string();
}

TEST(NmeaEmit, ChecksumOfPublishedExample)
{
    EXPECT_EQ(nmea_emit_checksum("$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47"), 0x47);
    EXPECT_EQ(nmea_emit_checksum("$GPGGA,,,,,,0,00,99.99,,,,,,*48"), 0x48);
    EXPECT_EQ(nmea_emit_checksum("$GNGST,,,,,,,,"), 0x49); // by hand, see the header
}

TEST(NmeaEmit, GgaGnssFix)
{
    EXPECT_EQ(gga(example_fix()), "$GNGGA,123519.00,4807.03800,N,01131.00000,E,1,08,0.90,545.4,M,46.9,M,,*47\r\n");
}

TEST(NmeaEmit, RmcGnssFix)
{
    EXPECT_EQ(rmc(example_fix()), "$GNRMC,123519.00,A,4807.03800,N,01131.00000,E,22.400,84.40,230394,,,A*7C\r\n");
}

TEST(NmeaEmit, GstSigmas)
{
    EXPECT_EQ(gst(example_fix()), "$GNGST,123519.00,,,,,1.20,0.80,2.50*78\r\n");
}

TEST(NmeaEmit, DeadReckoningSouthWest)
{
    const nmea_emit_fix_t f = south_west_fix(NMEA_EMIT_DR);
    EXPECT_EQ(gga(f), "$GNGGA,235959.50,3326.93400,S,07040.15800,W,6,00,,-12.3,M,-0.5,M,,*50\r\n");
    EXPECT_EQ(rmc(f), "$GNRMC,235959.50,A,3326.93400,S,07040.15800,W,0.000,350.00,311223,,,E*7C\r\n");
}

TEST(NmeaEmit, UntrustedDeadReckoningIsVoidInRmc)
{
    const nmea_emit_fix_t f = south_west_fix(NMEA_EMIT_DR_UNTRUSTED);
    EXPECT_EQ(gga(f), "$GNGGA,235959.50,3326.93400,S,07040.15800,W,6,00,,-12.3,M,-0.5,M,,*50\r\n");
    EXPECT_EQ(rmc(f), "$GNRMC,235959.50,V,3326.93400,S,07040.15800,W,0.000,350.00,311223,,,E*6B\r\n");
}

TEST(NmeaEmit, NoFixHasEmptyFields)
{
    nmea_emit_fix_t f = example_fix(); // position fields set but must not be written
    f.mode = NMEA_EMIT_NOFIX;
    f.tod_ms = 1000u;
    f.date_valid = false;
    EXPECT_EQ(gga(f), "$GNGGA,000001.00,,,,,0,00,,,,,,,*57\r\n");
    EXPECT_EQ(rmc(f), "$GNRMC,000001.00,V,,,,,,,,,,N*62\r\n");
    EXPECT_EQ(gst(f), "$GNGST,000001.00,,,,,,,*66\r\n");
    f.time_valid = false;
    EXPECT_EQ(gst(f), "$GNGST,,,,,,,,*49\r\n");
}

TEST(NmeaEmit, MinutesRoundIntoTheNextDegreeAndTimeCarriesIntoALeapDay)
{
    nmea_emit_fix_t f;
    std::memset(&f, 0, sizeof(f));
    f.mode = NMEA_EMIT_GNSS;
    f.lat_deg = 10.0 + 59.999996 / 60.0; // 59.999996' rounds to 60.00000': 11 deg 00.00000'
    f.lon_deg = -1e-9;                    // rounds to zero: no "W" for a zero angle
    f.time_valid = true;
    f.tod_ms = 86400000u + 3723456u;      // one day and 01:02:03.456 after 2024-02-28 00:00
    f.date_valid = true;
    f.year = 2024;
    f.month = 2;
    f.day = 28;
    f.alt_valid = f.geoid_valid = f.hdop_valid = true;
    f.hdop = 1.0f;
    f.num_sv = 12;
    EXPECT_EQ(gga(f), "$GNGGA,010203.46,1100.00000,N,00000.00000,E,1,12,1.00,0.0,M,0.0,M,,*72\r\n");
    EXPECT_EQ(rmc(f), "$GNRMC,010203.46,A,1100.00000,N,00000.00000,E,,,290224,,,A*4D\r\n");
    // 23:59:59.996 on 2023-12-31 rounds to the centisecond 24:00:00.00: 00:00:00.00 on 2024-01-01
    f.tod_ms = 86399996u;
    f.year = 2023;
    f.month = 12;
    f.day = 31;
    EXPECT_EQ(rmc(f), "$GNRMC,000000.00,A,1100.00000,N,00000.00000,E,,,010124,,,A*46\r\n");
}

// The course field, as text between the 8th and 9th comma of an RMC.
std::string rmc_course(float course_deg)
{
    nmea_emit_fix_t f = example_fix();
    f.course_deg = course_deg;
    const std::string s = rmc(f);
    size_t p = 0;
    for (int i = 0; i < 8; i++) p = s.find(',', p) + 1;
    return s.substr(p, s.find(',', p) - p);
}

TEST(NmeaEmit, CourseWrapsIntoOneTurn)
{
    EXPECT_EQ(rmc_course(0.0f), "0.00");
    EXPECT_EQ(rmc_course(-10.0f), "350.00");
    EXPECT_EQ(rmc_course(359.999f), "0.00");
    EXPECT_EQ(rmc_course(720.5f), "0.50");
    EXPECT_EQ(rmc_course(-370.25f), "349.75");
}

TEST(NmeaEmit, WidestFieldsStayWithin82CharactersAndParse)
{
    nmea_emit_fix_t f = example_fix();
    f.mode = NMEA_EMIT_DR_UNTRUSTED;
    f.tod_ms = 86399990u - 1u;
    f.lat_deg = -(89.0 + 59.99999 / 60.0);
    f.lon_deg = -(179.0 + 59.99999 / 60.0);
    f.alt_msl_m = -1.0e9f; // clamped to -1000.0 (the parser's lower limit)
    f.geoid_sep_m = -1.0e9f;
    f.num_sv = 255;
    f.hdop = 1.0e9f;
    f.speed_mps = 1.0e9f;
    f.course_deg = 359.99f;
    f.sigma_n_m = f.sigma_e_m = f.sigma_d_m = 1.0e12f;
    char buf[NMEA_EMIT_BUF_LEN];
    int (*const fns[])(const nmea_emit_fix_t *, char *, size_t) = {nmea_emit_gga, nmea_emit_rmc, nmea_emit_gst};
    for (auto fn : fns) {
        const int n = fn(&f, buf, sizeof(buf));
        ASSERT_GT(n, 0);
        EXPECT_LE(n, NMEA_EMIT_MAX_LEN);
        EXPECT_EQ(std::strlen(buf), static_cast<size_t>(n));
        nmea_sentence_t s;
        std::string body(buf, static_cast<size_t>(n) - 2u); // without CR LF
        EXPECT_EQ(nmea_parse(body.c_str(), &s), 1) << body;
    }
    const std::string g = gga(f);
    EXPECT_EQ(g.substr(0, g.size() - 5),
              "$GNGGA,235959.99,8959.99999,S,17959.99999,W,6,99,99.99,-1000.0,M,-200.0,M,,");
    const std::string r = rmc(f);
    EXPECT_EQ(r.substr(0, r.size() - 5),
              "$GNRMC,235959.99,V,8959.99999,S,17959.99999,W,1000.000,359.99,230394,,,E");
    const std::string t = gst(f);
    EXPECT_EQ(t.substr(0, t.size() - 5), "$GNGST,235959.99,,,,,99999.99,99999.99,99999.99");
}

// The project's own parser reads back what the encoder wrote, to its resolution.
TEST(NmeaEmit, RoundTripThroughTheParser)
{
    nmea_emit_fix_t f = example_fix();
    f.lat_deg = 45.123456789;
    f.lon_deg = -73.987654321;
    f.tod_ms = 45296789u; // 12:34:56.789 -> .79
    nmea_sentence_t s;
    std::string g = gga(f);
    g.resize(g.size() - 2u);
    ASSERT_EQ(nmea_parse(g.c_str(), &s), 1) << g;
    EXPECT_EQ(s.type, NMEA_GGA);
    EXPECT_STREQ(s.talker, "GN");
    EXPECT_EQ(s.fix_quality, 1);
    EXPECT_EQ(s.num_sv, 8);
    // 1e-5 arc-minute is 1.67e-7 deg: half of it plus the parser's 0.5e-7 deg rounding
    EXPECT_NEAR(s.lat_e7 * 1e-7, f.lat_deg, 0.5e-5 / 60.0 + 0.5e-7);
    EXPECT_NEAR(s.lon_e7 * 1e-7, f.lon_deg, 0.5e-5 / 60.0 + 0.5e-7);
    EXPECT_EQ(s.alt_msl_mm, 545400);
    EXPECT_EQ(s.geoid_sep_mm, 46900);
    EXPECT_TRUE(s.time.valid);
    EXPECT_EQ(s.time.hour, 12);
    EXPECT_EQ(s.time.min, 34);
    EXPECT_EQ(s.time.sec, 56);
    EXPECT_EQ(s.time.ms, 790);
    std::string r = rmc(f);
    r.resize(r.size() - 2u);
    ASSERT_EQ(nmea_parse(r.c_str(), &s), 1) << r;
    EXPECT_EQ(s.type, NMEA_RMC);
    EXPECT_TRUE(s.status_active);
    EXPECT_NEAR(s.speed_mps, 22.4 * kKnotMps, 0.0005 * kKnotMps + 1e-5);
    EXPECT_NEAR(s.course_deg, 84.4, 0.005 + 1e-4);
    EXPECT_TRUE(s.date.valid);
    EXPECT_EQ(s.date.year, 1994);
    EXPECT_EQ(s.date.month, 3);
    EXPECT_EQ(s.date.day, 23);
    std::string t = gst(f);
    t.resize(t.size() - 2u);
    ASSERT_EQ(nmea_parse(t.c_str(), &s), 1) << t;
    EXPECT_TRUE(s.gst_valid);
    EXPECT_NEAR(s.gst_sigma_lat_m, 1.2, 1e-5);
    EXPECT_NEAR(s.gst_sigma_lon_m, 0.8, 1e-5);
    EXPECT_NEAR(s.gst_sigma_alt_m, 2.5, 1e-5);
}

// Many random fixes over the whole globe and every mode: each sentence is at most 82 characters,
// the project's parser accepts it, and the position and time it reads are the input's to the
// sentence's resolution.
TEST(NmeaEmit, RandomFixesAlwaysParseBackToTheirValues)
{
    uint64_t state = 0x9E3779B97F4A7C15ull;
    auto next = [&state]() {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        return state;
    };
    auto uniform = [&next](double lo, double hi) { return lo + (hi - lo) * static_cast<double>(next() >> 11) * 0x1.0p-53; };
    for (int i = 0; i < 20000; i++) {
        nmea_emit_fix_t f = example_fix();
        f.mode = static_cast<nmea_emit_mode_t>(next() % 4u);
        f.lat_deg = uniform(-90.0, 90.0);
        f.lon_deg = uniform(-180.0, 180.0);
        f.tod_ms = static_cast<uint32_t>(next() % (3u * 86400000u));
        f.alt_msl_m = static_cast<float>(uniform(-20000.0, 200000.0));
        f.geoid_sep_m = static_cast<float>(uniform(-2000.0, 2000.0));
        f.hdop = static_cast<float>(uniform(0.0, 200.0));
        f.num_sv = static_cast<uint8_t>(next() % 256u);
        f.speed_mps = static_cast<float>(uniform(0.0, 10000.0));
        f.course_deg = static_cast<float>(uniform(-1000.0, 1000.0));
        f.sigma_n_m = static_cast<float>(uniform(0.0, 2.0e5));
        f.sigma_e_m = static_cast<float>(uniform(0.0, 100.0));
        f.sigma_d_m = static_cast<float>(uniform(0.0, 100.0));
        const bool pos = f.mode != NMEA_EMIT_NOFIX;
        char buf[NMEA_EMIT_BUF_LEN];
        int (*const fns[])(const nmea_emit_fix_t *, char *, size_t) = {nmea_emit_gga, nmea_emit_rmc, nmea_emit_gst};
        for (auto fn : fns) {
            const int n = fn(&f, buf, sizeof(buf));
            ASSERT_GT(n, 0) << i;
            ASSERT_LE(n, NMEA_EMIT_MAX_LEN) << buf;
            std::string body(buf, static_cast<size_t>(n) - 2u);
            nmea_sentence_t s;
            ASSERT_EQ(nmea_parse(body.c_str(), &s), 1) << body;
            ASSERT_TRUE(s.time.valid) << body;
            const uint32_t cs = (f.tod_ms + 5u) / 10u % 8640000u;
            EXPECT_EQ(((s.time.hour * 60u + s.time.min) * 60u + s.time.sec) * 100u + s.time.ms / 10u, cs) << body;
            if (s.type == NMEA_GST) {
                EXPECT_EQ(s.gst_valid, pos) << body;
                continue;
            }
            ASSERT_EQ(s.pos_valid, pos) << body;
            if (pos) {
                EXPECT_NEAR(s.lat_e7 * 1e-7, f.lat_deg, 0.5e-5 / 60.0 + 0.5e-7 + 1e-12) << body;
                EXPECT_NEAR(s.lon_e7 * 1e-7, f.lon_deg, 0.5e-5 / 60.0 + 0.5e-7 + 1e-12) << body;
            }
            if (s.type == NMEA_GGA) {
                EXPECT_EQ(s.fix_quality, f.mode == NMEA_EMIT_GNSS ? 1 : pos ? 6 : 0) << body;
            } else {
                EXPECT_EQ(s.status_active, f.mode == NMEA_EMIT_GNSS || f.mode == NMEA_EMIT_DR) << body;
            }
        }
    }
}

TEST(NmeaEmit, BadInputIsRefusedNotWritten)
{
    char buf[NMEA_EMIT_BUF_LEN];
    nmea_emit_fix_t f = example_fix();
    EXPECT_EQ(nmea_emit_gga(nullptr, buf, sizeof(buf)), IBB_EINVAL);
    EXPECT_EQ(nmea_emit_gga(&f, nullptr, sizeof(buf)), IBB_EINVAL);
    EXPECT_EQ(nmea_emit_gga(&f, buf, NMEA_EMIT_MAX_LEN), IBB_ENOSPC);
    f.lat_deg = std::numeric_limits<double>::quiet_NaN();
    EXPECT_EQ(nmea_emit_gga(&f, buf, sizeof(buf)), IBB_EINVAL);
    f = example_fix();
    f.lat_deg = 90.0000001;
    EXPECT_EQ(nmea_emit_rmc(&f, buf, sizeof(buf)), IBB_EINVAL);
    f = example_fix();
    f.lon_deg = -180.5;
    EXPECT_EQ(nmea_emit_gga(&f, buf, sizeof(buf)), IBB_EINVAL);
    f = example_fix();
    f.hdop = std::numeric_limits<float>::infinity();
    EXPECT_EQ(nmea_emit_gga(&f, buf, sizeof(buf)), IBB_EINVAL);
    f.hdop_valid = false; // an invalid field is not looked at
    EXPECT_GT(nmea_emit_gga(&f, buf, sizeof(buf)), 0);
    f = example_fix();
    f.course_deg = 2.0e6f;
    EXPECT_EQ(nmea_emit_rmc(&f, buf, sizeof(buf)), IBB_EINVAL);
    f = example_fix();
    f.month = 13;
    EXPECT_EQ(nmea_emit_rmc(&f, buf, sizeof(buf)), IBB_EINVAL);
    f.month = 2;
    f.day = 30;
    EXPECT_EQ(nmea_emit_rmc(&f, buf, sizeof(buf)), IBB_EINVAL);
    f = example_fix();
    f.year = 2023;
    f.month = 2;
    f.day = 29; // not a leap year
    EXPECT_EQ(nmea_emit_gst(&f, buf, sizeof(buf)), IBB_EINVAL);
    f = example_fix();
    f.tod_ms = (NMEA_EMIT_MAX_CARRY_DAYS + 1u) * 86400000u;
    EXPECT_EQ(nmea_emit_gga(&f, buf, sizeof(buf)), IBB_ERANGE);
    f = example_fix();
    f.mode = static_cast<nmea_emit_mode_t>(7);
    EXPECT_EQ(nmea_emit_gga(&f, buf, sizeof(buf)), IBB_EINVAL);
    f = example_fix();
    f.mode = NMEA_EMIT_NOFIX;
    f.lat_deg = std::numeric_limits<double>::quiet_NaN(); // no position: not looked at
    EXPECT_GT(nmea_emit_gga(&f, buf, sizeof(buf)), 0);
}

} // namespace
