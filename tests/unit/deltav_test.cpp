// Delta-V trigger (firmware/collision/deltav.c) against analytic pulses.
// A half-sine pulse a(t) = -A sin(pi t / T) on [0, T] changes the velocity by -2 A T / pi.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

extern "C" {
#include "collision/deltav.h"
}

namespace {

constexpr float kHz = 200.0f;

struct PulseRun {
    std::vector<deltav_event_t> events;
    std::vector<uint64_t> trigger_us;
};

// Feed samples (lon, lat) starting at t = 1 s, each 5 ms, padded with 1 s of zeros before and after.
PulseRun feed(const std::vector<float> &lon, const std::vector<float> &lat, const deltav_config_t *cfg = nullptr)
{
    deltav_config_t c;
    deltav_config_default(&c, kHz);
    if (cfg) c = *cfg;
    deltav_t d;
    EXPECT_EQ(deltav_init(&d, &c), 0);
    PulseRun r;
    uint64_t t = 0;
    auto step = [&](float a_lon, float a_lat) {
        bool trig = false;
        deltav_event_t ev;
        if (deltav_update(&d, t, a_lon, a_lat, false, &trig, &ev) == 1) r.events.push_back(ev);
        if (trig) r.trigger_us.push_back(t);
        t += 5000;
    };
    for (int i = 0; i < 200; i++) step(0, 0);
    for (size_t i = 0; i < lon.size(); i++) step(lon[i], lat.empty() ? 0.0f : lat[i]);
    for (int i = 0; i < 400; i++) step(0, 0);
    return r;
}

std::vector<float> half_sine(float dv_kmh, float dur_s, float sign = -1.0f)
{
    const float dv = dv_kmh / 3.6f;
    const float A = dv * static_cast<float>(M_PI) / (2.0f * dur_s);
    const int n = static_cast<int>(std::lround(dur_s * kHz));
    std::vector<float> a(n);
    for (int i = 0; i < n; i++) {
        const float tm = (static_cast<float>(i) + 0.5f) / kHz;  // midpoint rule
        a[i] = sign * A * std::sin(static_cast<float>(M_PI) * tm / dur_s);
    }
    return a;
}

TEST(DeltaV, FrontalPulseOf12KmhIsOneEventWithItsDeltaV)
{
    PulseRun r = feed(half_sine(12.0f, 0.100f), {});
    ASSERT_EQ(r.events.size(), 1u);
    const deltav_event_t &e = r.events[0];
    EXPECT_NEAR(e.dv_lon_kmh, -12.0f, 0.12f);  // within 1 %
    EXPECT_NEAR(e.dv_lat_kmh, 0.0f, 1e-3f);
    EXPECT_NEAR(e.max_dv_kmh, 12.0f, 0.12f);
    EXPECT_EQ(e.event_no, 1u);
    EXPECT_EQ(e.crash_no, 1u);
    EXPECT_LT(e.since_prev_s, 0.0f);
    // Time zero is within the first 20 ms of the pulse (which starts at t = 1 s).
    EXPECT_GE(e.t0_us, 1000000u);
    EXPECT_LE(e.t0_us, 1020000u);
    // The trigger fired on the epoch the 8 km/h threshold was crossed, inside the pulse.
    ASSERT_EQ(r.trigger_us.size(), 1u);
    EXPECT_EQ(e.trigger_us, r.trigger_us[0]);
    EXPECT_GT(e.trigger_us, 1000000u);
    EXPECT_LT(e.trigger_us, 1100000u);
    // Maximum at the end of the pulse (~100 ms after t0), reported within a few ms.
    EXPECT_NEAR(e.max_dv_ms, 100.0f - static_cast<float>(e.t0_us - 1000000u) / 1000.0f, 10.0f);
}

TEST(DeltaV, PulseRecordIsTheCumulativeDeltaVEvery10ms)
{
    PulseRun r = feed(half_sine(20.0f, 0.120f), {});
    ASSERT_EQ(r.events.size(), 1u);
    const deltav_event_t &e = r.events[0];
    const double t0_s = static_cast<double>(e.t0_us) * 1e-6 - 1.0;  // relative to pulse start
    const double dv = 20.0, T = 0.120;
    for (unsigned k = 0; k < DELTAV_PULSE_LEN; k++) {
        // analytic cumulative delta-V from the pulse start to t0 + 10 k ms, minus nothing before t0
        double t = t0_s + 0.010 * k + 0.005;  // sample covers the epoch that ends at this time
        double cum = t >= T ? dv : dv * 0.5 * (1.0 - std::cos(M_PI * std::max(0.0, t) / T));
        EXPECT_NEAR(-e.pulse_lon_kmh[k], cum, 1.0) << "k=" << k;
    }
    EXPECT_NEAR(e.pulse_lon_kmh[DELTAV_PULSE_LEN - 1], -20.0f, 0.25f);
}

TEST(DeltaV, LateralImpactIsLateral)
{
    std::vector<float> zero(20, 0.0f);
    auto lat = half_sine(10.0f, 0.080f, +1.0f);
    std::vector<float> lon(lat.size(), 0.0f);
    PulseRun r = feed(lon, lat);
    ASSERT_EQ(r.events.size(), 1u);
    EXPECT_NEAR(r.events[0].dv_lat_kmh, 10.0f, 0.15f);
    EXPECT_NEAR(r.events[0].dv_lon_kmh, 0.0f, 1e-3f);
}

TEST(DeltaV, BelowTriggerIsNoEvent)
{
    PulseRun r = feed(half_sine(6.0f, 0.100f), {});
    EXPECT_TRUE(r.events.empty());
    EXPECT_TRUE(r.trigger_us.empty());
}

TEST(DeltaV, SlowDeltaVOutsideTheWindowIsNoEvent)
{
    // 10 km/h spread over 600 ms: never 8 km/h within 150 ms.
    PulseRun r = feed(half_sine(10.0f, 0.600f), {});
    EXPECT_TRUE(r.events.empty());
}

TEST(DeltaV, OneGBrakingNeverArms)
{
    // 1 g of deceleration adds 0.706 km/h per 20 ms: below the 0.8 km/h time-zero threshold.
    std::vector<float> brake(400, -9.80665f);
    PulseRun r = feed(brake, {});
    EXPECT_TRUE(r.events.empty());
}

TEST(DeltaV, SymmetricShockHasNoNetDeltaV)
{
    // A pothole-like +-30 m/s^2 full sine over 40 ms: large peaks, zero net delta-V.
    std::vector<float> a(8);
    for (int i = 0; i < 8; i++) a[i] = 30.0f * std::sin(2.0f * static_cast<float>(M_PI) * (i + 0.5f) / 8.0f);
    PulseRun r = feed(a, {});
    EXPECT_TRUE(r.events.empty());
}

TEST(DeltaV, TwoImpactsWithin5sAreOneCrash)
{
    auto p = half_sine(12.0f, 0.100f);
    std::vector<float> two = p;
    two.insert(two.end(), 400, 0.0f);  // 2 s apart
    two.insert(two.end(), p.begin(), p.end());
    two.insert(two.end(), 1400, 0.0f);  // 7 s later
    two.insert(two.end(), p.begin(), p.end());
    PulseRun r = feed(two, {});
    ASSERT_EQ(r.events.size(), 3u);
    EXPECT_EQ(r.events[0].crash_no, 1u);
    EXPECT_EQ(r.events[1].crash_no, 1u);
    EXPECT_EQ(r.events[2].crash_no, 2u);
    EXPECT_EQ(r.events[2].event_no, 3u);
    EXPECT_NEAR(r.events[1].since_prev_s, 2.1f, 0.05f);
}

TEST(DeltaV, LowSpeedSettingCatchesA5KmhPulse)
{
    deltav_config_t c;
    deltav_config_default(&c, kHz);
    c.trigger_kmh = 5.0f;
    PulseRun r = feed(half_sine(6.0f, 0.100f), {}, &c);
    ASSERT_EQ(r.events.size(), 1u);
    EXPECT_NEAR(r.events[0].dv_lon_kmh, -6.0f, 0.1f);
}

TEST(DeltaV, NonFiniteInputDoesNotPoison)
{
    std::vector<float> a = half_sine(12.0f, 0.100f);
    a.insert(a.begin(), NAN);
    PulseRun r = feed(a, {});
    ASSERT_EQ(r.events.size(), 1u);
    EXPECT_TRUE(std::isfinite(r.events[0].dv_lon_kmh));
}

TEST(DeltaV, RejectsBadConfig)
{
    deltav_config_t c;
    deltav_config_default(&c, kHz);
    c.trigger_window_ms = 1000.0f;  // 200 epochs > ring
    deltav_t d;
    EXPECT_EQ(deltav_init(&d, &c), -4);
}

}  // namespace
