// Calibration session: static detection on a synthetic turn-and-hold stream (LSM303DLHC-class
// noise, known eq. 5 parameters), coverage, refusal of face-only sets, gyro bias, bad input.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <random>
#include <vector>

extern "C" {
#include "calib/calib.h"
#include "calib/calib_session.h"
#include "calib/gravity.h"
#include "hal/err.h"
}

namespace {

struct Truth {
    double sf[3] = {1.016589, 0.981164, 1.007043};
    double m[3] = {-0.008338, 0.007947, 0.006612};
    double b[3] = {-0.08144, -0.09561, 0.17900};
    double gb[3] = {0.004576, -0.004458, -0.009185};  // gyro bias, rad/s
};

Eigen::Vector3d forward(const Truth &t, const Eigen::Vector3d &X)
{
    Eigen::Matrix3d M;
    M << 1, -t.m[2], t.m[1], 0, 1, -t.m[0], 0, 0, 1;
    Eigen::Vector3d d = M.inverse() * X;
    return Eigen::Vector3d(t.sf[0] * d[0] + t.b[0], t.sf[1] * d[1] + t.b[1], t.sf[2] * d[2] + t.b[2]);
}

Eigen::Vector3d down_of(int i)
{
    double d[3];
    calib_canonical_down(i, d);
    return Eigen::Vector3d(d[0], d[1], d[2]);
}

class Stream {
  public:
    Stream(calib_session_t *s, const Truth &t, double g, unsigned seed) : s_(s), t_(t), g_(g), rng_(seed) {}
    std::vector<int> events;
    // hold the down direction d for sec seconds
    void hold(const Eigen::Vector3d &d, double sec) { run(d, d, sec, false); }
    // turn from a to b (great circle) in sec seconds
    void turn(const Eigen::Vector3d &a, const Eigen::Vector3d &b, double sec) { run(a, b, sec, true); }
    Eigen::Vector3d cur{0, 0, 1};

  private:
    void run(const Eigen::Vector3d &a, const Eigen::Vector3d &b, double sec, bool moving)
    {
        std::normal_distribution<double> na(0.0, 3.11e-3 * 9.80665), ng(0.0, 0.00722);
        const int n = (int)std::lround(sec * 200.0);
        for (int k = 0; k < n; k++) {
            double u = moving ? (k + 1.0) / n : 1.0;
            u = 0.5 - 0.5 * std::cos(M_PI * u);  // smooth start and stop
            Eigen::Vector3d d = (a * (1 - u) + b * u);
            if (d.norm() < 1e-6) d = Eigen::Vector3d(1, 0, 0);  // antipodal: pass through an axis
            d.normalize();
            const Eigen::Vector3d raw = forward(t_, -g_ * d);
            // the rate of the turn: angle(a, b) * du/dt about a x b
            Eigen::Vector3d w = Eigen::Vector3d::Zero();
            if (moving) {
                Eigen::Vector3d ax = a.cross(b);
                if (ax.norm() < 1e-9) ax = a.unitOrthogonal();
                const double ang = std::acos(std::max(-1.0, std::min(1.0, a.dot(b))));
                const double dudt = 0.5 * M_PI * std::sin(M_PI * (k + 1.0) / n) / sec;
                w = -ax.normalized() * ang * dudt;
            }
            float acc[3], gyr[3];
            for (int i = 0; i < 3; i++) {
                acc[i] = (float)(raw[i] + na(rng_));
                gyr[i] = (float)(t_.gb[i] + ng(rng_) + w[i]);
            }
            const int ev = calib_session_feed(s_, acc, gyr, nullptr);
            if (ev > 0) events.push_back(ev);
        }
        cur = b;
    }
    calib_session_t *s_;
    Truth t_;
    double g_;
    std::mt19937 rng_;
};

calib_session_config_t config()
{
    calib_session_config_t c;
    calib_session_default_config(&c);
    c.lat_rad = 45.4946 * M_PI / 180;
    c.h_m = -7.0;
    return c;
}

int count(const std::vector<int> &v, int what)
{
    int n = 0;
    for (int e : v) n += e == what;
    return n;
}

}  // namespace

