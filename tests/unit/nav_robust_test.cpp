// Navigator robustness (firmware/nav/nav.c): a lost IMU, absurd and unreachable fixes, runs of
// rejected fixes, the antimeridian, and the residual mounting estimate.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>

#include "nav_fixtures.h"

extern "C" {
#include "hal/err.h"
#include "nav/ins.h"
#include "nav/nav.h"
}

namespace {

using nav_fixtures::kNoRate;

constexpr double kMPerDegLat = 111132.95;  // at 45 N (what the drives below use for their truth)

using nav_fixtures::fix_at;


// Straight drive north from 45 N, 1 Hz exact fixes, no latency. The IMU sees the vehicle's specific
// force and rate through R^T (R = vehicle from IMU-as-the-header-says, identity by default).
struct Drive {
    nav_t n;
    uint64_t t = 1000000;
    double north_m = 0.0, u = 10.0;
    bool gnss = true;
    float r[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    const float *rate_override = nullptr;  // e.g. NaN: a failed gyro
    double lat() const { return 45.0 + north_m / kMPerDegLat; }
    void align()
    {
        nav_config_t c;
        nav_config_default(&c);
        c.gnss_latency_s = 0.0f;
        nav_init_config(&n, &c);
        const float f_v[3] = {0.0f, 0.0f, -9.80665f};
        for (int i = 0; i < 300; i++) {
            t += 5000;
            feed(f_v);
        }
        gnss_fix_t f = fix_at(t, lat(), -73.0, static_cast<float>(u), 0.0f);
        ASSERT_EQ(nav_gnss_update(&n, &f), 0);
        ASSERT_TRUE(n.aligned);
    }
    void feed(const float f_v[3])
    {
        float f_b[3];
        for (int i = 0; i < 3; i++) {  // f_b = R^T f_v
            f_b[i] = r[i] * f_v[0] + r[3 + i] * f_v[1] + r[6 + i] * f_v[2];
        }
        nav_predict(&n, t, f_b, rate_override != nullptr ? rate_override : kNoRate);
    }
    void epochs(int count, double accel)
    {
        for (int i = 0; i < count; i++) {
            const float a = static_cast<float>(nav_fixtures::straight_step(t, u, north_m, accel));
            const float f_v[3] = {a, 0.0f, -9.80665f};
            feed(f_v);
            if (gnss && (t / 5000) % 200 == 0) {
                gnss_fix_t fx = fix_at(t, lat(), -73.0, static_cast<float>(u), 0.0f);
                (void)nav_gnss_update(&n, &fx);
            }
        }
    }
    double north_err(const nav_output_t &o) const { return (o.lat_deg - lat()) * kMPerDegLat; }
};

TEST(NavRobust, LostImuFallsBackToTheReceiverAlone)
{
    Drive d;
    d.align();
    d.epochs(200 * 10, 0.0);
    const float nan3[3] = {NAN, NAN, NAN};
    d.rate_override = nan3;  // app.c passes NaN for a missing or failed gyro
    d.epochs(static_cast<int>(NAV_IMU_LOST_EPOCHS), 0.0);
    EXPECT_TRUE(d.n.aligned) << "a few bad epochs are only skipped";
    d.epochs(200 * 3, 0.0);
    nav_output_t o;
    nav_get_output(&d.n, d.t, &o);
    EXPECT_EQ(d.n.stats.imu_lost, 1u);
    EXPECT_FALSE(o.imu_ok);
    EXPECT_FALSE(o.aligned) << "no dead reckoning on a missing gyro";
    EXPECT_EQ(o.state, NAV_STATE_GNSS) << "fresh accepted fixes: the receiver's position";
    EXPECT_NEAR(d.north_err(o), 0.0, 0.05) << "the last fix, carried on with its velocity";
    EXPECT_NEAR(o.sigma_h_m, 2.25f, 1e-3f) << "with its own sigma (HDOP 0.9 x 2.5 m)";
    // the receiver goes quiet: DR with a growing sigma, then DEGRADED, never GNSS
    d.gnss = false;
    float last_sigma = o.sigma_h_m;
    bool ever_gnss = false;
    for (int s = 0; s < 40; s++) {
        d.epochs(200, 0.0);
        nav_get_output(&d.n, d.t, &o);
        if (s >= 2) {
            ever_gnss |= o.state == NAV_STATE_GNSS;
            EXPECT_GT(o.sigma_h_m, last_sigma);
        }
        last_sigma = o.sigma_h_m;
    }
    EXPECT_FALSE(ever_gnss);
    EXPECT_EQ(o.state, NAV_STATE_DEGRADED);
    EXPECT_GE(o.sigma_h_m, std::fabs(d.north_err(o))) << "the sigma covers the stale fix";
    // the gyro comes back: re-alignment while driving (tilt from the low-passed specific force)
    d.gnss = true;
    d.rate_override = nullptr;
    d.epochs(200 * 10, 0.0);
    nav_get_output(&d.n, d.t, &o);
    EXPECT_TRUE(o.imu_ok);
    EXPECT_TRUE(o.aligned);
    EXPECT_EQ(o.state, NAV_STATE_GNSS);
    EXPECT_NEAR(d.north_err(o), 0.0, 3.0);
}

TEST(NavRobust, ReceiverOnlyOutputIsCarriedOnWithTheFixVelocity)
{
    // no IMU, fixes without speed or course (RMC lost) 1 s apart, 10 m/s north: the velocity comes
    // from the two fixes, the output moves on with it (latency 0.3 s + age), the sigma grows with it
    nav_t n;
    nav_init(&n);
    for (int i = 0; i < 2; i++) {
        gnss_fix_t f = fix_at(1000000 + 1000000ull * i, 45.0 + 10.0 * i / kMPerDegLat, -73.0, 0.0f, 0.0f);
        f.vel_valid = false;
        f.course_valid = false;
        ASSERT_EQ(nav_gnss_update(&n, &f), IBB_OK);
    }
    nav_output_t o;
    nav_get_output(&n, 2800000, &o);
    EXPECT_EQ(o.state, NAV_STATE_GNSS);
    EXPECT_NEAR((o.lat_deg - 45.0) * kMPerDegLat, 10.0 + 10.0 * (0.8 + 0.3), 0.05);
    EXPECT_NEAR(o.speed_mps, 10.0f, 0.01f);
    const float nan3[3] = {NAN, NAN, NAN};  // no IMU: the epochs still run
    nav_predict(&n, 12000000, nan3, nan3);
    nav_get_output(&n, 12000000, &o);  // 10 s later: DR, carried at most 2 s, sigma (10 + 1) m/s x 10 s
    EXPECT_EQ(o.state, NAV_STATE_DR);
    EXPECT_NEAR((o.lat_deg - 45.0) * kMPerDegLat, 10.0 + 10.0 * 2.0, 0.05);
    EXPECT_NEAR(o.sigma_h_m, 2.25f + 110.0f, 0.05f);
    // a single fix without velocity: not carried on, sigma grows at 15 m/s + 1
    nav_init(&n);
    gnss_fix_t f = fix_at(1000000, 45.0, -73.0, 0.0f, 0.0f);
    f.vel_valid = false;
    ASSERT_EQ(nav_gnss_update(&n, &f), IBB_OK);
    nav_predict(&n, 3000000, nan3, nan3);
    nav_get_output(&n, 3000000, &o);
    EXPECT_EQ(o.state, NAV_STATE_DR);
    EXPECT_NEAR((o.lat_deg - 45.0) * kMPerDegLat, 0.0, 1e-3);
    EXPECT_NEAR(o.sigma_h_m, 2.25f + 32.0f, 0.01f);
}

TEST(NavRobust, AbsurdSpeedIsRefusedOutright)
{
    Drive d;
    d.align();
    d.epochs(200 * 10, 0.0);
    gnss_fix_t f = fix_at(d.t, d.lat(), -73.0, 9999.0f * 0.514444f, 0.0f);  // 9999 kn
    EXPECT_EQ(nav_gnss_update(&d.n, &f), IBB_EINVAL);
    f = fix_at(d.t, d.lat(), -73.0, NAN, 0.0f);
    EXPECT_EQ(nav_gnss_update(&d.n, &f), IBB_EINVAL);
    EXPECT_EQ(d.n.stats.speed_rejected, 2u);
    nav_output_t o;
    nav_get_output(&d.n, d.t, &o);
    EXPECT_NEAR(o.speed_mps, 10.0f, 0.1f) << "never followed";
}

TEST(NavRobust, FixesAtThePoleNeverMoveTheTrack)
{
    // the fault campaign's gnss-absurd-far: 89.99 N 179.99 E with the true speed and course
    Drive d;
    d.align();
    d.epochs(200 * 10, 0.0);
    for (int i = 0; i < 15; i++) {
        d.gnss = false;
        d.epochs(199, 0.0);
        d.epochs(1, 0.0);
        gnss_fix_t bad = fix_at(d.t, 89.99, 179.99, static_cast<float>(d.u), 0.0f);
        EXPECT_EQ(nav_gnss_update(&d.n, &bad), IBB_ERANGE);
    }
    EXPECT_EQ(d.n.stats.jump_rejected, 15u);
    EXPECT_EQ(d.n.stats.far_resets, 0u);
    EXPECT_EQ(d.n.stats.pos_resets, 0u);
    nav_output_t o;
    nav_get_output(&d.n, d.t, &o);
    EXPECT_NEAR(d.north_err(o), 0.0, 5.0);
    EXPECT_NEAR(o.lon_deg, -73.0, 1e-4);
    d.gnss = true;
    d.epochs(200 * 2, 0.0);
    nav_get_output(&d.n, d.t, &o);
    EXPECT_EQ(o.state, NAV_STATE_GNSS) << "good fixes are taken again at once";
}

TEST(NavRobust, AWrongFirstFixIsLeftForAConsistentRun)
{
    // the first fix is 3000 km off (receiver start-up garbage); the real ones agree with each other
    // at the reported speed: after pos_reject_reset of them the receiver is believed
    nav_t n;
    nav_init(&n);
    gnss_fix_t f = fix_at(1000000, 20.0, -50.0, 0.0f, 0.0f);
    ASSERT_EQ(nav_gnss_update(&n, &f), IBB_OK);
    int refused = 0;
    for (int i = 1; i <= 12; i++) {
        f = fix_at(1000000 + 1000000ull * i, 45.0 + 10.0 * i / kMPerDegLat, -73.0, 10.0f, 0.0f);
        refused += nav_gnss_update(&n, &f) != IBB_OK;
    }
    EXPECT_EQ(refused, static_cast<int>(n.cfg.pos_reject_reset) - 1);
    EXPECT_EQ(n.stats.far_resets, 1u);
    nav_output_t o;
    nav_get_output(&n, f.t_us, &o);
    EXPECT_NEAR((o.lat_deg - 45.0) * kMPerDegLat, 120.0 + 10.0 * 0.3, 0.05) << "carried over the latency";
    EXPECT_NEAR(o.lon_deg, -73.0, 1e-6);
}

TEST(NavRobust, LongitudesWrapAcrossTheAntimeridian)
{
    // GNSS-only (no IMU): eastward at 20 m/s from 179.999 E; 1e-5 deg of longitude is 0.786 m at 45 N
    nav_t n;
    nav_init(&n);
    const double m_per_deg_lon = 78710.0;
    double lon = 179.999;
    for (int i = 0; i < 20; i++) {
        gnss_fix_t f = fix_at(1000000 + 1000000ull * i, 45.0, lon > 180.0 ? lon - 360.0 : lon, 20.0f, 90.0f);
        ASSERT_EQ(nav_gnss_update(&n, &f), IBB_OK) << "fix " << i;
        nav_output_t o;
        nav_get_output(&n, f.t_us, &o);
        EXPECT_GE(o.lon_deg, -180.0);
        EXPECT_LT(o.lon_deg, 180.0);
        double want = lon + 20.0 * 0.3 / m_per_deg_lon;  // carried over the 0.3 s latency
        want = want >= 180.0 ? want - 360.0 : want;
        EXPECT_NEAR(o.lon_deg, want, 2e-7) << "fix " << i;
        lon += 20.0 / m_per_deg_lon;
    }
    EXPECT_EQ(n.stats.fixes_rejected, 0u);
}

TEST(NavRobust, AlignedTrackWrapsAcrossTheAntimeridian)
{
    // the INS origin at 179.9999 E; a position 100 m east is output at -179.9986..
    Drive d;
    d.align();
    nav_t &n = d.n;
    n.origin_lon_rad = 179.9999 * M_PI / 180.0;
    const float p[3] = {0.0f, 100.0f, 0.0f};
    std::memcpy(n.ins.p, p, sizeof(p));
    nav_output_t o;
    nav_get_output(&n, d.t, &o);
    EXPECT_LT(o.lon_deg, -179.99);
    EXPECT_GE(o.lon_deg, -180.0);
}

TEST(NavRobust, IntermittentCorruptedFixesNeverResetThePosition)
{
    // every fix for 40 s is corrupted (40-300 m in a random direction, as bit flips in the digits
    // give): each is gated, and since they do not agree with each other they never make a run
    Drive d;
    d.align();
    d.epochs(200 * 10, 0.0);
    d.gnss = false;
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> dist(40.0, 300.0), ang(0.0, 2.0 * M_PI);
    for (int i = 0; i < 40; i++) {
        d.epochs(200, 0.0);
        const double r = dist(rng), a = ang(rng);
        gnss_fix_t bad = fix_at(d.t, d.lat() + r * std::cos(a) / kMPerDegLat, -73.0 + r * std::sin(a) / 78710.0,
                                static_cast<float>(d.u), 0.0f);
        (void)nav_gnss_update(&d.n, &bad);
    }
    EXPECT_EQ(d.n.stats.pos_resets, 0u);
    EXPECT_GE(d.n.stats.pos_gated, 38u);
    nav_output_t o;
    nav_get_output(&d.n, d.t, &o);
    EXPECT_LT(std::fabs(d.north_err(o)), 10.0) << "the filter dead-reckoned through them";
    EXPECT_NE(o.state, NAV_STATE_GNSS) << "and does not claim a fresh fix";
}

TEST(NavRobust, BadFixesBetweenGoodOnesDoNotWalkTheFilterOff)
{
    // every other fix is corrupted 5-60 m off, always to the same side (east): the gate refuses the
    // large ones, any that pass are pulled back by the good ones, and no run forms
    Drive d;
    d.align();
    d.epochs(200 * 10, 0.0);
    d.gnss = false;
    std::mt19937 rng(3);
    std::uniform_real_distribution<double> off(5.0, 60.0);
    double worst = 0.0;
    for (int i = 0; i < 60; i++) {
        d.epochs(200, 0.0);
        const double e_m = (i % 2) ? off(rng) : 0.0;
        gnss_fix_t fx = fix_at(d.t, d.lat(), -73.0 + e_m / 78710.0, static_cast<float>(d.u), 0.0f);
        (void)nav_gnss_update(&d.n, &fx);
        nav_output_t o;
        nav_get_output(&d.n, d.t, &o);
        worst = std::max(worst, std::fabs((o.lon_deg + 73.0) * 78710.0));
    }
    EXPECT_EQ(d.n.stats.pos_resets, 0u);
    EXPECT_GE(d.n.stats.pos_gated, 15u);
    EXPECT_LT(d.n.stats.pos_gated, 30u) << "some of the small ones pass the gate";
    std::printf("bad fixes between good ones: %u gated, worst cross-track %.2f m\n", static_cast<unsigned>(d.n.stats.pos_gated), worst);
    EXPECT_LT(worst, 3.0) << "largest cross-track offset of the output, m";
}

// 10 min on a straight road: 40 cycles of 5 s at +2 m/s^2, 3 s cruising, 5 s at -2 m/s^2, 2 s
// standing - what the mounting estimate learns from.
void accelerate_and_brake(Drive &d)
{
    for (int cycle = 0; cycle < 40; cycle++) {
        d.epochs(200 * 5, 2.0);
        d.epochs(200 * 3, 0.0);
        d.epochs(200 * 5, -2.0);
        d.epochs(200 * 2, 0.0);
    }
}

TEST(NavRobust, ResidualMountingPitchAndYawConverge)
{
    // the IMU is installed 2 deg nose-up and 3 deg to the right of what the header says; the drive
    // accelerates and brakes between 8 and 18 m/s on a straight road for 10 minutes
    Drive d;
    const float pitch = static_cast<float>(2.0 * M_PI / 180.0), yaw = static_cast<float>(3.0 * M_PI / 180.0);
    float q[4];
    ins_quat_from_euler(0.0f, pitch, yaw, q);
    ins_quat_to_dcm(q, d.r);
    d.align();
    accelerate_and_brake(d);
    nav_output_t o;
    nav_get_output(&d.n, d.t, &o);
    std::printf("mounting estimate after %.0f s of qualifying driving: pitch %.3f deg, yaw %.3f deg (true 2, 3)\n",
                static_cast<double>(o.mount_s), static_cast<double>(o.mount_pitch_deg),
                static_cast<double>(o.mount_yaw_deg));
    EXPECT_GT(o.mount_s, 300.0f);
    EXPECT_NEAR(o.mount_pitch_deg, 2.0f, 0.3f);
    EXPECT_NEAR(o.mount_yaw_deg, 3.0f, 0.3f);
    EXPECT_NEAR(d.north_err(o), 0.0, 3.0);
    // and the constraint uses it: a 20 s outage at 18 m/s stays within a few metres
    d.gnss = false;
    d.epochs(200 * 20, 0.0);
    nav_get_output(&d.n, d.t, &o);
    EXPECT_LT(std::fabs(d.north_err(o)), 5.0);
    EXPECT_LT(std::fabs((o.lon_deg + 73.0) * 78710.0), 5.0) << "no sideways drift";
}

TEST(NavRobust, TheTrueMountingIsEstimatedNearZero)
{
    Drive d;
    d.align();
    accelerate_and_brake(d);
    nav_output_t o;
    nav_get_output(&d.n, d.t, &o);
    std::printf("mounting estimate with the true mounting: pitch %.3f deg, yaw %.3f deg\n",
                static_cast<double>(o.mount_pitch_deg), static_cast<double>(o.mount_yaw_deg));
    EXPECT_NEAR(o.mount_pitch_deg, 0.0f, 0.2f);
    EXPECT_NEAR(o.mount_yaw_deg, 0.0f, 0.2f);
}

}  // namespace
