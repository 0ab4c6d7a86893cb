// NMEA parser specification (drivers/nmea.h).
//
// References: the real u-blox captures in shared/data/nmea (every sentence has a valid checksum),
// widely published example sentences whose checksums are known ("$GPGGA,,,,,,0,00,99.99,,,,,,*48",
// the NovAtel GST example "*6A", the ZDA example "*60"), and positions computed by hand with exact
// rational arithmetic: 40 deg + 2.10513' / 60 = 40.0350855 deg -> 400350855 e-7 deg.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

extern "C" {
#include "drivers/nmea.h"
}

namespace {

// Independent XOR checksum, used only to build malformed-but-checksummed test sentences.
std::string with_checksum(const std::string &body)
{
    unsigned ck = 0;
    for (char c : body) ck ^= static_cast<unsigned char>(c);
    char tail[8];
    std::snprintf(tail, sizeof tail, "*%02X", ck);
    return "$" + body + tail;
}

int parse(const std::string &s, nmea_sentence_t *out)
{
    return nmea_parse(s.c_str(), out);
}

// Feed a whole string byte by byte; collect every non-zero return value.
std::vector<int> feed_all(nmea_parser_t *p, const std::string &bytes, std::vector<nmea_sentence_t> *got = nullptr)
{
    std::vector<int> rets;
    for (unsigned char b : bytes) {
        nmea_sentence_t s;
        int r = nmea_feed(p, b, &s);
        if (r != 0) {
            rets.push_back(r);
            if (r == 1 && got) got->push_back(s);
        }
    }
    return rets;
}

const char *kGga = "$GPGGA,143252.00,4002.10513,N,07531.20562,W,1,07,1.72,183.8,M,-34.4,M,,*61";
const char *kRmc = "$GPRMC,143252.00,A,4002.10513,N,07531.20562,W,0.016,,241013,,,A*60";

} // namespace

// ---------------------------------------------------------------- decoded values ----

TEST(NmeaGga, DecodesEveryFieldOfARealSentence)
{
    nmea_sentence_t s;
    ASSERT_EQ(parse(kGga, &s), 1);
    EXPECT_EQ(s.type, NMEA_GGA);
    EXPECT_STREQ(s.talker, "GP");
    ASSERT_TRUE(s.time.valid);
    EXPECT_EQ(s.time.hour, 14);
    EXPECT_EQ(s.time.min, 32);
    EXPECT_EQ(s.time.sec, 52);
    EXPECT_EQ(s.time.ms, 0);
    ASSERT_TRUE(s.pos_valid);
    EXPECT_EQ(s.lat_e7, 400350855);  // 40 + 2.10513/60 = 40.0350855 exactly
    EXPECT_EQ(s.lon_e7, -755200937); // 75 + 31.20562/60 = 75.52009366..., rounded, West negative
    EXPECT_EQ(s.fix_quality, 1);
    EXPECT_EQ(s.num_sv, 7);
    ASSERT_TRUE(s.hdop_valid);
    EXPECT_FLOAT_EQ(s.hdop, 1.72f);
    ASSERT_TRUE(s.alt_valid);
    EXPECT_EQ(s.alt_msl_mm, 183800);
    EXPECT_EQ(s.geoid_sep_mm, -34400);
}

TEST(NmeaGga, NoFixSentenceWithEmptyFieldsIsAcceptedButNotValid)
{
    nmea_sentence_t s;
    ASSERT_EQ(parse("$GPGGA,,,,,,0,00,99.99,,,,,,*48", &s), 1);
    EXPECT_EQ(s.type, NMEA_GGA);
    EXPECT_FALSE(s.time.valid);
    EXPECT_FALSE(s.pos_valid);
    EXPECT_FALSE(s.alt_valid);
    EXPECT_EQ(s.fix_quality, 0);
    EXPECT_EQ(s.num_sv, 0);
    EXPECT_TRUE(s.hdop_valid);
    EXPECT_FLOAT_EQ(s.hdop, 99.99f);
}

