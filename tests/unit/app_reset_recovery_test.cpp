// An event interrupted by a reset (firmware/record/recorder.h retained block, firmware/app
// ibb_app_recover): the host has no reset, so one is simulated as the board's would be: the
// ibb_app_t bytes are left as they are (the board keeps them in .noinit), the chips' registers
// and the clock start over, the flash keeps its contents, and the application is initialised
// again over the retained bytes.
//
// The crash pulse is a rectangle of -5 g: each 5 ms epoch adds 5 * 9.80665 * 0.005 m/s =
// 0.8826 km/h of longitudinal delta-V (the independent reference for what the recovered record
// must hold).
#include <cmath>
#include <cstddef>
#include <cstring>

#include "app_rig.h"

extern "C" {
#include "log/ibb_log.h"
}

namespace {

constexpr float kG = kAppRigG;
constexpr double kKmhPerEpoch = 5.0 * 9.80665 * 0.005 * 3.6;

class AppReset : public AppRig {
protected:
    void SetUp() override
    {
        AppRig::SetUp();
        std::memset(app.get(), 0, sizeof(ibb_app_t)); // power-on RAM of the simulation: zeros
        cfg.recover_event = true;
    }
    // The reset: registers and clock start over, the flash keeps its bytes, app is untouched.
    int reset_and_boot()
    {
        std::vector<uint8_t> flash(hb->flash, hb->flash + sizeof(hb->flash));
        host_board_init(hb.get());
        std::memcpy(hb->flash, flash.data(), flash.size());
        t = 0;
        cap = AppCaptured();
        return boot();
    }
    // 6 s at rest (the 5 s pre-crash history fills), then `pulse` epochs of -5 g: the loop
    // "hangs" there (no more epochs).
    void drive_into_a_crash(int pulse)
    {
        for (int i = 0; i < 1200; i++) epoch(0.0f);
        for (int i = 0; i < pulse; i++) epoch(-5.0f * kG);
    }
    uint32_t stored() const { return store_count(&app->store); }
    ibb_record_t read(uint32_t i) const
    {
        static ibb_record_t rec;
        static uint8_t buf[RECORD_MAX_BYTES];
        EXPECT_EQ(store_read(&app->store, i, &rec, buf, sizeof(buf)), IBB_OK);
        return rec;
    }
};

} // namespace

