// Foundation navigator (firmware/nav/nav.c): GNSS fixes, dead reckoning, states, float origin.
#include <gtest/gtest.h>

#include <cmath>
#include <algorithm>
#include <cstring>

#include "nav_fixtures.h"

extern "C" {
#include "hal/err.h"
#include "nav/nav.h"
}

namespace {

using nav_fixtures::kLevel;
using nav_fixtures::kNoRate;

// The shared fix with the course not marked valid: these tests set course_valid where they want it.
gnss_fix_t fix_at(uint64_t t_us, double lat, double lon, float speed, float course)
{
    gnss_fix_t f = nav_fixtures::fix_at(t_us, lat, lon, speed, course);
    f.course_valid = false;
    return f;
}


TEST(Nav, NoFixMeansNoPosition)
{
    nav_t n;
    nav_init(&n);
    nav_predict(&n, 5000, kLevel, kNoRate);
    nav_output_t o;
    nav_get_output(&n, 5000, &o);
    EXPECT_EQ(o.state, NAV_STATE_NONE);
    gnss_fix_t f = fix_at(5000, 45.0, -73.0, 0, 0);
    f.fix_quality = 0;
    EXPECT_EQ(nav_gnss_update(&n, &f), -5);  // IBB_EAGAIN: receiver alive, no fix
}

TEST(Nav, FixIsReproducedToTheMillimetre)
{
    nav_t n;
    nav_init(&n);
    gnss_fix_t f = fix_at(1000000, 45.4946123, -73.5627456, 0, 0);
    ASSERT_EQ(nav_gnss_update(&n, &f), 0);
    nav_output_t o;
    nav_get_output(&n, 1000000, &o);
    EXPECT_EQ(o.state, NAV_STATE_GNSS);
    EXPECT_NEAR(o.lat_deg, 45.4946123, 1e-8);
    EXPECT_NEAR(o.lon_deg, -73.5627456, 1e-8);
    EXPECT_NEAR(o.h_m, 20.0f, 1e-3f);  // MSL 50 m + geoid -30 m
    EXPECT_NEAR(o.sigma_h_m, 2.25f, 1e-4f);  // 2.5 m UERE x HDOP 0.9
}

TEST(Nav, SecondFixTenKmAwayKeepsMillimetres)
{
    // float32 offsets from a double origin: 10 km away the position still resolves to < 5 mm.
    // (200 s later: 10 km in one second is unreachable and refused, see UnreachableFix...)
    nav_t n;
    nav_init(&n);
    gnss_fix_t f = fix_at(1000000, 45.0, -73.0, 0, 0);
    ASSERT_EQ(nav_gnss_update(&n, &f), 0);
    f = fix_at(201000000, 45.09, -73.0000001, 0, 0);
    ASSERT_EQ(nav_gnss_update(&n, &f), 0);
    nav_output_t o;
    nav_get_output(&n, 201000000, &o);
    EXPECT_NEAR(o.lat_deg, 45.09, 5e-8);
    EXPECT_NEAR(o.lon_deg, -73.0000001, 5e-8);
}

// The EKF needs a tilt (a static second) and a heading (a fix moving faster than 3 m/s) first.
// No receiver latency here: the fix time is the fix epoch.
void align_at(nav_t *n, uint64_t *t, double lat, double lon, float speed, float course)
{
    nav_config_t c;
    nav_config_default(&c);
    c.gnss_latency_s = 0.0f;
    nav_init_config(n, &c);
    for (int i = 0; i < 300; i++) {  // 1.5 s at rest
        *t += 5000;
        nav_predict(n, *t, kLevel, kNoRate);
    }
    gnss_fix_t f = fix_at(*t, lat, lon, speed, course);
    f.course_valid = true;
    ASSERT_EQ(nav_gnss_update(n, &f), 0);
    ASSERT_TRUE(n->aligned);
}

TEST(Nav, DeadReckoningStraightNorthAt10mps)
{
    nav_t n;
    uint64_t t = 1000000;
    align_at(&n, &t, 45.0, -73.0, 10.0f, 0.0f);
    for (int i = 0; i < 2000; i++) {  // 10 s of no GNSS, level, no acceleration
        t += 5000;
        nav_predict(&n, t, kLevel, kNoRate);
    }
    nav_output_t o;
    nav_get_output(&n, t, &o);
    EXPECT_EQ(o.state, NAV_STATE_DR);
    // 100 m north: 1 deg of latitude at 45 deg is 111132.95 m (WGS-84 meridian arc rate). The input
    // lacks the Coriolis term (2 Omega v = 1.5e-3 m/s^2: 7 cm in 10 s) and uses g0 for gravity.
    EXPECT_NEAR((o.lat_deg - 45.0) * 111132.95, 100.0, 0.3);
    EXPECT_NEAR((o.lon_deg + 73.0) * 78846.8, 0.0, 0.3);
    EXPECT_GT(o.sigma_h_m, 2.25f);
    EXPECT_LT(o.sigma_h_m, 20.0f);
}

TEST(Nav, GyroTurnsTheDeadReckonedHeading)
{
    nav_t n;
    uint64_t t = 1000000;
    align_at(&n, &t, 45.0, -73.0, 10.0f, 0.0f);
    const float w = static_cast<float>(M_PI / 2.0 / 5.0);  // 90 deg in 5 s, right turn
    const float rate[3] = {0.0f, 0.0f, w};
    const float f[3] = {0.0f, 10.0f * w, -9.80665f};      // centripetal acceleration to the right
    for (int i = 0; i < 1000; i++) {
        t += 5000;
        nav_predict(&n, t, f, rate);
    }
    nav_output_t o;
    nav_get_output(&n, t, &o);
    EXPECT_NEAR(o.yaw_deg, 90.0f, 0.5f);
    // Quarter circle of radius v/w = 10 / (pi/10) = 31.83 m: ends 31.83 m north and 31.83 m east.
    EXPECT_NEAR((o.lat_deg - 45.0) * 111132.95, 31.83, 0.3);
    EXPECT_NEAR((o.lon_deg + 73.0) * 78846.8, 31.83, 0.3);  // 1 deg lon at 45 deg: (N) cos(lat) = 78846.8 m
}

TEST(Nav, LongOutageBecomesDegraded)
{
    nav_t n;
    nav_init(&n);
    nav_predict(&n, 1000000, kLevel, kNoRate);
    gnss_fix_t f = fix_at(1000000, 45.0, -73.0, 15.0f, 0.0f);
    ASSERT_EQ(nav_gnss_update(&n, &f), 0);
    uint64_t t = 1000000;
    float last_sigma = 0.0f;
    nav_state_t st = NAV_STATE_GNSS;
    for (int i = 0; i < 200 * 90; i++) {
        t += 5000;
        nav_predict(&n, t, kLevel, kNoRate);
        if (i % 200 == 199) {
            nav_output_t o;
            nav_get_output(&n, t, &o);
            EXPECT_GE(o.sigma_h_m, last_sigma);
            last_sigma = o.sigma_h_m;
            st = o.state;
        }
    }
    EXPECT_EQ(st, NAV_STATE_DEGRADED);
    f = fix_at(t, 45.01, -73.0, 15.0f, 0.0f);
    ASSERT_EQ(nav_gnss_update(&n, &f), 0);
    nav_output_t o;
    nav_get_output(&n, t, &o);
    EXPECT_EQ(o.state, NAV_STATE_GNSS);
}

TEST(Nav, AbsurdFixIsRejected)
{
    nav_t n;
    nav_init(&n);
    gnss_fix_t f = fix_at(1000000, 45.0, -73.0, 0, 0);
    f.lat_e7 = 950000000;
    EXPECT_EQ(nav_gnss_update(&n, &f), -4);
    EXPECT_EQ(n.fixes_rejected, 1u);
}

TEST(Nav, TiltFromGravity)
{
    nav_t n;
    nav_init(&n);
    // 10 deg nose-up pitch at rest: f = [g sin(th), 0, -g cos(th)]
    const float th = static_cast<float>(10.0 * M_PI / 180.0);
    const float f[3] = {9.80665f * std::sin(th), 0.0f, -9.80665f * std::cos(th)};
    nav_predict(&n, 5000, f, kNoRate);
    nav_output_t o;
    nav_get_output(&n, 5000, &o);
    EXPECT_NEAR(o.pitch_deg, 10.0f, 1e-3f);
    EXPECT_NEAR(o.roll_deg, 0.0f, 1e-3f);
    float lin[3];
    nav_linear_accel(&n, lin);
    for (float v : lin) EXPECT_NEAR(v, 0.0f, 1e-5f);
}

}  // namespace

