// Powell's dog leg (Madsen et al. 2004, Alg. 3.21) and the eq. 7 triad fit: known minima,
// finite-difference Jacobians, noise-free recovery, observability of face-only sets, gravity.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cfloat>
#include <cmath>
#include <cstring>
#include <random>
#include <vector>

extern "C" {
#include "calib/calib.h"
#include "calib/calib_fit.h"
#include "calib/calib_session.h"
#include "calib/dogleg.h"
#include "calib/finite_d.h"
#include "calib/gravity.h"
#include "hal/err.h"
}

namespace {

// the solver asks for one residual k (and its Jacobian row) at a time
int rosenbrock(void *, const double *x, int k, double *r, double *J)
{
    const double rr[2] = {10.0 * (x[1] - x[0] * x[0]), 1.0 - x[0]};
    const double JJ[4] = {-20.0 * x[0], 10.0, -1.0, 0.0};
    *r = rr[k];
    if (J) {
        J[0] = JJ[2 * k];
        J[1] = JJ[2 * k + 1];
    }
    return 0;
}

// f(x) = [x0 - 1, x1 - 2, x0 x1 - 2.5]: a residual that cannot vanish (least squares, not roots)
int inconsistent(void *, const double *x, int k, double *r, double *J)
{
    const double rr[3] = {x[0] - 1.0, x[1] - 2.0, x[0] * x[1] - 2.5};
    const double JJ[6] = {1, 0, 0, 1, x[1], x[0]};
    *r = rr[k];
    if (J) {
        J[0] = JJ[2 * k];
        J[1] = JJ[2 * k + 1];
    }
    return 0;
}

int failing(void *, const double *, int, double *, double *) { return IBB_EIO; }

Eigen::Matrix3d misalign(const double m[3])
{
    Eigen::Matrix3d M;
    M << 1, -m[2], m[1], 0, 1, -m[0], 0, 0, 1;
    return M;
}

// raw reading that eq. 5 with (sf, m, b) maps exactly to the true specific force X
Eigen::Vector3d forward(const double sf[3], const double m[3], const double b[3], const Eigen::Vector3d &X)
{
    Eigen::Vector3d d = misalign(m).inverse() * X;
    return Eigen::Vector3d(sf[0] * d[0] + b[0], sf[1] * d[1] + b[1], sf[2] * d[2] + b[2]);
}

std::vector<Eigen::Vector3d> canonical_forces(double g)
{
    std::vector<Eigen::Vector3d> out;
    for (int i = 0; i < CALIB_N_CANONICAL; i++) {
        double d[3];
        calib_canonical_down(i, d);
        out.push_back(-g * Eigen::Vector3d(d[0], d[1], d[2]));
    }
    return out;
}

}  // namespace

TEST(DogLeg, RosenbrockFromTheClassicStart)
{
    dl_options_t o;
    dl_default_options(&o);
    dl_work_t w;
    dl_result_t res;
    double x[2] = {-1.2, 1.0};
    ASSERT_EQ(dl_solve(rosenbrock, nullptr, 2, 2, x, &o, &w, &res), 0);
    EXPECT_NEAR(x[0], 1.0, 1e-10);
    EXPECT_NEAR(x[1], 1.0, 1e-10);
    EXPECT_NE(res.stop, DL_STOP_MAX_ITER);
    EXPECT_LT(res.iterations, 100);
    EXPECT_GT(res.cost0, 1.0);  // F(x0) = 1/2 (4.4^2 + 2.2^2) = 12.1
    EXPECT_NEAR(res.cost0, 12.1, 1e-12);
    // a trust region of 1 from (-1.2, 1) forces steps other than plain Gauss-Newton
    EXPECT_GT(res.sd_steps + res.blend_steps, 0);
    EXPECT_GT(res.gn_steps, 0);
}

