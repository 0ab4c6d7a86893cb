// The gyro bias temperature model of the navigator (firmware/nav/nav.c nav_set_temp_c, ekf.c states
// 15-16): without a temperature the filter is exactly the filter without those states; a warming unit
// whose yaw-axis gyro bias follows the temperature has its coefficient learnt from the stops (ZARU at
// different temperatures), and the bias estimate then follows the temperature through an outage.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>

#include "nav_fixtures.h"

extern "C" {
#include "hal/err.h"
#include "nav/nav.h"
}

namespace {

using nav_fixtures::kLevel;
using nav_fixtures::kNoRate;


using nav_fixtures::fix_at;

// Straight drive north from 45 N; the z gyro reads bias_z(T); the temperature (when given) is
// quantised to 1/8 degC like the LSM303DLHC's.
struct WarmDrive {
    nav_t n;
    uint64_t t = 1000000;
    double north_m = 0.0, u = 0.0;
    double temp0_c = 20.0, rise_c = 0.0, tau_s = 60.0;  // T(t) = temp0 + rise (1 - exp(-t / tau))
    double bias0 = 0.001, kt_true = 0.0;                 // z gyro bias = bias0 + kt (T - temp0)
    bool feed_temp = true, const_temp = false, gnss = true;
    double lat() const { return 45.0 + north_m / 111132.95; }
    double temp(double ts) const { return temp0_c + rise_c * (1.0 - std::exp(-ts / tau_s)); }
    double bias_now() const { return bias0 + kt_true * (temp(t * 1e-6) - temp0_c); }

    explicit WarmDrive(bool use_temp = true)
    {
        nav_config_t c;
        nav_config_default(&c);
        c.gnss_latency_s = 0.0f;
        c.use_temp = use_temp;
        nav_init_config(&n, &c);
    }
    void epochs(int count, double accel)
    {
        for (int i = 0; i < count; i++) {
            const float a = static_cast<float>(nav_fixtures::straight_step(t, u, north_m, accel));
            const float f[3] = {a, 0.0f, kLevel[2]};
            const float w[3] = {0.0f, 0.0f, static_cast<float>(bias_now())};
            if (feed_temp) {
                const double tc = const_temp ? temp0_c : temp(t * 1e-6);
                nav_set_temp_c(&n, static_cast<float>(std::round(tc * 8.0) / 8.0));
            }
            nav_predict(&n, t, f, w);
            if (gnss && (t / 5000) % 200 == 0) {
                gnss_fix_t fx = fix_at(t, lat(), -73.0, static_cast<float>(u), 0.0f);
                (void)nav_gnss_update(&n, &fx);
            }
        }
    }
    // 1.5 s at rest, then accelerate to 10 m/s: the heading is taken from the course
    void start()
    {
        epochs(300, 0.0);
        epochs(200 * 5, 2.0);
        ASSERT_TRUE(n.aligned);
    }
    void stop_and_go(double stand_s, double drive_s)
    {
        epochs(200 * 5, -2.0);
        epochs(static_cast<int>(200 * stand_s), 0.0);
        epochs(200 * 5, 2.0);
        epochs(static_cast<int>(200 * drive_s), 0.0);
    }
};

void expect_same_filter(const nav_t &a, const nav_t &b)
{
    for (int i = 0; i < 3; i++) {
        EXPECT_EQ(a.ins.p[i], b.ins.p[i]) << i;
        EXPECT_EQ(a.ins.v[i], b.ins.v[i]) << i;
        EXPECT_EQ(a.ins.bg[i], b.ins.bg[i]) << i;
        EXPECT_EQ(a.ins.ba[i], b.ins.ba[i]) << i;
    }
    for (int i = 0; i < 4; i++) {
        EXPECT_EQ(a.ins.q[i], b.ins.q[i]) << i;
    }
    EXPECT_EQ(std::memcmp(a.ekf.P, b.ekf.P, sizeof(a.ekf.P)), 0) << "covariance differs";
}

}  // namespace

TEST(NavTemp, WithoutATemperatureTheStatesAreFrozenAndTheFilterUnchanged)
{
    // three ways of having no usable temperature change: none given, a constant one, and a
    // changing one with use_temp off. All must give bit-identical filters.
    WarmDrive none, flat, off(false);
    none.feed_temp = false;
    flat.const_temp = true;
    for (WarmDrive *d : {&none, &flat, &off}) {
        d->rise_c = 8.0;
        d->kt_true = 2e-4;
        d->start();
        d->stop_and_go(20.0, 40.0);
        d->stop_and_go(20.0, 40.0);
    }
    expect_same_filter(none.n, flat.n);
    expect_same_filter(none.n, off.n);
    const float s0 = none.n.cfg.kt_sigma0;
    for (int i = 0; i < EKF_NKT; i++) {
        EXPECT_EQ(none.n.ins.kt[i], 0.0f);
        for (int j = 0; j < EKF_N; j++) {
            EXPECT_EQ(none.n.ekf.P[EKF_IKT + i][j], j == EKF_IKT + i ? s0 * s0 : 0.0f) << i << "," << j;
        }
    }
}

TEST(NavTemp, WarmingUnitCoefficientIsLearntAndTheHeadingHoldsThroughAnOutage)
{
    // 8 degC with a 120 s time constant, z bias 2e-4 rad/s per degC (0.011 dps/degC, the scenario's
    // 1-sigma class): 1.6e-3 rad/s of bias change over the warm-up. Four stops (ZARU at four
    // temperatures), then 60 s of straight driving without GNSS while the unit warms by ~1.3 degC.
    WarmDrive with, without(false);
    double yaw_err[2];
    int idx = 0;
    for (WarmDrive *d : {&with, &without}) {
        d->rise_c = 8.0;
        d->tau_s = 120.0;
        d->kt_true = 2e-4;
        d->start();
        for (int k = 0; k < 4; k++) {
            d->stop_and_go(15.0, 5.0);
        }
        d->gnss = false;
        d->epochs(200 * 60, 0.0);
        nav_output_t o;
        nav_get_output(&d->n, d->t, &o);
        yaw_err[idx++] = std::fabs(std::remainder(static_cast<double>(o.yaw_deg), 360.0));
    }
    const double kt_err = std::fabs(static_cast<double>(with.n.ins.kt[1]) - with.kt_true);
    EXPECT_LT(kt_err, 5e-5) << "learnt " << with.n.ins.kt[1];
    EXPECT_LT(yaw_err[0], 0.5 * yaw_err[1]) << "with " << yaw_err[0] << " without " << yaw_err[1] << " deg";
    std::printf("kt learnt %.3g (truth %.3g); heading error after the 60 s outage %.3f deg (temperature model) "
                "against %.3f deg (random walk only)\n",
                static_cast<double>(with.n.ins.kt[1]), with.kt_true, yaw_err[0], yaw_err[1]);
}

TEST(NavTemp, ImplausibleTemperaturesAreIgnored)
{
    WarmDrive d;
    d.start();
    const float t_before = d.n.temp_lp_c;
    nav_set_temp_c(&d.n, NAN);
    nav_set_temp_c(&d.n, 4000.0f);  // a broken read (TEMP_OUT is 12-bit: at most +-256 degC)
    EXPECT_FALSE(d.n.temp_new);
    EXPECT_EQ(d.n.temp_lp_c, t_before);
}