namespace {

// Straight drive north from 45 N at speed u(t): 1 Hz fixes exactly on the truth (no latency).
struct NorthDrive {
    nav_t n;
    uint64_t t = 1000000;
    double north_m = 0.0, u = 10.0;
    bool gnss = true;
    double lat() const { return 45.0 + north_m / 111132.95; }
    void epochs(int count, double accel, const float *rate = nullptr, const float *f_extra = nullptr)
    {
        for (int i = 0; i < count; i++) {
            const float a = static_cast<float>(nav_fixtures::straight_step(t, u, north_m, accel));
            float f[3] = {a, 0.0f, -9.80665f};
            if (f_extra != nullptr) {
                for (int k = 0; k < 3; k++) {
                    f[k] += f_extra[k];
                }
            }
            nav_predict(&n, t, f, rate != nullptr ? rate : kNoRate);
            if (gnss && (t / 5000) % 200 == 0) {
                gnss_fix_t fx = fix_at(t, lat(), -73.0, static_cast<float>(u), 0.0f);
                fx.course_valid = u > 0.1;
                (void)nav_gnss_update(&n, &fx);
            }
        }
    }
};

}  // namespace

TEST(NavEkf, MultipathJumpIsGatedAndCounted)
{
    NorthDrive d;
    align_at(&d.n, &d.t, 45.0, -73.0, 10.0f, 0.0f);
    d.epochs(200 * 20, 0.0);
    ASSERT_EQ(d.n.stats.pos_gated, 0u);
    gnss_fix_t bad = fix_at(d.t, d.lat() + 150.0 / 111132.95, -73.0, 10.0f, 0.0f);
    bad.course_valid = true;
    EXPECT_EQ(nav_gnss_update(&d.n, &bad), IBB_ERANGE);
    EXPECT_EQ(d.n.stats.pos_gated, 1u);
    nav_output_t o;
    nav_get_output(&d.n, d.t, &o);
    EXPECT_NEAR((o.lat_deg - d.lat()) * 111132.95, 0.0, 1.0) << "the jump must not be absorbed";
    // a receiver that stays 150 m off for longer than pos_reject_reset fixes is believed in the end
    // (driving on between them: the offset fixes agree with each other at the reported speed, which
    // a run must do before it resets the position)
    d.gnss = false;
    for (unsigned i = 0; i < d.n.cfg.pos_reject_reset; i++) {
        d.epochs(200, 0.0);
        bad = fix_at(d.t, d.lat() + 150.0 / 111132.95, -73.0, 10.0f, 0.0f);
        (void)nav_gnss_update(&d.n, &bad);
    }
    EXPECT_EQ(d.n.stats.pos_resets, 1u);
}

