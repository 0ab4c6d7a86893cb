// Strapdown mechanization (firmware/nav/ins.c) against closed-form motions. The sensor inputs are
// computed here in double from the kinematics (f_b = C^T (a_n - g_n + (2 w_ie + w_en) x v_n),
// w_b = w_nb^b + C^T (w_ie + w_en)), independently of the C code.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

extern "C" {
#include "nav/align.h"
#include "nav/ins.h"
}

#include "ref/ekf_ref.hpp"

namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;

Matrix3d dcm(double roll, double pitch, double yaw)  // C_nb = Rz Ry Rx
{
    return (Eigen::AngleAxisd(yaw, Vector3d::UnitZ()) * Eigen::AngleAxisd(pitch, Vector3d::UnitY()) *
            Eigen::AngleAxisd(roll, Vector3d::UnitX()))
        .toRotationMatrix();
}

struct Strap {
    ins_state_t s;
    ins_earth_t e;
    float lat0, h0;
    Strap(double lat, double h, double roll, double pitch, double yaw, const Vector3d &v0)
    {
        std::memset(&s, 0, sizeof(s));
        ins_quat_from_euler(static_cast<float>(roll), static_cast<float>(pitch), static_cast<float>(yaw), s.q);
        for (int i = 0; i < 3; i++) {
            s.v[i] = static_cast<float>(v0[i]);
        }
        lat0 = static_cast<float>(lat);
        h0 = static_cast<float>(h);
        ins_earth_update(&e, lat0, h0, s.v);
    }
    void step(const Vector3d &f, const Vector3d &w, double dt)
    {
        ins_earth_update(&e, lat0 + s.p[0] / e.rm_h, h0 - s.p[2], s.v);
        const float ff[3] = {static_cast<float>(f.x()), static_cast<float>(f.y()), static_cast<float>(f.z())};
        const float wf[3] = {static_cast<float>(w.x()), static_cast<float>(w.y()), static_cast<float>(w.z())};
        ins_mechanize(&s, &e, ff, wf, static_cast<float>(dt), nullptr, nullptr);
    }
    double yaw() const
    {
        float r, p, y;
        ins_quat_to_euler(s.q, &r, &p, &y);
        return y;
    }
    Vector3d p() const { return Vector3d(s.p[0], s.p[1], s.p[2]); }
    Vector3d v() const { return Vector3d(s.v[0], s.v[1], s.v[2]); }
};

// Sensor signals of a body with attitude C, NED velocity v and acceleration a, rotating at w_nb^b.
void signals(double lat, double h, const Matrix3d &c, const Vector3d &v, const Vector3d &a, const Vector3d &wnb,
             Vector3d *f, Vector3d *w)
{
    const ref::Earth e = ref::earth(lat, h, v);
    *f = c.transpose() * (a - e.g + (2 * e.wie + e.wen).cross(v));
    *w = wnb + c.transpose() * (e.wie + e.wen);
}

class Static : public ::testing::TestWithParam<double> {};

TEST_P(Static, AtRestOnlyEarthRateAndGravity)
{
    const double lat = GetParam() * M_PI / 180.0, h = 120.0, dt = 0.005;
    const Matrix3d c = dcm(0.02, -0.03, 1.1);
    Vector3d f, w;
    signals(lat, h, c, Vector3d::Zero(), Vector3d::Zero(), Vector3d::Zero(), &f, &w);
    Strap r(lat, h, 0.02, -0.03, 1.1, Vector3d::Zero());
    Strap no_earth(lat, h, 0.02, -0.03, 1.1, Vector3d::Zero());  // gyro without the Earth rate
    for (int i = 0; i < 60 * 200; i++) {
        r.step(f, w, dt);
        no_earth.step(f, Vector3d::Zero(), dt);
    }
    EXPECT_LT(r.v().norm(), 2e-3) << "velocity after 60 s at rest (m/s)";
    EXPECT_LT(r.p().norm(), 0.05) << "position after 60 s at rest (m)";
    const Eigen::Quaterniond q0(c), q1(r.s.q[0], r.s.q[1], r.s.q[2], r.s.q[3]);
    EXPECT_LT(q0.angularDistance(q1), 2e-5) << "attitude after 60 s (rad)";
    // Without the Earth rate the frame rotation is not cancelled: 60 s x 7.29e-5 rad/s = 4.4e-3 rad
    // (the 4e-7 rad steps are near the float32 resolution of the quaternion: within 15 %)
    const Eigen::Quaterniond q2(no_earth.s.q[0], no_earth.s.q[1], no_earth.s.q[2], no_earth.s.q[3]);
    EXPECT_NEAR(q0.angularDistance(q2), 60.0 * ref::kOmega, 0.15 * 60.0 * ref::kOmega);
}

INSTANTIATE_TEST_SUITE_P(Latitudes, Static, ::testing::Values(0.0, 30.0, 45.5, 70.0, -35.0));

