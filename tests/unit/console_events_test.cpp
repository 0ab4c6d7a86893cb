// Console record commands on the application's flash store: `events` lists what store_read gives,
// `event N` finds records by their journal sequence number, `event export N` delivers the stored
// bytes intact across polls (tools/ibb-console turns them into record_to_json's text, checked here
// against the C function), and the record commands stay out of a calibration session's way.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "console_harness.h"

extern "C" {
#include "record/record.h"
#include "record/store.h"
}

namespace {

void fill(ibb_record_t *r, int k)
{
    std::memset(r, 0, sizeof(*r));
    r->event_no = (uint16_t)(k + 1);
    r->crash_no = 1;
    r->mode = 0;
    r->nav_state = NAV_STATE_GNSS;
    r->flags = RECORD_F_COMPLETE | RECORD_F_LOCKED;
    r->t0_us = 10000000ull * (uint64_t)(k + 1);
    r->trigger_us = r->t0_us + 40000;
    r->end_us = r->t0_us + 120000;
    r->lat_deg = 45.4946 + 0.001 * k;
    r->lon_deg = -73.5627;
    r->h_m = 20.0f;
    r->sigma_h_m = 2.5f;
    r->heading_deg = 60.0f;
    r->speed_mps = 8.0f;
    r->dv_lon_kmh = -11.5f - (float)k;
    r->dv_lat_kmh = 0.5f;
    r->max_dv_kmh = 11.6f + (float)k;
    r->max_dv_ms = 90.0f;
    r->since_prev_s = k == 0 ? -1.0f : 10.0f;
    for (unsigned i = 0; i < RECORD_PULSE_N; i++) {
        r->pulse_lon_kmh[i] = -0.45f * (float)i;
        r->pulse_lat_kmh[i] = 0.02f * (float)i;
    }
    r->pre_n = RECORD_PRE_N;
    for (unsigned i = 0; i < RECORD_PRE_N; i++) {
        r->pre_speed_mps[i] = 8.0f;
        r->pre_lat_e7[i] = 454946000;
        r->pre_lon_e7[i] = -735627000;
    }
    r->accel_mps2_per_count = 0.0024f;
    r->gyro_rads_per_count = 0.0003f;
    r->raw_hz = 200;
    r->raw_n = 20;
    r->raw_pre = 5;
    std::strcpy(r->fw_version, "ibb test");
    r->cal_id = 7;
}

// Queue n records and run epochs until the store has written them.
void store_records(ConsoleRig &r, int n)
{
    for (int k = 0; k < n; k++) {
        ibb_record_t rec;
        fill(&rec, k);
        ASSERT_EQ(store_append(&r.app.store, &rec), IBB_OK);
        for (int i = 0; i < 400 && store_count(&r.app.store) < (uint32_t)(k + 1); i++) r.epoch();
    }
    ASSERT_EQ(store_count(&r.app.store), (uint32_t)n);
}

// tools/ibb-console --record-json HEX (the PC side of `event export`)
std::string pc_json(const std::string &hex)
{
    const std::string cmd = std::string(IBB_SOURCE_DIR) + "/tools/ibb-console --record-json " + hex;
    FILE *p = popen(cmd.c_str(), "r");
    if (p == nullptr) return "(popen failed)";
    std::string out;
    char b[4096];
    size_t n;
    while ((n = fread(b, 1, sizeof(b), p)) > 0) out.append(b, n);
    const int rc = pclose(p);
    if (!out.empty() && out.back() == '\n') out.pop_back();
    return rc == 0 ? out : "(exit " + std::to_string(rc) + ") " + out;
}

}  // namespace