TEST(NavEkf, CorruptSamplesAreSkippedAndADivergedFilterRealigns)
{
    NorthDrive d;
    align_at(&d.n, &d.t, 45.0, -73.0, 10.0f, 0.0f);
    d.epochs(200 * 5, 0.0);
    const float nan_f[3] = {NAN, 0.0f, 0.0f};
    d.epochs(1, 0.0, nullptr, nan_f);
    EXPECT_EQ(d.n.stats.bad_samples, 1u);
    EXPECT_TRUE(d.n.aligned && d.n.healthy);
    // a finite but absurd sample (a saturated, mis-scaled bus read) throws the velocity to 5 km/s
    const float huge_f[3] = {1.0e6f, 0.0f, 0.0f};
    d.epochs(1, 0.0, nullptr, huge_f);
    d.epochs(40, 0.0);  // the next aiding step runs the health check
    nav_output_t o;
    nav_get_output(&d.n, d.t, &o);
    EXPECT_FALSE(o.healthy);
    EXPECT_FALSE(o.aligned);
    EXPECT_EQ(d.n.stats.filter_resets, 1u);
    EXPECT_TRUE(std::isfinite(o.lat_deg) && std::isfinite(o.lon_deg) && std::isfinite(o.sigma_h_m));
    // driving on: the tilt comes from the low-passed specific force (after 3 tracker time
    // constants), the heading from the course
    d.epochs(200 * 8, 0.0);
    nav_get_output(&d.n, d.t, &o);
    EXPECT_TRUE(o.aligned);
    EXPECT_TRUE(o.healthy);
    EXPECT_EQ(d.n.stats.alignments, 2u);
    d.epochs(200 * 5, 0.0);
    nav_get_output(&d.n, d.t, &o);
    EXPECT_NEAR((o.lat_deg - d.lat()) * 111132.95, 0.0, 3.0);
}