TEST(DogLeg, InconsistentLeastSquaresMatchesNormalEquations)
{
    dl_options_t o;
    dl_default_options(&o);
    dl_work_t w;
    dl_result_t res;
    double x[2] = {0.0, 0.0};
    ASSERT_EQ(dl_solve(inconsistent, nullptr, 3, 2, x, &o, &w, &res), 0);
    EXPECT_NE(res.stop, DL_STOP_MAX_ITER) << res.iterations;
    // stationarity J^T f = 0 at the solution, checked independently
    const double r0 = x[0] - 1, r1 = x[1] - 2, r2 = x[0] * x[1] - 2.5;
    // large-residual problem: Gauss-Newton converges only linearly, the radius test ends it
    EXPECT_NEAR(r0 + x[1] * r2, 0.0, 1e-8) << "stop " << res.stop << " after " << res.iterations;
    EXPECT_NEAR(r1 + x[0] * r2, 0.0, 1e-8);
    EXPECT_GT(res.cost, 1e-3);  // the residual does not vanish
}

TEST(DogLeg, BadArgumentsAndCallbackErrors)
{
    dl_options_t o;
    dl_default_options(&o);
    dl_work_t w;
    dl_result_t res;
    double x[2] = {0.0, 0.0};
    EXPECT_EQ(dl_solve(rosenbrock, nullptr, 1, 2, x, &o, &w, &res), IBB_EINVAL);  // n < p
    EXPECT_EQ(dl_solve(rosenbrock, nullptr, DL_MAX_N + 1, 2, x, &o, &w, &res), IBB_EINVAL);
    EXPECT_EQ(dl_solve(nullptr, nullptr, 2, 2, x, &o, &w, &res), IBB_EINVAL);
    double nan_x[2] = {NAN, 0.0};
    EXPECT_EQ(dl_solve(rosenbrock, nullptr, 2, 2, nan_x, &o, &w, &res), IBB_EINVAL);
    EXPECT_EQ(dl_solve(failing, nullptr, 2, 2, x, &o, &w, &res), IBB_EIO);
    o.max_iter = 2;
    double y[2] = {-1.2, 1.0};
    ASSERT_EQ(dl_solve(rosenbrock, nullptr, 2, 2, y, &o, &w, &res), 0);
    EXPECT_EQ(res.stop, DL_STOP_MAX_ITER);
    EXPECT_EQ(res.iterations, 2);
}

TEST(Gravity, SomiglianaValues)
{
    // WGS-84 normal gravity: equator, pole (TR8350.2 table 3.4) and 45 deg (Somigliana by hand)
    EXPECT_NEAR(calib_normal_gravity(0.0, 0.0), 9.7803253359, 1e-9);
    EXPECT_NEAR(calib_normal_gravity(M_PI / 2, 0.0), 9.8321849378, 1e-9);
    const double s2 = 0.5, e2 = (1 / 298.257223563) * (2 - 1 / 298.257223563);
    EXPECT_NEAR(calib_normal_gravity(M_PI / 4, 0.0),
                9.7803253359 * (1 + 0.00193185265241 * s2) / std::sqrt(1 - e2 * s2), 1e-12);
    // free-air gradient about -3.086e-6 s^-2
    const double dg = calib_normal_gravity(M_PI / 4, 1000.0) - calib_normal_gravity(M_PI / 4, 0.0);
    EXPECT_NEAR(dg, -3.086e-3, 0.01e-3);
}

TEST(Gravity, TheSeriesSineMatchesTheLibraryOnEveryLatitude)
{
    // gravity.c sums sin(lat) as a Taylor series: the formula with the C library's sine, every
    // 0.01 deg from pole to pole and at a few heights, must agree to the double's rounding
    const double e2 = (1 / 298.257223563) * (2 - 1 / 298.257223563);
    const double f = 1 / 298.257223563, a = 6378137.0, m = 0.00344978650684;
    double worst = 0.0;
    for (int i = -9000; i <= 9000; i++) {
        const double lat = i * 0.01 * M_PI / 180;
        for (double h : {-400.0, 0.0, 2500.0, 8800.0}) {
            const double s = std::sin(lat), s2 = s * s;
            const double g0 = 9.7803253359 * (1 + 0.00193185265241 * s2) / std::sqrt(1 - e2 * s2);
            const double g = g0 * (1 - 2 / a * (1 + f + m - 2 * f * s2) * h + 3 * h * h / (a * a));
            worst = std::max(worst, std::abs(calib_normal_gravity(lat, h) - g) / g);
        }
    }
    EXPECT_LT(worst, 1e-15);
    // beyond the poles the latitude is clamped
    EXPECT_EQ(calib_normal_gravity(2.0, 0.0), calib_normal_gravity(M_PI / 2, 0.0));
    EXPECT_EQ(calib_normal_gravity(-2.0, 0.0), calib_normal_gravity(M_PI / 2, 0.0));
}

