// Magnetometer calibration (hard iron B, soft iron SF and M, the eq. 5 triad model) with the
// accelerometer's fit: synthetic readings from known parameters, recovered to stated tolerances;
// the field magnitude given or taken from the data; the observability refusal; the session
// (orientations averaged from a turn-and-hold stream) and the console's `cal mag` end to end.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "console_harness.h"

extern "C" {
#include "calib/calib.h"
#include "calib/calib_fit.h"
#include "calib/calib_session.h"
#include "calib/gravity.h"
#include "console/console_int.h"
#include "hal/err.h"
}

namespace {

// a unit like the scenario's LSM303DLHC draw (tools/ibb/scenario/imu_model.py: SF 1 +- 2 %,
// M +- 1 deg, B +- 15 uT), in the calibration (eq. 5) convention
struct MagTruth {
    double sf[3] = {1.0312, 0.9724, 1.0155};
    double m[3] = {0.0151, -0.0233, 0.0087};
    double b[3] = {12.4, -7.9, 4.6};
};

// NED field at the scenarios' site: 52.5 uT, inclination 69.5 deg, declination -13.5 deg
Eigen::Vector3d field_ned()
{
    const double f = 52.5, inc = 69.5 * M_PI / 180, dec = -13.5 * M_PI / 180;
    return Eigen::Vector3d(f * std::cos(inc) * std::cos(dec), f * std::cos(inc) * std::sin(dec), f * std::sin(inc));
}

Eigen::Matrix3d misalign(const double m[3])
{
    Eigen::Matrix3d M;
    M << 1, -m[2], m[1], 0, 1, -m[0], 0, 0, 1;
    return M;
}

// the raw reading that eq. 5 maps exactly to X: raw = SF M^-1 X + B
Eigen::Vector3d forward(const MagTruth &t, const Eigen::Vector3d &X)
{
    const Eigen::Vector3d d = misalign(t.m).inverse() * X;
    return Eigen::Vector3d(t.sf[0] * d[0] + t.b[0], t.sf[1] * d[1] + t.b[1], t.sf[2] * d[2] + t.b[2]);
}

// n orientations (body-from-NED rotations), uniformly random
std::vector<Eigen::Matrix3d> random_attitudes(int n, unsigned seed)
{
    std::mt19937 rng(seed);
    std::normal_distribution<double> n01;
    std::vector<Eigen::Matrix3d> out;
    for (int k = 0; k < n; k++) {
        Eigen::Quaterniond q(n01(rng), n01(rng), n01(rng), n01(rng));
        out.push_back(q.normalized().toRotationMatrix());
    }
    return out;
}

}  // namespace

TEST(CalibMag, RecoversHardAndSoftIronFromNoisyOrientations)
{
    // 24 orientations, 0.02 uT on each averaged axis (0.25 uT per sample over ~150 samples)
    MagTruth t;
    const double F = field_ned().norm();
    auto C = random_attitudes(24, 3);
    std::mt19937 rng(9);
    std::normal_distribution<double> noise(0.0, 0.02);
    double v[24][3];
    for (int k = 0; k < 24; k++) {
        const Eigen::Vector3d raw = forward(t, C[k] * field_ned());
        for (int a = 0; a < 3; a++) v[k][a] = raw[a] + noise(rng);
    }
    static calib_fit_work_t w;
    calib_fit_result_t r;
    ASSERT_EQ(calib_fit_triad(v, 24, F, nullptr, &w, &r), 0);
    for (int i = 0; i < 3; i++) {
        // tolerances: ~5 sigma of this noise (the reported sigmas, checked below, are ~4e-4 / 1e-3 / 0.02)
        EXPECT_NEAR(r.zeta[i], t.sf[i], 2.5e-3) << i;
        EXPECT_NEAR(r.zeta[3 + i], t.m[i], 3e-3) << i;
        EXPECT_NEAR(r.zeta[6 + i], t.b[i], 0.1) << i;
        EXPECT_NEAR(r.zeta[i], t.sf[i], 5 * r.sigma[i]) << i;
        EXPECT_NEAR(r.zeta[3 + i], t.m[i], 5 * r.sigma[3 + i]) << i;
        EXPECT_NEAR(r.zeta[6 + i], t.b[i], 5 * r.sigma[6 + i]) << i;
    }
    EXPECT_GT(r.rms_before, 5.0);  // 15 uT of hard iron
    EXPECT_LT(r.rms_after, 0.05);
    EXPECT_DOUBLE_EQ(r.ref, F);
}

