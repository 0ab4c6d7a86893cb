// Event record format (record.c), capture (recorder.c) and the eCall MSD encoder (msd.c).
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <string>
#include <vector>

extern "C" {
#include "hal/err.h"
#include "record/msd.h"
#include "record/record.h"
#include "record/recorder.h"
}

namespace {

ibb_record_t sample_record()
{
    ibb_record_t r;
    std::memset(&r, 0, sizeof(r));
    r.seq = 42;
    r.event_no = 3;
    r.crash_no = 2;
    r.mode = 0;
    r.tier = 1;
    r.nav_state = NAV_STATE_DR;
    r.flags = RECORD_F_COMPLETE | RECORD_F_UTC_VALID | RECORD_F_LOCKED;
    r.t0_us = 123456789;
    r.trigger_us = 123501789;
    r.end_us = 123756789;
    r.utc_year = 2024; r.utc_month = 5; r.utc_day = 14; r.utc_hour = 9; r.utc_min = 7; r.utc_sec = 5.25f;
    r.lat_deg = 45.4946123;
    r.lon_deg = -73.5627456;
    r.h_m = -7.5f; r.sigma_h_m = 12.25f; r.heading_deg = 61.0f; r.speed_mps = 10.0f;
    r.dv_lon_kmh = -6.5f; r.dv_lat_kmh = 1.25f; r.max_dv_kmh = 6.62f; r.max_dv_ms = 110.0f;
    r.since_prev_s = 2.5f;
    r.clipped_samples = 4;
    r.pre_n = 11;
    for (int i = 0; i < 11; i++) {
        r.pre_speed_mps[i] = 10.0f - 0.1f * i;
        r.pre_lat_e7[i] = 454946123 - 100 * (10 - i);
        r.pre_lon_e7[i] = -735627456 - 50 * (10 - i);
    }
    r.raw_n = 3;
    r.raw_pre = 1;
    r.raw_hz = 200;
    r.raw[1].accel[0] = -2048;
    r.raw[2].gyro[2] = 32767;
    std::strcpy(r.fw_version, "ibb 0.1.0");
    r.cal_id = 99;
    return r;
}

TEST(RecordFormat, EncodeDecodeIsExactAndLengthIsChecked)
{
    ibb_record_t r = sample_record();
    std::vector<uint8_t> b(RECORD_MAX_BYTES);
    const int n = record_encode(&r, b.data(), b.size());
    ASSERT_GT(n, 0);
    ibb_record_t d;
    ASSERT_EQ(record_decode(b.data(), static_cast<size_t>(n), &d), IBB_OK);
    std::vector<uint8_t> b2(RECORD_MAX_BYTES);
    ASSERT_EQ(record_encode(&d, b2.data(), b2.size()), n);
    EXPECT_EQ(0, std::memcmp(b.data(), b2.data(), static_cast<size_t>(n)));
    EXPECT_EQ(d.lat_deg, r.lat_deg);
    EXPECT_EQ(d.raw[1].accel[0], -2048);
    EXPECT_EQ(d.raw[2].gyro[2], 32767);
    EXPECT_STREQ(d.fw_version, "ibb 0.1.0");
    // Little endian at the documented places: format byte, then seq at offset 10.
    EXPECT_EQ(b[0], RECORD_FORMAT);
    EXPECT_EQ(b[10], 42);
    EXPECT_EQ(b[11], 0);
    // Every shorter length and a longer one are refused; a full record never fits 100 bytes.
    for (int len = 0; len < n; len += 7) EXPECT_EQ(record_decode(b.data(), static_cast<size_t>(len), &d), IBB_EBADMSG);
    EXPECT_EQ(record_decode(b.data(), static_cast<size_t>(n) + 1, &d), IBB_EBADMSG);
    EXPECT_EQ(record_encode(&r, b.data(), 100), IBB_ENOSPC);
    r.raw_n = RECORD_RAW_MAX + 1;
    EXPECT_EQ(record_encode(&r, b.data(), b.size()), IBB_EINVAL);
    // The largest record fits RECORD_MAX_BYTES.
    r.raw_n = RECORD_RAW_MAX;
    r.raw_pre = 10;
    EXPECT_GT(record_encode(&r, b.data(), b.size()), 0);
}

TEST(RecordFormat, Format3CarriesGapsAndResetCauseAndFormat1StillDecodes)
{
    ibb_record_t r = sample_record();
    r.gaps = 3;
    r.reset_cause = RECORD_RESET_WATCHDOG;
    r.flags |= RECORD_F_RECOVERED;
    std::vector<uint8_t> b(RECORD_MAX_BYTES);
    const int n = record_encode(&r, b.data(), b.size());
    ASSERT_GT(n, 4);
    // the 4 bytes after the raw window (3 samples of 14 B): gaps, reset cause, 2 reserved zeros
    EXPECT_EQ(b[static_cast<size_t>(n) - 4], 3);
    EXPECT_EQ(b[static_cast<size_t>(n) - 3], RECORD_RESET_WATCHDOG);
    EXPECT_EQ(b[static_cast<size_t>(n) - 2], 0);
    EXPECT_EQ(b[static_cast<size_t>(n) - 1], 0);
    ibb_record_t d;
    ASSERT_EQ(record_decode(b.data(), static_cast<size_t>(n), &d), IBB_OK);
    EXPECT_EQ(d.gaps, 3);
    EXPECT_EQ(d.reset_cause, RECORD_RESET_WATCHDOG);
    EXPECT_TRUE(d.flags & RECORD_F_RECOVERED);
    // A format 1 payload of older firmware: the same bytes without the last 4.
    std::vector<uint8_t> old(b.begin(), b.begin() + (n - 4));
    old[0] = RECORD_FORMAT_V1;
    ASSERT_EQ(record_decode(old.data(), old.size(), &d), IBB_OK);
    EXPECT_EQ(d.gaps, 0);
    EXPECT_EQ(d.reset_cause, RECORD_RESET_NONE);
    EXPECT_EQ(d.raw_n, 3);
    EXPECT_EQ(d.cal_id, 99u);
    // ... but a format 3 byte on format 1 bytes (4 missing), or format 1 with 4 extra, is refused
    old[0] = RECORD_FORMAT;
    EXPECT_EQ(record_decode(old.data(), old.size(), &d), IBB_EBADMSG);
    b[0] = RECORD_FORMAT_V1;
    EXPECT_EQ(record_decode(b.data(), static_cast<size_t>(n), &d), IBB_EBADMSG);
    b[0] = 5;
    EXPECT_EQ(record_decode(b.data(), static_cast<size_t>(n), &d), IBB_EBADMSG);
    char json[4096];
    ASSERT_GT(record_to_json(&r, json, sizeof(json)), 0);
    const std::string j(json);
    for (const char *want : {"\"recovered\":true", "\"reset_cause\":\"watchdog\"", "\"gaps\":3"})
        EXPECT_NE(j.find(want), std::string::npos) << want << " in " << j;
}

TEST(RecordFormat, JsonAndSummaryCarryTheValues)
{
    const ibb_record_t r = sample_record();
    char buf[4096];
    const int n = record_to_json(&r, buf, sizeof(buf));
    ASSERT_GT(n, 0);
    const std::string j(buf);
    EXPECT_EQ(static_cast<size_t>(n), j.size());
    for (const char *want : {"{\"seq\":42,", "\"event_no\":3,", "\"crash_no\":2,", "\"trigger\":\"delta_v\"",
                             "\"tier\":1", "\"t_s\":123.457", "\"trigger_t_s\":123.502", "\"nav_state\":\"DR\"",
                             "\"lat_deg\":45.494612300", "\"lon_deg\":-73.562745600", "\"h_m\":-7.500",
                             "\"sigma_h_m\":12.250", "\"speed_kmh\":36.00", "\"delta_v_lon_kmh\":-6.50",
                             "\"utc\":\"2024-05-14T09:07:05.250Z\"", "\"since_prev_s\":2.500",
                             "\"clipped_samples\":4", "\"complete\":true", "\"locked\":true",
                             "\"raw_samples\":3", "\"fw_version\":\"ibb 0.1.0\"", "\"cal_id\":99}"}) {
        EXPECT_NE(j.find(want), std::string::npos) << want << " in " << j;
    }
    EXPECT_EQ(record_to_json(&r, buf, 100), IBB_ENOSPC);
    ASSERT_GT(record_summary(&r, buf, sizeof(buf)), 0);
    EXPECT_STREQ(buf, "#42 event 3 crash 2 t0 123.457 s dv 6.6 km/h delta_v DR 45.494612 -73.562746 complete");
}

TEST(Recorder, PreCrashRingRawWindowAndCompleteFlag)
{
    recorder_config_t c;
    recorder_config_default(&c);
    c.raw_pre = 4;
    c.raw_post = 6;
    recorder_t r;
    ASSERT_EQ(recorder_init(&r, &c), IBB_OK);
    nav_output_t nav{};
    nav.state = NAV_STATE_GNSS;
    ibb_log_imu_t imu{};
    // 6 s at 200 Hz: speed ramps with time, so the 2 Hz ring's samples are identifiable.
    int k = 0;
    for (; k < 1200; k++) {
        nav.speed_mps = 0.01f * k;
        nav.lat_deg = 45.0 + 1e-6 * k;
        nav.lon_deg = -73.0;
        imu.accel[0] = static_cast<int16_t>(k);
        recorder_epoch(&r, &imu, 0.5f, 0.1f, &nav);
    }
    recorder_t0(&r, &nav);
    deltav_event_t ev{};
    ev.event_no = 1;
    ev.t0_us = 6000000;
    ev.end_us = 6300000;
    ev.gaps = 2;
    for (int i = 0; i < 5; i++, k++) {
        imu.accel[0] = static_cast<int16_t>(k);
        recorder_epoch(&r, &imu, 0.5f, 0.1f, &nav);
    }
    recorder_event(&r, &ev, &nav);
    EXPECT_EQ(recorder_take(&r), nullptr) << "the raw window after t0 is not complete yet";
    imu.accel[0] = static_cast<int16_t>(k++);
    recorder_epoch(&r, &imu, 0.5f, 0.1f, &nav);
    ibb_record_t *rec = recorder_take(&r);
    ASSERT_NE(rec, nullptr);
    EXPECT_TRUE(rec->flags & RECORD_F_COMPLETE);
    ASSERT_EQ(rec->pre_n, RECORD_PRE_N);
    // The ring is sampled every 100 epochs (epochs 99, 199, ..., 1199): the last is t0's.
    for (unsigned i = 0; i < RECORD_PRE_N; i++) {
        EXPECT_NEAR(rec->pre_speed_mps[i], 0.01f * (99 + 100 * (i + 1)), 1e-4f) << i;
        EXPECT_NEAR(rec->pre_yaw_rate_dps[i], 0.1f * 57.29578f, 1e-3f);
        EXPECT_EQ(rec->pre_lat_e7[i], static_cast<int32_t>(std::lround((45.0 + 1e-6 * (99 + 100 * (i + 1))) * 1e7)));
    }
    ASSERT_EQ(rec->raw_n, 10u);
    EXPECT_EQ(rec->raw_pre, 4u);
    EXPECT_EQ(rec->gaps, 2u) << "the engine's gap count is carried into the record";
    for (int i = 0; i < 10; i++) EXPECT_EQ(rec->raw[i].accel[0], 1196 + i) << i;
    EXPECT_EQ(recorder_take(&r), nullptr);
}

TEST(Recorder, EarlyEventIsNotComplete)
{
    recorder_config_t c;
    recorder_config_default(&c);
    recorder_t r;
    ASSERT_EQ(recorder_init(&r, &c), IBB_OK);
    nav_output_t nav{};
    ibb_log_imu_t imu{};
    for (int k = 0; k < 300; k++) recorder_epoch(&r, &imu, 0, 0, &nav);  // 1.5 s since boot
    recorder_t0(&r, &nav);
    for (int k = 0; k < 200; k++) recorder_epoch(&r, &imu, 0, 0, &nav);
    deltav_event_t ev{};
    ev.end_us = 1;
    recorder_event(&r, &ev, &nav);
    ibb_record_t *rec = recorder_take(&r);
    ASSERT_NE(rec, nullptr);
    EXPECT_EQ(rec->pre_n, 3u);
    EXPECT_FALSE(rec->flags & RECORD_F_COMPLETE);
    recorder_config_t bad = c;
    bad.raw_pre = 100;
    bad.raw_post = 100;
    EXPECT_EQ(recorder_init(&r, &bad), IBB_EINVAL);
    bad.raw_pre = RECORDER_RAW_PRE_MAX + 1;  // more than the ring keeps, though pre + post would fit
    bad.raw_post = 10;
    EXPECT_EQ(recorder_init(&r, &bad), IBB_EINVAL);
    bad.raw_pre = RECORDER_RAW_PRE_MAX;
    EXPECT_EQ(recorder_init(&r, &bad), IBB_OK);
}

TEST(Recorder, FullPreWindowComesFromTheRingInOrder)
{
    // raw_pre = the ring's size, after the ring wrapped several times: the window must be the last
    // RECORDER_RAW_PRE_MAX samples, oldest first, then the post samples.
    recorder_config_t c;
    recorder_config_default(&c);
    c.raw_pre = RECORDER_RAW_PRE_MAX;
    c.raw_post = 3;
    recorder_t r;
    ASSERT_EQ(recorder_init(&r, &c), IBB_OK);
    nav_output_t nav{};
    ibb_log_imu_t imu{};
    int k = 0;
    for (; k < 1000; k++) {
        imu.gyro[1] = static_cast<int16_t>(k);
        recorder_epoch(&r, &imu, 0, 0, &nav);
    }
    recorder_t0(&r, &nav);
    for (int i = 0; i < 3; i++, k++) {
        imu.gyro[1] = static_cast<int16_t>(k);
        recorder_epoch(&r, &imu, 0, 0, &nav);
    }
    deltav_event_t ev{};
    recorder_event(&r, &ev, &nav);
    ibb_record_t *rec = recorder_take(&r);
    ASSERT_NE(rec, nullptr);
    ASSERT_EQ(rec->raw_n, RECORDER_RAW_PRE_MAX + 3u);
    EXPECT_EQ(rec->raw_pre, RECORDER_RAW_PRE_MAX);
    for (unsigned i = 0; i < rec->raw_n; i++) {
        EXPECT_EQ(rec->raw[i].gyro[1], static_cast<int>(1000 - RECORDER_RAW_PRE_MAX + i)) << i;
    }
}

TEST(Recorder, AFinishedRecordWaitsIntactUntilTaken)
{
    // The application takes a record only when the store can queue it (one at a time): until
    // then the finished record must not change, and a new time zero is not recorded.
    recorder_config_t c;
    recorder_config_default(&c);
    c.raw_pre = 4;
    c.raw_post = 2;
    recorder_t r;
    ASSERT_EQ(recorder_init(&r, &c), IBB_OK);
    nav_output_t nav{};
    ibb_log_imu_t imu{};
    int k = 0;
    auto epoch = [&]() {
        imu.accel[1] = static_cast<int16_t>(k++);
        recorder_epoch(&r, &imu, 0, 0, &nav);
    };
    for (int i = 0; i < 10; i++) epoch();
    recorder_t0(&r, &nav);
    deltav_event_t ev{};
    ev.event_no = 1;
    recorder_event(&r, &ev, &nav);
    epoch();
    epoch();  // post window complete: the record is finished
    for (int i = 0; i < 50; i++) {  // not taken for 50 epochs; a second time zero and event arrive
        epoch();
        if (i == 10) {
            recorder_t0(&r, &nav);
            deltav_event_t ev2{};
            ev2.event_no = 2;
            recorder_event(&r, &ev2, &nav);
        }
    }
    ibb_record_t *rec = recorder_take(&r);
    ASSERT_NE(rec, nullptr);
    EXPECT_EQ(rec->event_no, 1u);
    ASSERT_EQ(rec->raw_n, 6u);
    for (int i = 0; i < 6; i++) EXPECT_EQ(rec->raw[i].accel[1], 6 + i) << i;
    EXPECT_EQ(recorder_take(&r), nullptr) << "the second event was not recorded";
    // The next capture starts from the ring, which kept running.
    recorder_t0(&r, &nav);
    epoch();
    epoch();
    recorder_event(&r, &ev, &nav);
    rec = recorder_take(&r);
    ASSERT_NE(rec, nullptr);
    ASSERT_EQ(rec->raw_n, 6u);
    EXPECT_EQ(rec->raw[0].accel[1], k - 6);
    EXPECT_EQ(rec->raw[5].accel[1], k - 1);
}

TEST(Msd, HandDerivedVector)
{
    // Same vector as tools/tests/test_msd.py (the derivation is written out there).
    msd_fields_t f{};
    f.message_id = 1;
    f.automatic = true;
    f.position_trusted = true;
    f.vehicle_type = 1;
    std::strcpy(f.vin, "00000000000000000");
    f.propulsion = 0x01;
    f.passengers = -1;
    uint8_t out[MSD_MAX_BYTES];
    const int n = msd_encode(&f, out, sizeof(out));
    ASSERT_EQ(n, 32);
    std::vector<uint8_t> want(32, 0);
    want[0] = 2;
    want[1] = 30;
    want[2 + 1] = 0x06;
    want[2 + 2] = 0x80;
    want[2 + 15] = 0x04;
    want[2 + 16] = 0x08;
    want[2 + 20] = 0x04;
    want[2 + 24] = 0x04;
    EXPECT_EQ(std::vector<uint8_t>(out, out + n), want);
}

TEST(Msd, FromRecordPositionTrustDirectionAndRecentLocations)
{
    ibb_record_t r = sample_record();
    msd_vehicle_t v{};
    std::strcpy(v.vin, "1M8GDM9AXKP042788");
    v.vehicle_type = 1;
    v.passengers = 2;
    msd_fields_t f;
    ASSERT_EQ(msd_from_record(&r, &v, 7, &f), IBB_OK);
    EXPECT_EQ(f.lat_mas, static_cast<int32_t>(std::lround(45.4946123 * 3600000.0)));
    EXPECT_EQ(f.lon_mas, static_cast<int32_t>(std::lround(-73.5627456 * 3600000.0)));
    EXPECT_TRUE(f.position_trusted);           // 2 DRMS = 2 x 12.25 m = 24.5 m <= 150 m
    EXPECT_EQ(f.direction, 31u);               // 61 deg / 2, rounded
    EXPECT_EQ(f.timestamp, 1715677625u);       // 2024-05-14T09:07:05Z
    ASSERT_TRUE(f.have_n1 && f.have_n2);
    // N1: 1 s before t0 = 2 ring samples back: -200e-7 deg lat = -72 mas -> -0.72 -> -1 (100 mas)
    EXPECT_EQ(f.n1_dlat, -1);
    EXPECT_EQ(f.n1_dlon, 0);                   // -100e-7 deg = -36 mas -> 0
    uint8_t out[MSD_MAX_BYTES];
    const int n = msd_encode(&f, out, sizeof(out));
    EXPECT_GT(n, 30);
    EXPECT_LE(n, 140);
    r.sigma_h_m = 74.0f;                       // 2 DRMS = 148 m: trusted
    ASSERT_EQ(msd_from_record(&r, &v, 7, &f), IBB_OK);
    EXPECT_TRUE(f.position_trusted);
    r.sigma_h_m = 76.0f;                       // 2 DRMS = 152 m: not trusted
    ASSERT_EQ(msd_from_record(&r, &v, 7, &f), IBB_OK);
    EXPECT_FALSE(f.position_trusted);
    r.nav_state = NAV_STATE_NONE;
    ASSERT_EQ(msd_from_record(&r, &v, 7, &f), IBB_OK);
    EXPECT_EQ(f.lat_mas, 0x7FFFFFFF);
    EXPECT_EQ(f.direction, 255u);
    EXPECT_FALSE(f.have_n1);
    std::strcpy(f.vin, "IOQ00000000000000");  // I, O, Q are not VIN characters
    EXPECT_EQ(msd_encode(&f, out, sizeof(out)), IBB_EINVAL);
}

}  // namespace
