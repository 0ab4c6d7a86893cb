// UBX frames (drivers/ubx.h) and the u-blox receiver driver (drivers/ublox.h): byte-exact worked
// frames from the hardware reference, the streaming parser, ACK/NAK, NAV-PVT, the NMEA+UBX demux,
// the grouping of sentences into one fix per epoch for both sentence orders, and the non-blocking
// start-up configuration against the host board's virtual UART.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

extern "C" {
#include "drivers/ublox.h"
#include "drivers/ubx.h"
#include "hal_host/host_board.h"
}

using Bytes = std::vector<uint8_t>;

namespace {

// Independent Fletcher-8 (the test's own), to build frames the receiver would send.
Bytes frame(uint8_t cls, uint8_t id, const Bytes &payload)
{
    Bytes f = { 0xB5, 0x62, cls, id, static_cast<uint8_t>(payload.size() & 0xFF),
                static_cast<uint8_t>(payload.size() >> 8) };
    f.insert(f.end(), payload.begin(), payload.end());
    unsigned a = 0, b = 0;
    for (size_t i = 2; i < f.size(); i++) {
        a = (a + f[i]) & 0xFF;
        b = (b + a) & 0xFF;
    }
    f.push_back(static_cast<uint8_t>(a));
    f.push_back(static_cast<uint8_t>(b));
    return f;
}

Bytes ack(uint8_t cls, uint8_t id, bool ok = true)
{
    return frame(0x05, ok ? 0x01 : 0x00, { cls, id });
}

std::string nmea(const std::string &body)
{
    unsigned ck = 0;
    for (char c : body) ck ^= static_cast<unsigned char>(c);
    char tail[8];
    std::snprintf(tail, sizeof tail, "*%02X\r\n", ck);
    return "$" + body + tail;
}

Bytes built(int (*fn)(uint8_t *, size_t))
{
    uint8_t buf[64];
    int n = fn(buf, sizeof buf);
    EXPECT_GT(n, 0);
    return Bytes(buf, buf + (n > 0 ? n : 0));
}

int feed_str(ublox_t *dev, const std::string &s, uint64_t t, gnss_fix_t *out)
{
    return ublox_feed(dev, reinterpret_cast<const uint8_t *>(s.data()), s.size(), t, out);
}

} // namespace

// ------------------------------------------------------------- worked frames ----

TEST(UbxBuild, WorkedFramesFromTheHardwareReferenceByteForByte)
{
    EXPECT_EQ(built([](uint8_t *b, size_t n) { return ubx_build_cfg_msg(b, n, 0xF0, 0x00, 0); }),
              (Bytes{ 0xB5, 0x62, 0x06, 0x01, 0x03, 0x00, 0xF0, 0x00, 0x00, 0xFA, 0x0F }));
    EXPECT_EQ(built([](uint8_t *b, size_t n) { return ubx_build_cfg_rate(b, n, 200, 1, 1); }),
              (Bytes{ 0xB5, 0x62, 0x06, 0x08, 0x06, 0x00, 0xC8, 0x00, 0x01, 0x00, 0x01, 0x00, 0xDE, 0x6A }));
    EXPECT_EQ(built([](uint8_t *b, size_t n) { return ubx_build_cfg_rate(b, n, 100, 1, 1); }),
              (Bytes{ 0xB5, 0x62, 0x06, 0x08, 0x06, 0x00, 0x64, 0x00, 0x01, 0x00, 0x01, 0x00, 0x7A, 0x12 }));
    EXPECT_EQ(built([](uint8_t *b, size_t n) { return ubx_build_cfg_prt_uart(b, n, 1, 115200, 3, 3); }),
              (Bytes{ 0xB5, 0x62, 0x06, 0x00, 0x14, 0x00, 0x01, 0x00, 0x00, 0x00, 0xD0, 0x08, 0x00, 0x00,
                      0x00, 0xC2, 0x01, 0x00, 0x03, 0x00, 0x03, 0x00, 0x00, 0x00, 0x00, 0x00, 0xBC, 0x5E }));
    EXPECT_EQ(built([](uint8_t *b, size_t n) { return ubx_build_cfg_msg(b, n, 0x01, 0x07, 1); }),
              (Bytes{ 0xB5, 0x62, 0x06, 0x01, 0x03, 0x00, 0x01, 0x07, 0x01, 0x13, 0x51 }));
}

TEST(UbxBuild, ChecksumAgreesWithAnIndependentFletcherAndBadArgumentsAreRefused)
{
    uint8_t buf[64];
    const uint8_t payload[5] = { 1, 2, 3, 250, 251 };
    int n = ubx_build(buf, sizeof buf, 0x0A, 0x04, payload, sizeof payload);
    ASSERT_EQ(n, 13);
    EXPECT_EQ(Bytes(buf, buf + n), frame(0x0A, 0x04, Bytes(payload, payload + 5)));
    EXPECT_EQ(ubx_build(buf, 12, 0x0A, 0x04, payload, sizeof payload), IBB_ENOSPC);
    EXPECT_EQ(ubx_build_cfg_rate(buf, sizeof buf, 0, 1, 1), IBB_EINVAL);
    EXPECT_EQ(ubx_build_cfg_prt_uart(buf, sizeof buf, 1, 1200, 3, 3), IBB_EINVAL);
    EXPECT_EQ(ubx_build_cfg_prt_uart(buf, sizeof buf, 0, 9600, 3, 3), IBB_EINVAL); // port 0 is I2C
    n = ubx_build(buf, sizeof buf, 0x0A, 0x04, nullptr, 0); // empty payload (a poll request)
    EXPECT_EQ(Bytes(buf, buf + n), frame(0x0A, 0x04, {}));
}

// ------------------------------------------------------------- parser ----