TEST_F(AppReset, AnEventCutByAWatchdogResetIsFinishedAndStoredMarkedRecovered)
{
    ASSERT_EQ(boot(), IBB_OK);
    EXPECT_EQ(app->stats.retained, IBB_ENOENT) << "zeroed RAM holds no event";
    drive_into_a_crash(15); // triggered (8 km/h after ~10 epochs), still measuring
    ASSERT_EQ(app->deltav.phase, DELTAV_TRIGGERED);
    ASSERT_EQ(stored(), 0u) << "nothing of this event is in flash yet";
    const uint64_t t0_us = app->deltav.cur.t0_us;
    const uint16_t raw_pre = app->recorder.rec.raw_pre;

    ASSERT_EQ(reset_and_boot(), IBB_OK);
    EXPECT_EQ(app->stats.retained, IBB_OK);
    EXPECT_EQ(stored(), 0u);
    ASSERT_EQ(ibb_app_recover(app.get(), RECORD_RESET_WATCHDOG), 1);
    ASSERT_EQ(stored(), 1u) << "committed before ibb_app_recover returns";
    EXPECT_EQ(app->stats.records_recovered, 1u);
    EXPECT_EQ(app->recorder.retain.magic, 0u) << "invalidated once in flash";
    EXPECT_TRUE(diag_has("recovered"));
    ASSERT_EQ(cap.records.size(), 1u) << "the record sink sees the recovered record too";
    EXPECT_TRUE(cap.records[0].flags & RECORD_F_RECOVERED);
    EXPECT_EQ(cap.records[0].seq, 1u) << "after the store gave it its sequence number";

    const ibb_record_t r = read(0);
    EXPECT_TRUE(r.flags & RECORD_F_RECOVERED);
    EXPECT_FALSE(r.flags & RECORD_F_COMPLETE) << "Part 563 'complete file recorded': no";
    EXPECT_EQ(r.reset_cause, RECORD_RESET_WATCHDOG);
    EXPECT_EQ(r.t0_us, t0_us);
    EXPECT_EQ(r.end_us, 0u) << "the event had not ended";
    EXPECT_NE(r.trigger_us, 0u);
    EXPECT_EQ(r.event_no, 1u);
    EXPECT_EQ(r.crash_no, 1u);
    EXPECT_EQ(r.mode, DETECTOR_DELTA_V);
    EXPECT_EQ(r.pre_n, RECORD_PRE_N);
    EXPECT_EQ(r.raw_pre, raw_pre);
    // every post-t0 sample sealed before the hang is there (t0 is back-dated by the t0 window)
    EXPECT_GE(r.raw_n, raw_pre + 10u);
    EXPECT_LE(r.raw_n, raw_pre + 16u);
    // 15 epochs of the pulse measured before the reset: 13.2 km/h (1 epoch of tolerance)
    EXPECT_NEAR(r.dv_lon_kmh, -15.0 * kKmhPerEpoch, kKmhPerEpoch);
    EXPECT_NEAR(r.max_dv_kmh, 15.0 * kKmhPerEpoch, kKmhPerEpoch);
    for (unsigned i = 0; i < RECORD_PULSE_N; i++) EXPECT_TRUE(std::isfinite(r.pulse_lon_kmh[i])) << i;
    EXPECT_NEAR(r.pulse_lon_kmh[RECORD_PULSE_N - 1], r.dv_lon_kmh, 1.0) << "slots not reached hold the last value";
    char json[8192];
    ASSERT_GT(record_to_json(&r, json, sizeof(json)), 0);
    EXPECT_NE(std::strstr(json, "\"recovered\":true"), nullptr) << json;
    EXPECT_NE(std::strstr(json, "\"reset_cause\":\"watchdog\""), nullptr) << json;
    ASSERT_GT(record_summary(&r, json, sizeof(json)), 0);
    EXPECT_NE(std::strstr(json, " partial recovered after reset (watchdog)"), nullptr) << json;

    // The application goes on: the next crash is an ordinary record after the recovered one.
    for (int i = 0; i < 1200; i++) epoch(0.0f);
    for (int i = 0; i < 20; i++) epoch(-5.0f * kG);
    for (int i = 0; i < 400; i++) epoch(0.0f);
    ASSERT_EQ(stored(), 2u);
    const ibb_record_t n = read(1);
    EXPECT_FALSE(n.flags & RECORD_F_RECOVERED);
    EXPECT_EQ(n.reset_cause, RECORD_RESET_NONE);
    EXPECT_TRUE(n.flags & RECORD_F_COMPLETE);
    EXPECT_NEAR(n.dv_lon_kmh, -20.0 * kKmhPerEpoch, 0.5);

    // A reset now finds nothing to recover: no duplicate.
    ASSERT_EQ(reset_and_boot(), IBB_OK);
    EXPECT_EQ(app->stats.retained, IBB_ENOENT);
    EXPECT_EQ(ibb_app_recover(app.get(), RECORD_RESET_WATCHDOG), 0);
    EXPECT_EQ(stored(), 2u);
}

