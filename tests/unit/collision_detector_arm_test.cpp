// The detector as the ARM images build it (IBB_DETECTOR_PAPER 0, cmake/flags.cmake: the delta-V
// rule only): it refuses the paper mode, and in delta-V mode it reports what the full detector
// (both rules, linked from the firmware library) reports, epoch for epoch, on pulses, shocks, a
// free fall and random noise. detector.c is compiled a second time here under other names.
#include <gtest/gtest.h>

#include <cstddef>
#include <cstring>
#include <random>
#include <vector>

extern "C" {
#include "collision/detector.h"
#include "hal/err.h"

#define IBB_DETECTOR_PAPER 0
#define detector_mode_str arm_detector_mode_str
#define detector_mode_parse arm_detector_mode_parse
#define detector_config_default arm_detector_config_default
#define detector_init arm_detector_init
#define detector_number_preview arm_detector_number_preview
#define detector_update arm_detector_update
#include "../../firmware/collision/detector.c"
#undef detector_mode_str
#undef detector_mode_parse
#undef detector_config_default
#undef detector_init
#undef detector_number_preview
#undef detector_update
}

namespace {

constexpr float kG = 9.80665f;

TEST(CollisionDetectorArm, RefusesThePaperRule)
{
    detector_config_t c;
    arm_detector_config_default(&c, 200.0f);
    c.mode = DETECTOR_PAPER;
    detector_t d;
    deltav_t dv;
    EXPECT_EQ(arm_detector_init(&d, &c, &dv), IBB_ENOTSUP);
    c.mode = DETECTOR_DELTA_V;
    EXPECT_EQ(arm_detector_init(&d, &c, &dv), IBB_OK);
}

TEST(CollisionDetectorArm, DeltaVModeReportsWhatTheFullDetectorReports)
{
    detector_config_t c;
    detector_config_default(&c, 200.0f);
    detector_t full, arm;
    deltav_t dv_full, dv_arm;
    ASSERT_EQ(detector_init(&full, &c, &dv_full), IBB_OK);
    ASSERT_EQ(arm_detector_init(&arm, &c, &dv_arm), IBB_OK);
    std::mt19937 rng(11);
    std::normal_distribution<float> noise(0.0f, 0.3f);
    int events = 0, vetoed = 0;
    uint64_t t = 0;
    for (int k = 0; k < 60000; k++) {
        detector_input_t x{};
        x.t_us = t;
        const int phase = k % 6000;
        float ax = noise(rng), ay = noise(rng);
        if (phase >= 1000 && phase < 1020) ax += -5.0f * kG;                        // crash pulse
        if (phase >= 2000 && phase < 2004) ay += (phase % 2 ? 8.0f : -8.0f) * kG;  // symmetric shock
        if (phase >= 3000 && phase < 3300) ax += -0.6f * kG;                        // braking
        const bool falling = phase >= 4000 && phase < 4030;                         // dropped unit
        if (phase >= 4030 && phase < 4036) ax += -12.0f * kG;                       // and its landing
        x.lin_acc_mps2[0] = ax;
        x.lin_acc_mps2[1] = ay;
        x.lin_acc_mps2[2] = noise(rng);
        x.specific_force_mps2 = falling ? 0.5f : kG;
        x.yaw_rate_rads = 0.2f * noise(rng);
        x.speed_mps = 12.0f;
        x.clipped = phase == 1005;
        detector_status_t s1, s2;
        deltav_event_t e1, e2;
        std::memset(&e1, 0, sizeof(e1));
        std::memset(&e2, 0, sizeof(e2));
        const int r1 = detector_update(&full, &x, &s1, &e1);
        const int r2 = arm_detector_update(&arm, &x, &s2, &e2);
        ASSERT_EQ(r1, r2) << k;
        ASSERT_EQ(s1.measuring, s2.measuring) << k;
        ASSERT_EQ(s1.t0_now, s2.t0_now) << k;
        ASSERT_EQ(s1.triggered_now, s2.triggered_now) << k;
        if (r1 == 1) {
            events++;
            // every field (not the tail padding)
            ASSERT_EQ(std::memcmp(&e1, &e2, offsetof(deltav_event_t, reserved) + 1u), 0) << k;
        }
        t += 5000;
    }
    vetoed = (int)arm.vetoed;
    EXPECT_EQ(full.vetoed, arm.vetoed);
    EXPECT_GE(events, 10); // one crash per 30 s cycle
    EXPECT_GE(vetoed, 1);  // the dropped unit's landing
}

} // namespace