TEST(UbxParse, WorkedFramesParseAndBadChecksumIsDropped)
{
    ubx_parser_t p;
    ubx_parser_init(&p);
    Bytes f = { 0xB5, 0x62, 0x06, 0x08, 0x06, 0x00, 0xC8, 0x00, 0x01, 0x00, 0x01, 0x00, 0xDE, 0x6A };
    int last = 0;
    for (size_t i = 0; i < f.size(); i++) {
        last = ubx_feed(&p, f[i]);
        if (i + 1 < f.size()) {
            EXPECT_EQ(last, 0) << i;
        }
    }
    ASSERT_EQ(last, UBX_FRAME);
    EXPECT_EQ(p.cls, 0x06);
    EXPECT_EQ(p.id, 0x08);
    ASSERT_EQ(p.len, 6);
    EXPECT_EQ(Bytes(p.payload, p.payload + 6), (Bytes{ 0xC8, 0x00, 0x01, 0x00, 0x01, 0x00 }));

    f[8] ^= 0x01; // corrupt one payload byte
    for (uint8_t b : f) last = ubx_feed(&p, b);
    EXPECT_EQ(last, IBB_EBADMSG);
    EXPECT_EQ(p.bad_checksum, 1u);
    EXPECT_EQ(p.frames, 1u);
}

TEST(UbxParse, NonUbxBytesAreHandedBackAndLoneSyncIsDropped)
{
    ubx_parser_t p;
    ubx_parser_init(&p);
    EXPECT_EQ(ubx_feed(&p, '$'), UBX_NOT_MINE);
    EXPECT_EQ(ubx_feed(&p, 0xB5), 0);
    EXPECT_FALSE(ubx_in_frame(&p));
    EXPECT_EQ(ubx_feed(&p, 'G'), UBX_NOT_MINE); // 0xB5 not followed by 0x62: the G is NMEA's
    EXPECT_EQ(ubx_feed(&p, 0xB5), 0);
    EXPECT_EQ(ubx_feed(&p, 0xB5), 0); // B5 B5 62: the second B5 is the real sync
    EXPECT_EQ(ubx_feed(&p, 0x62), 0);
    EXPECT_TRUE(ubx_in_frame(&p));
}

TEST(UbxParse, ImpossibleLengthResynchronisesAtOnce)
{
    ubx_parser_t p;
    ubx_parser_init(&p);
    const Bytes hdr = { 0xB5, 0x62, 0x01, 0x07, 0xFF, 0xFF }; // 65535-byte payload
    int last = 0;
    for (uint8_t b : hdr) last = ubx_feed(&p, b);
    EXPECT_EQ(last, IBB_EBADMSG);
    EXPECT_EQ(p.oversize, 1u);
    EXPECT_EQ(ubx_feed(&p, '$'), UBX_NOT_MINE); // the stream is not swallowed
}

TEST(UbxAck, AckAndNakDecode)
{
    uint8_t c = 0, i = 0;
    const uint8_t pl[2] = { 0x06, 0x08 };
    EXPECT_EQ(ubx_decode_ack(0x05, 0x01, pl, 2, &c, &i), 1);
    EXPECT_EQ(c, 0x06);
    EXPECT_EQ(i, 0x08);
    EXPECT_EQ(ubx_decode_ack(0x05, 0x00, pl, 2, &c, &i), 0);
    EXPECT_EQ(ubx_decode_ack(0x05, 0x01, pl, 1, &c, &i), IBB_EINVAL);
    EXPECT_EQ(ubx_decode_ack(0x06, 0x01, pl, 2, &c, &i), IBB_EINVAL);
}

TEST(UbxNavPvt, SeventhSeries84BytePayload)
{
    Bytes pl(84, 0);
    auto put = [&](size_t off, uint64_t v, int n) {
        for (int k = 0; k < n; k++) pl[off + k] = static_cast<uint8_t>(v >> (8 * k));
    };
    put(0, 345600000u, 4);                         // iTOW 4 days
    put(4, 2026, 2);
    pl[6] = 12, pl[7] = 14, pl[8] = 1, pl[9] = 2, pl[10] = 3, pl[11] = 0x07;
    put(12, 25u, 4);
    put(16, static_cast<uint32_t>(-1200), 4);      // nano -1200 ns
    pl[20] = 3, pl[21] = 0x01, pl[23] = 9;
    put(24, static_cast<uint32_t>(-755200937), 4); // lon
    put(28, 400350855u, 4);                        // lat
    put(32, 149400u, 4);
    put(36, 183800u, 4);
    put(40, 2500u, 4);
    put(44, 4100u, 4);
    put(48, static_cast<uint32_t>(-1500), 4);
    put(52, 2500u, 4);
    put(56, static_cast<uint32_t>(-20), 4);
    put(60, 2915u, 4);
    put(64, 12100000u, 4);                         // 121.00000 deg
    put(68, 300u, 4);
    put(72, 150000u, 4);
    put(76, 172u, 2);
    ubx_nav_pvt_t v;
    ASSERT_EQ(ubx_decode_nav_pvt(pl.data(), 84, &v), IBB_OK);
    EXPECT_EQ(v.itow_ms, 345600000u);
    EXPECT_EQ(v.year, 2026);
    EXPECT_EQ(v.month, 12);
    EXPECT_EQ(v.day, 14);
    EXPECT_EQ(v.hour, 1);
    EXPECT_EQ(v.min, 2);
    EXPECT_EQ(v.sec, 3);
    EXPECT_EQ(v.valid, 0x07);
    EXPECT_EQ(v.nano_ns, -1200);
    EXPECT_EQ(v.fix_type, 3);
    EXPECT_EQ(v.flags, 1);
    EXPECT_EQ(v.num_sv, 9);
    EXPECT_EQ(v.lon_e7, -755200937);
    EXPECT_EQ(v.lat_e7, 400350855);
    EXPECT_EQ(v.height_mm, 149400);
    EXPECT_EQ(v.hmsl_mm, 183800);
    EXPECT_EQ(v.h_acc_mm, 2500u);
    EXPECT_EQ(v.v_acc_mm, 4100u);
    EXPECT_EQ(v.vel_n_mms, -1500);
    EXPECT_EQ(v.vel_e_mms, 2500);
    EXPECT_EQ(v.vel_d_mms, -20);
    EXPECT_EQ(v.g_speed_mms, 2915);
    EXPECT_EQ(v.head_mot_e5, 12100000);
    EXPECT_EQ(v.s_acc_mms, 300u);
    EXPECT_EQ(v.head_acc_e5, 150000u);
    EXPECT_EQ(v.pdop_e2, 172);
    Bytes m8(92, 0);
    EXPECT_EQ(ubx_decode_nav_pvt(m8.data(), 92, &v), IBB_OK);
    EXPECT_EQ(ubx_decode_nav_pvt(pl.data(), 83, &v), IBB_EINVAL);
}

// ------------------------------------------------------------- fix grouping ----