TEST_F(AppReset, ARecordCutWhileBeingProgrammedIsStoredOnceAndKeepsItsCompleteFlag)
{
    ASSERT_EQ(boot(), IBB_OK);
    drive_into_a_crash(20);
    int k = 0;
    while (app->recorder.retain.state != RECORDER_RETAIN_QUEUED && k++ < 400) epoch(0.0f);
    ASSERT_EQ(app->recorder.retain.state, RECORDER_RETAIN_QUEUED);
    for (int i = 0; i < 10; i++) epoch(0.0f); // a few program steps: the entry is torn at the reset
    ASSERT_EQ(stored(), 0u);

    ASSERT_EQ(reset_and_boot(), IBB_OK);
    ASSERT_EQ(ibb_app_recover(app.get(), RECORD_RESET_FAULT), 1);
    ASSERT_EQ(stored(), 1u);
    const ibb_record_t r = read(0);
    EXPECT_TRUE(r.flags & RECORD_F_RECOVERED);
    EXPECT_TRUE(r.flags & RECORD_F_COMPLETE) << "it was finished before the reset, only not in flash";
    EXPECT_EQ(r.reset_cause, RECORD_RESET_FAULT);
    EXPECT_NEAR(r.dv_lon_kmh, -20.0 * kKmhPerEpoch, 0.5);
    store_status_t st;
    store_get_status(&app->store, &st);
    EXPECT_EQ(st.torn, 1u) << "the torn entry is skipped, not read as a record";
}

TEST_F(AppReset, AResetAfterTheCommitDoesNotStoreItTwice)
{
    ASSERT_EQ(boot(), IBB_OK);
    drive_into_a_crash(20);
    for (int i = 0; i < 400; i++) epoch(0.0f);
    ASSERT_EQ(stored(), 1u);
    EXPECT_EQ(app->recorder.retain.magic, 0u);
    ASSERT_EQ(reset_and_boot(), IBB_OK);
    EXPECT_EQ(ibb_app_recover(app.get(), RECORD_RESET_WATCHDOG), 0);
    EXPECT_EQ(stored(), 1u);
}

TEST_F(AppReset, ACorruptedRegionIsRefused)
{
    ASSERT_EQ(boot(), IBB_OK);
    drive_into_a_crash(15);
    app->recorder.rec.raw[app->recorder.rec.raw_n - 3].accel[0] ^= 0x0100; // one bit of a raw sample
    ASSERT_EQ(reset_and_boot(), IBB_OK);
    EXPECT_EQ(app->stats.retained, IBB_EBADMSG);
    EXPECT_TRUE(diag_has("fails its CRC"));
    EXPECT_EQ(ibb_app_recover(app.get(), RECORD_RESET_WATCHDOG), 0);
    EXPECT_EQ(stored(), 0u);

    // a flipped bit in the event's fields, and one in the block itself
    SetUp();
    ASSERT_EQ(boot(), IBB_OK);
    drive_into_a_crash(15);
    reinterpret_cast<uint8_t *>(&app->recorder.rec.lat_deg)[3] ^= 0x10;
    ASSERT_EQ(reset_and_boot(), IBB_OK);
    EXPECT_EQ(app->stats.retained, IBB_EBADMSG);
    SetUp();
    ASSERT_EQ(boot(), IBB_OK);
    drive_into_a_crash(15);
    app->recorder.retain.raw_n++;
    ASSERT_EQ(reset_and_boot(), IBB_OK);
    EXPECT_EQ(app->stats.retained, IBB_EBADMSG);
    EXPECT_EQ(ibb_app_recover(app.get(), RECORD_RESET_WATCHDOG), 0);
    EXPECT_EQ(stored(), 0u);
}

TEST_F(AppReset, ARegionOfAnOlderFirmwareLayoutIsRefused)
{
    ASSERT_EQ(boot(), IBB_OK);
    drive_into_a_crash(15);
    // what an older firmware would have sealed: right magic and CRCs, another layout word
    recorder_retain_t *k = &app->recorder.retain;
    k->layout = recorder_retain_layout() - (1u << 24);
    k->crc = ibb_crc32(0u, reinterpret_cast<const uint8_t *>(k), offsetof(recorder_retain_t, crc));
    ASSERT_EQ(reset_and_boot(), IBB_OK);
    EXPECT_EQ(app->stats.retained, IBB_ENOTSUP);
    EXPECT_TRUE(diag_has("another firmware layout"));
    EXPECT_EQ(ibb_app_recover(app.get(), RECORD_RESET_WATCHDOG), 0);
    EXPECT_EQ(stored(), 0u);
}