TEST(NmeaAngles, ExactE7FromIntegerArithmetic)
{
    struct Case {
        const char *lat, *ns, *lon, *ew;
        int32_t lat_e7, lon_e7;
    } cases[] = {
        // values from exact rational arithmetic: deg + minutes/60, times 1e7, rounded half up
        { "5155.55442", "N", "00434.65873", "E", 519259070, 45776455 },
        { "4002.10504", "S", "07531.20566", "W", -400350840, -755200943 },
        { "0000.000003", "N", "00000.000003", "E", 1, 1 },     // 0.5e-7 deg rounds to 1
        { "0000.000003", "S", "00000.000003", "W", -1, -1 },   // rounding symmetric about 0
        { "8959.99999", "N", "17959.999999", "E", 899999998, 1800000000 },
        { "9000.0000", "N", "18000.0000", "W", 900000000, -1800000000 },
        { "4002", "N", "07531", "W", 400333333, -755166667 }, // no fraction: 2/60, 31/60
    };
    for (const Case &c : cases) {
        std::string body = std::string("GPGLL,") + c.lat + "," + c.ns + "," + c.lon + "," + c.ew + ",143252.00,A,A";
        nmea_sentence_t s;
        ASSERT_EQ(parse(with_checksum(body), &s), 1) << body;
        EXPECT_TRUE(s.pos_valid);
        EXPECT_EQ(s.lat_e7, c.lat_e7) << body;
        EXPECT_EQ(s.lon_e7, c.lon_e7) << body;
    }
}

TEST(NmeaAngles, OutOfRangeOrMalformedIsRejected)
{
    const char *bad[] = {
        "GPGLL,9000.0001,N,00000.0,E,143252.00,A,A",   // more than 90 deg
        "GPGLL,4060.0000,N,00000.0,E,143252.00,A,A",   // 60 minutes
        "GPGLL,40x2.1000,N,00000.0,E,143252.00,A,A",   // not a digit
        "GPGLL,4002.1000,N,0000.0,E,143252.00,A,A",    // longitude needs 3 degree digits
        "GPGLL,4002.1000,N,,,143252.00,A,A",           // latitude without longitude
    };
    for (const char *b : bad) {
        nmea_sentence_t s;
        EXPECT_EQ(parse(with_checksum(b), &s), -NMEA_REJ_BAD_FIELD) << b;
    }
}

TEST(NmeaAngles, BadHemisphereIsRejected)
{
    nmea_sentence_t s;
    EXPECT_EQ(parse(with_checksum("GPGGA,143252.00,4002.10513,X,07531.20562,W,1,07,1.72,183.8,M,-34.4,M,,"), &s),
              -NMEA_REJ_BAD_FIELD);
    EXPECT_EQ(parse(with_checksum("GPGGA,143252.00,4002.10513,E,07531.20562,W,1,07,1.72,183.8,M,-34.4,M,,"), &s),
              -NMEA_REJ_BAD_FIELD); // E is not a latitude hemisphere
    EXPECT_EQ(parse(with_checksum("GPGGA,143252.00,4002.10513,N,07531.20562,,1,07,1.72,183.8,M,-34.4,M,,"), &s),
              -NMEA_REJ_BAD_FIELD); // missing hemisphere
}

TEST(NmeaRmc, SpeedInKnotsBecomesMetresPerSecondAndDateIsDecoded)
{
    nmea_sentence_t s;
    ASSERT_EQ(parse("$GPRMC,083723.00,A,5155.55442,N,00434.65873,E,0.211,,210810,,,A*7F", &s), 1);
    EXPECT_EQ(s.type, NMEA_RMC);
    EXPECT_TRUE(s.status_active);
    ASSERT_TRUE(s.speed_valid);
    EXPECT_NEAR(s.speed_mps, 0.211 * 1852.0 / 3600.0, 1e-6);
    EXPECT_FALSE(s.course_valid); // empty course field (stationary)
    ASSERT_TRUE(s.date.valid);
    EXPECT_EQ(s.date.day, 21);
    EXPECT_EQ(s.date.month, 8);
    EXPECT_EQ(s.date.year, 2010);
    EXPECT_EQ(s.lat_e7, 519259070);
    EXPECT_EQ(s.lon_e7, 45776455);

    ASSERT_EQ(parse(with_checksum("GPRMC,225446,A,4916.45,N,12311.12,W,000.5,054.7,191194,020.3,E"), &s), 1);
    EXPECT_NEAR(s.speed_mps, 0.5 * 0.514444, 1e-5);
    ASSERT_TRUE(s.course_valid);
    EXPECT_FLOAT_EQ(s.course_deg, 54.7f);
    EXPECT_EQ(s.date.year, 1994);
    EXPECT_EQ(s.lat_e7, 492741667); // 49 + 16.45/60 = 49.274166..
}

TEST(NmeaRmc, VoidStatusIsReportedNotActive)
{
    nmea_sentence_t s;
    ASSERT_EQ(parse(with_checksum("GPRMC,,V,,,,,,,,,,N"), &s), 1);
    EXPECT_FALSE(s.status_active);
    EXPECT_FALSE(s.pos_valid);
    EXPECT_FALSE(s.speed_valid);
    EXPECT_FALSE(s.date.valid);
}