TEST(CalibSession, CapturesAllOrientationsAndRecoversTheParameters)
{
    static calib_session_t s;
    calib_session_config_t c = config();
    ASSERT_EQ(calib_session_init(&s, &c), 0);
    Truth t;
    const double g = calib_normal_gravity(c.lat_rad, c.h_m);
    Stream st(&s, t, g, 5);
    const Eigen::Vector3d flat(0, 0, 1);
    st.hold(flat, 6.0);
    calib_progress_t p;
    calib_session_progress(&s, &p);
    EXPECT_EQ(p.phase, CALIB_PHASE_CAPTURE);
    EXPECT_EQ(count(st.events, CALIB_EV_INIT_DONE), 1);
    for (int i = 0; i < CALIB_N_CANONICAL; i++) {
        if (i == 4) continue;  // +Z: we started there
        st.turn(st.cur, down_of(i), 2.5);
        st.hold(down_of(i), 4.0);
    }
    st.turn(st.cur, flat, 2.5);
    st.hold(flat, 4.0);
    calib_session_progress(&s, &p);
    // the final flat hold is still a running static interval: solve() closes it
    EXPECT_EQ(p.poses, 26);
    EXPECT_TRUE(p.is_static);
    EXPECT_TRUE(p.pending);
    EXPECT_TRUE(p.ready);
    EXPECT_EQ(p.canonical_captured, 26);
    EXPECT_EQ(p.undetermined, 0);
    int missing[26];
    EXPECT_EQ(calib_session_missing(&s, missing, 26), 0);

    static calib_session_result_t r;
    ASSERT_EQ(calib_session_solve(&s, &r), 0);
    EXPECT_EQ(r.accel.n, 27);
    for (int k = 1; k < 27; k++) {
        calib_pose_t qq;
        ASSERT_TRUE(calib_session_pose(&s, k, &qq));
        const calib_pose_t *q = &qq;
        // 4 s holds plus the nearly still ends of the turns, minus the trimmed motion window
        EXPECT_GT(q->samples, 700u);
        EXPECT_LE(q->samples, 950u);
    }
    const double truth[9] = {t.sf[0], t.sf[1], t.sf[2], t.m[0], t.m[1], t.m[2], t.b[0], t.b[1], t.b[2]};
    for (int j = 0; j < 9; j++) {
        // within 4 reported sigmas, and the sigmas are of the expected size (0.1 mg per averaged axis)
        EXPECT_NEAR(r.accel.zeta[j], truth[j], 4 * r.accel.sigma[j]) << calib_param_name(j);
        EXPECT_LT(r.accel.sigma[j], j < 6 ? 1.5e-4 : 1.5e-3) << calib_param_name(j);
        EXPECT_GT(r.accel.sigma[j], j < 6 ? 5e-6 : 5e-5) << calib_param_name(j);
    }
    EXPECT_GT(r.accel.rms_before, 0.05);
    EXPECT_LT(r.accel.rms_after, 0.2e-3 * 9.80665 * 3);
    for (int i = 0; i < 3; i++) {
        EXPECT_NEAR(r.gyro.b[i], t.gb[i], 1e-4);
        EXPECT_EQ(r.gyro.sf[i], 1.0f);
        EXPECT_EQ(r.gyro.m[i], 0.0f);
    }
    EXPECT_EQ(calib_check(&r.accel.cal), 0);
    EXPECT_NEAR(r.gravity, 9.806667, 1e-5);
}