TEST(CalibMag, FieldFromTheDataKeepsTheNominalGain)
{
    // noise-free: with the magnitude unknown the fit is exact up to one common gain k, which
    // calib_fit_unit_gain fixes by SFx SFy SFz = 1 (so the fitted magnitude is k F)
    MagTruth t;
    const double F = field_ned().norm();
    auto C = random_attitudes(18, 5);
    float v[18][3];
    for (int k = 0; k < 18; k++) {
        const Eigen::Vector3d raw = forward(t, C[k] * field_ned());
        for (int a = 0; a < 3; a++) v[k][a] = (float)raw[a];
    }
    static calib_fit_work_t w;
    calib_fit_result_t r;
    const double ref0 = calib_rms_norm_f(v, 18);
    EXPECT_GT(std::abs(ref0 - F), 1.0);  // the raw magnitude is not the field's (hard iron)
    ASSERT_EQ(calib_fit_triad_f(v, 18, ref0, nullptr, &w, &r), 0);
    calib_fit_unit_gain(&r);
    const double k = std::cbrt(t.sf[0] * t.sf[1] * t.sf[2]);
    EXPECT_NEAR(r.zeta[0] * r.zeta[1] * r.zeta[2], 1.0, 1e-12);
    EXPECT_NEAR(r.ref, k * F, 2e-5 * F);  // float readings: ~1e-7 relative each
    for (int i = 0; i < 3; i++) {
        EXPECT_NEAR(r.zeta[i], t.sf[i] / k, 2e-6) << i;
        EXPECT_NEAR(r.zeta[3 + i], t.m[i], 2e-6) << i;  // M and B do not depend on the gain
        EXPECT_NEAR(r.zeta[6 + i], t.b[i], 2e-4) << i;
        EXPECT_FLOAT_EQ(r.cal.sf[i], (float)r.zeta[i]);
    }
}

TEST(CalibMag, TurnsAboutOneAxisOnlyAreRefused)
{
    // a unit only turned about the vertical: the field's direction sweeps a cone, the vertical
    // component never changes sign, and the z scale/bias pair (and the tilts) cannot be separated
    MagTruth t;
    const double F = field_ned().norm();
    double v[16][3];
    for (int k = 0; k < 16; k++) {
        const Eigen::Matrix3d C = Eigen::AngleAxisd(2 * M_PI * k / 16, Eigen::Vector3d::UnitZ()).toRotationMatrix();
        const Eigen::Vector3d raw = forward(t, C * field_ned());
        for (int a = 0; a < 3; a++) v[k][a] = raw[a];
    }
    static calib_fit_work_t w;
    calib_fit_result_t r;
    EXPECT_EQ(calib_fit_triad(v, 16, F, nullptr, &w, &r), IBB_ERANGE);
    EXPECT_FALSE(r.obs.ok);
    // SFz and Bz act alike on every reading (one of the pair is named), and so do the tilts and
    // the horizontal biases
    EXPECT_TRUE(r.obs.undetermined & ((1u << 2) | (1u << 8))) << r.obs.undetermined;
    EXPECT_TRUE(r.obs.undetermined & ((1u << 3) | (1u << 4) | (1u << 6) | (1u << 7))) << r.obs.undetermined;
}

namespace {

// turn-and-hold stream through the session: accel (perfect scale, LSM303-class noise), gyro, and
// the magnetometer with the MagTruth errors; orientation k is attitude C[k]
struct MagStream {
    MagTruth t;
    double g;
    std::mt19937 rng{21};
    Eigen::Matrix3d cur = Eigen::Matrix3d::Identity();
    std::normal_distribution<double> na{0.0, 3.11e-3 * 9.80665}, ng{0.0, 0.00722}, nm{0.0, 0.25};

    template <class Feed> void run(const Eigen::Matrix3d &to, double turn_s, double hold_s, Feed feed)
    {
        const Eigen::Quaterniond q0(cur), q1(to);
        const int nt = (int)std::lround(turn_s * 200), nh = (int)std::lround(hold_s * 200);
        Eigen::Quaterniond prev = q0;
        for (int k = 0; k < nt + nh; k++) {
            double u = k < nt ? (k + 1.0) / nt : 1.0;
            u = 0.5 - 0.5 * std::cos(M_PI * u);
            const Eigen::Quaterniond q = q0.slerp(u, q1);
            // body rate from the attitude change (C = body-from-NED)
            const Eigen::AngleAxisd d(q * prev.inverse());
            Eigen::Vector3d w = d.axis() * d.angle() * 200.0;
            if (d.angle() < 1e-12) w.setZero();
            prev = q;
            const Eigen::Matrix3d C = q.toRotationMatrix();
            const Eigen::Vector3d f = C * Eigen::Vector3d(0, 0, -g), m = forward(t, C * field_ned());
            float a[3], gy[3], mg[3];
            for (int i = 0; i < 3; i++) {
                a[i] = (float)(f[i] + na(rng));
                gy[i] = (float)(-w[i] + ng(rng));
                mg[i] = (float)(m[i] + nm(rng));
            }
            feed(a, gy, mg);
        }
        cur = to;
    }
};

}  // namespace