TEST(ConsoleEvents, PcRenderingMatchesRecordToJson)
{
    // records that exercise every branch of record_to_json: no position, UTC, negative and
    // non-finite values, a recovered record with its reset cause, odd firmware text, both formats
    static ibb_record_t rec;
    static uint8_t buf[RECORD_MAX_BYTES];
    static char json[8192];
    for (int k = 0; k < 6; k++) {
        fill(&rec, k);
        rec.seq = 40u + (uint32_t)k;
        if (k == 1) rec.nav_state = NAV_STATE_NONE;
        if (k == 2) {
            rec.flags |= RECORD_F_UTC_VALID | RECORD_F_RECOVERED;
            rec.utc_year = 2026, rec.utc_month = 12, rec.utc_day = 14, rec.utc_hour = 7, rec.utc_min = 5;
            rec.utc_sec = 59.9996f;
            rec.reset_cause = RECORD_RESET_WATCHDOG;
            rec.gaps = 3;
        }
        if (k == 3) {
            rec.heading_deg = NAN;
            rec.dv_vert_kmh = -0.004f;
            rec.speed_mps = 1e30f;
            rec.pre_n = 4;
            rec.mode = 1;
            rec.tier = 2;
            std::strcpy(rec.fw_version, "a\"b\\c\x01d");
        }
        if (k == 4) {
            rec.flags = 0;
            rec.lat_deg = -33.123456789123;
            rec.lon_deg = 151.987654321;
            rec.raw_n = 0;
            rec.raw_pre = 0;
        }
        if (k == 5) {
            rec.raw_n = RECORD_RAW_MAX;
            rec.raw_pre = 40;
            rec.t0_us = 123456789012345ull;
            rec.utc_sec = -1.0f;
            rec.flags |= RECORD_F_UTC_VALID;
        }
        const int n = record_encode(&rec, buf, sizeof(buf));
        ASSERT_GT(n, 0) << k;
        ibb_record_t back;
        ASSERT_EQ(record_decode(buf, (size_t)n, &back), IBB_OK) << k;
        const int jl = record_to_json(&back, json, sizeof(json));
        ASSERT_GT(jl, 0) << k;
        EXPECT_EQ(pc_json(to_hex(buf, (size_t)n)), std::string(json, (size_t)jl)) << k;
        // with a chain tag (format 4): the tag is skipped
        buf[0] = RECORD_FORMAT_MAC;
        std::memset(buf + n, 0xA5, 32);
        EXPECT_EQ(pc_json(to_hex(buf, (size_t)n + 32u)), std::string(json, (size_t)jl)) << k;
    }
    // a damaged record is one line of error and a non-zero exit
    EXPECT_EQ(pc_json("0301").rfind("(exit ", 0), 0u);
    EXPECT_EQ(pc_json("zz").rfind("(exit ", 0), 0u);
}

TEST(ConsoleEvents, ListMatchesTheStore)
{
    auto r = make_rig();
    ASSERT_TRUE(r->app.store_ok);
    EXPECT_EQ(r->answer("events").rfind("0 records, ", 0), 0u);
    store_records(*r, 3);
    const std::string out = r->answer("events");
    EXPECT_EQ(out.rfind("3 records, ", 0), 0u) << out;
    static ibb_record_t rec;
    static uint8_t buf[RECORD_MAX_BYTES];
    for (uint32_t i = 0; i < 3; i++) {
        ASSERT_EQ(store_read(&r->app.store, i, &rec, buf, sizeof(buf)), IBB_OK);
        char sum[200];
        ASSERT_GT(record_summary(&rec, sum, sizeof(sum)), 0);
        EXPECT_NE(out.find(std::string("  ") + sum + "\r\n"), std::string::npos) << sum << "\n" << out;
    }
}