namespace {

struct Replay {
    int fixes = 0;
    std::vector<gnss_fix_t> got;
    std::vector<std::string> emitted_on; // the sentence type whose line completed each fix
};

Replay replay_capture(const std::string &path, ublox_t *dev, bool *present)
{
    Replay r;
    std::ifstream f(path);
    *present = static_cast<bool>(f);
    std::string line;
    uint64_t t = 0;
    while (std::getline(f, line)) {
        t += 1000;
        gnss_fix_t fix;
        if (feed_str(dev, line + "\n", t, &fix) == 1) {
            r.got.push_back(fix);
            r.emitted_on.push_back(line.size() > 6 ? line.substr(3, 3) : line);
        }
    }
    return r;
}

int count_lines_with(const std::string &path, const std::string &what)
{
    std::ifstream f(path);
    std::string line;
    int n = 0;
    while (std::getline(f, line)) n += line.rfind(what, 0) == 0;
    return n;
}

} // namespace

TEST(UbloxGrouping, RmcVtgGgaOrderOfTheGr601CaptureEmitsOnGga)
{
    const std::string path = std::string(IBB_SHARED_DIR) + "/data/nmea/gr601-w.log";
    ublox_t dev;
    ublox_init(&dev, nullptr);
    bool present;
    Replay r = replay_capture(path, &dev, &present);
    if (!present) GTEST_SKIP() << "capture not present";
    ASSERT_EQ(static_cast<int>(r.got.size()), count_lines_with(path, "$GPGGA"));
    for (const std::string &on : r.emitted_on) EXPECT_EQ(on, "GGA");
    const gnss_fix_t &f = r.got.at(0);
    EXPECT_EQ(f.utc_time.hour, 14);
    EXPECT_EQ(f.utc_time.min, 32);
    EXPECT_EQ(f.utc_time.sec, 52);
    ASSERT_TRUE(f.utc_date.valid);
    EXPECT_EQ(f.utc_date.day, 24);
    EXPECT_EQ(f.utc_date.month, 10);
    EXPECT_EQ(f.utc_date.year, 2013);
    EXPECT_EQ(f.fix_quality, 1);
    EXPECT_EQ(f.num_sv, 7);
    EXPECT_TRUE(f.pos_valid);
    EXPECT_EQ(f.lat_e7, 400350855);
    EXPECT_EQ(f.lon_e7, -755200937);
    EXPECT_EQ(f.alt_msl_mm, 183800);
    EXPECT_EQ(f.geoid_sep_mm, -34400);
    EXPECT_TRUE(f.vel_valid);
    EXPECT_NEAR(f.speed_mps, 0.016 * 0.514444, 1e-6);
    EXPECT_FALSE(f.course_valid);
    EXPECT_EQ(f.sentences, UBLOX_S_RMC | UBLOX_S_VTG | UBLOX_S_GGA);
    EXPECT_EQ(dev.rejected, 0u);
    EXPECT_EQ(dev.incomplete, 0u);
    // the lone GLL of 14:32:51 at the start of the capture had no GGA: dropped, not emitted
    EXPECT_EQ(dev.dropped, 1u);
}

TEST(UbloxGrouping, Lea5hCaptureWithAGapGivesOneFixPerGga)
{
    const std::string path = std::string(IBB_SHARED_DIR) + "/data/nmea/ublox-lea-5h.log";
    ublox_t dev;
    ublox_init(&dev, nullptr);
    bool present;
    Replay r = replay_capture(path, &dev, &present);
    if (!present) GTEST_SKIP() << "capture not present";
    EXPECT_EQ(static_cast<int>(r.got.size()), count_lines_with(path, "$GPGGA"));
    EXPECT_EQ(dev.rejected, 0u);
    // The epoch of 08:55:15 begins in mid-capture (after the cut, at VTG): its GGA cannot be
    // completed by RMC and is emitted when 08:55:16 starts: exactly one incomplete epoch.
    EXPECT_EQ(dev.incomplete, 1u);
    for (size_t i = 1; i < r.got.size(); i++) {
        const nmea_time_t &a = r.got[i - 1].utc_time, &b = r.got[i].utc_time;
        EXPECT_LT(a.hour * 3600 + a.min * 60 + a.sec, b.hour * 3600 + b.min * 60 + b.sec) << i;
    }
}

TEST(UbloxGrouping, GgaRmcGstOrderWaitsForGstOnceItHasBeenSeen)
{
    ublox_t dev;
    ublox_init(&dev, nullptr);
    const char *times[] = { "120000.00", "120000.20", "120000.40" };
    std::vector<int> rets;
    std::vector<gnss_fix_t> fixes;
    for (const char *t : times) {
        std::string T = t;
        const std::string lines[] = {
            nmea("GNGGA," + T + ",4002.10513,N,07531.20562,W,1,09,0.90,183.8,M,-34.4,M,,"),
            nmea("GNRMC," + T + ",A,4002.10513,N,07531.20562,W,10.00,045.0,141226,,,A"),
            nmea("GNGST," + T + ",1.2,2.0,1.0,30.0,1.50,1.10,2.70"),
        };
        for (const std::string &l : lines) {
            gnss_fix_t fix;
            int r = feed_str(&dev, l, 0, &fix);
            rets.push_back(r);
            if (r == 1) fixes.push_back(fix);
        }
    }
    // epoch 1: complete on RMC (nothing learned yet); its GST comes late and is learned;
    // epochs 2 and 3: complete on GST, with the error estimates
    EXPECT_EQ(rets, (std::vector<int>{ 0, 1, 0, 0, 0, 1, 0, 0, 1 }));
    ASSERT_EQ(fixes.size(), 3u);
    EXPECT_FALSE(fixes[0].gst_valid);
    for (int k = 1; k < 3; k++) {
        EXPECT_TRUE(fixes[k].gst_valid);
        EXPECT_FLOAT_EQ(fixes[k].sigma_lat_m, 1.5f);
        EXPECT_FLOAT_EQ(fixes[k].sigma_lon_m, 1.1f);
        EXPECT_FLOAT_EQ(fixes[k].sigma_alt_m, 2.7f);
        EXPECT_EQ(fixes[k].utc_time.ms, k == 1 ? 200 : 400);
        EXPECT_TRUE(fixes[k].course_valid);
        EXPECT_FLOAT_EQ(fixes[k].course_deg, 45.0f);
        EXPECT_NEAR(fixes[k].speed_mps, 10.0 * 0.514444, 1e-4);
    }
}