TEST(NavEkf, StandstillReestimatesTheGyroBiasAndHoldsTheHeading)
{
    NorthDrive d;
    align_at(&d.n, &d.t, 45.0, -73.0, 10.0f, 0.0f);
    const float drift[3] = {0.0f, 0.0f, 0.003f};  // 0.17 deg/s of z bias the alignment did not see
    d.epochs(200 * 10, 0.0, drift);
    d.epochs(200 * 6, -2.0, drift);  // brake to a stop in 5 s
    ASSERT_NEAR(d.u, 0.0, 1e-9);
    const float err0 = std::fabs(d.n.ins.bg[2] - 0.003f);
    d.epochs(200 * 30, 0.0, drift);
    EXPECT_GT(d.n.stats.zupts, 200u);
    const float err1 = std::fabs(d.n.ins.bg[2] - 0.003f);
    EXPECT_LT(err1, 3e-4f);
    EXPECT_LT(err1, 0.2f * err0) << "before the stop " << err0 << " rad/s";
    nav_output_t o1, o2;
    nav_get_output(&d.n, d.t, &o1);
    d.epochs(200 * 10, 0.0, drift);
    nav_get_output(&d.n, d.t, &o2);
    EXPECT_NEAR(o2.yaw_deg, o1.yaw_deg, 0.1f) << "ZARU holds the heading at standstill";
    EXPECT_LT(o2.speed_mps, 0.01f);
}

TEST(NavEkf, ReacquisitionDoesNotJumpTheOutput)
{
    NorthDrive d;
    align_at(&d.n, &d.t, 45.0, -73.0, 10.0f, 0.0f);
    d.epochs(200 * 20, 0.0);
    d.gnss = false;
    const float bias[3] = {0.08f, 0.0f, 0.0f};  // an accelerometer error the filter has not seen
    d.epochs(200 * 30, 0.0, nullptr, bias);
    nav_output_t o;
    nav_get_output(&d.n, d.t, &o);
    const double err_dr = (o.lat_deg - d.lat()) * 111132.95;
    ASSERT_GT(std::fabs(err_dr), 10.0) << "the outage must have built up an error";
    d.gnss = true;
    double prev = err_dr, max_step = 0.0;
    for (int i = 0; i < 200 * 15; i++) {
        d.epochs(1, 0.0, nullptr, bias);
        if (i % 20 == 19) {  // the 10 Hz output
            nav_get_output(&d.n, d.t, &o);
            const double e = (o.lat_deg - d.lat()) * 111132.95;
            max_step = std::max(max_step, std::fabs(e - prev));
            prev = e;
        }
    }
    EXPECT_LT(max_step, 0.2 * std::fabs(err_dr)) << "largest 0.1 s step of the output";
    EXPECT_LT(std::fabs(prev), 2.0) << "converged 15 s after the fix came back";
}