TEST(ConsoleEvents, EventAndExportBySequenceNumber)
{
    auto r = make_rig();
    store_records(*r, 2);
    static ibb_record_t rec;
    static uint8_t buf[RECORD_MAX_BYTES];
    ASSERT_EQ(store_read(&r->app.store, 1, &rec, buf, sizeof(buf)), IBB_OK);
    const std::string n = std::to_string(rec.seq);
    const std::string ev = r->answer("event " + n);
    char sum[200];
    ASSERT_GT(record_summary(&rec, sum, sizeof(sum)), 0);
    EXPECT_EQ(ev.rfind(std::string(sum) + "\r\n", 0), 0u) << ev;
    EXPECT_NE(ev.find("delta-V lon -12.50 lat 0.50"), std::string::npos) << ev;
    EXPECT_NE(ev.find("max 12.60 km/h at 90 ms"), std::string::npos) << ev;
    EXPECT_NE(ev.find("complete, locked; firmware ibb test, calibration id 7"), std::string::npos) << ev;
    // the whole answer, pinned (written by the chained cl_* calls before the console had cl_fmt;
    // the pulses since in two lines each: 26 values did not fit one line, which ended cut)
    EXPECT_EQ(ev.find('~'), std::string::npos) << ev;
    EXPECT_EQ(ev,
              "#2 event 2 crash 1 t0 20.000 s dv 12.6 km/h delta_v GNSS 45.495600 -73.562700 complete\r\n"
              "  time zero 20.000 s device clock; UTC unknown; since previous 10.0 s\r\n"
              "  position 45.495600 -73.562696 h 20.0 m, sigma_h 2.5 m, heading 60.0 deg, speed 8.00 m/s\r\n"
              "  delta-V lon -12.50 lat 0.50 vert 0.00 km/h; max 12.60 km/h at 90 ms; clipped samples 0\r\n"
              "  pulse lon (km/h, 0..120 ms /10 ms): 0.0 -0.5 -0.9 -1.3 -1.8 -2.3 -2.7 -3.1 -3.6 -4.0 -4.5 -5.0 -5.4\r\n"
              "  pulse lon (km/h, 130..250 ms /10 ms): -5.9 -6.3 -6.8 -7.2 -7.7 -8.1 -8.6 -9.0 -9.5 -9.9 -10.3 -10.8 "
              "-11.3\r\n"
              "  pulse lat (km/h, 0..120 ms /10 ms): 0.0 0.0 0.0 0.1 0.1 0.1 0.1 0.1 0.2 0.2 0.2 0.2 0.2\r\n"
              "  pulse lat (km/h, 130..250 ms /10 ms): 0.3 0.3 0.3 0.3 0.3 0.4 0.4 0.4 0.4 0.4 0.5 0.5 0.5\r\n"
              "  pre-crash speed (m/s, 2 Hz, oldest first): 8.00 8.00 8.00 8.00 8.00 8.00 8.00 8.00 8.00 8.00 8.00\r\n"
              "  pre-crash accel (m/s^2): 0.00 0.00 0.00 0.00 0.00 0.00 0.00 0.00 0.00 0.00 0.00\r\n"
              "  pre-crash yaw rate (deg/s): 0.00 0.00 0.00 0.00 0.00 0.00 0.00 0.00 0.00 0.00 0.00\r\n"
              "  raw window 20 samples at 200 Hz (5 before time zero); complete, locked; firmware ibb test, calibration id 7\r\n") << ev;
    // the stored bytes arrive whole, in hex on one line, exactly as the store holds them
    const uint32_t len = r->app.store.index[1].len;
    ASSERT_GT(len, 60u) << "the record should need several pieces";
    const std::string ex = r->answer("event export " + n);
    EXPECT_EQ(ex, "record " + to_hex(buf, len) + "\r\n");
    // and tools/ibb-console makes record_to_json's text of them, character for character
    static char json[8192];
    const int jl = record_to_json(&rec, json, sizeof(json));
    ASSERT_GT(jl, 0);
    EXPECT_EQ(pc_json(to_hex(buf, len)), std::string(json, (size_t)jl));
    // errors
    EXPECT_EQ(r->answer("event 999"), "error: event: no record #999\r\n");
    EXPECT_EQ(r->answer("event export x1"), "error: event export: N is the record number `events` lists, got x1\r\n");
}

TEST(ConsoleEvents, RefusedWhileACalibrationSessionIsOpen)
{
    auto r = make_rig();
    store_records(*r, 1);
    ASSERT_EQ(r->answer("cal accel 45 0").rfind("cal accel: site lat 45.0000 deg, h 0 m, as given", 0), 0u);
    EXPECT_EQ(r->answer("events"), "error: events: a calibration session is open (cal save or cal abort first)\r\n");
    EXPECT_EQ(r->answer("cal abort"), "ok: session ended, nothing changed\r\n");
    EXPECT_EQ(r->answer("events").rfind("1 record, ", 0), 0u);
}

TEST(ConsoleEvents, NoStoreIsSaid)
{
    auto r = std::make_unique<ConsoleRig>();
    host_board_init(&r->hb);
    r->hb.hal.console = hal_uart_t{ConsoleRig::u_read, ConsoleRig::u_write, nullptr, r.get()};
    r->hb.hal.flash.erase_page = nullptr;  // a board without usable flash
    ibb_app_config_default(&r->cfg);
    r->cfg.gnss_configure = false;
    (void)ibb_app_init(&r->app, &r->hb.hal, &r->cfg, nullptr);
    r->epochs(2);
    EXPECT_EQ(r->answer("events"), "error: events: no record store (flash not mounted)\r\n");
    EXPECT_EQ(r->answer("event 1"), "error: events: no record store (flash not mounted)\r\n");
}
