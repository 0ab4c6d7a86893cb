// Boot: the application takes the calibration stored in flash when its configuration has none
// (cal_id 0), corrects samples with it and writes it into the native log header; a configured
// calibration (a replayed log's) is never overridden; a damaged store leaves the identity. And the
// console's `cal save` -> reboot -> the parameters and every triad's statistics are back.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <cmath>
#include <cstring>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "console_harness.h"

extern "C" {
#include "app/app.h"
#include "calib/calib.h"
#include "calib/calib_store.h"
#include "console/console_int.h"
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
    calib_record_t r;
    calib_record_init(&r);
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

namespace {

// A session started by the console's command, then solved: the result as calib_session_solve
// leaves it (the session's fits have their own tests: calib_session_test, calib_mag_test), since
// here only what `cal save` makes of it is under test.
void solved(ConsoleRig &R, char kind)
{
    console_t *c = &R.app.console;
    const std::string start = R.answer(kind == 'a' ? "cal accel 45 0" : (kind == 'm' ? "cal mag 52.5" : "cal gyro 45 0"));
    ASSERT_EQ(start.rfind(kind == 'a' ? "cal accel: " : (kind == 'm' ? "cal mag: " : "cal gyro: "), 0), 0u) << start;
    calib_session_result_t &res = g_console_scratch.cal.result;
    std::memset(&res, 0, sizeof(res));
    calib_identity(&res.accel.cal);
    calib_identity(&res.mag.cal);
    calib_identity(&res.gyro);
    if (kind == 'a') {
        const double sf[3] = {1.0166, 0.9812, 1.0021}, m[3] = {0.0012, -0.0034, 0.0066}, b[3] = {0.051, -0.082, 0.179};
        for (int i = 0; i < 3; i++) {
            res.accel.cal.sf[i] = (float)sf[i];
            res.accel.cal.m[i] = (float)m[i];
            res.accel.cal.b[i] = (float)b[i];
            res.accel.zeta[i] = sf[i];
            res.accel.zeta[3 + i] = m[i];
            res.accel.zeta[6 + i] = b[i];
            res.gyro.b[i] = 0.5f;  // cal accel's gyro bias is shown, not saved
        }
        for (int j = 0; j < 9; j++) res.accel.sigma[j] = 1e-5 * (j + 1);
        res.accel.rms_before = 0.151;
        res.accel.rms_after = 0.0042;
        res.accel.n = 27;
        res.gravity = 9.80619;
    } else if (kind == 'm') {
        const double sf[3] = {1.0312, 0.9724, 1.0155}, m[3] = {0.0151, -0.0233, 0.0087}, b[3] = {12.4, -7.9, 4.6};
        for (int i = 0; i < 3; i++) {
            res.mag.cal.sf[i] = (float)sf[i];
            res.mag.cal.m[i] = (float)m[i];
            res.mag.cal.b[i] = (float)b[i];
        }
        for (int j = 0; j < 9; j++) res.mag.sigma[j] = 0.001 * (j + 1);
        res.mag.rms_before = 9.87;
        res.mag.rms_after = 0.213;
        res.mag.ref = 52.5;
        res.mag.n = 22;
    } else {
        const double p[6] = {0.012, -0.009, 0.017, 0.004, -0.006, 0.003};
        for (int i = 0; i < 3; i++) {
            res.gyro.sf[i] = (float)(1.0 + p[i]);
            res.gyro.m[i] = (float)p[3 + i];
            res.gyro.b[i] = 0.002f * (float)(i + 1);
            res.gyro_bias_sigma[i] = 6e-5f * (float)(i + 1);
        }
        res.gyro_rot.ok = true;
        for (int j = 0; j < 6; j++) {
            res.gyro_rot.p[j] = p[j];
            res.gyro_rot.sigma[j] = 2e-4 * (j + 1);
        }
        res.gyro_rot.rms_before = 0.0123;
        res.gyro_rot.rms_after = 0.00041;
        res.gyro_rot.segments = 20;
        res.gyro_rot_applied = true;
    }
    ASSERT_TRUE(c->cal_active);
    ASSERT_EQ(c->cal_kind, kind);
    c->cal_solved = true;  // as cmd_cal_solve does after a successful solve
}

// `cal save` and the epochs that write it (one flash operation each)
void save(ConsoleRig &R, uint32_t id)
{
    R.app.console.authed = true;
    // (the session's own progress lines may come first: the rig's epochs feed it)
    const std::string out = R.answer("cal save");
    ASSERT_NE(out.find("ok: calibration id " + std::to_string(id) + " in use; writing it to flash\r\n"), std::string::npos)
        << out;
    const size_t from = R.tx.size();
    R.epochs(20);
    ASSERT_NE(R.tx.find("cal: saved to flash (loaded at boot)", from), std::string::npos) << R.tx.substr(from);
}

// power off and on: the application starts again from the firmware defaults (cal_id 0), the
// board's flash keeps what was written
void reboot(ConsoleRig &R)
{
    ibb_app_config_default(&R.cfg);
    R.cfg.gnss_configure = false;
    ASSERT_EQ(ibb_app_init(&R.app, &R.hb.hal, &R.cfg, nullptr), IBB_OK);
    R.epochs(2);
}

}  // namespace

TEST(CalibBoot, CalSaveThenRebootBringsBackEveryTriadWithItsStatistics)
{
    auto rig = make_rig();
    ConsoleRig &R = *rig;
    solved(R, 'a');
    save(R, 1);
    solved(R, 'm');
    save(R, 2);
    solved(R, 'g');
    save(R, 3);
    const ibb_triad_cal_t accel = R.app.cfg.cal_accel, gyro = R.app.cfg.cal_gyro, mag = R.app.cfg.cal_mag;
    reboot(R);
    EXPECT_EQ(R.app.cfg.cal_id, 3u);
    EXPECT_TRUE(triad_eq(R.app.cfg.cal_accel, accel));
    EXPECT_TRUE(triad_eq(R.app.cfg.cal_gyro, gyro));
    EXPECT_TRUE(triad_eq(R.app.cfg.cal_mag, mag));
    // the parameters are the solved ones (each save kept the other sensors')
    EXPECT_EQ(R.app.cfg.cal_accel.sf[0], 1.0166f);
    EXPECT_EQ(R.app.cfg.cal_mag.b[0], 12.4f);
    EXPECT_EQ(R.app.cfg.cal_gyro.sf[2], (float)(1.0 + 0.017));
    EXPECT_EQ(R.app.cfg.cal_gyro.m[1], -0.006f);
    EXPECT_EQ(R.app.cfg.cal_gyro.b[1], 0.004f);
    ibb_log_header_t h;
    ibb_app_log_header(&R.app.cfg, &h);
    EXPECT_EQ(h.cal_id, 3u);
    EXPECT_TRUE(triad_eq(h.cal_mag, mag));
    EXPECT_TRUE(triad_eq(h.cal_gyro, gyro));
    // the statistics of all three, from the one record
    calib_record_t r;
    int slot;
    uint32_t seq;
    ASSERT_EQ(calib_store_load(&R.hb.hal.flash, calib_store_default_offset(&R.hb.hal.flash), &r, &slot, &seq), 0);
    EXPECT_EQ(seq, 3u);
    EXPECT_EQ(r.flags, CALIB_REC_ACCEL | CALIB_REC_MAG | CALIB_REC_GYRO_BIAS | CALIB_REC_GYRO_SM);
    for (int j = 0; j < 9; j++) {
        EXPECT_EQ(r.accel_sigma[j], (float)(1e-5 * (j + 1))) << j;
        EXPECT_EQ(r.mag_sigma[j], (float)(0.001 * (j + 1))) << j;
    }
    EXPECT_EQ(r.rms_before, 0.151f);
    EXPECT_EQ(r.rms_after, 0.0042f);
    EXPECT_EQ(r.gravity, (float)9.80619);
    EXPECT_EQ(r.poses, 27);
    EXPECT_EQ(r.mag_rms_before_ut, 9.87f);
    EXPECT_EQ(r.mag_rms_after_ut, 0.213f);
    EXPECT_EQ(r.mag_field_ut, 52.5f);
    EXPECT_EQ(r.mag_poses, 22);
    for (int j = 0; j < 6; j++) EXPECT_EQ(r.gyro_sm_sigma[j], (float)(2e-4 * (j + 1))) << j;
    for (int j = 0; j < 3; j++) EXPECT_EQ(r.gyro_bias_sigma[j], 6e-5f * (float)(j + 1)) << j;
    EXPECT_EQ(r.gyro_rot_rms_before_rad, 0.0123f);
    EXPECT_EQ(r.gyro_rot_rms_after_rad, 0.00041f);
    EXPECT_EQ(r.gyro_segments, 20);
    // and `cal show` prints them from the stored record
    const std::string show = R.answer("cal show");
    for (const char *line : {
             "flash: calibration id 3 stored (slot 0, sequence 3, 27 orientations, residual 0.00420 m/s^2, mag calibrated)\r\n",
             "  flash accel SF 1.016600 +- 0.000010, 0.981200 +- 0.000020, 1.002100 +- 0.000030\r\n",
             "  flash accel M  1.2000 +- 0.0400, -3.4000 +- 0.0500, 6.6000 +- 0.0600 mrad\r\n",
             "  flash accel B  0.05100 +- 0.00007, -0.08200 +- 0.00008, 0.17900 +- 0.00009 m/s^2\r\n",
             "  flash accel residual |f| - g RMS: before 0.15100, after 0.00420 m/s^2 (27 orientations, g 9.80619)\r\n",
             "  flash gyro  SF 1.012000 +- 0.000200, 0.991000 +- 0.000400, 1.017000 +- 0.000600\r\n",
             "  flash gyro  M  4.0000 +- 0.8000, -6.0000 +- 1.0000, 3.0000 +- 1.2000 mrad\r\n",
             "  flash gyro  B  2.00000 +- 0.06000, 4.00000 +- 0.12000, 6.00000 +- 0.18000 mrad/s\r\n",
             "  flash gyro  bias estimated; scale/misalignment from 20 turns, direction error RMS: before 12.30, after 0.41 mrad\r\n",
             "  flash mag   SF 1.031200 +- 0.001000, 0.972400 +- 0.002000, 1.015500 +- 0.003000\r\n",
             "  flash mag   M  15.1000 +- 4.0000, -23.3000 +- 5.0000, 8.7000 +- 6.0000 mrad\r\n",
             "  flash mag   B  12.400 +- 0.007, -7.900 +- 0.008, 4.600 +- 0.009 uT\r\n",
             "  flash mag   residual |f| - F RMS: before 9.87000, after 0.21300 uT (22 orientations, F 52.500 uT)\r\n"}) {
        EXPECT_NE(show.find(line), std::string::npos) << line << "\n" << show;
    }
}

TEST(CalibBoot, ABootFromAVersion1RecordShowsTheNewStatisticsAsNotAvailable)
{
    auto rig = make_rig();
    ConsoleRig &R = *rig;
    // a version 1 record (as the previous firmware wrote it): version 2's first 176 bytes
    calib_record_t v1 = stored();
    for (int j = 0; j < 9; j++) v1.accel_sigma[j] = 1e-5f;
    std::vector<uint8_t> img(CALIB_STORE_HDR + CALIB_STORE_PAYLOAD + 4);
    calib_record_encode(&v1, img.data() + CALIB_STORE_HDR);
    const uint8_t hdr[12] = {'I', 'B', 'B', 'C', 1, 0, (uint8_t)CALIB_STORE_PAYLOAD_V1, 0, 9, 0, 0, 0};
    std::memcpy(img.data(), hdr, sizeof(hdr));
    const uint32_t crc = ibb_crc32(0, img.data(), CALIB_STORE_HDR + CALIB_STORE_PAYLOAD_V1);
    std::memcpy(img.data() + CALIB_STORE_HDR + CALIB_STORE_PAYLOAD_V1, &crc, 4);  // little-endian host
    const uint32_t off = calib_store_default_offset(&R.hb.hal.flash);
    ASSERT_EQ(R.hb.hal.flash.erase_page(R.hb.hal.flash.ctx, off), 0);
    ASSERT_EQ(R.hb.hal.flash.program(R.hb.hal.flash.ctx, off, img.data(), CALIB_STORE_HDR + CALIB_STORE_PAYLOAD_V1 + 4), 0);
    reboot(R);
    EXPECT_EQ(R.app.cfg.cal_id, 42u);
    EXPECT_TRUE(triad_eq(R.app.cfg.cal_accel, v1.accel));
    const std::string show = R.answer("cal show");
    EXPECT_NE(show.find("  flash accel SF 1.016600 +- 0.000010, 0.981200 +- 0.000010"), std::string::npos) << show;
    EXPECT_NE(show.find("  flash mag   SF 1.000000 +- n/a, 1.000000 +- n/a, 1.000000 +- n/a\r\n"), std::string::npos)
        << show;
    EXPECT_NE(show.find("  flash gyro  bias estimated; scale/misalignment not estimated\r\n"), std::string::npos) << show;
    // a cal mag save then writes version 2 with the version 1 accel statistics kept
    solved(R, 'm');
    save(R, 43);
    calib_record_t r;
    ASSERT_EQ(calib_store_load(&R.hb.hal.flash, off, &r, nullptr, nullptr), 0);
    EXPECT_EQ(r.accel_sigma[3], 1e-5f);
    EXPECT_EQ(r.mag_sigma[0], 0.001f);
    EXPECT_EQ(r.flags, CALIB_REC_ACCEL | CALIB_REC_GYRO_BIAS | CALIB_REC_MAG);
}

TEST(CalibBoot, StatisticsOfParametersNoLongerInUseAreNotKept)
{
    auto rig = make_rig();
    ConsoleRig &R = *rig;
    solved(R, 'a');
    save(R, 1);
    solved(R, 'm');
    save(R, 2);
    R.app.console.authed = true;
    (void)R.answer("cal reset");  // identity in use (RAM only); the record still has id 2
    solved(R, 'g');
    save(R, 1);
    calib_record_t r;
    ASSERT_EQ(calib_store_load(&R.hb.hal.flash, calib_store_default_offset(&R.hb.hal.flash), &r, nullptr, nullptr), 0);
    EXPECT_EQ(r.flags, CALIB_REC_GYRO_BIAS | CALIB_REC_GYRO_SM);
    EXPECT_EQ(r.accel.sf[0], 1.0f);  // the identity in use, saved
    EXPECT_TRUE(std::isnan(r.accel_sigma[0]));
    EXPECT_TRUE(std::isnan(r.rms_after));
    EXPECT_EQ(r.poses, 0);
    EXPECT_TRUE(std::isnan(r.mag_sigma[8]));
    EXPECT_TRUE(std::isnan(r.mag_field_ut));
    EXPECT_EQ(r.mag_poses, 0);
    EXPECT_EQ(r.gyro_sm_sigma[0], (float)2e-4);
}

namespace {

// A unit turned from orientation to orientation and held still (as tests/unit/calib_mag_test.cpp
// drives the console's cal mag): accel with LSM303-class noise, gyro from the attitude change, and
// a magnetometer with hard and soft iron errors (raw = SF M^-1 X + B), in the 52.5 uT field.
struct Turns {
    double sf[3] = {1.0312, 0.9724, 1.0155}, m[3] = {0.0151, -0.0233, 0.0087}, b[3] = {12.4, -7.9, 4.6};
    std::mt19937 rng{5};
    Eigen::Matrix3d cur = Eigen::Matrix3d::Identity();
    std::normal_distribution<double> na{0.0, 0.03}, ng{0.0, 0.007}, nm{0.0, 0.25};

    Eigen::Vector3d raw_mag(const Eigen::Vector3d &X) const
    {
        Eigen::Matrix3d M;
        M << 1, -m[2], m[1], 0, 1, -m[0], 0, 0, 1;
        const Eigen::Vector3d d = M.inverse() * X;
        return Eigen::Vector3d(sf[0] * d[0] + b[0], sf[1] * d[1] + b[1], sf[2] * d[2] + b[2]);
    }
    template <class Feed> void run(const Eigen::Matrix3d &to, double turn_s, double hold_s, Feed feed)
    {
        const double f = 52.5, inc = 69.5 * M_PI / 180, dec = -13.5 * M_PI / 180;
        const Eigen::Vector3d field(f * std::cos(inc) * std::cos(dec), f * std::cos(inc) * std::sin(dec), f * std::sin(inc));
        const Eigen::Quaterniond q0(cur), q1(to);
        const int nt = (int)std::lround(turn_s * 200), nh = (int)std::lround(hold_s * 200);
        Eigen::Quaterniond prev = q0;
        for (int k = 0; k < nt + nh; k++) {
            double u = k < nt ? (k + 1.0) / nt : 1.0;
            u = 0.5 - 0.5 * std::cos(M_PI * u);
            const Eigen::Quaterniond q = q0.slerp(u, q1);
            const Eigen::AngleAxisd d(q * prev.inverse());
            Eigen::Vector3d w = d.axis() * d.angle() * 200.0;
            if (d.angle() < 1e-12) w.setZero();
            prev = q;
            const Eigen::Matrix3d C = q.toRotationMatrix();
            const Eigen::Vector3d a = C * Eigen::Vector3d(0, 0, -9.80665), mg = raw_mag(C * field);
            float af[3], gf[3], mf[3];
            for (int i = 0; i < 3; i++) {
                af[i] = (float)(a[i] + na(rng));
                gf[i] = (float)(-w[i] + ng(rng));
                mf[i] = (float)(mg[i] + nm(rng));
            }
            feed(af, gf, mf);
        }
        cur = to;
    }
};

}  // namespace

TEST(CalibBoot, ARealCalMagSessionSavedIsBackAfterTheReboot)
{
    auto rig = make_rig();
    ConsoleRig &R = *rig;
    ASSERT_EQ(R.answer("cal mag 52.5").rfind("cal mag: field 52.50 uT as given", 0), 0u);
    Turns st;
    auto feed = [&](const float *a, const float *g, const float *m) {
        host_lsm303_set_mag(&R.hb, m);  // read by the application's epoch, which feeds the session
        host_lsm303_set_accel(&R.hb, a);
        host_l3gd20_set_rate(&R.hb, g);
        host_clock_set_us(&R.hb, R.t_us);
        (void)ibb_app_epoch(&R.app);
        R.t_us += 5000;
    };
    st.run(Eigen::Matrix3d::Identity(), 0.0, 6.0, feed);
    std::mt19937 rng(12);
    std::normal_distribution<double> n01;
    for (int k = 0; k < 20; k++) {
        const Eigen::Quaterniond q(n01(rng), n01(rng), n01(rng), n01(rng));
        st.run(q.normalized().toRotationMatrix(), 2.0, 3.0, feed);
    }
    const std::string out = R.answer("cal solve");
    ASSERT_NE(out.find("cal: magnetometer from "), std::string::npos) << out;
    const calib_fit_result_t fit = g_console_scratch.cal.result.mag;  // what cal solve printed
    ASSERT_GE(fit.n, 12);
    save(R, 1);
    reboot(R);
    calib_record_t r;
    ASSERT_EQ(calib_store_load(&R.hb.hal.flash, calib_store_default_offset(&R.hb.hal.flash), &r, nullptr, nullptr), 0);
    EXPECT_EQ(R.app.cfg.cal_id, 1u);
    EXPECT_TRUE(triad_eq(R.app.cfg.cal_mag, fit.cal));
    EXPECT_TRUE(triad_eq(r.mag, fit.cal));
    EXPECT_EQ(r.flags, CALIB_REC_MAG);
    EXPECT_EQ(r.mag_poses, fit.n);
    EXPECT_EQ(r.mag_field_ut, 52.5f);
    EXPECT_EQ(r.mag_rms_before_ut, (float)fit.rms_before);
    EXPECT_EQ(r.mag_rms_after_ut, (float)fit.rms_after);
    for (int j = 0; j < 9; j++) EXPECT_EQ(r.mag_sigma[j], (float)fit.sigma[j]) << j;
    // the fit is the truth within a few of its sigmas, and the residual fell to the noise
    for (int i = 0; i < 3; i++) {
        EXPECT_NEAR(r.mag.b[i], st.b[i], 5.0 * (double)r.mag_sigma[6 + i] + 0.02) << i;
        EXPECT_NEAR(r.mag.sf[i], st.sf[i], 5.0 * (double)r.mag_sigma[i] + 1e-4) << i;
        EXPECT_GT(r.mag_sigma[i], 0.0f);
    }
    EXPECT_GT(r.mag_rms_before_ut, 2.0f);  // 15 uT of hard iron
    EXPECT_LT(r.mag_rms_after_ut, 0.5f);   // 0.25 uT of noise per sample, averaged
    // the accel statistics were never estimated: not available
    EXPECT_TRUE(std::isnan(r.accel_sigma[0]));
    EXPECT_TRUE(std::isnan(r.rms_after));
}
