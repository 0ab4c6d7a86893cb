// Independent host reference of the navigation filter (firmware/nav/ins.c + ekf.c), written from
// the equations in ins.h / ekf.h with Eigen, in double precision:
//   - mechanization with Eigen quaternions and angle-axis rotations,
//   - dense 17x17 transition Phi = I + F dt and P = Phi P Phi^T + Q (the C code works on 3x3 blocks),
//     including the gyro bias temperature coefficients of body y and z (states 15-16, dbg' = T' dk),
//   - batch measurement updates K = P H^T S^-1 with the Joseph form (the C code fuses one scalar at a
//     time with the symmetric form P -= (P h)(P h)^T / s).
// Fed the same inputs, the C filter (float32) must agree with it to float tolerance.
#pragma once

#include <Eigen/Dense>
#include <cmath>

namespace ref {

using Eigen::Matrix;
using Eigen::Matrix3d;
using Eigen::Quaterniond;
using Eigen::Vector3d;
constexpr int kN = 19;
using Mat15 = Matrix<double, kN, kN>;  // (named for the 15 states it started with)
using Vec15 = Matrix<double, kN, 1>;

constexpr double kOmega = 7.292115e-5;
constexpr double kA = 6378137.0;
constexpr double kF = 1.0 / 298.257223563;
constexpr double kE2 = 6.69437999014e-3;

inline Matrix3d skew(const Vector3d &v)
{
    Matrix3d m;
    m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
    return m;
}

inline Quaterniond rotvec(const Vector3d &r)
{
    const double a = r.norm();
    if (a < 1e-15) {
        return Quaterniond(1, 0.5 * r.x(), 0.5 * r.y(), 0.5 * r.z()).normalized();
    }
    return Quaterniond(Eigen::AngleAxisd(a, r / a));
}

// NIMA TR8350.2 normal gravity: Somigliana plus the second-order height term.
inline double gravity(double lat, double h)
{
    const double s2 = std::sin(lat) * std::sin(lat);
    const double g0 = 9.7803253359 * (1 + 0.00193185265241 * s2) / std::sqrt(1 - kE2 * s2);
    return g0 * (1 - 2 / kA * (1 + kF + 0.00344978650684 - 2 * kF * s2) * h + 3 * h * h / (kA * kA));
}

struct Earth {
    double rm_h = 0, rn_h = 0;
    Vector3d wie, wen, g;
};

inline Earth earth(double lat, double h, const Vector3d &v)
{
    Earth e;
    const double s = std::sin(lat), c = std::cos(lat), w = std::sqrt(1 - kE2 * s * s);
    e.rn_h = kA / w + h;
    e.rm_h = kA * (1 - kE2) / (w * w * w) + h;
    e.wie = Vector3d(kOmega * c, 0, -kOmega * s);
    e.wen = Vector3d(v.y() / e.rn_h, -v.x() / e.rm_h, -v.y() * std::tan(lat) / e.rn_h);
    e.g = Vector3d(0, 0, gravity(lat, h));
    return e;
}

struct Noise {
    double vrw, arw, gyro_sf, bg_rw, ba_rw;
    double gp_tau = 0;  // receiver error correlation time, s (0: a random constant)
};

struct Filter {
    Vector3d p = Vector3d::Zero(), v = Vector3d::Zero(), bg = Vector3d::Zero(), ba = Vector3d::Zero();
    Eigen::Vector2d kt = Eigen::Vector2d::Zero();  // gyro bias per degC, body y and z
    // receiver position error N, E = gp_frac * sigma_fix * gp + white; gp a unit Gauss-Markov process
    Eigen::Vector2d gp = Eigen::Vector2d::Zero();
    double gp_frac = 0.95;
    Quaterniond q = Quaterniond::Identity();
    Vector3d dth_prev = Vector3d::Zero(), dv_prev = Vector3d::Zero();
    bool have_prev = false;
    Mat15 P = Mat15::Zero();

    Matrix3d C() const { return q.toRotationMatrix(); }

    // Returns the specific force in NED over the step; wb the bias-compensated rate.
    Vector3d mechanize(const Earth &e, const Vector3d &f, const Vector3d &w, double dt, Vector3d *wb = nullptr)
    {
        const Vector3d dth = (w - bg) * dt, dv = (f - ba) * dt;
        if (wb) {
            *wb = w - bg;
        }
        Vector3d alpha = dth, dvb = dv + 0.5 * dth.cross(dv);
        if (have_prev) {
            alpha += dth_prev.cross(dth) / 12.0;
            dvb += (dth_prev.cross(dv) + dv_prev.cross(dth)) / 12.0;
        }
        dth_prev = dth;
        dv_prev = dv;
        have_prev = true;
        const Vector3d win = (e.wie + e.wen) * dt;
        Vector3d dvn = C() * dvb;
        dvn -= 0.5 * win.cross(dvn);
        const Vector3d vold = v;
        v += dvn + (e.g - (2 * e.wie + e.wen).cross(v)) * dt;
        p += 0.5 * (vold + v) * dt;
        q = (rotvec(-win) * q * rotvec(alpha)).normalized();
        return dvn / dt;
    }