TEST(UbloxGrouping, NoFixEpochIsStillEmittedWithQualityZero)
{
    ublox_t dev;
    ublox_init(&dev, nullptr);
    int n = 0;
    gnss_fix_t fix{};
    for (int k = 0; k < 3; k++) {
        n += feed_str(&dev, "$GPGGA,,,,,,0,00,99.99,,,,,,*48\r\n", 10 + k, &fix);
        n += feed_str(&dev, nmea("GPRMC,,V,,,,,,,,,,N"), 20 + k, &fix);
    }
    EXPECT_EQ(n, 3);
    EXPECT_EQ(fix.fix_quality, 0);
    EXPECT_FALSE(fix.pos_valid);
    EXPECT_FALSE(fix.vel_valid);
    EXPECT_EQ(fix.t_us, 22u); // stamped when the epoch's last sentence arrived
}

TEST(UbloxGrouping, LostSentenceDoesNotLoseTheEpoch)
{
    // RMC,VTG,GGA order; the RMC of the second epoch is lost: that epoch's GGA cannot complete it
    // by the learned rule, so it is emitted when the third epoch starts (counted incomplete).
    ublox_t dev;
    ublox_init(&dev, nullptr);
    auto epoch = [&](const std::string &t, bool with_rmc, std::vector<int> *rets) {
        const std::string rmc = nmea("GPRMC," + t + ",A,5155.55442,N,00434.65873,E,0.211,,210810,,,A");
        const std::string vtg = nmea("GPVTG,,T,,M,0.211,N,0.391,K,A");
        const std::string gga = nmea("GPGGA," + t + ",5155.55442,N,00434.65873,E,1,06,2.51,-4.0,M,46.0,M,,");
        gnss_fix_t fix;
        if (with_rmc) rets->push_back(feed_str(&dev, rmc, 0, &fix));
        rets->push_back(feed_str(&dev, vtg, 0, &fix));
        rets->push_back(feed_str(&dev, gga, 0, &fix));
    };
    std::vector<int> rets;
    epoch("083723.00", true, &rets);
    epoch("083724.00", false, &rets);
    epoch("083725.00", true, &rets);
    // epoch 1 on its GGA; epoch 2 (VTG ignored: no open epoch; GGA alone) emitted by the RMC of 3;
    // epoch 3 then completes on its GGA by the rule learned from epoch 2 (GGA only).
    EXPECT_EQ(rets, (std::vector<int>{ 0, 0, 1, 0, 0, 1, 0, 1 }));
    EXPECT_EQ(dev.fixes, 3u);
    EXPECT_EQ(dev.incomplete, 1u);
}

// ------------------------------------------------------------- demux ----

TEST(UbloxDemux, UbxFramesBetweenAndInsideSentences)
{
    ublox_t dev;
    ublox_init(&dev, nullptr);
    // A NAV-PVT whose payload holds '$', CR and LF bytes: must not start or end any sentence.
    Bytes pl(84, 0);
    pl[0] = '$', pl[1] = 'G', pl[2] = '\r', pl[3] = '\n', pl[20] = 3, pl[23] = 8;
    Bytes pvt = frame(0x01, 0x07, pl);
    std::string pvt_s(pvt.begin(), pvt.end());
    const std::string rmc = "$GPRMC,143252.00,A,4002.10513,N,07531.20562,W,0.016,,241013,,,A*60\r\n";
    const std::string gga = "$GPGGA,143252.00,4002.10513,N,07531.20562,W,1,07,1.72,183.8,M,-34.4,M,,*61\r\n";
    gnss_fix_t fix;
    EXPECT_EQ(feed_str(&dev, rmc + pvt_s + gga, 5, &fix), 1);
    EXPECT_EQ(dev.rejected, 0u);
    EXPECT_EQ(dev.ubx_frames, 1u);
    EXPECT_EQ(dev.ubx_errors, 0u);
    EXPECT_EQ(fix.lat_e7, 400350855);

    // A frame that starts in the middle of a sentence aborts that sentence (counted rejected);
    // the frame itself is still decoded and the next sentence parses.
    const std::string half = gga.substr(0, 30);
    EXPECT_EQ(feed_str(&dev, half + pvt_s + rmc, 6, &fix), 0);
    EXPECT_EQ(dev.rejected, 1u);
    EXPECT_EQ(dev.ubx_frames, 2u);
    EXPECT_EQ(dev.sentences, 3u);
}

// ------------------------------------------------------------- configuration ----

namespace {

Bytes take_tx(host_board_t *hb)
{
    Bytes b(hb->uart_tx, hb->uart_tx + hb->uart_tx_len);
    hb->uart_tx_len = 0;
    return b;
}

void push(host_board_t *hb, const Bytes &b)
{
    host_uart_push(hb, b.data(), b.size());
}

const Bytes kPrt115200 = { 0xB5, 0x62, 0x06, 0x00, 0x14, 0x00, 0x01, 0x00, 0x00, 0x00, 0xD0, 0x08, 0x00, 0x00,
                           0x00, 0xC2, 0x01, 0x00, 0x03, 0x00, 0x03, 0x00, 0x00, 0x00, 0x00, 0x00, 0xBC, 0x5E };
const Bytes kRate5Hz = { 0xB5, 0x62, 0x06, 0x08, 0x06, 0x00, 0xC8, 0x00, 0x01, 0x00, 0x01, 0x00, 0xDE, 0x6A };
const Bytes kGgaOff = { 0xB5, 0x62, 0x06, 0x01, 0x03, 0x00, 0xF0, 0x00, 0x00, 0xFA, 0x0F };
const Bytes kPvtOn = { 0xB5, 0x62, 0x06, 0x01, 0x03, 0x00, 0x01, 0x07, 0x01, 0x13, 0x51 };

ublox_config_t test_config()
{
    ublox_config_t c;
    ublox_config_default(&c);
    c.msgs[0] = { 0xF0, 0x00, 0 };
    c.msgs[1] = { 0x01, 0x07, 1 };
    c.n_msgs = 2;
    return c;
}

} // namespace