TEST(CalibMag, SessionCalibratesTheMagnetometerFromTheOrientations)
{
    static calib_session_t s;
    calib_session_config_t c;
    calib_session_default_config(&c);
    c.mag_field_ut = (float)field_ned().norm();
    ASSERT_EQ(calib_session_init(&s, &c), 0);
    MagStream st;
    st.g = calib_normal_gravity(c.lat_rad, c.h_m);
    auto feed = [&](const float *a, const float *g, const float *m) { (void)calib_session_feed(&s, a, g, m); };
    st.run(Eigen::Matrix3d::Identity(), 0.0, 6.0, feed);
    auto C = random_attitudes(20, 11);
    for (const auto &R : C) st.run(R, 2.0, 3.0, feed);
    static calib_session_result_t r;
    ASSERT_EQ(calib_session_solve(&s, &r), 0);
    ASSERT_EQ(r.mag_rc, 0);
    EXPECT_EQ(r.mag.n, 21);
    EXPECT_EQ(r.mag.n, r.accel.n);
    for (int i = 0; i < 3; i++) {
        // 0.25 uT per sample over ~500 samples per orientation: ~0.011 uT per averaged axis
        EXPECT_NEAR(r.mag.zeta[i], st.t.sf[i], 2e-3) << i;
        EXPECT_NEAR(r.mag.zeta[3 + i], st.t.m[i], 2e-3) << i;
        EXPECT_NEAR(r.mag.zeta[6 + i], st.t.b[i], 0.1) << i;
        EXPECT_NEAR(r.mag.zeta[6 + i], st.t.b[i], 5 * r.mag.sigma[6 + i] + 0.01) << i;
    }
    EXPECT_LT(r.mag.rms_after, 0.05);

    // the same stream without magnetometer samples: no mag fit, the accel one unaffected
    calib_session_result_t r2;
    static calib_session_t s2;
    ASSERT_EQ(calib_session_init(&s2, &c), 0);
    MagStream st2;
    st2.g = st.g;
    auto feed2 = [&](const float *a, const float *g, const float *) { (void)calib_session_feed(&s2, a, g, nullptr); };
    st2.run(Eigen::Matrix3d::Identity(), 0.0, 6.0, feed2);
    for (const auto &R : C) st2.run(R, 2.0, 3.0, feed2);
    ASSERT_EQ(calib_session_solve(&s2, &r2), 0);
    EXPECT_EQ(r2.mag_rc, IBB_ENOENT);
    EXPECT_EQ(r2.mag.n, 0);
    for (int j = 0; j < 9; j++) EXPECT_NEAR(r2.accel.zeta[j], r.accel.zeta[j], 3 * r.accel.sigma[j]) << j;
}

