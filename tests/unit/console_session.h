// The calibration session the console tests drive: a unit at rest for the noise measurement, then
// turned between random orientations and held still (gravity only; the gyro reads the rotation),
// one application epoch per 5 ms step on the ConsoleRig. Shared by console_cal_report_test.cpp and
// console_queue_test.cpp (a fixed seed: both pin what this session prints).
#ifndef IBB_TESTS_CONSOLE_SESSION_H
#define IBB_TESTS_CONSOLE_SESSION_H

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "console_harness.h"

inline void drive_session(ConsoleRig &R, int orientations)
{
    std::mt19937 rng(7);
    std::normal_distribution<double> na(0.0, 0.03), ng(0.0, 0.007), n01;
    Eigen::Quaterniond cur = Eigen::Quaterniond::Identity();
    auto step = [&](const Eigen::Quaterniond &q, const Eigen::Vector3d &w) {
        const Eigen::Vector3d a = q.toRotationMatrix() * Eigen::Vector3d(0, 0, -9.80665);
        float af[3], gf[3];
        for (int i = 0; i < 3; i++) {
            af[i] = (float)(a[i] + na(rng));
            gf[i] = (float)(-w[i] + ng(rng));
        }
        host_lsm303_set_accel(&R.hb, af);
        host_l3gd20_set_rate(&R.hb, gf);
        host_clock_set_us(&R.hb, R.t_us);
        R.epoch_written = 0;
        (void)ibb_app_epoch(&R.app);
        R.t_us += 5000;
    };
    for (int k = 0; k < 1200; k++) step(cur, Eigen::Vector3d::Zero());
    for (int o = 0; o < orientations; o++) {
        const Eigen::Quaterniond to = Eigen::Quaterniond(n01(rng), n01(rng), n01(rng), n01(rng)).normalized();
        Eigen::Quaterniond prev = cur;
        for (int k = 0; k < 400; k++) {
            const double u = 0.5 - 0.5 * std::cos(M_PI * (k + 1.0) / 400.0);
            const Eigen::Quaterniond q = cur.slerp(u, to);
            const Eigen::AngleAxisd d(q * prev.inverse());
            step(q, d.angle() < 1e-12 ? Eigen::Vector3d::Zero() : Eigen::Vector3d(d.axis() * d.angle() * 200.0));
            prev = q;
        }
        cur = to;
        for (int k = 0; k < 600; k++) step(cur, Eigen::Vector3d::Zero());
    }
}

#endif