TEST(NmeaOther, GsaGstVtgGsvZdaTxtGll)
{
    nmea_sentence_t s;
    ASSERT_EQ(parse("$GPGSA,A,3,28,17,01,08,09,11,32,,,,,,2.94,1.72,2.39*0C", &s), 1);
    EXPECT_EQ(s.type, NMEA_GSA);
    EXPECT_EQ(s.gsa_fix_type, 3);
    EXPECT_TRUE(s.dop_valid);
    EXPECT_FLOAT_EQ(s.pdop, 2.94f);
    EXPECT_FLOAT_EQ(s.hdop, 1.72f);
    EXPECT_FLOAT_EQ(s.vdop, 2.39f);

    ASSERT_EQ(parse("$GPGST,172814.0,0.006,0.023,0.020,273.6,0.023,0.020,0.031*6A", &s), 1);
    EXPECT_EQ(s.type, NMEA_GST);
    EXPECT_TRUE(s.gst_valid);
    EXPECT_EQ(s.time.hour, 17);
    EXPECT_EQ(s.time.ms, 0);
    EXPECT_FLOAT_EQ(s.gst_rms_m, 0.006f);
    EXPECT_FLOAT_EQ(s.gst_sigma_lat_m, 0.023f);
    EXPECT_FLOAT_EQ(s.gst_sigma_lon_m, 0.020f);
    EXPECT_FLOAT_EQ(s.gst_sigma_alt_m, 0.031f);

    ASSERT_EQ(parse("$GPVTG,,T,,M,0.285,N,0.528,K,A*23", &s), 1);
    EXPECT_EQ(s.type, NMEA_VTG);
    EXPECT_TRUE(s.speed_valid);
    EXPECT_NEAR(s.speed_mps, 0.285 * 0.514444, 1e-5);
    EXPECT_FALSE(s.course_valid);

    ASSERT_EQ(parse(with_checksum("GPVTG,054.7,T,034.4,M,,N,010.2,K"), &s), 1); // km/h only
    EXPECT_NEAR(s.speed_mps, 10.2 / 3.6, 1e-5);
    EXPECT_FLOAT_EQ(s.course_deg, 54.7f);

    ASSERT_EQ(parse("$GPGSV,3,2,11,09,27,201,18,11,25,054,14,17,55,292,28,20,30,116,15*7B", &s), 1);
    EXPECT_EQ(s.type, NMEA_GSV);
    EXPECT_EQ(s.num_sv, 11);

    ASSERT_EQ(parse("$GPZDA,201530.00,04,07,2002,00,00*60", &s), 1);
    EXPECT_EQ(s.type, NMEA_ZDA);
    EXPECT_TRUE(s.date.valid);
    EXPECT_EQ(s.date.day, 4);
    EXPECT_EQ(s.date.month, 7);
    EXPECT_EQ(s.date.year, 2002);
    EXPECT_EQ(s.time.hour, 20);
    EXPECT_EQ(s.time.min, 15);
    EXPECT_EQ(s.time.sec, 30);

    ASSERT_EQ(parse("$GPTXT,01,01,02,EXT CORE 6.00 (33247) May 13 2009 17:35:46*49", &s), 1);
    EXPECT_EQ(s.type, NMEA_TXT);
    EXPECT_STREQ(s.text, "EXT CORE 6.00 (33247) May 13 2009 17:35:46");
    ASSERT_EQ(parse(with_checksum("GPTXT,01,01,02,a,b,c"), &s), 1); // commas inside the text
    EXPECT_STREQ(s.text, "a,b,c");

    ASSERT_EQ(parse("$GPGLL,4002.10504,N,07531.20566,W,143251.00,A,A*7A", &s), 1);
    EXPECT_EQ(s.type, NMEA_GLL);
    EXPECT_TRUE(s.status_active);
    EXPECT_EQ(s.lat_e7, 400350840);
    EXPECT_EQ(s.time.sec, 51);
}

TEST(NmeaTalkers, GnssTalkersAreRecognisedOthersAreUnknown)
{
    const char *talkers[] = { "GP", "GN", "GL", "GA", "GB" };
    for (const char *t : talkers) {
        nmea_sentence_t s;
        std::string body = std::string(t) + "GGA,143252.00,4002.10513,N,07531.20562,W,1,07,1.72,183.8,M,-34.4,M,,";
        ASSERT_EQ(parse(with_checksum(body), &s), 1) << t;
        EXPECT_EQ(s.type, NMEA_GGA) << t;
        EXPECT_STREQ(s.talker, t);
        EXPECT_EQ(s.lat_e7, 400350855);
    }
    nmea_sentence_t s;
    ASSERT_EQ(parse(with_checksum("PUBX,00,143252.00,4002.10513,N"), &s), 1);
    EXPECT_EQ(s.type, NMEA_UNKNOWN);
    ASSERT_EQ(parse(with_checksum("GPXYZ,1,2,3"), &s), 1);
    EXPECT_EQ(s.type, NMEA_UNKNOWN);
}