TEST(CalibFit, JacobianMatchesFiniteDifferences)
{
    std::mt19937 rng(7);
    std::normal_distribution<double> n01;
    double v[12][3];
    for (auto &p : v)
        for (double &c : p) c = 9.8 * n01(rng) / std::sqrt(3.0);
    const double z[9] = {1.02, 0.97, 1.01, 0.01, -0.02, 0.015, 0.2, -0.1, 0.3};
    double r[12], J[12 * 9];
    calib_fit_residuals(v, 12, 9.8, z, r, J);
    for (int j = 0; j < 9; j++) {
        double zp[9], zm[9], rp[12], rm[12];
        std::copy(z, z + 9, zp);
        std::copy(z, z + 9, zm);
        const double h = 1e-6;
        zp[j] += h;
        zm[j] -= h;
        calib_fit_residuals(v, 12, 9.8, zp, rp, nullptr);
        calib_fit_residuals(v, 12, 9.8, zm, rm, nullptr);
        for (int k = 0; k < 12; k++) {
            const double fd = (rp[k] - rm[k]) / (2 * h);
            EXPECT_NEAR(J[k * 9 + j], fd, 1e-5 * (1 + std::abs(fd))) << "param " << j << " pose " << k;
        }
    }
}

TEST(CalibFit, RecoversParametersFromNoiseFreeOrientations)
{
    const double g = calib_normal_gravity(45.4946 * M_PI / 180, -7.0);
    const double sf[3] = {1.016589, 0.981164, 1.007043};
    const double m[3] = {-0.008338, 0.007947, 0.006612};
    const double b[3] = {-0.08144, -0.09561, 0.17900};
    // each canonical orientation spun about the vertical does not change the force in the body
    // frame; use all 26
    std::vector<Eigen::Vector3d> F = canonical_forces(g);
    double v[26][3];
    for (int k = 0; k < 26; k++) {
        Eigen::Vector3d raw = forward(sf, m, b, F[k]);
        for (int a = 0; a < 3; a++) v[k][a] = raw[a];
    }
    calib_fit_work_t w;
    calib_fit_result_t res;
    ASSERT_EQ(calib_fit_triad(v, 26, g, nullptr, &w, &res), 0);
    for (int i = 0; i < 3; i++) {
        EXPECT_NEAR(res.zeta[i], sf[i], 1e-9);
        EXPECT_NEAR(res.zeta[3 + i], m[i], 1e-9);
        EXPECT_NEAR(res.zeta[6 + i], b[i], 1e-9);
    }
    EXPECT_GT(res.rms_before, 0.05);  // ~1.6 % scale errors: ~0.1 m/s^2 of norm error
    EXPECT_LT(res.rms_after, 1e-9);
    EXPECT_TRUE(res.obs.ok);
    // the applied float calibration maps every raw pose to gravity's magnitude
    for (int k = 0; k < 26; k++) {
        float in[3] = {(float)v[k][0], (float)v[k][1], (float)v[k][2]}, out[3];
        calib_apply(&res.cal, in, out);
        EXPECT_NEAR(std::sqrt(out[0] * out[0] + out[1] * out[1] + out[2] * out[2]), g, 2e-5);
    }
}