class UbloxConfigure : public ::testing::Test {
protected:
    void SetUp() override
    {
        hb = new host_board_t;
        host_board_init(hb);
        ublox_init(&dev, &hb->hal.gnss);
    }
    void TearDown() override { delete hb; }
    int poll(uint64_t t)
    {
        gnss_fix_t fix;
        return ublox_poll(&dev, t, &fix);
    }
    host_board_t *hb = nullptr;
    ublox_t dev;
};

TEST_F(UbloxConfigure, FullSequenceWithAcksSendsTheWorkedFramesInOrder)
{
    ublox_config_t c = test_config();
    EXPECT_EQ(ublox_configure_status(&dev), IBB_ENOENT);
    ASSERT_EQ(ublox_configure_start(&dev, &c, 0), IBB_OK);
    EXPECT_EQ(ublox_configure_status(&dev), IBB_EBUSY);
    // 1. CFG-PRT at the old baud
    EXPECT_EQ(hb->uart_baud, 9600u);
    EXPECT_EQ(take_tx(hb), kPrt115200);
    poll(50000); // still settling: nothing sent, baud unchanged
    EXPECT_EQ(hb->uart_tx_len, 0u);
    EXPECT_EQ(hb->uart_baud, 9600u);
    // 2. after the settle time the host switches and repeats CFG-PRT at the new baud
    poll(100000);
    EXPECT_EQ(hb->uart_baud, 115200u);
    EXPECT_EQ(take_tx(hb), kPrt115200);
    // an ACK for another message does not advance
    push(hb, ack(0x06, 0x08));
    poll(110000);
    EXPECT_EQ(hb->uart_tx_len, 0u);
    push(hb, ack(0x06, 0x00));
    poll(120000);
    // 3. CFG-RATE
    EXPECT_EQ(take_tx(hb), kRate5Hz);
    push(hb, ack(0x06, 0x08));
    poll(130000);
    // 4. the CFG-MSG steps, each after the previous ACK
    EXPECT_EQ(take_tx(hb), kGgaOff);
    push(hb, ack(0x06, 0x01));
    poll(140000);
    EXPECT_EQ(take_tx(hb), kPvtOn);
    EXPECT_EQ(ublox_configure_status(&dev), IBB_EBUSY);
    push(hb, ack(0x06, 0x01));
    poll(150000);
    EXPECT_EQ(ublox_configure_status(&dev), IBB_OK);
    EXPECT_EQ(hb->uart_tx_len, 0u);
}

TEST_F(UbloxConfigure, NakIsReportedWithTheMessageThatFailed)
{
    ublox_config_t c = test_config();
    ASSERT_EQ(ublox_configure_start(&dev, &c, 0), IBB_OK);
    poll(100000);
    push(hb, ack(0x06, 0x00));
    poll(110000);
    push(hb, ack(0x06, 0x08, false));
    poll(120000);
    EXPECT_EQ(ublox_configure_status(&dev), IBB_ENAK);
    EXPECT_EQ(dev.failed_cls, 0x06);
    EXPECT_EQ(dev.failed_id, 0x08);
}

TEST_F(UbloxConfigure, SilentReceiverTimesOutAfterTheConfiguredAttempts)
{
    ublox_config_t c = test_config();
    c.attempts = 2;
    c.ack_timeout_us = 500000;
    ASSERT_EQ(ublox_configure_start(&dev, &c, 0), IBB_OK);
    take_tx(hb);
    poll(100000); // baud switch, CFG-PRT at 115200, deadline 600000
    EXPECT_EQ(take_tx(hb), kPrt115200);
    poll(599999);
    EXPECT_EQ(ublox_configure_status(&dev), IBB_EBUSY);
    EXPECT_EQ(hb->uart_tx_len, 0u);
    poll(600000); // attempt 2: sent again
    EXPECT_EQ(take_tx(hb), kPrt115200);
    EXPECT_EQ(ublox_configure_status(&dev), IBB_EBUSY);
    poll(1100000);
    EXPECT_EQ(ublox_configure_status(&dev), IBB_ETIMEDOUT);
    EXPECT_EQ(dev.failed_id, 0x00);
    EXPECT_EQ(hb->uart_baud, 9600u); // back where the receiver was, so its NMEA keeps coming
}

TEST_F(UbloxConfigure, NoAckAfterTheBaudSwitchIsTimedOutOnLaterStepsToo)
{
    ublox_config_t c = test_config();
    c.attempts = 1;
    ASSERT_EQ(ublox_configure_start(&dev, &c, 0), IBB_OK);
    poll(100000);
    push(hb, ack(0x06, 0x00));
    poll(100001);
    take_tx(hb);
    poll(1100001); // CFG-RATE (sent at 100001) never acknowledged
    EXPECT_EQ(ublox_configure_status(&dev), IBB_ETIMEDOUT);
    EXPECT_EQ(dev.failed_id, 0x08);
    EXPECT_EQ(hb->uart_baud, 115200u); // the link at the new baud was proven: stays
}

TEST_F(UbloxConfigure, FixesKeepFlowingWhileConfiguring)
{
    ublox_config_t c = test_config();
    ASSERT_EQ(ublox_configure_start(&dev, &c, 0), IBB_OK);
    take_tx(hb);
    const std::string s = "$GPRMC,143252.00,A,4002.10513,N,07531.20562,W,0.016,,241013,,,A*60\r\n"
                          "$GPGGA,143252.00,4002.10513,N,07531.20562,W,1,07,1.72,183.8,M,-34.4,M,,*61\r\n";
    push(hb, Bytes(s.begin(), s.end()));
    push(hb, ack(0x06, 0x00)); // the receiver acknowledged CFG-PRT before switching
    gnss_fix_t fix;
    EXPECT_EQ(ublox_poll(&dev, 20000, &fix), 1); // the fix, in the same poll
    EXPECT_EQ(fix.lat_e7, 400350855);
    EXPECT_EQ(hb->uart_baud, 115200u);           // and the configuration moved on
    EXPECT_EQ(take_tx(hb), kPrt115200);
    EXPECT_EQ(ublox_configure_status(&dev), IBB_EBUSY);
}

TEST_F(UbloxConfigure, FeedWithNoBytesAdvancesTheTimeouts)
{
    ublox_config_t c = test_config();
    c.attempts = 1;
    ASSERT_EQ(ublox_configure_start(&dev, &c, 0), IBB_OK);
    gnss_fix_t fix;
    EXPECT_EQ(ublox_feed(&dev, nullptr, 0, 100000, &fix), 0); // settle time over: switch baud
    EXPECT_EQ(hb->uart_baud, 115200u);
    EXPECT_EQ(ublox_feed(&dev, nullptr, 0, 1100000, &fix), 0);
    EXPECT_EQ(ublox_configure_status(&dev), IBB_ETIMEDOUT);
}