TEST(NmeaTime, FractionalSecondsAndRange)
{
    nmea_sentence_t s;
    ASSERT_EQ(parse(with_checksum("GPGST,235959.5,,,,,,,"), &s), 1);
    EXPECT_EQ(s.time.hour, 23);
    EXPECT_EQ(s.time.ms, 500);
    EXPECT_FALSE(s.gst_valid);
    ASSERT_EQ(parse(with_checksum("GPGST,120000.125,,,,,,,"), &s), 1);
    EXPECT_EQ(s.time.ms, 125);
    EXPECT_EQ(parse(with_checksum("GPGST,240000.00,,,,,,,"), &s), -NMEA_REJ_BAD_FIELD);
    EXPECT_EQ(parse(with_checksum("GPGST,126000.00,,,,,,,"), &s), -NMEA_REJ_BAD_FIELD);
    EXPECT_EQ(parse(with_checksum("GPGST,1200,,,,,,,"), &s), -NMEA_REJ_BAD_FIELD);
}

// ---------------------------------------------------------------- rejections ----

TEST(NmeaReject, ChecksumIsRequiredAndChecked)
{
    nmea_sentence_t s;
    std::string bad = kGga;
    bad.back() = '2'; // *61 -> *62
    EXPECT_EQ(parse(bad, &s), -NMEA_REJ_CHECKSUM);
    std::string flipped = kGga;
    flipped[20] = '3'; // a digit of the latitude changed, checksum kept
    EXPECT_EQ(parse(flipped, &s), -NMEA_REJ_CHECKSUM);
    std::string missing(kGga, std::string(kGga).size() - 3);
    EXPECT_EQ(parse(missing, &s), -NMEA_REJ_MISSING_CHECKSUM);
    std::string one_digit(kGga, std::string(kGga).size() - 1);
    EXPECT_EQ(parse(one_digit, &s), -NMEA_REJ_TRUNCATED);
    std::string nonhex = std::string(kGga, std::string(kGga).size() - 2) + "G1";
    EXPECT_EQ(parse(nonhex, &s), -NMEA_REJ_CHECKSUM);
    std::string lower = "$GPGSA,A,3,28,17,01,08,09,11,32,,,,,,2.94,1.72,2.39*0c";
    EXPECT_EQ(parse(lower, &s), 1); // hex digits in lower case are still the same checksum
}

TEST(NmeaReject, LengthLimitIsExact)
{
    // "$GPTXT,01,01,02," is 16 characters, "*hh" 3: text of 63 gives 82, of 64 gives 83.
    std::string t82 = with_checksum("GPTXT,01,01,02," + std::string(63, 'x'));
    std::string t83 = with_checksum("GPTXT,01,01,02," + std::string(64, 'x'));
    ASSERT_EQ(t82.size(), 82u);
    ASSERT_EQ(t83.size(), 83u);
    nmea_sentence_t s;
    EXPECT_EQ(parse(t82, &s), 1);
    EXPECT_EQ(parse(t83, &s), -NMEA_REJ_TOO_LONG);

    nmea_parser_t p;
    nmea_parser_init(&p);
    std::vector<nmea_sentence_t> got;
    // the overlong one is rejected whole (once), the parser skips to the next '$'
    auto r = feed_all(&p, t83 + "\r\n" + kGga + "\r\n", &got);
    ASSERT_EQ(r.size(), 2u);
    EXPECT_EQ(r[0], -NMEA_REJ_TOO_LONG);
    EXPECT_EQ(r[1], 1);
    EXPECT_EQ(got.at(0).type, NMEA_GGA);
    EXPECT_EQ(p.rejected, 1u);
    EXPECT_EQ(p.accepted, 1u);
    r = feed_all(&p, t82 + "\r\n", &got);
    ASSERT_EQ(r.size(), 1u);
    EXPECT_EQ(r[0], 1);
}