TEST(CalibFit, SigmasMatchTheMonteCarloSpread)
{
    // 18 orientations, 0.1 mg noise on each averaged axis: the reported sigma of each parameter
    // must match the spread of the estimates over 300 noisy repetitions within 25 %
    const double g = 9.80619920;
    const double sf[3] = {1.01, 0.99, 1.005}, m[3] = {0.004, -0.003, 0.006}, b[3] = {0.05, -0.1, 0.2};
    std::vector<Eigen::Vector3d> F = canonical_forces(g);
    std::mt19937 rng(11);
    std::normal_distribution<double> noise(0.0, 0.1e-3 * 9.80665);
    const int reps = 300, n = 18;
    Eigen::MatrixXd est(reps, 9);
    Eigen::VectorXd sig_mean = Eigen::VectorXd::Zero(9);
    calib_fit_work_t w;
    calib_fit_result_t res;
    for (int rep = 0; rep < reps; rep++) {
        double v[n][3];
        for (int k = 0; k < n; k++) {
            Eigen::Vector3d raw = forward(sf, m, b, F[k]);
            for (int a = 0; a < 3; a++) v[k][a] = raw[a] + noise(rng);
        }
        ASSERT_EQ(calib_fit_triad(v, n, g, nullptr, &w, &res), 0);
        for (int j = 0; j < 9; j++) {
            est(rep, j) = res.zeta[j];
            sig_mean[j] += res.sigma[j] / reps;
        }
    }
    for (int j = 0; j < 9; j++) {
        const double mu = est.col(j).mean();
        const double sd = std::sqrt((est.col(j).array() - mu).square().sum() / (reps - 1));
        EXPECT_NEAR(sig_mean[j] / sd, 1.0, 0.25) << calib_param_name(j);
    }
}

TEST(CalibObservability, SixFacesLeaveTheMisalignmentsUndetermined)
{
    std::vector<Eigen::Vector3d> F = canonical_forces(9.8);
    double v[26][3];
    for (int k = 0; k < 26; k++)
        for (int a = 0; a < 3; a++) v[k][a] = F[k][a];
    // faces twice (12 poses: enough in number, not in geometry)
    double faces[12][3];
    for (int k = 0; k < 12; k++)
        for (int a = 0; a < 3; a++) faces[k][a] = v[k % 6][a] * (1.0 + 1e-3 * k);
    calib_observability_t o;
    static calib_obs_work_t ow;
    ASSERT_EQ(calib_check_observability(faces, 12, CALIB_DILUTION_LIMIT, &ow, &o), 0);
    EXPECT_FALSE(o.ok);
    EXPECT_EQ(o.undetermined, (1u << 3) | (1u << 4) | (1u << 5));
    calib_fit_work_t w;
    calib_fit_result_t res;
    EXPECT_EQ(calib_fit_triad(faces, 12, 9.8, nullptr, &w, &res), IBB_ERANGE);
    EXPECT_EQ(res.obs.undetermined, (1u << 3) | (1u << 4) | (1u << 5));

    // one x-y edge settles Mz only
    double fe[13][3];
    for (int k = 0; k < 12; k++)
        for (int a = 0; a < 3; a++) fe[k][a] = faces[k][a];
    for (int a = 0; a < 3; a++) fe[12][a] = v[6][a];  // "+X+Y"
    ASSERT_EQ(calib_check_observability(fe, 13, CALIB_DILUTION_LIMIT, &ow, &o), 0);
    EXPECT_EQ(o.undetermined, (1u << 3) | (1u << 4));

    // suggestions for the faces-only set: every non-face orientation once, and the first three
    // together make the set observable (one per misalignment)
    int sug[26];
    const int ns = calib_suggest(faces, 12, 0x3Fu, &ow, sug, 26);
    EXPECT_EQ(ns, 20);
    uint32_t seen = 0;
    for (int i = 0; i < ns; i++) {
        EXPECT_GE(sug[i], 6);
        EXPECT_FALSE(seen & (1u << sug[i]));
        seen |= 1u << sug[i];
    }
    double f3[15][3];
    for (int k = 0; k < 12; k++)
        for (int a = 0; a < 3; a++) f3[k][a] = faces[k][a];
    for (int i = 0; i < 3; i++)
        for (int a = 0; a < 3; a++) f3[12 + i][a] = v[sug[i]][a];
    ASSERT_EQ(calib_check_observability(f3, 15, CALIB_DILUTION_LIMIT, &ow, &o), 0);
    EXPECT_TRUE(o.ok) << calib_canonical_name(sug[0]) << " " << calib_canonical_name(sug[1]) << " "
                      << calib_canonical_name(sug[2]);
    double f2[14][3];
    for (int k = 0; k < 14; k++)
        for (int a = 0; a < 3; a++) f2[k][a] = f3[k][a];
    ASSERT_EQ(calib_check_observability(f2, 14, CALIB_DILUTION_LIMIT, &ow, &o), 0);
    EXPECT_FALSE(o.ok);  // two are not enough

    // all 26 are fine, and so are faces + the 8 corners
    ASSERT_EQ(calib_check_observability(v, 26, CALIB_DILUTION_LIMIT, &ow, &o), 0);
    EXPECT_TRUE(o.ok);
    EXPECT_NEAR(o.max_dilution, 0.7276, 1e-3);  // numpy on the same rows
    double fc[14][3];
    for (int k = 0; k < 6; k++)
        for (int a = 0; a < 3; a++) fc[k][a] = v[k][a];
    for (int k = 0; k < 8; k++)
        for (int a = 0; a < 3; a++) fc[6 + k][a] = v[18 + k][a];
    ASSERT_EQ(calib_check_observability(fc, 14, CALIB_DILUTION_LIMIT, &ow, &o), 0);
    EXPECT_TRUE(o.ok);
    EXPECT_NEAR(o.max_dilution, 1.0607, 1e-3);
}

