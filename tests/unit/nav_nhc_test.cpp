// The vertical non-holonomic constraint of the navigator (firmware/nav/nav.c): the sprung body
// pitches on its suspension while the car accelerates, so the body's vertical velocity is not zero
// then; the constraint's sigma grows with speed x |a_x| (nhc_susp_rad_per_mps2).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "nav_fixtures.h"

extern "C" {
#include "nav/ins.h"
#include "nav/nav.h"
}

namespace {

using nav_fixtures::fix_at;

constexpr double kMPerDegLat = 111132.95;  // at 45 N
constexpr double kG = 9.80665;

// Straight drive north, level road, 1 Hz exact fixes without latency. The IMU is the sprung body:
// it pitches by theta = -k a through a first-order lag (nose down braking, up accelerating), so it
// sees the vehicle's specific force rotated by theta, a pitch rate, and a body velocity that is not
// along its x axis while theta is not zero.
struct SuspensionDrive {
    nav_t n;
    uint64_t t = 1000000;
    double north_m = 0.0, u = 10.0, theta = 0.0;
    double k_rad_per_mps2 = 0.25 * M_PI / 180.0, tau_s = 0.3;  // the scenarios' suspension
    bool gnss = true;
    double lat() const { return 45.0 + north_m / kMPerDegLat; }
    void start(float susp)
    {
        nav_config_t c;
        nav_config_default(&c);
        c.gnss_latency_s = 0.0f;
        c.estimate_mount = false;  // the pitch fit would take up part of the suspension: not the subject here
        c.nhc_susp_rad_per_mps2 = susp;
        nav_init_config(&n, &c);
        const float f[3] = {0.0f, 0.0f, static_cast<float>(-kG)};
        const float w[3] = {0.0f, 0.0f, 0.0f};
        for (int i = 0; i < 300; i++) {
            t += 5000;
            nav_predict(&n, t, f, w);
        }
        gnss_fix_t fx = fix_at(t, lat(), -73.0, static_cast<float>(u), 0.0f);
        ASSERT_EQ(nav_gnss_update(&n, &fx), 0);
        ASSERT_TRUE(n.aligned);
    }
    void epochs(int count, double accel)
    {
        for (int i = 0; i < count; i++) {
            const double a = nav_fixtures::straight_step(t, u, north_m, accel);
            const double rate = (-k_rad_per_mps2 * a - theta) / tau_s;
            theta += rate * 0.005;
            // f_b = Ry(theta)^T (a, 0, -g): the vehicle's specific force in the pitched body
            const double c = std::cos(theta), s = std::sin(theta);
            const float f[3] = {static_cast<float>(c * a + s * kG), 0.0f, static_cast<float>(s * a - c * kG)};
            const float w[3] = {0.0f, static_cast<float>(rate), 0.0f};
            nav_predict(&n, t, f, w);
            if (gnss && (t / 5000) % 200 == 0) {
                gnss_fix_t fx = fix_at(t, lat(), -73.0, static_cast<float>(u), 0.0f);
                (void)nav_gnss_update(&n, &fx);
            }
        }
    }
    double north_err(const nav_output_t &o) const { return (o.lat_deg - lat()) * kMPerDegLat; }
};

// Accelerate and brake for a while, cruise 15 s, then outage_s without fixes: returns the
// along-track error at the end of the outage.
double outage_after_accelerations(float susp, double *pitch_err_deg, int outage_s)
{
    SuspensionDrive d;
    d.start(susp);
    for (int cycle = 0; cycle < 6; cycle++) {
        d.epochs(200 * 4, 2.0);
        d.epochs(200 * 3, 0.0);
        d.epochs(200 * 4, -2.0);
        d.epochs(200 * 3, 0.0);
    }
    d.epochs(200 * 4, 2.0);
    d.epochs(200 * 15, 0.0);
    nav_output_t o;
    nav_get_output(&d.n, d.t, &o);
    *pitch_err_deg = static_cast<double>(o.pitch_deg) - d.theta * 180.0 / M_PI;
    d.gnss = false;
    d.epochs(200 * outage_s, 0.0);
    nav_get_output(&d.n, d.t, &o);
    return d.north_err(o);
}

TEST(NavNhc, SuspensionPitchDoesNotTiltTheFilter)
{
    double pitch_with = 0.0, pitch_without = 0.0;
    // 60 s: the effect is in the accelerometer bias the constraint left behind, it grows as t^2
    // (measured with a 0.5 deg per m/s^2 body: 20 / 30 / 45 / 60 s outages 0.5 / 0.9 / 1.9 / 3.3 m with
    // the term, 0.4 / 1.9 / 6.8 / 16.5 m without; with the 0.25 deg here, 60 s: 1.2 against 5.5 m)
    const double with = outage_after_accelerations(0.5f * static_cast<float>(M_PI / 180.0), &pitch_with, 60);
    const double without = outage_after_accelerations(0.0f, &pitch_without, 60);
    std::printf("60 s outage after accelerations (body pitch 0.25 deg per m/s^2, sigma term 0.5): along-track error %.2f m "
                "with the suspension term, %.2f m without; pitch error at the entry %.3f / %.3f deg\n",
                with, without, pitch_with, pitch_without);
    EXPECT_LT(std::fabs(with), 5.0);
    EXPECT_LT(std::fabs(with), 0.4 * std::fabs(without));
}

}  // namespace