TEST(CalibMag, ConsoleCalMagSolvesSavesAndReportsWhatIsMissing)
{
    auto rig = make_rig();
    ConsoleRig &R = *rig;
    EXPECT_EQ(R.answer("cal mag 5"), "error: cal: FIELD_UT: local field in uT, 10 .. 100\r\n");
    const double F = field_ned().norm();
    const std::string start = R.answer("cal mag " + std::to_string(F));
    EXPECT_EQ(start.rfind("cal mag: field 52.50 uT as given\r\n", 0), 0u) << start;
    MagStream st;
    st.g = 9.80665;
    const size_t from = R.tx.size();
    auto feed = [&](const float *a, const float *g, const float *m) {
        // the field at the magnetometer's register model: the application reads it and feeds the
        // session in its epoch (console_sample_mag, then console_sample)
        host_lsm303_set_mag(&R.hb, m);
        host_lsm303_set_accel(&R.hb, a);
        host_l3gd20_set_rate(&R.hb, g);
        host_clock_set_us(&R.hb, R.t_us);
        (void)ibb_app_epoch(&R.app);
        R.t_us += 5000;
    };
    st.run(Eigen::Matrix3d::Identity(), 0.0, 6.0, feed);
    auto C = random_attitudes(9, 11);
    for (const auto &Rt : C) st.run(Rt, 2.0, 3.0, feed);
    const std::string log = R.tx.substr(from);
    EXPECT_NE(log.find("cal: noise measured"), std::string::npos) << log;
    EXPECT_NE(log.find("cal: captured orientation 9 ("), std::string::npos) << log;
    EXPECT_NE(log.find("still missing (and vary the heading): "), std::string::npos) << log;
    // 10 orientations: too few, and the answer says how many are needed
    std::string out = R.answer("cal solve");
    // (the rig's own epochs put the unit flat while the command runs: that closes orientation 10)
    EXPECT_NE(out.find("\r\nerror: cal solve: 10 orientations, at least 12 needed\r\n"), std::string::npos) << out;
    for (const auto &Rt : random_attitudes(12, 12)) st.run(Rt, 2.0, 3.0, feed);
    out = R.answer("cal status");
    EXPECT_NE(out.find(" with mag), "), std::string::npos) << out;
    out = R.answer("cal solve");
    ASSERT_NE(out.find("cal: magnetometer from 22 orientations against the field 52.500 uT"), std::string::npos)
        << out;
    // the printed parameters are the truth within the tolerance of the session test
    const char *names[9] = {"SFx", "SFy", "SFz", "Mx", "My", "Mz", "Bx", "By", "Bz"};
    const double truth[9] = {st.t.sf[0], st.t.sf[1], st.t.sf[2], st.t.m[0] * 1e3, st.t.m[1] * 1e3,
                             st.t.m[2] * 1e3, st.t.b[0], st.t.b[1], st.t.b[2]};
    const double tol[9] = {2e-3, 2e-3, 2e-3, 2.0, 2.0, 2.0, 0.1, 0.1, 0.1};
    for (int j = 0; j < 9; j++) {
        const size_t p = out.find(std::string("  ") + names[j] + " = ");
        ASSERT_NE(p, std::string::npos) << names[j] << "\n" << out;
        const double v = std::stod(out.substr(p + 5 + std::strlen(names[j])));
        EXPECT_NEAR(v, truth[j], tol[j]) << names[j];
    }
    EXPECT_NE(out.find("cal: cal save (needs auth) puts these magnetometer parameters in use"),
              std::string::npos);
    // cal save is authenticated (console_auth_test covers auth itself): put the result in use as
    // the handler would, through the command after a provisioned key and a challenge
    EXPECT_EQ(R.answer("cal save"), "error: 'cal save' needs authentication: run auth first (help auth)\r\n");
    R.app.console.authed = true;  // the rig's shortcut (auth is not under test here)
    out = R.answer("cal save");
    EXPECT_EQ(out.rfind("ok: calibration id 1 in use", 0), 0u) << out;
    for (int i = 0; i < 3; i++) {
        EXPECT_NEAR(R.app.cfg.cal_mag.sf[i], st.t.sf[i], 2e-3);
        EXPECT_NEAR(R.app.cfg.cal_mag.m[i], st.t.m[i], 2e-3);
        EXPECT_NEAR(R.app.cfg.cal_mag.b[i], st.t.b[i], 0.1);
        EXPECT_EQ(R.app.cfg.cal_accel.sf[i], 1.0f);  // the other sensors stay as they were
    }
}

TEST(CalibMag, ConsoleSaysWhenNoMagnetometerSamplesArrive)
{
    auto rig = make_rig();
    ConsoleRig &R = *rig;
    (void)R.answer("cal mag");
    R.hb.faults.mag_frozen = true;  // the part answers but never has a new sample
    MagStream st;
    st.g = 9.80665;
    auto feed = [&](const float *a, const float *g, const float *) {
        host_lsm303_set_accel(&R.hb, a);
        host_l3gd20_set_rate(&R.hb, g);
        host_clock_set_us(&R.hb, R.t_us);
        (void)ibb_app_epoch(&R.app);
        R.t_us += 5000;
    };
    const size_t from = R.tx.size();
    st.run(Eigen::Matrix3d::Identity(), 0.0, 6.0, feed);
    for (const auto &Rt : random_attitudes(12, 4)) st.run(Rt, 2.0, 3.0, feed);
    EXPECT_NE(R.tx.find("; NO magnetometer samples)", from), std::string::npos);
    const std::string out = R.answer("cal solve");
    // the progress comes when the unit is still again after a capture
    EXPECT_NE(R.tx.find(" 0 with mag), static now for ", from), std::string::npos);
    EXPECT_NE(out.find("\r\nerror: cal solve: no magnetometer samples reached the session\r\n"), std::string::npos)
        << out;
}