TEST(NmeaReject, OverlongSentenceIsNeverCutIntoAValidOne)
{
    // A valid sentence with 90 characters of junk in front of its '*': even if the first 82
    // characters happen to end like "...*hh", nothing may be accepted.
    std::string junk = "$GPGGA,143252.00,4002.10513,N,07531.20562,W,1,07,1.72,183.8,M,-34.4,M,,*61" +
                       std::string(20, 'A') + "*00";
    nmea_parser_t p;
    nmea_parser_init(&p);
    auto r = feed_all(&p, junk + "\r\n");
    ASSERT_EQ(r.size(), 1u);
    EXPECT_EQ(r[0], -NMEA_REJ_TOO_LONG);
}

TEST(NmeaReject, DollarMidSentenceRestarts)
{
    nmea_parser_t p;
    nmea_parser_init(&p);
    std::vector<nmea_sentence_t> got;
    auto r = feed_all(&p, std::string("$GPGGA,143252.00,4002.105") + kRmc + "\r\n", &got);
    ASSERT_EQ(r.size(), 2u);
    EXPECT_EQ(r[0], -NMEA_REJ_TRUNCATED);
    EXPECT_EQ(r[1], 1);
    EXPECT_EQ(got.at(0).type, NMEA_RMC);
}

TEST(NmeaReject, TruncatedLineWithoutChecksum)
{
    nmea_parser_t p;
    nmea_parser_init(&p);
    auto r = feed_all(&p, "$GPGGA,143252.00,4002.10513,N,075\r\n");
    ASSERT_EQ(r.size(), 1u);
    EXPECT_EQ(r[0], -NMEA_REJ_MISSING_CHECKSUM);
    EXPECT_EQ(p.last_reject, NMEA_REJ_MISSING_CHECKSUM);
}

TEST(NmeaReject, NonPrintableByteRejectsTheSentence)
{
    std::string s = kGga;
    s[30] = '\x01';
    nmea_parser_t p;
    nmea_parser_init(&p);
    std::vector<nmea_sentence_t> got;
    auto r = feed_all(&p, s + "\r\n" + kRmc + "\r\n", &got);
    ASSERT_EQ(r.size(), 2u);
    EXPECT_EQ(r[0], -NMEA_REJ_BAD_CHAR);
    EXPECT_EQ(r[1], 1);
    EXPECT_EQ(got.at(0).type, NMEA_RMC);
    nmea_sentence_t out;
    EXPECT_EQ(parse(s, &out), -NMEA_REJ_BAD_CHAR);
}

TEST(NmeaReject, TooFewFieldsIsAMalformedSentence)
{
    nmea_sentence_t s;
    EXPECT_EQ(parse(with_checksum("GPGGA,143252.00,4002.10513,N"), &s), -NMEA_REJ_BAD_FIELD);
    EXPECT_EQ(parse(with_checksum("GPRMC,143252.00,A"), &s), -NMEA_REJ_BAD_FIELD);
    EXPECT_EQ(parse(with_checksum("GPGGA,143252.00,4002.10513,N,07531.20562,W,1,x7,1.72,183.8,M,-34.4,M,,"), &s),
              -NMEA_REJ_BAD_FIELD);
}

TEST(NmeaStream, BinaryNoiseAndUbxFramesBetweenSentencesDoNotConfuseIt)
{
    // Deterministic noise (LCG) over all byte values, including '$', CR and LF, then real sentences.
    std::string noise;
    uint32_t x = 12345u;
    for (int i = 0; i < 4000; i++) {
        x = x * 1664525u + 1013904223u;
        noise.push_back(static_cast<char>(x >> 24));
    }
    // a UBX CFG-PRT frame (hardware reference worked frame) between two sentences
    const unsigned char ubx[] = { 0xB5, 0x62, 0x06, 0x00, 0x14, 0x00, 0x01, 0x00, 0x00, 0x00, 0xD0, 0x08,
                                  0x00, 0x00, 0x00, 0xC2, 0x01, 0x00, 0x03, 0x00, 0x03, 0x00, 0x00, 0x00,
                                  0x00, 0x00, 0xBC, 0x5E };
    std::string stream = noise + "\r\n" + kGga + "\r\n" + std::string(reinterpret_cast<const char *>(ubx), sizeof ubx) +
                         kRmc + "\r\n";
    nmea_parser_t p;
    nmea_parser_init(&p);
    std::vector<nmea_sentence_t> got;
    feed_all(&p, stream, &got);
    // noise can form no sentence with a valid checksum here (checked: none accepted before the GGA)
    ASSERT_EQ(got.size(), 2u);
    EXPECT_EQ(got[0].type, NMEA_GGA);
    EXPECT_EQ(got[0].lat_e7, 400350855);
    EXPECT_EQ(got[1].type, NMEA_RMC);
    EXPECT_GT(p.rejected, 0u); // the noise had '$' in it: those fragments were rejected
}