TEST_F(UbloxConfigure, BadConfigurationIsRefused)
{
    ublox_config_t c = test_config();
    c.attempts = 0;
    EXPECT_EQ(ublox_configure_start(&dev, &c, 0), IBB_EINVAL);
    c = test_config();
    c.n_msgs = UBLOX_MAX_CFG_MSGS + 1;
    EXPECT_EQ(ublox_configure_start(&dev, &c, 0), IBB_EINVAL);
    c = test_config();
    c.baud = 300;
    EXPECT_EQ(ublox_configure_start(&dev, &c, 0), IBB_EINVAL);
}

TEST_F(UbloxConfigure, PollDrainsTheUartAndReportsAFix)
{
    const std::string s = "$GPRMC,143252.00,A,4002.10513,N,07531.20562,W,0.016,,241013,,,A*60\r\n"
                          "$GPVTG,,T,,M,0.016,N,0.030,K,A*27\r\n"
                          "$GPGGA,143252.00,4002.10513,N,07531.20562,W,1,07,1.72,183.8,M,-34.4,M,,*61\r\n";
    push(hb, Bytes(s.begin(), s.end()));
    gnss_fix_t fix;
    ASSERT_EQ(ublox_poll(&dev, 777, &fix), 1);
    EXPECT_EQ(fix.t_us, 777u);
    EXPECT_EQ(fix.lat_e7, 400350855);
    EXPECT_EQ(host_uart_pending(hb), 0u);
    EXPECT_EQ(ublox_poll(&dev, 800, &fix), 0);
}

// ------------------------------------------------------------- robustness ----

TEST(UbloxRobustness, RandomBytesNeverCrashAndNeverMakeAFix)
{
    ublox_t dev;
    ublox_init(&dev, nullptr);
    uint32_t x = 0xC0FFEEu;
    uint8_t buf[4096];
    int fixes = 0;
    for (int round = 0; round < 250; round++) { // 1 MiB of noise
        for (uint8_t &b : buf) {
            x ^= x << 13, x ^= x >> 17, x ^= x << 5;
            b = static_cast<uint8_t>(x);
        }
        gnss_fix_t fix;
        fixes += ublox_feed(&dev, buf, sizeof buf, 0, &fix);
    }
    EXPECT_EQ(fixes, 0);
    EXPECT_GT(dev.rejected + dev.ubx_errors, 0u);
    // and it still works afterwards (the parsers resynchronise)
    gnss_fix_t fix;
    const std::string s = "\r\n$GPRMC,143252.00,A,4002.10513,N,07531.20562,W,0.016,,241013,,,A*60\r\n"
                          "$GPGGA,143252.00,4002.10513,N,07531.20562,W,1,07,1.72,183.8,M,-34.4,M,,*61\r\n";
    // a partial UBX frame may still be open: at most UBX_MAX_PAYLOAD + 8 bytes are consumed by it
    std::string pad(UBX_MAX_PAYLOAD + UBX_OVERHEAD, '\n');
    EXPECT_EQ(feed_str(&dev, pad + s + s, 1, &fix), 1);
    EXPECT_EQ(fix.lat_e7, 400350855);
}

TEST(UbloxRobustness, CaptureWithUbxFramesBetweenEverySentenceGivesTheSameFixes)
{
    const std::string path = std::string(IBB_SHARED_DIR) + "/data/nmea/ublox-lea-5h.log";
    std::ifstream f(path);
    if (!f) GTEST_SKIP() << "capture not present";
    ublox_t plain, mixed;
    ublox_init(&plain, nullptr);
    ublox_init(&mixed, nullptr);
    Bytes pl(84, '$'); // a NAV-PVT full of '$' bytes
    Bytes pvt = frame(0x01, 0x07, pl);
    const std::string pvt_s(pvt.begin(), pvt.end());
    std::string line;
    int a = 0, b = 0;
    while (std::getline(f, line)) {
        gnss_fix_t fa, fb;
        a += feed_str(&plain, line + "\r\n", 0, &fa);
        int r = feed_str(&mixed, line + "\r\n" + pvt_s, 0, &fb);
        b += r;
        if (r == 1) {
            EXPECT_EQ(fa.lat_e7, fb.lat_e7);
            EXPECT_EQ(fa.alt_msl_mm, fb.alt_msl_mm);
        }
    }
    EXPECT_EQ(a, b);
    EXPECT_EQ(a, count_lines_with(path, "$GPGGA"));
    EXPECT_EQ(mixed.rejected, 0u);
    EXPECT_GT(mixed.ubx_frames, 100u);
}

// ------------------------------------------- lost and damaged sentences (uart-loss/noise) ----
// The sentences are those of the bench receiver (tools/ibb/sensors.py: u-blox 7 order RMC, VTG,
// GGA, GSA, GST at 1 Hz, 9600 baud), each delivered at the device time its last byte arrives.