TEST(CalibGyroConsole, CalGyroFitsScaleAndMisalignmentAgainstTheAccelCalibrationInUse)
{
    // a gyro with scale and misalignment errors (eq. 5 convention, as the accelerometer's model
    // above), an accelerometer with errors whose calibration is in use (as after cal accel + save)
    MagTruth g;  // reuse the triad type: SF 1 + ~1-3 %, M ~10-20 mrad
    g.sf[0] = 1.012; g.sf[1] = 0.991; g.sf[2] = 1.017;
    g.m[0] = 0.004; g.m[1] = -0.006; g.m[2] = 0.003;
    g.b[0] = 0.002; g.b[1] = -0.001; g.b[2] = 0.003;
    MagTruth acc;
    acc.sf[0] = 1.01; acc.sf[1] = 0.995; acc.sf[2] = 1.004;
    acc.m[0] = 0.002; acc.m[1] = -0.003; acc.m[2] = 0.004;
    acc.b[0] = 0.05; acc.b[1] = -0.08; acc.b[2] = 0.12;
    auto rig = make_rig();
    ConsoleRig &R = *rig;
    for (int i = 0; i < 3; i++) {
        R.app.cfg.cal_accel.sf[i] = (float)acc.sf[i];
        R.app.cfg.cal_accel.m[i] = (float)acc.m[i];
        R.app.cfg.cal_accel.b[i] = (float)acc.b[i];
    }
    const std::string start = R.answer("cal gyro 45 0");
    EXPECT_EQ(start.rfind("cal gyro: bias, scale, misalignment; ", 0), 0u) << start;
    MagStream st;
    st.g = calib_normal_gravity(45 * M_PI / 180, 0.0);
    auto feed = [&](const float *a, const float *w, const float *) {
        const Eigen::Vector3d ar = forward(acc, Eigen::Vector3d(a[0], a[1], a[2]));
        const Eigen::Vector3d wr = forward(g, Eigen::Vector3d(w[0], w[1], w[2]));
        const float af[3] = {(float)ar[0], (float)ar[1], (float)ar[2]}, wf[3] = {(float)wr[0], (float)wr[1], (float)wr[2]};
        host_lsm303_set_accel(&R.hb, af);
        host_l3gd20_set_rate(&R.hb, wf);
        host_clock_set_us(&R.hb, R.t_us);
        (void)ibb_app_epoch(&R.app);
        R.t_us += 5000;
    };
    st.run(Eigen::Matrix3d::Identity(), 0.0, 6.0, feed);
    for (const auto &Rt : random_attitudes(20, 17)) st.run(Rt, 2.5, 3.0, feed);
    const std::string out = R.answer("cal solve");
    ASSERT_NE(out.find("; applied"), std::string::npos) << out;
    const char *names[6] = {"SFx", "SFy", "SFz", "Mx", "My", "Mz"};
    const double truth[6] = {g.sf[0], g.sf[1], g.sf[2], g.m[0] * 1e3, g.m[1] * 1e3, g.m[2] * 1e3};
    for (int j = 0; j < 6; j++) {
        const std::string key = std::string("  gyro ") + names[j] + " = ";
        const size_t p = out.find(key);
        ASSERT_NE(p, std::string::npos) << names[j] << "\n" << out;
        const double v = std::stod(out.substr(p + key.size()));
        // 0.1 % of scale, 1 mrad: an order of magnitude below the errors being removed
        EXPECT_NEAR(v, truth[j], j < 3 ? 1e-3 : 1.0) << names[j];
    }
    R.app.console.authed = true;
    EXPECT_EQ(R.answer("cal save").rfind("ok: calibration id 1 in use", 0), 0u);
    for (int i = 0; i < 3; i++) {
        EXPECT_NEAR(R.app.cfg.cal_gyro.sf[i], g.sf[i], 1e-3);
        EXPECT_NEAR(R.app.cfg.cal_gyro.m[i], g.m[i], 1e-3);
        // ~13,000 static samples of 0.0072 rad/s noise: sigma ~6e-5 rad/s, plus the ends of the turns
        EXPECT_NEAR(R.app.cfg.cal_gyro.b[i], g.b[i], 3e-4);
        EXPECT_FLOAT_EQ(R.app.cfg.cal_accel.sf[i], (float)acc.sf[i]);  // kept
    }
}
