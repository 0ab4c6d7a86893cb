// Boot: the application takes the calibration stored in flash when its configuration has none
// (cal_id 0), corrects samples with it and writes it into the native log header; a configured
// calibration (a replayed log's) is never overridden; a damaged store leaves the identity.
#include <gtest/gtest.h>

#include <cstring>
#include <memory>

extern "C" {
#include "app/app.h"
#include "calib/calib.h"
#include "calib/calib_store.h"
#include "hal/err.h"
#include "hal_host/host_board.h"
}

namespace {

struct Rig {
    host_board_t hb;
    ibb_app_t app;
    ibb_app_config_t cfg;
};

calib_record_t stored()
{
    calib_record_t r{};
    r.cal_id = 42;
    calib_identity(&r.accel);
    calib_identity(&r.gyro);
    calib_identity(&r.mag);
    r.accel.sf[0] = 1.0166f;
    r.accel.sf[1] = 0.9812f;
    r.accel.m[2] = 0.0066f;
    r.accel.b[2] = 0.179f;
    r.gyro.b[0] = 0.0046f;
    r.poses = 27;
    r.flags = CALIB_REC_ACCEL | CALIB_REC_GYRO_BIAS;
    return r;
}

bool triad_eq(const ibb_triad_cal_t &a, const ibb_triad_cal_t &b) { return std::memcmp(&a, &b, sizeof(a)) == 0; }

}  // namespace

TEST(CalibBoot, StoredCalibrationIsLoadedAndLogged)
{
    auto r = std::make_unique<Rig>();
    host_board_init(&r->hb);
    const calib_record_t rec = stored();
    ASSERT_EQ(calib_store_save(&r->hb.hal.flash, calib_store_default_offset(&r->hb.hal.flash), &rec), 0);
    ibb_app_config_default(&r->cfg);
    r->cfg.gnss_configure = false;
    ASSERT_EQ(r->cfg.cal_id, 0u);
    (void)ibb_app_init(&r->app, &r->hb.hal, &r->cfg, nullptr);
    EXPECT_EQ(r->app.cfg.cal_id, 42u);
    EXPECT_TRUE(triad_eq(r->app.cfg.cal_accel, rec.accel));
    EXPECT_TRUE(triad_eq(r->app.cfg.cal_gyro, rec.gyro));
    ibb_log_header_t h;
    ibb_app_log_header(&r->app.cfg, &h);
    EXPECT_EQ(h.cal_id, 42u);
    EXPECT_TRUE(triad_eq(h.cal_accel, rec.accel));
    EXPECT_TRUE(triad_eq(h.cal_gyro, rec.gyro));
}

TEST(CalibBoot, ConfiguredCalibrationWins)
{
    auto r = std::make_unique<Rig>();
    host_board_init(&r->hb);
    const calib_record_t rec = stored();
    ASSERT_EQ(calib_store_save(&r->hb.hal.flash, calib_store_default_offset(&r->hb.hal.flash), &rec), 0);
    ibb_app_config_default(&r->cfg);
    r->cfg.gnss_configure = false;
    r->cfg.cal_id = 7;  // e.g. from a replayed log's header
    r->cfg.cal_accel.b[0] = 0.5f;
    (void)ibb_app_init(&r->app, &r->hb.hal, &r->cfg, nullptr);
    EXPECT_EQ(r->app.cfg.cal_id, 7u);
    EXPECT_EQ(r->app.cfg.cal_accel.b[0], 0.5f);
}

TEST(CalibBoot, BlankOrDamagedStoreLeavesTheIdentity)
{
    for (int damaged = 0; damaged < 2; damaged++) {
        auto r = std::make_unique<Rig>();
        host_board_init(&r->hb);
        const uint32_t off = calib_store_default_offset(&r->hb.hal.flash);
        if (damaged) {
            const calib_record_t rec = stored();
            ASSERT_EQ(calib_store_save(&r->hb.hal.flash, off, &rec), 0);
            r->hb.flash[off + CALIB_STORE_HDR + 8] ^= 0x40;  // one bit of a scale factor
        }
        ibb_app_config_default(&r->cfg);
        r->cfg.gnss_configure = false;
        (void)ibb_app_init(&r->app, &r->hb.hal, &r->cfg, nullptr);
        ibb_triad_cal_t id;
        calib_identity(&id);
        EXPECT_EQ(r->app.cfg.cal_id, 0u);
        EXPECT_TRUE(triad_eq(r->app.cfg.cal_accel, id));
    }
}