    // dtemp: change of the temperature over dt; the nominal bias follows it (b_g = b_g0 + k (T - T_ref))
    void propagate(const Matrix3d &c, const Vector3d &fn, double rate, double dt, const Noise &n, double dtemp = 0)
    {
        bg.tail<2>() += kt * dtemp;
        Mat15 F = Mat15::Zero();
        F.block<3, 3>(0, 3) = Matrix3d::Identity();
        F.block<3, 3>(3, 6) = skew(fn);
        F.block<3, 3>(3, 12) = -c;
        F.block<3, 3>(6, 9) = c;
        F.block<2, 2>(10, 15) = (dtemp / dt) * Eigen::Matrix2d::Identity();  // dbg_yz' = T' dk
        if (n.gp_tau > 0) {
            F.block<2, 2>(17, 17) = (-1.0 / n.gp_tau) * Eigen::Matrix2d::Identity();
        }
        const Mat15 Phi = Mat15::Identity() + F * dt;
        const double phi_gp = Phi(17, 17);
        gp *= phi_gp;
        Vec15 qd = Vec15::Zero();
        qd.segment<3>(3).setConstant(n.vrw * n.vrw * dt);
        qd.segment<3>(6).setConstant((n.arw * n.arw + (n.gyro_sf * rate) * (n.gyro_sf * rate)) * dt);
        qd.segment<3>(9).setConstant(n.bg_rw * n.bg_rw * dt);
        qd.segment<3>(12).setConstant(n.ba_rw * n.ba_rw * dt);
        qd.segment<2>(17).setConstant(1 - phi_gp * phi_gp);  // keeps the unit variance
        P = Phi * P * Phi.transpose();
        P += qd.asDiagonal();
    }

    void inject(const Vec15 &dx)
    {
        p -= dx.segment<3>(0);
        v -= dx.segment<3>(3);
        q = (rotvec(dx.segment<3>(6)) * q).normalized();
        bg -= dx.segment<3>(9);
        ba -= dx.segment<3>(12);
        kt -= dx.segment<2>(15);
        gp -= dx.segment<2>(17);
    }

    // Gate, Joseph update, inject. Returns false when gated out; chi2 receives the statistic.
    // r_gate (optional): the variances the chi-square gate uses instead of r
    template <int M>
    bool update(const Matrix<double, M, kN> &H, const Matrix<double, M, 1> &y, const Matrix<double, M, 1> &r,
                double chi2_max, double *chi2 = nullptr, const Matrix<double, M, 1> *r_gate = nullptr)
    {
        const Matrix<double, M, M> R = r.asDiagonal();
        const Matrix<double, M, M> Sg = H * P * H.transpose() + Matrix<double, M, M>((r_gate ? *r_gate : r).asDiagonal());
        const double c2 = y.dot(Sg.inverse() * y);
        const Matrix<double, M, M> S = H * P * H.transpose() + R;
        const Matrix<double, M, M> Si = S.inverse();
        if (chi2) {
            *chi2 = c2;
        }
        if (chi2_max > 0 && c2 > chi2_max) {
            return false;
        }
        const Matrix<double, kN, M> K = P * H.transpose() * Si;
        const Mat15 IKH = Mat15::Identity() - K * H;
        P = IKH * P * IKH.transpose() + K * R * K.transpose();
        inject(K * y);
        return true;
    }

    bool gnss_pos(const Vector3d &z, const Vector3d &sig, const Vector3d &lever, double tau, double chi2_max)
    {
        const Vector3d l = C() * lever;
        Matrix<double, 3, kN> H = Matrix<double, 3, kN>::Zero();
        H.block<3, 3>(0, 0) = Matrix3d::Identity();
        H.block<3, 3>(0, 3) = -tau * Matrix3d::Identity();
        H.block<3, 3>(0, 6) = skew(l);
        Vector3d y = p + l - v * tau - z;
        const Vector3d r_gate = sig.cwiseProduct(sig);  // gated on the whole sigma as white
        Vector3d r = r_gate;
        for (int i = 0; i < 2; i++) {
            H(i, 17 + i) = gp_frac * sig[i];
            y[i] += gp_frac * sig[i] * gp[i];
            r[i] *= 1 - gp_frac * gp_frac;
        }
        return update<3>(H, y, r, chi2_max, nullptr, &r_gate);
    }

    bool gnss_vel(const Eigen::Vector2d &z, double sig, const Vector3d &acc, double tau, double chi2_max)
    {
        Matrix<double, 2, kN> H = Matrix<double, 2, kN>::Zero();
        H(0, 3) = 1;
        H(1, 4) = 1;
        const Eigen::Vector2d y = (v - acc * tau).head<2>() - z;
        return update<2>(H, y, Eigen::Vector2d::Constant(sig * sig), chi2_max);
    }

    // r_vb: the vehicle frame is r_vb times the body frame (residual mounting), identity by default
    bool nhc(double s_lat, double s_vert, double chi2_max, const Matrix3d &r_vb = Matrix3d::Identity())
    {
        const Matrix3d ct = r_vb * C().transpose();
        const Vector3d vb = ct * v;
        const Matrix3d ha = -ct * skew(v);
        Matrix<double, 2, kN> H = Matrix<double, 2, kN>::Zero();
        H.block<2, 3>(0, 3) = ct.block<2, 3>(1, 0);
        H.block<2, 3>(0, 6) = ha.block<2, 3>(1, 0);
        return update<2>(H, vb.tail<2>(), Eigen::Vector2d(s_lat * s_lat, s_vert * s_vert), chi2_max);
    }

    bool zupt(double sig)
    {
        Matrix<double, 3, kN> H = Matrix<double, 3, kN>::Zero();
        H.block<3, 3>(0, 3) = Matrix3d::Identity();
        return update<3>(H, v, Vector3d::Constant(sig * sig), 0.0);
    }

    bool zaru(const Vector3d &w_meas, const Vector3d &w_true, double sig)
    {
        Matrix<double, 3, kN> H = Matrix<double, 3, kN>::Zero();
        H.block<3, 3>(0, 9) = -Matrix3d::Identity();
        return update<3>(H, Vector3d(w_meas - bg - w_true), Vector3d::Constant(sig * sig), 0.0);
    }
};

}  // namespace ref