TEST(NmeaStream, LfOnlyAndCrLfLineEndingsBothWork)
{
    nmea_parser_t p;
    nmea_parser_init(&p);
    std::vector<nmea_sentence_t> got;
    auto r = feed_all(&p, std::string(kGga) + "\n" + kRmc + "\r\n" + kGga + "\r", &got);
    EXPECT_EQ(r, (std::vector<int>{ 1, 1, 1 }));
    EXPECT_EQ(got.size(), 3u);
}

TEST(NmeaStrings, NamesForDiagnostics)
{
    EXPECT_STREQ(nmea_type_str(NMEA_GST), "GST");
    EXPECT_STREQ(nmea_type_str(NMEA_UNKNOWN), "unknown");
    EXPECT_STREQ(nmea_reject_str(NMEA_REJ_CHECKSUM), "bad checksum");
    EXPECT_STREQ(nmea_reject_str(static_cast<nmea_reject_t>(99)), "unknown rejection");
}

// ---------------------------------------------------------------- real captures ----

class NmeaCapture : public ::testing::TestWithParam<const char *> {};

TEST_P(NmeaCapture, EverySentenceOfTheCaptureIsAccepted)
{
    std::string path = std::string(IBB_SHARED_DIR) + "/data/nmea/" + GetParam();
    std::ifstream f(path, std::ios::binary);
    if (!f) GTEST_SKIP() << "capture not present: " << path;
    std::string line;
    int lines = 0, known = 0, unknown = 0;
    nmea_parser_t p;
    nmea_parser_init(&p);
    while (std::getline(f, line)) {
        if (!line.empty() && line.back() == '\r') line.pop_back();
        if (line.empty() || line[0] == '#') continue; // comment lines of the capture
        lines++;
        nmea_sentence_t s;
        int r = nmea_parse(line.c_str(), &s);
        ASSERT_EQ(r, 1) << line << ": " << nmea_reject_str(static_cast<nmea_reject_t>(-r));
        (s.type == NMEA_UNKNOWN ? unknown : known)++;
        // and the same bytes through the streaming parser
        std::vector<nmea_sentence_t> got;
        auto rets = feed_all(&p, line + "\r\n", &got);
        ASSERT_EQ(rets, std::vector<int>{ 1 }) << line;
        EXPECT_EQ(got.at(0).type, s.type);
        EXPECT_EQ(got.at(0).lat_e7, s.lat_e7);
    }
    EXPECT_GT(lines, 50);
    EXPECT_EQ(p.rejected, 0u);
    EXPECT_EQ(static_cast<int>(p.accepted + p.unknown), lines);
    EXPECT_EQ(unknown, 0) << "the u-blox captures hold only the nine supported types";
}

