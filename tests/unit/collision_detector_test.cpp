// Collision detector facade (firmware/collision/detector.c) and the paper's rule (paper.c) against
// analytic inputs: pulses with known delta-V, symmetric shocks, steady braking, free fall.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

extern "C" {
#include "collision/detector.h"
#include "collision/paper.h"
#include "hal/err.h"
}

namespace {

constexpr float kHz = 200.0f;
constexpr float kG = 9.80665f;
constexpr float kPi = 3.14159265f;

struct Sample {
    float a[3];
    float yaw_rads = 0.0f;
    float speed_mps = 10.0f;
    float f_mps2 = kG;  // |specific force|
};

struct DetRun {
    std::vector<deltav_event_t> events;
    std::vector<uint64_t> trig_us, t0_us;
};

DetRun feed(const std::vector<Sample> &in, const detector_config_t *cfg = nullptr)
{
    detector_config_t c;
    detector_config_default(&c, kHz);
    if (cfg) c = *cfg;
    detector_t d;
    deltav_t dv;
    EXPECT_EQ(detector_init(&d, &c, &dv), 0);
    DetRun r;
    uint64_t t = 0;
    auto step = [&](const Sample &s) {
        detector_input_t x{};
        x.t_us = t;
        for (int i = 0; i < 3; i++) x.lin_acc_mps2[i] = s.a[i];
        x.specific_force_mps2 = s.f_mps2;
        x.yaw_rate_rads = s.yaw_rads;
        x.speed_mps = s.speed_mps;
        detector_status_t st;
        deltav_event_t ev;
        if (detector_update(&d, &x, &st, &ev) == 1) r.events.push_back(ev);
        if (st.triggered_now) r.trig_us.push_back(t);
        if (st.t0_now) r.t0_us.push_back(t);
        t += 5000;
    };
    const Sample quiet{{0, 0, 0}};
    for (int i = 0; i < 400; i++) step(quiet);
    for (const auto &s : in) step(s);
    for (int i = 0; i < 600; i++) step(quiet);
    return r;
}

// Haversine pulse of delta-V dv_kmh over dur_s along unit direction (ux, uy), midpoint samples.
std::vector<Sample> pulse(float dv_kmh, float dur_s, float ux, float uy)
{
    const float A = 2.0f * (dv_kmh / 3.6f) / dur_s;
    const int n = static_cast<int>(std::lround(dur_s * kHz));
    std::vector<Sample> v(n);
    for (int i = 0; i < n; i++) {
        const float s = std::sin(kPi * (i + 0.5f) / n);
        v[i] = Sample{{A * s * s * ux, A * s * s * uy, 0.0f}};
    }
    return v;
}

float kmh_crossed_at(float dv_kmh, float dur_s, float thr_kmh)
{
    // time (s after the pulse start) at which the haversine's cumulative delta-V reaches thr
    for (float t = 0; t < dur_s; t += 1e-5f) {
        const float c = dv_kmh * (t / dur_s - std::sin(2.0f * kPi * t / dur_s) / (2.0f * kPi));
        if (c >= thr_kmh) return t;
    }
    return dur_s;
}

TEST(CollisionDetector, ObliqueImpactTriggersOnTheResultant)
{
    // Part 563 setting (8 km/h). 8.5 km/h from 45 degrees: 6.0 km/h per axis, below 8 on either
    // axis; the resultant is 8.5.
    detector_config_t c;
    detector_config_default(&c, kHz);
    c.deltav.trigger_kmh = 8.0f;
    auto p = pulse(8.5f, 0.100f, -0.70710678f, 0.70710678f);
    DetRun r = feed(p, &c);
    ASSERT_EQ(r.events.size(), 1u);
    EXPECT_NEAR(r.events[0].max_dv_kmh, 8.5f, 0.15f);
    EXPECT_NEAR(r.events[0].dv_lon_kmh, -6.01f, 0.1f);
    EXPECT_NEAR(r.events[0].dv_lat_kmh, 6.01f, 0.1f);
    EXPECT_EQ(r.events[0].tier, 0u);
    EXPECT_EQ(r.events[0].mode, DETECTOR_DELTA_V);
    EXPECT_EQ(r.events[0].event_no, 1u);
    EXPECT_EQ(r.events[0].crash_no, 1u);
    c.deltav.resultant = false;  // per-axis Part 563 rule: missed
    EXPECT_TRUE(feed(p, &c).events.empty());
}

TEST(CollisionDetector, LowSpeedTierAndLatencyWithinOneEpochOfTheCrossing)
{
    for (float dv : {5.0f, 6.5f}) {
        for (float dur : {0.050f, 0.150f}) {
            DetRun r = feed(pulse(dv, dur, -1.0f, 0.0f));
            ASSERT_EQ(r.events.size(), 1u) << dv << " " << dur;
            EXPECT_EQ(r.events[0].tier, 1u);
            ASSERT_EQ(r.trig_us.size(), 1u);
            // Pulse starts at epoch 400 (t = 2 s). The decision epoch is the first whose
            // cumulative sum reaches 4.5 km/h; samples are midpoints of 5 ms epochs, so the
            // decision comes at most one epoch after the analytic crossing.
            const double t_cross = 2.0 + static_cast<double>(kmh_crossed_at(dv, dur, 4.5f));
            const double t_trig = r.trig_us[0] * 1e-6;
            EXPECT_GE(t_trig, t_cross - 0.0051) << dv << " " << dur;
            EXPECT_LE(t_trig, t_cross + 0.0051) << dv << " " << dur;
        }
    }
}

TEST(CollisionDetector, FourKmhIsNotAnEvent)
{
    DetRun r = feed(pulse(4.0f, 0.080f, -1.0f, 0.0f));
    EXPECT_TRUE(r.events.empty());
}

TEST(CollisionDetector, Part563SettingIgnoresTheLowBand)
{
    detector_config_t c;
    detector_config_default(&c, kHz);
    c.deltav.trigger_kmh = 8.0f;
    EXPECT_TRUE(feed(pulse(7.0f, 0.1f, -1.0f, 0.0f), &c).events.empty());
    DetRun r = feed(pulse(9.0f, 0.1f, -1.0f, 0.0f), &c);
    ASSERT_EQ(r.events.size(), 1u);
    EXPECT_EQ(r.events[0].tier, 0u);
}

TEST(CollisionDetector, SteadyBrakingDoesNotAddToAShock)
{
    // 0.95 g braking for 3 s with a 2.5 g, 13 Hz pothole ring in the middle (first lobe with the
    // braking): the ring arms time zero, the baseline takes the braking out, no 4.5 km/h net change.
    std::vector<Sample> v;
    for (int i = 0; i < 600; i++) {
        float a = -0.95f * kG;
        const float t = (i - 300) / kHz;
        if (t >= 0.0f && t < 0.3f) {
            const float tr = 0.010f, w = 2.0f * kPi * 13.0f;
            a -= 2.5f * kG * (t / tr) * std::exp(1.0f - t / tr) * std::cos(w * t);
        }
        v.push_back(Sample{{a, 0.0f, 0.0f}});
    }
    DetRun r = feed(v);
    EXPECT_TRUE(r.events.empty());
    EXPECT_FALSE(r.t0_us.empty()) << "the ring does arm time zero (the rejection is the baseline)";
    // A real 6 km/h impact during the same braking is still detected, with its own delta-V
    // (the braking's 0.95 g is not counted).
    auto p = pulse(6.0f, 0.100f, -1.0f, 0.0f);
    for (size_t i = 0; i < p.size(); i++) v[300 + i].a[0] += p[i].a[0];
    DetRun r2 = feed(v);
    ASSERT_EQ(r2.events.size(), 1u);
    EXPECT_NEAR(r2.events[0].max_dv_kmh, 6.0f, 1.0f);
}

TEST(CollisionDetector, SymmetricKnockClippedAt8gIsNoEvent)
{
    std::vector<Sample> v;
    for (int i = 0; i < 60; i++) {
        const float t = i / kHz, tr = 0.003f, w = 2.0f * kPi * 70.0f;
        float a = 30.0f * kG * (t / tr) * std::exp(1.0f - t / tr) * std::sin(w * t);
        a = std::fmax(-8.0f * kG, std::fmin(8.0f * kG, a));
        v.push_back(Sample{{a, 0.0f, 0.0f}});
    }
    EXPECT_TRUE(feed(v).events.empty());
}

TEST(CollisionDetector, FreeFallVetoesADroppedUnit)
{
    // 0.3 s of free fall (|f| ~ 0), then a 10 km/h one-sided impact: vetoed; the same impact
    // without the fall is an event.
    std::vector<Sample> v;
    for (int i = 0; i < 60; i++) v.push_back(Sample{{0, 0, kG}, 0, 0, 0.2f});
    auto p = pulse(10.0f, 0.03f, -1.0f, 0.0f);
    v.insert(v.end(), p.begin(), p.end());
    detector_config_t c;
    detector_config_default(&c, kHz);
    detector_t d;
    deltav_t dv;
    ASSERT_EQ(detector_init(&d, &c, &dv), 0);
    DetRun r = feed(v);
    EXPECT_TRUE(r.events.empty());
    EXPECT_FALSE(feed(p).events.empty());
}

TEST(CollisionDetector, PaperModeEventNumbersAndTimes)
{
    detector_config_t c;
    detector_config_default(&c, kHz);
    c.mode = DETECTOR_PAPER;
    // 4 m/s^2 at t = 2 s for 50 ms, then a 30 deg/s yaw at 1 m/s (30 deg/m) 100 ms later.
    std::vector<Sample> v;
    for (int i = 0; i < 10; i++) v.push_back(Sample{{-4.0f, 0, 0}, 0.0f, 1.0f});
    for (int i = 0; i < 10; i++) v.push_back(Sample{{0, 0, 0}, 0.0f, 1.0f});
    v.push_back(Sample{{0, 0, 0}, 30.0f / 57.29578f, 1.0f});
    DetRun r = feed(v, &c);
    ASSERT_EQ(r.events.size(), 1u);
    EXPECT_EQ(r.events[0].mode, DETECTOR_PAPER);
    EXPECT_EQ(r.events[0].t0_us, 2000000u);
    EXPECT_EQ(r.events[0].trigger_us, 2000000u + 20u * 5000u);
    ASSERT_FALSE(r.t0_us.empty());
    EXPECT_EQ(r.t0_us[0], 2000000u);
}

TEST(PaperRule, CurvatureIsDegreesPerMetreWithAFloorOnTheSpeed)
{
    EXPECT_NEAR(paper_curvature_dpm(0.5f, 2.0f, 0.5f), 0.5f * 57.29578f / 2.0f, 1e-3f);
    EXPECT_NEAR(paper_curvature_dpm(-0.5f, 2.0f, 0.5f), 0.5f * 57.29578f / 2.0f, 1e-3f);
    EXPECT_NEAR(paper_curvature_dpm(0.1f, 0.0f, 0.5f), 0.1f * 57.29578f / 0.5f, 1e-3f);
    EXPECT_NEAR(paper_curvature_dpm(0.1f, NAN, 0.5f), 0.1f * 57.29578f / 0.5f, 1e-3f);
}

TEST(PaperRule, BothStepsAreNeededWithinTheConfirmWindow)
{
    paper_config_t c;
    paper_config_default(&c, kHz);
    paper_t p;
    ASSERT_EQ(paper_init(&p, &c), 0);
    const float acc_hi[3] = {3.0f, 2.5f, 0.0f};  // norm 3.905 > 3.7
    const float acc_lo[3] = {3.0f, 2.0f, 0.0f};  // norm 3.606 < 3.7
    const float zero[3] = {0, 0, 0};
    uint64_t s1 = 0, t = 0;
    // curvature alone: 20 deg/s at 1 m/s = 20 deg/m, no acceleration -> nothing
    for (int i = 0; i < 50; i++, t += 5000) EXPECT_EQ(paper_update(&p, t, acc_lo, 20.0f / 57.29578f, 1.0f, &s1), 0);
    // acceleration alone at 10 m/s with 20 deg/s: 2 deg/m -> nothing
    for (int i = 0; i < 50; i++, t += 5000) EXPECT_EQ(paper_update(&p, t, acc_hi, 20.0f / 57.29578f, 10.0f, &s1), 0);
    // step 1 now, step 2 after the 500 ms window: nothing
    EXPECT_EQ(paper_update(&p, t, acc_hi, 0.0f, 1.0f, &s1), 0);
    t += 5000;
    for (int i = 0; i < 101; i++, t += 5000) paper_update(&p, t, zero, 0.0f, 1.0f, &s1);
    EXPECT_EQ(paper_update(&p, t, zero, 20.0f / 57.29578f, 1.0f, &s1), 0);
    t += 5000;
    // step 1 then step 2 within the window: detection, reported with the time of step 1
    const uint64_t t1 = t;
    EXPECT_EQ(paper_update(&p, t, acc_hi, 0.0f, 1.0f, &s1), 0);
    t += 5000;
    for (int i = 0; i < 50; i++, t += 5000) paper_update(&p, t, zero, 0.0f, 1.0f, &s1);
    EXPECT_EQ(paper_update(&p, t, zero, 16.0f / 57.29578f, 1.0f, &s1), 1);
    EXPECT_EQ(s1, t1);
    // refractory: silent for 2 s
    t += 5000;
    EXPECT_EQ(paper_update(&p, t, acc_hi, 1.0f, 1.0f, &s1), 0);
}

TEST(CollisionDetector, MultiEventCrashNumbering)
{
    // Three 10 km/h impacts: the second 2 s after the first (same crash), the third 7 s later.
    auto p = pulse(10.0f, 0.1f, -1.0f, 0.0f);
    std::vector<Sample> v = p;
    v.resize(v.size() + 380, Sample{{0, 0, 0}});
    v.insert(v.end(), p.begin(), p.end());
    v.resize(v.size() + 1380, Sample{{0, 0, 0}});
    v.insert(v.end(), p.begin(), p.end());
    DetRun r = feed(v);
    ASSERT_EQ(r.events.size(), 3u);
    EXPECT_EQ(r.events[0].event_no, 1u);
    EXPECT_EQ(r.events[2].event_no, 3u);
    EXPECT_EQ(r.events[0].crash_no, 1u);
    EXPECT_EQ(r.events[1].crash_no, 1u);
    EXPECT_EQ(r.events[2].crash_no, 2u);
    EXPECT_LT(r.events[0].since_prev_s, 0.0f);
    EXPECT_NEAR(r.events[1].since_prev_s, 2.0f, 0.02f);  // 20 + 380 epochs
    EXPECT_NEAR(r.events[2].since_prev_s, 7.0f, 0.02f);  // 20 + 1380 epochs
}

TEST(CollisionDetector, RejectsBadConfiguration)
{
    detector_config_t c;
    detector_config_default(&c, kHz);
    c.mode = static_cast<detector_mode_t>(7);
    detector_t d;
    deltav_t dv;
    EXPECT_EQ(detector_init(&d, &c, &dv), IBB_EINVAL);
    detector_config_default(&c, kHz);
    c.paper.accel_mps2 = -1.0f;
    EXPECT_EQ(detector_init(&d, &c, &dv), IBB_EINVAL);
    detector_config_default(&c, kHz);
    EXPECT_EQ(detector_init(&d, &c, nullptr), IBB_EINVAL);
    EXPECT_EQ(detector_init(&d, &c, &dv), 0);
    detector_mode_t m;
    EXPECT_EQ(detector_mode_parse("paper", &m), 0);
    EXPECT_EQ(m, DETECTOR_PAPER);
    EXPECT_EQ(detector_mode_parse("delta_v", &m), 0);
    EXPECT_EQ(m, DETECTOR_DELTA_V);
    EXPECT_EQ(detector_mode_parse("dv", &m), IBB_EINVAL);
    EXPECT_EQ(detector_mode_parse(nullptr, &m), IBB_EINVAL);
}

}  // namespace