TEST(CalibObservability, ClassifyAndNames)
{
    for (int i = 0; i < CALIB_N_CANONICAL; i++) {
        double d[3];
        calib_canonical_down(i, d);
        const double f[3] = {-9.8 * d[0], -9.8 * d[1], -9.8 * d[2]};
        EXPECT_EQ(calib_classify(f, 15 * M_PI / 180), i);
    }
    const double flat[3] = {0.1, -0.2, -9.8};  // lying flat, z axis down
    EXPECT_STREQ(calib_canonical_name(calib_classify(flat, 0.26)), "+Z");
    const double between[3] = {-9.8 * std::cos(0.4), 0.0, -9.8 * std::sin(0.4)};  // 23 deg from +X
    EXPECT_EQ(calib_classify(between, 15 * M_PI / 180), -1);
    const double zero[3] = {0, 0, 0};
    EXPECT_EQ(calib_classify(zero, 0.26), -1);
    EXPECT_STREQ(calib_canonical_name(99), "?");
}

TEST(CalibFit, RejectsBadInput)
{
    double v[10][3] = {};
    calib_fit_work_t w;
    calib_fit_result_t res;
    EXPECT_EQ(calib_fit_triad(v, 9, 9.8, nullptr, &w, &res), IBB_EINVAL);
    EXPECT_EQ(calib_fit_triad(v, CALIB_MAX_POSES + 1, 9.8, nullptr, &w, &res), IBB_EINVAL);
    EXPECT_EQ(calib_fit_triad(v, 10, 9.8, nullptr, &w, &res), IBB_EINVAL);  // zero vectors
    std::vector<Eigen::Vector3d> F = canonical_forces(9.8);
    for (int k = 0; k < 10; k++)
        for (int a = 0; a < 3; a++) v[k][a] = F[k + 10][a];
    EXPECT_EQ(calib_fit_triad(v, 10, -1.0, nullptr, &w, &res), IBB_EINVAL);
    v[3][1] = NAN;
    EXPECT_EQ(calib_fit_triad(v, 10, 9.8, nullptr, &w, &res), IBB_EINVAL);
}

TEST(FiniteD, AgreesWithIsfiniteOnSpecialValuesAndRandomBits)
{
    const double special[] = {0.0, -0.0, 1.0, -1.0, DBL_MAX, -DBL_MAX, DBL_MIN, 4.9e-324, -4.9e-324,
                              HUGE_VAL, -HUGE_VAL, NAN, -NAN, 1e308 * 10.0};
    for (double x : special) EXPECT_EQ(ibb_finite_d(x), static_cast<bool>(std::isfinite(x))) << x;
    std::mt19937_64 rng(11);
    int nonfinite = 0;
    for (int i = 0; i < 200000; i++) {
        uint64_t u = rng();
        if (i % 4 == 0) u |= 0x7ff0000000000000ull; // every fourth an infinity or a NaN
        double x;
        std::memcpy(&x, &u, sizeof(x));
        nonfinite += !std::isfinite(x);
        ASSERT_EQ(ibb_finite_d(x), static_cast<bool>(std::isfinite(x))) << std::hex << u;
    }
    EXPECT_GT(nonfinite, 40000);
}