namespace {

struct Sent {
    uint64_t t_us;
    std::string line;
};

std::string rmc_at(const std::string &t, const std::string &kn, const std::string &lat = "4529.67693")
{
    return nmea("GPRMC," + t + ",A," + lat + ",N,07333.76314,W," + kn + ",44.57,140524,,,A");
}
std::string vtg_kn(const std::string &kn)
{
    return nmea("GPVTG,44.57,T,,M," + kn + ",N,,K,A");
}
std::string gga_at(const std::string &t, const std::string &lat = "4529.67693")
{
    return nmea("GPGGA," + t + "," + lat + ",N,07333.76314,W,1,12,1.03,22.9,M,-32.0,M,,");
}
std::string gst_at(const std::string &t)
{
    return nmea("GPGST," + t + ",1.3,,,,1.1,0.9,2.3");
}
const std::string kGsa = nmea("GPGSA,A,3,02,05,06,09,12,,,,,,,,1.90,1.03,1.60");

// One receiver second starting at device time t0 (s), sentences spaced as at 9600 baud.
std::vector<Sent> second(uint64_t t0_us, const std::string &t, const std::string &kn)
{
    return { { t0_us, rmc_at(t, kn) },          { t0_us + 35000, vtg_kn(kn) }, { t0_us + 115000, gga_at(t) },
             { t0_us + 185000, kGsa },          { t0_us + 225000, gst_at(t) } };
}

struct Out {
    uint64_t at_us;
    gnss_fix_t fix;
};

// Feed the sentences (skipping the lost ones by index) and poll every 5 ms as the app does.
std::vector<Out> run(ublox_t *dev, const std::vector<Sent> &s, const std::vector<size_t> &lost, uint64_t end_us)
{
    std::vector<Out> out;
    size_t k = 0;
    for (uint64_t t = 0; t <= end_us; t += 5000) {
        bool fed = false;
        while (k < s.size() && s[k].t_us <= t) {
            if (std::find(lost.begin(), lost.end(), k) == lost.end()) {
                gnss_fix_t f;
                if (feed_str(dev, s[k].line, t, &f) == 1) out.push_back({ t, f });
                fed = true;
            }
            k++;
        }
        if (!fed) {
            gnss_fix_t f;
            if (ublox_feed(dev, nullptr, 0, t, &f) == 1) out.push_back({ t, f });
        }
    }
    return out;
}

std::vector<Sent> three_seconds()
{
    std::vector<Sent> s;
    for (auto &x : second(0, "090020.00", "16.000")) s.push_back(x);
    for (auto &x : second(1000000, "090021.00", "17.000")) s.push_back(x);
    for (auto &x : second(2000000, "090022.00", "18.000")) s.push_back(x);
    return s;
}

} // namespace

TEST(UbloxLostSentences, CompleteEpochsAreTakenOnTheirLastSentence)
{
    ublox_t dev;
    ublox_init(&dev, nullptr);
    std::vector<Out> o = run(&dev, three_seconds(), {}, 3000000);
    ASSERT_EQ(o.size(), 3u);
    EXPECT_EQ(o[1].fix.utc_time.sec, 21);
    EXPECT_EQ(o[1].at_us, 1225000u); // on its GST
    EXPECT_EQ(o[1].fix.t_us, 1225000u);
    EXPECT_EQ(dev.incomplete, 0u);
}

TEST(UbloxLostSentences, AnEpochWhoseLastSentenceIsLostIsTakenWhenTheLineGoesQuiet)
{
    // GST of 09:00:21 lost. Before: the epoch waited for the RMC of 09:00:22, 1 s later, while its
    // t_us still said 1.114 s, so the navigator's latency compensation moved it by speed x 1 s.
    ublox_t dev;
    ublox_init(&dev, nullptr);
    std::vector<Out> o = run(&dev, three_seconds(), { 9 }, 3000000);
    ASSERT_EQ(o.size(), 3u);
    EXPECT_EQ(o[1].fix.utc_time.sec, 21);
    EXPECT_EQ(o[1].fix.t_us, 1115000u);                        // the GGA's arrival
    EXPECT_EQ(o[1].at_us, 1185000u + UBLOX_QUIET_CLOSE_US);    // 120 ms after the GSA, the last byte
    EXPECT_LT(o[1].at_us, 2000000u);                           // not at the next second
    EXPECT_NEAR(o[1].fix.speed_mps, 17.0 * 0.514444, 1e-4);
    EXPECT_FALSE(o[1].fix.gst_valid);
    EXPECT_EQ(dev.incomplete, 1u);
    EXPECT_EQ(o[2].fix.sentences, UBLOX_S_RMC | UBLOX_S_VTG | UBLOX_S_GGA | UBLOX_S_GST); // GST still awaited
    EXPECT_EQ(o[2].at_us, 2225000u);
}

TEST(UbloxLostSentences, AVtgWhoseRmcWasLostNeverGivesItsSpeedToTheEpochBefore)
{
    // The confirmed uart-loss case (ibb-sim replay of crash-suite --seed 1 with uart-loss=20000:
    // the fix of 09:00:34 carried 5.80 m/s, the speed of :35, instead of its own 3.82 m/s).
    // Lost: RMC and GST of :21, RMC of :22. Before, the VTG of :21 was dropped (no open epoch),
    // the GGA of :21 opened one that stayed open, and the VTG of :22 joined it: epoch :21 left 1 s
    // late with the speed of :22. Now each VTG joins the GGA right after it, i.e. its own epoch.
    ublox_t dev;
    ublox_init(&dev, nullptr);
    std::vector<Out> o = run(&dev, three_seconds(), { 5, 9, 10 }, 3000000);
    ASSERT_EQ(o.size(), 3u);
    EXPECT_EQ(o[1].fix.utc_time.sec, 21);
    ASSERT_TRUE(o[1].fix.vel_valid);
    EXPECT_NEAR(o[1].fix.speed_mps, 17.0 * 0.514444, 1e-4); // its own VTG, not the 18 kn of :22
    EXPECT_EQ(o[1].fix.sentences, UBLOX_S_VTG | UBLOX_S_GGA);
    EXPECT_LT(o[1].at_us, 2000000u);
    EXPECT_EQ(o[2].fix.utc_time.sec, 22);
    ASSERT_TRUE(o[2].fix.vel_valid);
    EXPECT_NEAR(o[2].fix.speed_mps, 18.0 * 0.514444, 1e-4);
    EXPECT_EQ(o[2].fix.sentences, UBLOX_S_VTG | UBLOX_S_GGA | UBLOX_S_GST);
}

TEST(UbloxLostSentences, AnOrphanVtgFollowedByAnythingButItsGgaIsDropped)
{
    ublox_t dev;
    ublox_init(&dev, nullptr);
    run(&dev, three_seconds(), {}, 995000);
    gnss_fix_t f;
    // the VTG of the next second, then its GGA is lost too (a rejected, damaged line), then the GSA
    EXPECT_EQ(feed_str(&dev, vtg_kn("99.000"), 2000000, &f), 0);
    std::string bad = gga_at("090021.00");
    bad[20] ^= 1;
    EXPECT_EQ(feed_str(&dev, bad, 2001000, &f), 0);
    EXPECT_EQ(feed_str(&dev, rmc_at("090022.00", "18.000"), 2002000, &f), 0);
    EXPECT_EQ(feed_str(&dev, vtg_kn("18.000"), 2003000, &f), 0);
    EXPECT_EQ(feed_str(&dev, gga_at("090022.00"), 2004000, &f), 0);
    ASSERT_EQ(feed_str(&dev, gst_at("090022.00"), 2005000, &f), 1);
    EXPECT_NEAR(f.speed_mps, 18.0 * 0.514444, 1e-4);
    EXPECT_GE(dev.orphans, 1u);
}