TEST(NavEkf, OutputIsNotCalledGnssWhileItStillShowsTheDeadReckoningError)
{
    // Same outage as above: while the smoothed output is still more than 5 m from where the filter
    // already is, the row must say DR, and GNSS only once the shown position is the receiver's.
    NorthDrive d;
    align_at(&d.n, &d.t, 45.0, -73.0, 10.0f, 0.0f);
    d.epochs(200 * 20, 0.0);
    d.gnss = false;
    const float bias[3] = {0.08f, 0.0f, 0.0f};
    d.epochs(200 * 30, 0.0, nullptr, bias);
    d.gnss = true;
    int gnss_rows = 0, dr_rows_after_fix = 0;
    double worst_gnss_err = 0.0;
    for (int i = 0; i < 200 * 15; i++) {
        d.epochs(1, 0.0, nullptr, bias);
        if (i % 20 == 19) {
            nav_output_t o;
            nav_get_output(&d.n, d.t, &o);
            const double e = std::fabs((o.lat_deg - d.lat()) * 111132.95);
            if (o.state == NAV_STATE_GNSS) {
                gnss_rows++;
                worst_gnss_err = std::max(worst_gnss_err, e);
            } else if (i > 200) {
                dr_rows_after_fix++;
            }
        }
    }
    EXPECT_GT(dr_rows_after_fix, 0) << "the first rows after the fix still show the smoothed-out error";
    EXPECT_GT(gnss_rows, 50) << "and GNSS comes back once it has decayed";
    EXPECT_LT(worst_gnss_err, 5.5) << "no GNSS row further from the truth than the 5 m offset bound (+ fix noise)";
}

// The mean latency. A receiver at 9600 baud reports its fix epoch te at te + 0.35 s: 45 ms before
// its first byte, 0.305 s of sentences. With the driver's burst time (gnss_fix_t.burst_us) the
// navigator takes 0.045 + 0.305 s and its position sits on the truth; without one (every sentence
// in one read, as in an imported log) it takes gnss_latency_s, 0.30 s, and lags 0.05 s x 20 m/s =
// 1 m along track.
namespace {

double lag_after_drive(uint32_t burst_us, float *latency_s)
{
    nav_t n;
    nav_init(&n); // the default configuration: gnss_out_delay_s 0.045, gnss_latency_s 0.30
    uint64_t t = 1000000;
    for (int i = 0; i < 300; i++) { // 1.5 s at rest for the tilt
        t += 5000;
        nav_predict(&n, t, kLevel, kNoRate);
    }
    const double u = 20.0, lat0 = 45.0;
    double north_m = 0.0;
    const uint64_t t_start = t, latency_us = 350000;
    uint64_t next_fix_us = t_start; // the next fix epoch
    struct { uint64_t te; double north; } queue[2] = {};
    int queued = 0;
    for (int i = 0; i < 200 * 120; i++) {
        t += 5000;
        north_m += u * 0.005;
        nav_predict(&n, t, kLevel, kNoRate);
        if (t >= next_fix_us) {
            queue[queued++] = { t, north_m };
            next_fix_us += 1000000;
        }
        if (queued > 0 && t >= queue[0].te + latency_us) {
            gnss_fix_t f = nav_fixtures::fix_at(t, lat0 + queue[0].north / 111132.95, -73.0, 20.0f, 0.0f);
            const uint64_t tod_ms = 9ull * 3600000 + queue[0].te / 1000;
            f.utc_time = { static_cast<uint8_t>(tod_ms / 3600000), static_cast<uint8_t>(tod_ms / 60000 % 60),
                           static_cast<uint8_t>(tod_ms / 1000 % 60), static_cast<uint16_t>(tod_ms % 1000), true };
            f.burst_us = burst_us;
            (void)nav_gnss_update(&n, &f);
            queue[0] = queue[1];
            queued--;
        }
    }
    EXPECT_TRUE(n.aligned);
    *latency_s = n.latency_s;
    nav_output_t o;
    nav_get_output(&n, t, &o);
    return north_m - (o.lat_deg - lat0) * 111132.95;
}

}  // namespace

TEST(NavLatency, TheMeanLatencyIsTheOutputDelayPlusTheMeasuredTransmission)
{
    float lat_s = 0.0f;
    const double lag = lag_after_drive(305000u, &lat_s);
    EXPECT_NEAR(lat_s, 0.35f, 1e-4f);
    EXPECT_NEAR(lag, 0.0, 0.25);
    const double lag_unknown = lag_after_drive(0u, &lat_s);
    EXPECT_NEAR(lat_s, 0.30f, 1e-6f);
    EXPECT_NEAR(lag_unknown, 1.0, 0.25);
}
