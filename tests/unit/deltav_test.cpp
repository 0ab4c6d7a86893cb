// Delta-V trigger (firmware/collision/deltav.c) against analytic pulses.
// A half-sine pulse a(t) = -A sin(pi t / T) on [0, T] changes the velocity by -2 A T / pi.
#include <gtest/gtest.h>

#include <algorithm>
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

// ------------------------------------------------------ real sample intervals (drop-epochs) ----
// A rectangular pulse of -50 m/s^2 for 100 ms (20 samples at 5 ms) is a delta-V of exactly
// 50 * 0.1 = 5 m/s = 18 km/h. The samples come with their timestamps; some are missing.

namespace {

struct Timed {
    uint64_t t_us;
    float a_lon;
};

// 1 s of zeros, the pulse on [1.0 s, 1.1 s) at 5 ms, 1 s of zeros; `drop` says which pulse
// samples (0..19) never arrive (the epoch did not run).
std::vector<Timed> rect_pulse(const std::vector<int> &drop, uint64_t extra_gap_us = 0, int gap_at = -1)
{
    std::vector<Timed> s;
    uint64_t t = 0;
    for (int i = 0; i < 200; i++, t += 5000) s.push_back({ t, 0.0f });
    for (int i = 0; i < 20; i++, t += 5000) {
        if (i == gap_at) t += extra_gap_us;
        if (std::find(drop.begin(), drop.end(), i) == drop.end()) s.push_back({ t, -50.0f });
    }
    for (int i = 0; i < 200; i++, t += 5000) s.push_back({ t, 0.0f });
    return s;
}

std::vector<deltav_event_t> run_timed(const std::vector<Timed> &s, float max_gap_ms = 50.0f)
{
    deltav_config_t c;
    deltav_config_default(&c, kHz);
    c.max_gap_ms = max_gap_ms;
    deltav_t d;
    EXPECT_EQ(deltav_init(&d, &c), 0);
    std::vector<deltav_event_t> ev;
    for (const Timed &x : s) {
        bool trig = false;
        deltav_event_t e;
        if (deltav_update(&d, x.t_us, x.a_lon, 0.0f, false, &trig, &e) == 1) ev.push_back(e);
    }
    return ev;
}

} // namespace

TEST(DeltaVIntervals, EveryEpochPresentGivesTheExactDeltaV)
{
    std::vector<deltav_event_t> ev = run_timed(rect_pulse({}));
    ASSERT_EQ(ev.size(), 1u);
    EXPECT_NEAR(ev[0].dv_lon_kmh, -18.0f, 0.01f);
    EXPECT_EQ(ev[0].gaps, 0u);
}

TEST(DeltaVIntervals, MissedEpochsAreBridgedByTheNextSample)
{
    // 4 of the 20 pulse samples missing (20 %): the sample after each missing one stands for 10 ms.
    // The pulse's last sample (19) is present, so the whole 100 ms is covered: still 18 km/h.
    std::vector<deltav_event_t> ev = run_timed(rect_pulse({ 2, 7, 11, 16 }));
    ASSERT_EQ(ev.size(), 1u);
    EXPECT_NEAR(ev[0].dv_lon_kmh, -18.0f, 0.01f);
    EXPECT_EQ(ev[0].gaps, 0u);
    // the old fixed 1/epoch_hz per sample (max_gap_ms 0) lost their share: 16 * 5 ms * 50 = 4 m/s
    std::vector<deltav_event_t> fixed = run_timed(rect_pulse({ 2, 7, 11, 16 }), 0.0f);
    ASSERT_EQ(fixed.size(), 1u);
    EXPECT_NEAR(fixed[0].dv_lon_kmh, -14.4f, 0.01f);
}

TEST(DeltaVIntervals, AGapLongerThanTheBoundIsNotIntegratedAcrossAndIsFlagged)
{
    // a 60 ms stall before pulse sample 10 (a 65 ms interval > 50 ms): that sample counts one
    // nominal 5 ms, the stall is not filled with its value: 20 samples * 5 ms * 50 = 18 km/h, 1 gap.
    std::vector<deltav_event_t> ev = run_timed(rect_pulse({}, 60000, 10));
    ASSERT_EQ(ev.size(), 1u);
    EXPECT_NEAR(ev[0].dv_lon_kmh, -18.0f, 0.01f);
    EXPECT_EQ(ev[0].gaps, 1u);
    // a 40 ms stall (45 ms interval, inside the bound) is bridged: 19 * 5 ms + 45 ms = 140 ms of
    // -50 m/s^2 = 7 m/s = 25.2 km/h (the next sample holds over the stall)
    std::vector<deltav_event_t> in = run_timed(rect_pulse({}, 40000, 10));
    ASSERT_EQ(in.size(), 1u);
    EXPECT_NEAR(in[0].dv_lon_kmh, -25.2f, 0.01f);
    EXPECT_EQ(in[0].gaps, 0u);
}

TEST(DeltaVIntervals, JitteredTimestampsIntegrateTheRealIntervals)
{
    // intervals alternating 4 ms and 6 ms over the pulse (a late epoch then an early one)
    std::vector<Timed> s;
    uint64_t t = 0;
    for (int i = 0; i < 200; i++, t += 5000) s.push_back({ t, 0.0f });
    t = s.back().t_us; // each pulse interval counts from the previous sample
    double want = 0.0;
    for (int i = 0; i < 20; i++) {
        const uint64_t dt = (i % 2) ? 6000u : 4000u;
        t += dt;
        s.push_back({ t, -50.0f });
        want += 50.0 * static_cast<double>(dt) * 1e-6 * 3.6;
    }
    for (int i = 0; i < 200; i++) s.push_back({ t += 5000, 0.0f });
    std::vector<deltav_event_t> ev = run_timed(s);
    ASSERT_EQ(ev.size(), 1u);
    EXPECT_NEAR(ev[0].dv_lon_kmh, -want, 0.01); // 100 ms in all: 18 km/h
    EXPECT_NEAR(want, 18.0, 1e-9);
}