TEST(InsMechanization, ConstantRateTurnClosesTheCircle)
{
    const double lat = 45.5 * M_PI / 180.0, h = 50.0, dt = 0.005;
    const double u = 10.0, om = 0.2, rad = u / om, psi0 = 0.4;  // right turn, 50 m radius
    const double period = 2 * M_PI / om;
    const int n = static_cast<int>(std::lround(period / dt));
    Strap r(lat, h, 0, 0, psi0, Vector3d(u * std::cos(psi0), u * std::sin(psi0), 0));
    for (int i = 0; i < n; i++) {
        const double psi = psi0 + om * (i + 0.5) * dt;  // mid-step truth for the rate-form sample
        const Vector3d v(u * std::cos(psi), u * std::sin(psi), 0);
        const Vector3d a(-u * om * std::sin(psi), u * om * std::cos(psi), 0);
        Vector3d f, w;
        signals(lat, h, dcm(0, 0, psi), v, a, Vector3d(0, 0, om), &f, &w);
        r.step(f, w, dt);
    }
    // back at the start after one period, heading psi0 again
    EXPECT_LT(std::hypot(r.s.p[0], r.s.p[1]), 0.05) << "circle of radius " << rad << " m not closed";
    EXPECT_NEAR(std::remainder(r.yaw() - psi0, 2 * M_PI), 0.0, 2e-4);
    EXPECT_NEAR(r.v().head<2>().norm(), u, 2e-3);
    // half way it is a diameter away, perpendicular to the initial heading (to the right)
    Strap h2(lat, h, 0, 0, psi0, Vector3d(u * std::cos(psi0), u * std::sin(psi0), 0));
    for (int i = 0; i < n / 2; i++) {
        const double psi = psi0 + om * (i + 0.5) * dt;
        Vector3d f, w;
        signals(lat, h, dcm(0, 0, psi), Vector3d(u * std::cos(psi), u * std::sin(psi), 0),
                Vector3d(-u * om * std::sin(psi), u * om * std::cos(psi), 0), Vector3d(0, 0, om), &f, &w);
        h2.step(f, w, dt);
    }
    const Vector3d right(-std::sin(psi0), std::cos(psi0), 0);
    EXPECT_NEAR(h2.p().dot(right), 2 * rad, 0.05);
    EXPECT_NEAR(h2.p().dot(Vector3d(std::cos(psi0), std::sin(psi0), 0)), 0.0, 0.05);
}

TEST(InsMechanization, StraightAccelerationMatchesKinematics)
{
    const double lat = -33.9 * M_PI / 180.0, h = 10.0, dt = 0.005, acc = 2.0, psi = 2.0;
    const Vector3d dir(std::cos(psi), std::sin(psi), 0);
    Strap r(lat, h, 0.01, 0.02, psi, Vector3d::Zero());
    const Matrix3d c = dcm(0.01, 0.02, psi);
    for (int i = 0; i < 2000; i++) {  // 10 s
        const double t = (i + 0.5) * dt;
        Vector3d f, w;
        signals(lat, h, c, acc * t * dir, acc * dir, Vector3d::Zero(), &f, &w);
        r.step(f, w, dt);
    }
    EXPECT_NEAR(r.p().dot(dir), 0.5 * acc * 100.0, 0.01);  // 100 m
    EXPECT_NEAR(r.v().dot(dir), acc * 10.0, 1e-3);         // 20 m/s
    EXPECT_LT((r.p() - r.p().dot(dir) * dir).norm(), 0.01);
}

TEST(InsMechanization, NormalGravityValues)
{
    // Somigliana: 9.7803253359 at the equator, 9.8321849378 at the poles (WGS-84)
    EXPECT_NEAR(ins_normal_gravity(0.0f, 0.0f), 9.7803253f, 2e-5f);
    EXPECT_NEAR(ins_normal_gravity(static_cast<float>(M_PI / 2), 0.0f), 9.8321849f, 2e-5f);
    // free-air gradient ~3.086e-6 s^-2
    EXPECT_NEAR(ins_normal_gravity(0.79f, 0.0f) - ins_normal_gravity(0.79f, 1000.0f), 3.086e-3f, 2e-5f);
}

TEST(Align, TiltAndMagneticHeading)
{
    const double roll = 0.05, pitch = -0.08, yaw = 1.2;
    const Matrix3d c = dcm(roll, pitch, yaw);
    const Vector3d fb = c.transpose() * Vector3d(0, 0, -9.81);
    const float f[3] = {static_cast<float>(fb.x()), static_cast<float>(fb.y()), static_cast<float>(fb.z())};
    float r = 0, p = 0, hdg = 0;
    ASSERT_TRUE(nav_align_tilt(f, &r, &p));
    EXPECT_NEAR(r, roll, 1e-5);
    EXPECT_NEAR(p, pitch, 1e-5);
    const Vector3d mb = c.transpose() * Vector3d(18.0, -4.0, 50.0);  // declination atan2(-4, 18)
    const float m[3] = {static_cast<float>(mb.x()), static_cast<float>(mb.y()), static_cast<float>(mb.z())};
    ASSERT_TRUE(nav_align_mag_heading(m, r, p, &hdg));
    EXPECT_NEAR(hdg, yaw - std::atan2(-4.0, 18.0), 1e-4);
    const float weak[3] = {0.0f, 0.0f, 0.0f};
    EXPECT_FALSE(nav_align_tilt(weak, &r, &p));
}

TEST(Align, StillDetectorSeesSteadyAccelerationAsMotionOnlyViaDrift)
{
    nav_still_cfg_t cfg = {0.25f, 0.15f, 0.03f, 0.4f, 0.08f, 0.01f};
    nav_still_t d;
    nav_still_init(&d);
    const float rest[3] = {0.0f, 0.0f, -9.81f}, zero[3] = {0.0f, 0.0f, 0.0f};
    for (int i = 0; i < 200; i++) {
        nav_still_update(&d, &cfg, rest, zero, 0.005f);
    }
    EXPECT_TRUE(d.still);
    // a ramp into 2 m/s^2 of acceleration breaks the quiet run through the drift of the mean
    bool any_still = false;
    for (int i = 0; i < 200; i++) {
        const float a = 2.0f * static_cast<float>(std::min(1.0, i / 100.0));
        const float f[3] = {a, 0.0f, -9.81f};
        any_still |= nav_still_update(&d, &cfg, f, zero, 0.005f) && i > 20 && i < 100;
    }
    EXPECT_FALSE(any_still);
}

}  // namespace