TEST_P(NmeaCapture, WholeFileAsOneByteStreamIncludingComments)
{
    std::string path = std::string(IBB_SHARED_DIR) + "/data/nmea/" + GetParam();
    std::ifstream f(path, std::ios::binary);
    if (!f) GTEST_SKIP() << "capture not present: " << path;
    std::string all((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    int dollars = 0;
    for (char c : all) dollars += c == '$';
    nmea_parser_t p;
    nmea_parser_init(&p);
    std::vector<nmea_sentence_t> got;
    feed_all(&p, all, &got);
    EXPECT_EQ(p.rejected, 0u);
    EXPECT_EQ(static_cast<int>(got.size()), dollars);
}

INSTANTIATE_TEST_SUITE_P(Shared, NmeaCapture, ::testing::Values("gr601-w.log", "ublox-lea-5h.log"));

TEST_P(NmeaCapture, AnySingleCharacterChangeIsRejected)
{
    // XOR over the body catches every single-byte substitution; a changed '*' or checksum digit
    // fails too. No corrupted sentence may be accepted as valid data.
    std::string path = std::string(IBB_SHARED_DIR) + "/data/nmea/" + GetParam();
    std::ifstream f(path, std::ios::binary);
    if (!f) GTEST_SKIP() << "capture not present: " << path;
    std::string line;
    long tried = 0, accepted = 0;
    const char repl[] = { '0', '7', 'A', 'N', ',', '.', '*', '-', ' ', 'z' };
    while (std::getline(f, line)) {
        if (line.empty() || line[0] != '$') continue;
        for (size_t i = 1; i < line.size(); i++) {
            for (char r : repl) {
                if (r == line[i]) continue;
                std::string bad = line;
                bad[i] = r;
                nmea_sentence_t s;
                tried++;
                accepted += nmea_parse(bad.c_str(), &s) == 1;
            }
        }
    }
    EXPECT_GT(tried, 10000);
    EXPECT_EQ(accepted, 0);
}

// ------------------------------------------------ damaged-but-checksummed sentences ----
// An XOR checksum lets two flips of the same bit through, so a sentence with a valid checksum
// can still carry impossible values. Each case below is a real-looking sentence with ONE field out
// of its range and a correct checksum: it must be refused as a malformed field and counted.

namespace {

const std::string kGgaBody = "GPGGA,090021.00,4529.67693,N,07333.76314,W,1,12,1.03,22.9,M,-32.0,M,,";
const std::string kRmcBody = "GPRMC,090021.00,A,4529.67693,N,07333.76314,W,16.210,44.57,140524,,,A";

std::string replace_field(const std::string &body, int index, const std::string &value)
{
    std::vector<std::string> f;
    size_t start = 0;
    for (;;) {
        size_t c = body.find(',', start);
        f.push_back(body.substr(start, c == std::string::npos ? std::string::npos : c - start));
        if (c == std::string::npos) break;
        start = c + 1;
    }
    f.at(static_cast<size_t>(index)) = value;
    std::string out = f[0];
    for (size_t i = 1; i < f.size(); i++) out += "," + f[i];
    return out;
}

} // namespace

TEST(NmeaPlausibility, TheUnchangedSentencesAreAccepted)
{
    nmea_sentence_t s;
    ASSERT_EQ(parse(with_checksum(kGgaBody), &s), 1);
    EXPECT_EQ(s.fix_quality, 1);
    ASSERT_EQ(parse(with_checksum(kRmcBody), &s), 1);
    EXPECT_NEAR(s.speed_mps, 16.210 * 1852.0 / 3600.0, 1e-4);
    EXPECT_FLOAT_EQ(s.course_deg, 44.57f);
}

struct BadField {
    const char *what;
    bool rmc;      // field of the RMC (else of the GGA)
    int index;     // field number after the address
    const char *value;
};

class NmeaPlausibilityCase : public ::testing::TestWithParam<BadField> {};

TEST_P(NmeaPlausibilityCase, IsRefusedAsAMalformedFieldAndCounted)
{
    const BadField &b = GetParam();
    const std::string line = with_checksum(replace_field(b.rmc ? kRmcBody : kGgaBody, b.index, b.value));
    nmea_sentence_t s;
    EXPECT_EQ(parse(line, &s), -NMEA_REJ_BAD_FIELD) << b.what << ": " << line;
    nmea_parser_t p;
    nmea_parser_init(&p);
    EXPECT_EQ(feed_all(&p, line + "\r\n"), std::vector<int>{ -NMEA_REJ_BAD_FIELD }) << b.what;
    EXPECT_EQ(p.rejected, 1u);
    EXPECT_EQ(p.accepted, 0u);
    EXPECT_EQ(p.last_reject, NMEA_REJ_BAD_FIELD);
}

INSTANTIATE_TEST_SUITE_P(
    OutOfRange, NmeaPlausibilityCase,
    ::testing::Values(BadField{ "latitude 91 deg", false, 2, "9100.00000" },
                      BadField{ "latitude 90 deg and a minute", false, 2, "9000.00001" },
                      BadField{ "longitude 181 deg", false, 4, "18100.00000" },
                      BadField{ "minutes of latitude 60", false, 2, "4560.00000" },
                      BadField{ "hour 24", false, 1, "240021.00" },
                      BadField{ "minute 60", false, 1, "096021.00" },
                      BadField{ "second 61", false, 1, "090061.00" },
                      BadField{ "negative HDOP", false, 8, "-1.03" },
                      BadField{ "zero HDOP", false, 8, "0.00" },
                      BadField{ "HDOP above 99.99", false, 8, "100.00" },
                      BadField{ "GGA quality 9", false, 6, "9" },
                      BadField{ "altitude 99 999.9 m", false, 9, "99999.9" },
                      BadField{ "altitude -2000 m", false, 9, "-2000.0" },
                      BadField{ "geoid separation 320 m", false, 11, "-320.0" },
                      BadField{ "speed 9999 kn", true, 7, "9999.000" },
                      BadField{ "negative speed", true, 7, "-16.210" },
                      BadField{ "course 361 deg", true, 8, "361.00" },
                      BadField{ "negative course", true, 8, "-4.57" },
                      BadField{ "RMC hour 25", true, 1, "250021.00" },
                      BadField{ "RMC longitude 200 deg", true, 5, "20000.00000" }));

TEST(NmeaPlausibility, LimitsThemselvesAreAccepted)
{
    nmea_sentence_t s;
    EXPECT_EQ(parse(with_checksum(replace_field(kGgaBody, 2, "9000.00000")), &s), 1);   // the pole
    EXPECT_EQ(parse(with_checksum(replace_field(kGgaBody, 4, "18000.00000")), &s), 1);  // the antimeridian
    EXPECT_EQ(parse(with_checksum(replace_field(kGgaBody, 8, "99.99")), &s), 1);        // u-blox "no DOP"
    EXPECT_EQ(parse(with_checksum(replace_field(kGgaBody, 1, "235960.00")), &s), 1);    // a leap second
    EXPECT_EQ(s.time.sec, 60);
    EXPECT_EQ(parse(with_checksum(replace_field(kRmcBody, 7, "999.999")), &s), 1);      // below 1000 kn
    EXPECT_EQ(parse(with_checksum(replace_field(kRmcBody, 8, "360.00")), &s), 1);
}

TEST(NmeaPlausibility, GsaAndGstRangesAndTheVtgKmhSpeed)
{
    nmea_sentence_t s;
    EXPECT_EQ(parse(with_checksum("GPGSA,A,3,02,05,,,,,,,,,,,1.90,-1.03,1.60"), &s), -NMEA_REJ_BAD_FIELD);
    EXPECT_EQ(parse(with_checksum("GPGSA,A,4,02,05,,,,,,,,,,,1.90,1.03,1.60"), &s), -NMEA_REJ_BAD_FIELD);
    EXPECT_EQ(parse(with_checksum("GPGSA,A,3,02,05,,,,,,,,,,,1.90,1.03,1.60"), &s), 1);
    EXPECT_EQ(parse(with_checksum("GPGST,090021.00,1.3,,,,-1.1,0.9,2.3"), &s), -NMEA_REJ_BAD_FIELD);
    EXPECT_EQ(parse(with_checksum("GPGST,090021.00,1.3,,,400.0,1.1,0.9,2.3"), &s), -NMEA_REJ_BAD_FIELD);
    EXPECT_EQ(parse(with_checksum("GPGST,090021.00,1.3,,,,1.1,0.9,2.3"), &s), 1);
    EXPECT_EQ(parse(with_checksum("GPVTG,44.57,T,,M,,N,18520.0,K,A"), &s), -NMEA_REJ_BAD_FIELD);
    EXPECT_EQ(parse(with_checksum("GPVTG,44.57,T,,M,,N,30.0,K,A"), &s), 1);
    EXPECT_NEAR(s.speed_mps, 30.0 / 3.6, 1e-5);
}

TEST(NmeaPlausibility, VtgKnotsAndKmhMustAgree)
{
    nmea_sentence_t s;
    // 16.210 kn = 30.021 km/h (the bench receiver prints both with 3 decimals)
    ASSERT_EQ(parse(with_checksum("GPVTG,44.57,T,,M,16.210,N,30.021,K,A"), &s), 1);
    EXPECT_NEAR(s.speed_mps, 16.210 * 1852.0 / 3600.0, 1e-4);
    // a receiver with one decimal: 0.1 kn = 0.185 km/h printed 0.2
    EXPECT_EQ(parse(with_checksum("GPVTG,,T,,M,0.1,N,0.2,K,A"), &s), 1);
    // one digit of the knots damaged (16 -> 36 kn) but the checksum kept: the km/h say 16 kn
    EXPECT_EQ(parse(with_checksum("GPVTG,44.57,T,,M,36.210,N,30.021,K,A"), &s), -NMEA_REJ_BAD_FIELD);
    EXPECT_EQ(parse(with_checksum("GPVTG,44.57,T,,M,16.210,N,31.021,K,A"), &s), -NMEA_REJ_BAD_FIELD);
}

TEST(NmeaPlausibility, DestroyedStarOrNoChecksumIsRefused)
{
    nmea_sentence_t s;
    const std::string good = with_checksum(kGgaBody);
    std::string star_gone = good;
    star_gone[star_gone.size() - 3] = '+'; // '*' (0x2A) with bit 0 flipped is '+' (0x2B)
    EXPECT_EQ(parse(star_gone, &s), -NMEA_REJ_MISSING_CHECKSUM);
    EXPECT_EQ(parse("$" + kGgaBody, &s), -NMEA_REJ_MISSING_CHECKSUM);
    std::string ck_digit_gone = good;
    ck_digit_gone[ck_digit_gone.size() - 1] = '*';
    EXPECT_LT(parse(ck_digit_gone, &s), 0);
}
