// The C error-state EKF (firmware/nav/ekf.c, ins.c; float32, block-sparse propagation, sequential
// scalar updates) against the independent Eigen reference (tests/ref/ekf_ref.hpp; double, dense
// Phi P Phi^T, batch Joseph updates), fed the same 90 s drive: start, acceleration, turns, braking,
// a standstill with ZUPT/ZARU, the non-holonomic constraint at 10 Hz and 1 Hz GNSS position and
// velocity with a lever arm and latency, one multipath jump that both must gate out. The IMU is
// mounted 1.5 deg pitch / 2.5 deg yaw off the vehicle frame and the NHC is given that rotation.
// Run twice: with a warming unit (10 degC, 40 s time constant, the y and z gyro biases following it)
// fed to both filters' temperature states, and without a temperature (those states must stay as
// initialised, uncorrelated, and the estimate zero).
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>

extern "C" {
#include "hal/err.h"
#include "nav/ekf.h"
#include "nav/ins.h"
}

#include "ref/ekf_ref.hpp"

namespace {

using Eigen::Vector3d;

struct Drive {  // 2-D kinematic truth: speed u(t), yaw rate r(t); level road
    static double accel(double t)
    {
        if (t < 5) return 0.0;
        if (t < 12) return 2.0;
        if (t < 40) return 0.0;
        if (t < 46) return -2.0;   // to 2 m/s... then a stop below
        if (t < 47) return -2.0;
        if (t < 60) return 0.0;
        if (t < 67) return 1.5;
        return 0.0;
    }
    static double yaw_rate(double t)
    {
        if (t > 20 && t < 28) return 0.2;
        if (t > 70 && t < 78) return -0.15;
        return 0.0;
    }
};

struct Truth {
    double u = 5.0, psi = 0.3;
    Vector3d p = Vector3d::Zero();
    void step(double t, double dt)
    {
        const double a = Drive::accel(t);
        u = std::max(0.0, u + a * dt);
        psi += Drive::yaw_rate(t) * dt;
        p += Vector3d(u * std::cos(psi), u * std::sin(psi), 0) * dt;
    }
};

void to_float(const Vector3d &v, float o[3])
{
    for (int i = 0; i < 3; i++) {
        o[i] = static_cast<float>(v[i]);
    }
}

double temp_c(double t)
{
    return 25.0 + 10.0 * (1.0 - std::exp(-t / 40.0));
}

void run_agreement(bool with_temp)
{
    const double lat0 = 45.5 * M_PI / 180.0, h0 = 30.0, dt = 0.005;
    const ekf_noise_t qn = {0.005f, 1.0e-3f, 0.02f, 2.0e-5f, 1.0e-3f, 120.0f};
    const ref::Noise qr = {0.005, 1.0e-3, 0.02, 2.0e-5, 1.0e-3, 120.0};
    const Vector3d bg_true(0.004, -0.006, 0.003), ba_true(0.05, -0.08, 0.1), lever(0.5, -0.2, -1.0);
    const Vector3d kt_true(0.0, 2.0e-4, -1.5e-4);  // rad/s per degC (x has none in the model)
    double temp_prop = temp_c(0.0);
    std::mt19937 rng(7);
    std::normal_distribution<double> nd(0.0, 1.0);

    // common initial state
    ins_state_t s;
    std::memset(&s, 0, sizeof(s));
    // residual mounting: vehicle = R * IMU; the IMU frame's attitude is C_nv R
    float q_nv[4], q_r[4], r_vb[9];
    ins_quat_from_euler(0.0f, static_cast<float>(1.5 * M_PI / 180.0), static_cast<float>(2.5 * M_PI / 180.0), q_r);
    ins_quat_to_dcm(q_r, r_vb);
    Eigen::Matrix3d R;
    for (int i = 0; i < 9; i++) {
        R(i / 3, i % 3) = r_vb[i];
    }
    ins_quat_from_euler(0.01f, -0.02f, 0.3f, q_nv);
    ins_quat_mul(q_nv, q_r, s.q);
    s.v[0] = static_cast<float>(5.0 * std::cos(0.3));
    s.v[1] = static_cast<float>(5.0 * std::sin(0.3));
    ekf_t k;
    const float sig0[EKF_N] = {2, 2, 3, 0.3f, 0.3f, 0.3f, 0.01f, 0.01f, 0.09f, 0.005f, 0.005f, 0.005f,
                               0.15f, 0.15f, 0.25f, 1.7e-4f, 1.7e-4f, 1.0f, 1.0f};
    ekf_init_diag(&k, sig0);
    k.P[EKF_IA][EKF_IBA + 1] = k.P[EKF_IBA + 1][EKF_IA] = 0.5f * 0.01f * 0.15f;  // a correlation
    const float fix_sig[2] = {2.0f, 2.0f};
    ekf_gp_restart(&k, &s, fix_sig);  // as nav.c starts it after taking the position from a fix
    ref::Filter r;
    r.gp_frac = EKF_GP_FRAC;
    r.p = Vector3d(s.p[0], s.p[1], s.p[2]);
    r.v = Vector3d(s.v[0], s.v[1], s.v[2]);
    r.q = Eigen::Quaterniond(s.q[0], s.q[1], s.q[2], s.q[3]);
    for (int i = 0; i < EKF_N; i++) {
        for (int j = 0; j < EKF_N; j++) {
            r.P(i, j) = k.P[i][j];
        }
    }

    Truth tr;
    ins_earth_t ec;
    ins_earth_update(&ec, static_cast<float>(lat0), static_cast<float>(h0), s.v);
    ref::Earth er = ref::earth(lat0, h0, r.v);
    float fn_acc[3] = {0, 0, 0}, rate_acc = 0;
    Vector3d fnr_acc = Vector3d::Zero();
    double rater_acc = 0;
    Vector3d w_still = Vector3d::Zero();
    int n_still = 0, gated_c = 0, gated_r = 0;
    double max_dp = 0, max_dv = 0, max_datt = 0, max_dp_rel = 0;
    const int n_epochs = static_cast<int>(90.0 / dt);
    for (int e = 1; e <= n_epochs; e++) {
        const double t = e * dt;
        // the previous epoch's truth gives the sensor signals of this step
        const double a = Drive::accel(t), rr = Drive::yaw_rate(t);
        const bool standing = tr.u <= 0.0 && a <= 0.0;
        Vector3d f(standing ? 0.0 : a, standing ? 0.0 : tr.u * rr, -ref::gravity(lat0, h0));
        Vector3d w(0, 0, standing ? 0.0 : rr);
        f = R.transpose() * f;  // what the mounted IMU measures
        w = R.transpose() * w;
        f += ba_true + 0.02 * Vector3d(nd(rng), nd(rng), nd(rng));
        w += bg_true + 0.005 * Vector3d(nd(rng), nd(rng), nd(rng));
        if (with_temp) {
            w += kt_true * (temp_c(t) - temp_c(0.0));
        }
        tr.step(t, dt);

        // C filter
        const float lat_c = static_cast<float>(lat0) + s.p[0] / ec.rm_h;
        ins_earth_update(&ec, lat_c, static_cast<float>(h0) - s.p[2], s.v);
        float ff[3], wf[3], fn[3], wb[3];
        to_float(f, ff);
        to_float(w, wf);
        ins_mechanize(&s, &ec, ff, wf, static_cast<float>(dt), fn, wb);
        // reference
        er = ref::earth(lat0 + r.p.x() / er.rm_h, h0 - r.p.z(), r.v);
        Vector3d wbr;
        const Vector3d fnr = r.mechanize(er, f, w, dt, &wbr);
        for (int i = 0; i < 3; i++) {
            fn_acc[i] += fn[i];
        }
        fnr_acc += fnr;
        rate_acc += std::sqrt(wb[0] * wb[0] + wb[1] * wb[1] + wb[2] * wb[2]);
        rater_acc += wbr.norm();
        if (e % 2 == 0) {  // covariance every 2 epochs with the mean specific force
            float c[9], fm[3];
            ins_quat_to_dcm(s.q, c);
            for (int i = 0; i < 3; i++) {
                fm[i] = fn_acc[i] / 2.0f;
                fn_acc[i] = 0;
            }
            const double dtemp = with_temp ? temp_c(t) - temp_prop : 0.0;
            temp_prop = temp_c(t);
            ekf_temp_drift(&s, static_cast<float>(dtemp));
            ekf_gp_decay(&s, static_cast<float>(2 * dt), qn.gp_tau_s);
            ekf_propagate(&k, c, fm, rate_acc / 2.0f, static_cast<float>(2 * dt), static_cast<float>(dtemp), &qn);
            r.propagate(r.C(), fnr_acc / 2.0, rater_acc / 2.0, 2 * dt, qr, dtemp);
            fnr_acc.setZero();
            rate_acc = 0;
            rater_acc = 0;
        }
        if (standing) {
            w_still += w;
            n_still++;
        }
        if (e % 20 == 0) {  // aiding at 10 Hz
            if (standing && n_still >= 20) {
                const Vector3d wm = w_still / n_still;
                float wmf[3], wt[3] = {0, 0, 0};
                to_float(wm, wmf);
                ASSERT_EQ(ekf_fuse_zupt(&k, &s, 0.02f, 0.0f), IBB_OK);
                ASSERT_EQ(ekf_fuse_zaru(&k, &s, wmf, wt, 0.003f), IBB_OK);
                r.zupt(0.02);
                r.zaru(wm, Vector3d::Zero(), 0.003);
            } else if (!standing) {
                ASSERT_EQ(ekf_fuse_nhc(&k, &s, r_vb, 0.1f, 0.1f, 0.0f, nullptr), IBB_OK);
                r.nhc(0.1, 0.1, 0.0, R);
            }
            w_still.setZero();
            n_still = 0;
        }
        if (e % 200 == 0) {  // 1 Hz GNSS at the antenna, 0.2 s old
            const double tau = 0.2;
            const Vector3d vt(tr.u * std::cos(tr.psi), tr.u * std::sin(tr.psi), 0);
            Vector3d z = tr.p - vt * tau + Eigen::AngleAxisd(tr.psi, Vector3d::UnitZ()) * lever +
                         Vector3d(nd(rng), nd(rng), 2 * nd(rng));
            if (e == 200 * 33) {
                z += Vector3d(80, -60, 0);  // multipath jump: both must refuse it
            }
            float zf[3], sg[3] = {1.5f, 1.5f, 3.0f}, lf[3], acc[3] = {0, 0, 0};
            to_float(z, zf);
            to_float(lever, lf);
            const int rc = ekf_fuse_gnss_pos(&k, &s, zf, sg, lf, static_cast<float>(tau), 16.27f, nullptr);
            const bool ok_r = r.gnss_pos(z, Vector3d(1.5, 1.5, 3.0), lever, tau, 16.27);
            ASSERT_EQ(rc == IBB_OK, ok_r) << "gate decisions differ at t=" << t;
            gated_c += rc == IBB_ERANGE;
            gated_r += !ok_r;
            if (tr.u > 1.0) {
                const Vector3d zv = vt + 0.05 * Vector3d(nd(rng), nd(rng), 0);
                const float zvf[2] = {static_cast<float>(zv.x()), static_cast<float>(zv.y())};
                ASSERT_EQ(ekf_fuse_gnss_vel(&k, &s, zvf, 0.1f, acc, static_cast<float>(tau), 13.82f, nullptr),
                          IBB_OK);
                r.gnss_vel(zv.head<2>(), 0.1, Vector3d::Zero(), tau, 13.82);
            }
            // agreement along the way
            for (int i = 0; i < 3; i++) {
                max_dp = std::max(max_dp, std::abs(static_cast<double>(s.p[i]) - r.p[i]));
                max_dv = std::max(max_dv, std::abs(static_cast<double>(s.v[i]) - r.v[i]));
            }
            const Eigen::Quaterniond qc(s.q[0], s.q[1], s.q[2], s.q[3]);
            max_datt = std::max(max_datt, qc.angularDistance(r.q));
            max_dp_rel = std::max(max_dp_rel, std::abs(std::sqrt(static_cast<double>(k.P[0][0])) - std::sqrt(r.P(0, 0))) /
                                                  std::sqrt(r.P(0, 0)));
        }
    }
    EXPECT_EQ(gated_c, 1);
    EXPECT_EQ(gated_r, 1);
    // float32 against double over 18000 epochs and ~450 updates
    EXPECT_LT(max_dp, 0.02) << "position (m)";
    EXPECT_LT(max_dv, 2e-3) << "velocity (m/s)";
    EXPECT_LT(max_datt, 5e-5) << "attitude (rad)";
    EXPECT_LT(max_dp_rel, 2e-3) << "position sigma (relative)";
    for (int i = 0; i < 3; i++) {
        EXPECT_NEAR(static_cast<double>(s.bg[i]), r.bg[i], 2e-6) << "gyro bias " << i;
        EXPECT_NEAR(static_cast<double>(s.ba[i]), r.ba[i], 2e-4) << "accel bias " << i;
    }
    for (int i = 0; i < EKF_NGP; i++) {
        // in metres: EKF_GP_FRAC * 1.5 m * dgp, within the 1 cm the positions agree to
        EXPECT_NEAR(static_cast<double>(s.gp[i]), r.gp[i], 7e-3) << "receiver error " << i;
    }
    for (int i = 0; i < EKF_NKT; i++) {
        EXPECT_NEAR(static_cast<double>(s.kt[i]), r.kt[i], 2e-6) << "temperature coefficient " << i;
        if (!with_temp) {  // frozen: exactly as initialised
            EXPECT_EQ(s.kt[i], 0.0f);
            for (int j = 0; j < EKF_N; j++) {
                EXPECT_EQ(k.P[EKF_IKT + i][j], j == EKF_IKT + i ? sig0[j] * sig0[j] : 0.0f) << i << "," << j;
            }
        }
    }
    // the whole covariance, element by element, relative to the diagonal scale
    double worst = 0;
    for (int i = 0; i < EKF_N; i++) {
        for (int j = 0; j < EKF_N; j++) {
            const double scale = std::sqrt(r.P(i, i) * r.P(j, j));
            worst = std::max(worst, std::abs(static_cast<double>(k.P[i][j]) - r.P(i, j)) / scale);
        }
    }
    EXPECT_LT(worst, 5e-3) << "covariance (relative to sqrt(Pii Pjj))";
    // and the filter worked: the biases were estimated
    const double bgz_now = bg_true.z() + (with_temp ? kt_true.z() * (temp_c(90.0) - temp_c(0.0)) : 0.0);
    EXPECT_NEAR(static_cast<double>(s.bg[2]), bgz_now, 3e-4);
    EXPECT_NEAR(static_cast<double>(s.ba[2]), ba_true.z(), 0.03);
    if (with_temp) {  // and the coefficients were learnt: closer to the truth than the prior (1.7e-4)
        EXPECT_LT(std::abs(static_cast<double>(s.kt[0]) - kt_true.y()), 1.0e-4);
        EXPECT_LT(std::abs(static_cast<double>(s.kt[1]) - kt_true.z()), 1.0e-4);
    }
    std::printf("temp %d: max |dp| %.2e m, |dv| %.2e m/s, |datt| %.2e rad, sigma_p rel %.2e, P rel %.2e, kt %.3g %.3g"
                " (truth %.3g %.3g), receiver error %.3g %.3g (ref %.3g %.3g)\n",
                with_temp, max_dp, max_dv, max_datt, max_dp_rel, worst, static_cast<double>(s.kt[0]),
                static_cast<double>(s.kt[1]), kt_true.y(), kt_true.z(), static_cast<double>(s.gp[0]),
                static_cast<double>(s.gp[1]), r.gp[0], r.gp[1]);
}

TEST(NavEkfReference, CFilterAgreesWithEigenReference)
{
    run_agreement(false);
}

TEST(NavEkfReference, CFilterAgreesWithEigenReferenceWithTemperature)
{
    run_agreement(true);
}

}  // namespace
