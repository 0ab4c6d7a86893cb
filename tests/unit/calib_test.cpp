// Calibration application (paper eq. 4-5) against an Eigen model.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <random>

extern "C" {
#include "calib/calib.h"
}

TEST(Calib, IdentityLeavesSamplesUnchanged)
{
    ibb_triad_cal_t c;
    calib_identity(&c);
    const float in[3] = {1.5f, -9.81f, 0.25f};
    float out[3];
    calib_apply(&c, in, out);
    for (int i = 0; i < 3; i++) EXPECT_FLOAT_EQ(out[i], in[i]);
    EXPECT_EQ(calib_check(&c), 0);
}

TEST(Calib, MatchesEigenModelOfEq5)
{
    std::mt19937 rng(42);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    for (int trial = 0; trial < 200; trial++) {
        ibb_triad_cal_t c;
        for (int i = 0; i < 3; i++) {
            c.sf[i] = static_cast<float>(1.0 + 0.05 * u(rng));
            c.m[i] = static_cast<float>(0.02 * u(rng));
            c.b[i] = static_cast<float>(0.5 * u(rng));
        }
        Eigen::Matrix3d M;
        M << 1, -c.m[2], c.m[1], 0, 1, -c.m[0], 0, 0, 1;
        Eigen::Vector3d sf(c.sf[0], c.sf[1], c.sf[2]), b(c.b[0], c.b[1], c.b[2]);
        Eigen::Vector3d x(10 * u(rng), 10 * u(rng), 10 * u(rng));
        Eigen::Vector3d ref = M * sf.cwiseInverse().asDiagonal() * (x - b);
        const float in[3] = {static_cast<float>(x[0]), static_cast<float>(x[1]), static_cast<float>(x[2])};
        float out[3];
        calib_apply(&c, in, out);
        for (int i = 0; i < 3; i++) EXPECT_NEAR(out[i], ref[i], 2e-5 * (1.0 + std::abs(ref[i])));
    }
}

TEST(Calib, InvertsTheForwardModelOfEq1)
{
    // raw = SF * M^-1 ... the paper's forward model is X~ = SF M X + B with M as in eq. 4 read as the
    // inverse of the correction; here we check eq. 5 inverts X~ = SF M^-1 X + B exactly.
    ibb_triad_cal_t c = {{0.96f, 1.03f, 0.99f}, {0.01f, -0.02f, 0.015f}, {0.3f, -0.1f, 0.2f}};
    Eigen::Matrix3d M;
    M << 1, -c.m[2], c.m[1], 0, 1, -c.m[0], 0, 0, 1;
    Eigen::Vector3d X(0.5, -2.0, -9.7);
    Eigen::Vector3d raw = Eigen::Vector3d(c.sf[0], c.sf[1], c.sf[2]).asDiagonal() * M.inverse() * X +
                          Eigen::Vector3d(c.b[0], c.b[1], c.b[2]);
    const float in[3] = {static_cast<float>(raw[0]), static_cast<float>(raw[1]), static_cast<float>(raw[2])};
    float out[3];
    calib_apply(&c, in, out);
    for (int i = 0; i < 3; i++) EXPECT_NEAR(out[i], X[i], 1e-5);
}

TEST(Calib, CheckRejectsNonsense)
{
    ibb_triad_cal_t c;
    calib_identity(&c);
    c.sf[1] = 0.0f;
    EXPECT_EQ(calib_check(&c), -4);
    calib_identity(&c);
    c.b[2] = NAN;
    EXPECT_EQ(calib_check(&c), -4);
}