// Gyro scale factors and misalignments from the turns between orientations (accumulated turn by
// turn against the accelerometer calibration in use, as the console's cal gyro): a physically
// consistent stream (slerp of the down direction, body rate -dtheta/dt (a x b) / |a x b|, gyro raw =
// SF M^-1 w + b, the eq. 5 inverse), visiting the 26 orientations nearest-first (no antipodal jumps).
TEST(CalibSession, GyroScaleAndMisalignmentFromTheRotations)
{
    static calib_session_t s;
    calib_session_config_t c = config();
    Truth t;
    // the accelerometer calibration in use (as after cal accel): the gravity directions' reference
    static ibb_triad_cal_t ac;
    for (int i = 0; i < 3; i++) {
        ac.sf[i] = (float)t.sf[i];
        ac.m[i] = (float)t.m[i];
        ac.b[i] = (float)t.b[i];
    }
    c.accel_cal = &ac;
    ASSERT_EQ(calib_session_init(&s, &c), 0);
    const double g = calib_normal_gravity(c.lat_rad, c.h_m);
    const double gsf[3] = {0.983, 1.012, 0.995}, gm[3] = {-0.0073, 0.0050, 0.0030};
    Eigen::Matrix3d GM;
    GM << 1, -gm[2], gm[1], 0, 1, -gm[0], 0, 0, 1;
    const Eigen::Matrix3d Ginv = GM.inverse();
    std::mt19937 rng(21);
    std::normal_distribution<double> na(0.0, 3.11e-3 * 9.80665), ng(0.0, 0.00722);
    auto feed = [&](const Eigen::Vector3d &d, const Eigen::Vector3d &w) {
        const Eigen::Vector3d raw = forward(t, -g * d);
        Eigen::Vector3d gw = Ginv * w;
        float acc[3], gyr[3];
        for (int i = 0; i < 3; i++) {
            acc[i] = (float)(raw[i] + na(rng));
            gyr[i] = (float)(gsf[i] * gw[i] + t.gb[i] + ng(rng));
        }
        (void)calib_session_feed(&s, acc, gyr, nullptr);
    };
    Eigen::Vector3d cur(0, 0, 1);
    for (int k = 0; k < 6 * 200; k++) feed(cur, Eigen::Vector3d::Zero());
    std::vector<int> todo;
    for (int i = 0; i < CALIB_N_CANONICAL; i++)
        if (i != 4) todo.push_back(i);
    while (!todo.empty()) {
        size_t best = 0;
        for (size_t i = 1; i < todo.size(); i++)
            if (down_of(todo[i]).dot(cur) > down_of(todo[best]).dot(cur)) best = i;
        const Eigen::Vector3d nxt = down_of(todo[best]);
        todo.erase(todo.begin() + (long)best);
        const double ang = std::acos(std::max(-1.0, std::min(1.0, cur.dot(nxt))));
        const Eigen::Vector3d axis = cur.cross(nxt).normalized();
        const int n = 3 * 200;
        for (int k = 0; k < n; k++) {
            const double u = 0.5 - 0.5 * std::cos(M_PI * (k + 0.5) / n);
            const double dudt = 0.5 * M_PI * std::sin(M_PI * (k + 0.5) / n) / 3.0;
            const Eigen::Vector3d d = (std::sin((1 - u) * ang) * cur + std::sin(u * ang) * nxt) / std::sin(ang);
            feed(d, -axis * ang * dudt);
        }
        cur = nxt;
        for (int k = 0; k < 4 * 200; k++) feed(cur, Eigen::Vector3d::Zero());
    }
    static calib_session_result_t r;
    ASSERT_EQ(calib_session_solve(&s, &r), 0);
    ASSERT_TRUE(r.gyro_rot.ok);
    ASSERT_TRUE(r.gyro_rot_applied);
    EXPECT_EQ(r.gyro_rot.segments, 25);
    for (int i = 0; i < 3; i++) {
        EXPECT_NEAR(r.gyro.sf[i], gsf[i], std::max(4 * r.gyro_rot.sigma[i], 5e-4)) << i;
        EXPECT_NEAR(r.gyro.m[i], gm[i], std::max(4 * r.gyro_rot.sigma[3 + i], 5e-4)) << i;
        EXPECT_LT(r.gyro_rot.sigma[i], 2e-3);
        // white noise 0.0072 rad/s over ~22000 static samples: sigma ~5e-5 (reported ~ the same)
        EXPECT_NEAR(r.gyro.b[i], t.gb[i], 4.0 * (double)r.gyro_bias_sigma[i] + 2e-5);
        EXPECT_LT(r.gyro_bias_sigma[i], 1e-4f);
    }
    EXPECT_LT(r.gyro_rot.rms_after, r.gyro_rot.rms_before / 3);
    // without an accelerometer calibration in use: bias only (the default)
    static calib_session_t s2;
    calib_session_config_t c2 = config();
    ASSERT_EQ(calib_session_init(&s2, &c2), 0);
    EXPECT_EQ(s2.cfg.accel_cal, nullptr);
}