TEST_F(AppReset, PowerOnGarbageIsNeverTakenAsAnEvent)
{
    uint32_t x = 12345u;
    uint8_t *b = reinterpret_cast<uint8_t *>(app.get());
    for (size_t i = 0; i < sizeof(ibb_app_t); i++) {
        x = x * 1103515245u + 12345u;
        b[i] = static_cast<uint8_t>(x >> 16);
    }
    ASSERT_EQ(boot(), IBB_OK);
    EXPECT_EQ(app->stats.retained, IBB_ENOENT);
    // garbage that happens to start with the magic
    for (size_t i = 0; i < sizeof(ibb_app_t); i++) {
        x = x * 1103515245u + 12345u;
        b[i] = static_cast<uint8_t>(x >> 16);
    }
    app->recorder.retain.magic = RECORDER_RETAIN_MAGIC;
    app->recorder.retain.layout = recorder_retain_layout();
    ASSERT_EQ(boot(), IBB_OK);
    EXPECT_EQ(app->stats.retained, IBB_EBADMSG);
    EXPECT_EQ(ibb_app_recover(app.get(), RECORD_RESET_WATCHDOG), 0);
    EXPECT_EQ(stored(), 0u);
    drive_into_a_crash(20);
    for (int i = 0; i < 400; i++) epoch(0.0f);
    EXPECT_EQ(stored(), 1u) << "the recorder works normally after refusing";
}

TEST_F(AppReset, ACandidateThatNeverTriggeredIsNoEvent)
{
    ASSERT_EQ(boot(), IBB_OK);
    drive_into_a_crash(4); // time zero (0.8 km/h in 20 ms) but not the 8 km/h trigger
    ASSERT_EQ(app->recorder.retain.state, RECORDER_RETAIN_CAPTURING);
    ASSERT_EQ(app->recorder.retain.triggered, 0u);
    ASSERT_EQ(reset_and_boot(), IBB_OK);
    EXPECT_EQ(app->stats.retained, IBB_ENOENT);
    EXPECT_EQ(ibb_app_recover(app.get(), RECORD_RESET_WATCHDOG), 0);
    EXPECT_EQ(stored(), 0u);
}

TEST_F(AppReset, WithoutRecoverEventTheRetainedBytesAreIgnoredAndWiped)
{
    ASSERT_EQ(boot(), IBB_OK);
    drive_into_a_crash(15);
    cfg.recover_event = false;
    ASSERT_EQ(reset_and_boot(), IBB_OK);
    EXPECT_EQ(app->stats.retained, 1);
    EXPECT_EQ(app->recorder.retain.magic, 0u);
    EXPECT_EQ(ibb_app_recover(app.get(), RECORD_RESET_WATCHDOG), 0);
    EXPECT_EQ(stored(), 0u);
}

TEST_F(AppReset, WithoutTheExplicitCallTheFirstEpochQueuesIt)
{
    ASSERT_EQ(boot(), IBB_OK);
    drive_into_a_crash(15);
    ASSERT_EQ(reset_and_boot(), IBB_OK);
    epoch(0.0f);
    EXPECT_EQ(app->stats.records_recovered, 1u);
    EXPECT_EQ(app->recorder.retain.state, RECORDER_RETAIN_QUEUED) << "kept until it is in flash";
    for (int i = 0; i < 400; i++) epoch(0.0f);
    ASSERT_EQ(stored(), 1u);
    EXPECT_EQ(app->recorder.retain.magic, 0u);
    const ibb_record_t r = read(0);
    EXPECT_TRUE(r.flags & RECORD_F_RECOVERED);
    EXPECT_EQ(r.reset_cause, RECORD_RESET_UNKNOWN);
}