TEST(UbloxLostSentences, GgaAndRmcThatDisagreeAreNotEmitted)
{
    // Two flips of one bit keep an XOR checksum: a GGA latitude 45 deg 29' read as 44 deg 29'
    // (111 km) with a valid checksum. Its RMC says otherwise: the epoch is refused and counted.
    ublox_t dev;
    ublox_init(&dev, nullptr);
    run(&dev, three_seconds(), {}, 995000);
    gnss_fix_t f;
    EXPECT_EQ(feed_str(&dev, rmc_at("090021.00", "17.000"), 1000000, &f), 0);
    EXPECT_EQ(feed_str(&dev, vtg_kn("17.000"), 1036000, &f), 0);
    EXPECT_EQ(feed_str(&dev, gga_at("090021.00", "4429.67693"), 1114000, &f), 0);
    EXPECT_EQ(feed_str(&dev, gst_at("090021.00"), 1225000, &f), 0);
    EXPECT_EQ(dev.inconsistent, 1u);
    // a speed that RMC and VTG disagree on is refused too
    EXPECT_EQ(feed_str(&dev, rmc_at("090022.00", "18.000"), 2000000, &f), 0);
    EXPECT_EQ(feed_str(&dev, vtg_kn("81.000"), 2036000, &f), 0);
    EXPECT_EQ(feed_str(&dev, gga_at("090022.00"), 2114000, &f), 0);
    EXPECT_EQ(feed_str(&dev, gst_at("090022.00"), 2225000, &f), 0);
    EXPECT_EQ(dev.inconsistent, 2u);
    // and agreeing ones go through again
    EXPECT_EQ(feed_str(&dev, rmc_at("090023.00", "18.000"), 3000000, &f), 0);
    EXPECT_EQ(feed_str(&dev, vtg_kn("18.000"), 3036000, &f), 0);
    EXPECT_EQ(feed_str(&dev, gga_at("090023.00"), 3114000, &f), 0);
    EXPECT_EQ(feed_str(&dev, gst_at("090023.00"), 3225000, &f), 1);
    EXPECT_EQ(f.utc_time.sec, 23);
}

// ------------------------------------------------------------- the output burst ----
// gnss_fix_t.burst_us: the time from the first byte of an epoch's output to the arrival of the
// sentence that completes it, learnt from the sentences' arrival times whatever the baud. Here
// each sentence arrives when its last byte does (d0 + the bytes so far at 10 bits per byte), the
// receiver starts each epoch's output 30-59 ms after its fix epoch, and the driver is fed at the
// app's 5 ms polls.

namespace {

struct BurstRun {
    std::vector<gnss_fix_t> fixes;
    double exact_us = 0.0;     // bytes through GST x byte time (every epoch has the same bytes)
    double exact_gga_us = 0.0; // ... through GGA
};

BurstRun burst_run(unsigned baud, int epochs, bool one_read)
{
    const double byte_us = 10.0e6 / baud;
    std::vector<Sent> s;
    double exact = 0.0, exact_gga = 0.0;
    for (int e = 0; e < epochs; e++) {
        const std::string t = "0900" + std::to_string(20 + e) + ".00"; // e < 40
        const std::string lines[5] = { rmc_at(t, "16.000"), vtg_kn("16.000"), gga_at(t), kGsa, gst_at(t) };
        const double start_us = 1.0e6 * e + 30000.0 + (e * 7919) % 29000; // the output delay varies
        double bytes = 0.0;
        for (const std::string &l : lines) {
            bytes += static_cast<double>(l.size());
            s.push_back({ static_cast<uint64_t>(start_us + bytes * byte_us), l });
            if (&l == &lines[2]) exact_gga = bytes * byte_us;
        }
        exact = bytes * byte_us;
        if (one_read) { // the whole epoch in one UART record, as tools/ibb/importer.py writes it
            std::string all;
            for (const std::string &l : lines) all += l;
            s.resize(s.size() - 5);
            s.push_back({ static_cast<uint64_t>(start_us + bytes * byte_us), all });
        }
    }
    ublox_t dev;
    ublox_init(&dev, nullptr);
    BurstRun r;
    for (const Out &o : run(&dev, s, {}, 1000000ull * epochs + 500000)) r.fixes.push_back(o.fix);
    r.exact_us = exact;
    r.exact_gga_us = exact_gga;
    return r;
}

} // namespace

TEST(UbloxBurst, TheEpochsTransmissionIsTimedFromItsSentencesAtAnyBaud)
{
    // 9600 baud: 0.3 s of sentences, the 5 ms polls are 2 % of the span; 115200: 26 ms, so the
    // polls matter and are averaged over the epochs (the output delay moves their phase)
    const struct { unsigned baud; double tol_us; } cases[] = { { 9600u, 2500.0 }, { 38400u, 1500.0 }, { 115200u, 1000.0 } };
    for (const auto &c : cases) {
        BurstRun r = burst_run(c.baud, 20, false);
        ASSERT_EQ(r.fixes.size(), 20u) << c.baud;
        // the first epoch closes on its GGA (the driver has not seen a GST yet): timed to there
        EXPECT_NEAR(static_cast<double>(r.fixes[0].burst_us), r.exact_gga_us, 5000.0 + 0.02 * r.exact_gga_us) << c.baud;
        double sum = 0.0;
        for (size_t i = 1; i < r.fixes.size(); i++) {
            const double b = static_cast<double>(r.fixes[i].burst_us);
            EXPECT_NEAR(b, r.exact_us, 5000.0 + 0.02 * r.exact_us) << c.baud << " fix " << i; // one poll
            sum += b;
        }
        EXPECT_NEAR(sum / static_cast<double>(r.fixes.size() - 1), r.exact_us, c.tol_us) << c.baud; // averaged
    }
}

TEST(UbloxBurst, AnEpochThatArrivesInOneReadLeavesTheBurstUnknown)
{
    BurstRun r = burst_run(9600u, 5, true);
    ASSERT_EQ(r.fixes.size(), 5u);
    for (const gnss_fix_t &f : r.fixes) EXPECT_EQ(f.burst_us, 0u);
}