TEST(CalibSession, FacesOnlyAreRefusedWithTheMissingOrientations)
{
    static calib_session_t s;
    calib_session_config_t c = config();
    ASSERT_EQ(calib_session_init(&s, &c), 0);
    Truth t;
    Stream st(&s, t, calib_normal_gravity(c.lat_rad, c.h_m), 9);
    st.hold(Eigen::Vector3d(0, 0, 1), 6.0);
    for (int rep = 0; rep < 2; rep++) {
        for (int i = 0; i < 6; i++) {
            st.turn(st.cur, down_of(i), 2.5);
            st.hold(down_of(i), 3.0);
        }
    }
    st.turn(st.cur, Eigen::Vector3d(0.6, 0.0, 0.8), 2.5);  // a tilt to make motion end the last hold
    calib_progress_t p;
    calib_session_progress(&s, &p);
    EXPECT_EQ(p.poses, 13);
    EXPECT_EQ(p.canonical_captured, 6);
    EXPECT_FALSE(p.ready);
    EXPECT_EQ(p.undetermined, (1u << 3) | (1u << 4) | (1u << 5));
    static calib_session_result_t r;
    EXPECT_EQ(calib_session_solve(&s, &r), IBB_ERANGE);
    EXPECT_EQ(r.accel.obs.undetermined, (1u << 3) | (1u << 4) | (1u << 5));
    int missing[26];
    const int nm = calib_session_missing(&s, missing, 26);
    EXPECT_EQ(nm, 20);
    // follow the advice: the first three suggestions make it solvable
    for (int k = 0; k < 3; k++) {
        st.turn(st.cur, down_of(missing[k]), 2.5);
        st.hold(down_of(missing[k]), 3.0);
    }
    calib_session_progress(&s, &p);
    EXPECT_EQ(p.poses, 15);
    EXPECT_TRUE(p.pending);  // the third is being held: it already counts
    EXPECT_TRUE(p.ready) << p.undetermined;
    EXPECT_EQ(calib_session_solve(&s, &r), 0);
}

TEST(CalibSession, MotionDuringTheInitialPeriodRestartsIt)
{
    static calib_session_t s;
    calib_session_config_t c = config();
    ASSERT_EQ(calib_session_init(&s, &c), 0);
    Truth t;
    Stream st(&s, t, 9.8066, 3);
    st.hold(Eigen::Vector3d(0, 0, 1), 2.0);
    st.turn(Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0, 0.5, 0.866), 1.0);
    st.hold(Eigen::Vector3d(0, 0.5, 0.866), 2.5);
    EXPECT_EQ(count(st.events, CALIB_EV_INIT_RESTART), 1);
    EXPECT_EQ(count(st.events, CALIB_EV_INIT_DONE), 0);
    calib_progress_t p;
    calib_session_progress(&s, &p);
    EXPECT_EQ(p.phase, CALIB_PHASE_INIT);
    EXPECT_GT(p.init_left_s, 0.0f);
    st.hold(Eigen::Vector3d(0, 0.5, 0.866), 5.0);
    EXPECT_EQ(count(st.events, CALIB_EV_INIT_DONE), 1);
    static calib_session_result_t r;
    EXPECT_EQ(calib_session_solve(&s, &r), IBB_EAGAIN);  // one orientation only
    EXPECT_EQ(r.accel.n, 1);
}

TEST(CalibSession, ShortHoldsAreIgnored)
{
    static calib_session_t s;
    calib_session_config_t c = config();
    ASSERT_EQ(calib_session_init(&s, &c), 0);
    Truth t;
    Stream st(&s, t, 9.8066, 4);
    st.hold(Eigen::Vector3d(0, 0, 1), 6.0);
    st.turn(st.cur, down_of(0), 2.0);
    st.hold(down_of(0), 1.0);  // shorter than min_static_s (2 s)
    st.turn(st.cur, down_of(2), 2.0);
    EXPECT_EQ(count(st.events, CALIB_EV_TOO_SHORT), 1);
    calib_progress_t p;
    calib_session_progress(&s, &p);
    EXPECT_EQ(p.poses, 1);
}

TEST(CalibSession, BadConfigurationAndSamples)
{
    static calib_session_t s;
    calib_session_config_t c = config();
    c.window_s = 1.0f;  // 200 samples > CALIB_WIN_MAX
    EXPECT_EQ(calib_session_init(&s, &c), IBB_EINVAL);
    c = config();
    c.lat_rad = 2.0;
    EXPECT_EQ(calib_session_init(&s, &c), IBB_EINVAL);
    c = config();
    c.threshold_k = 0.5f;
    EXPECT_EQ(calib_session_init(&s, &c), IBB_EINVAL);
    c = config();
    c.min_orientations = 5;  // fewer than the 10 the fit needs
    EXPECT_EQ(calib_session_init(&s, &c), IBB_EINVAL);
    c = config();
    ASSERT_EQ(calib_session_init(&s, &c), 0);
    const float bad[3] = {0.0f, NAN, 9.8f}, ok[3] = {0, 0, 0};
    EXPECT_EQ(calib_session_feed(&s, bad, ok, nullptr), IBB_EINVAL);
    EXPECT_EQ(calib_session_feed(&s, ok, bad, nullptr), IBB_EINVAL);
    EXPECT_STREQ(calib_param_name(3), "Mx");
    EXPECT_STREQ(calib_param_name(9), "?");
}
