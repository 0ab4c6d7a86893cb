// Shared by the navigator's tests (nav_test, nav_robust_test, nav_temp_test, nav_nhc_test): a
// receiver fix built from numbers, the inputs of an IMU at rest and level, and one 5 ms step of a
// straight drive north.
#ifndef IBB_TESTS_NAV_FIXTURES_H
#define IBB_TESTS_NAV_FIXTURES_H

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

extern "C" {
#include "nav/nav.h"
}

namespace nav_fixtures {

inline const float kLevel[3] = {0.0f, 0.0f, -9.80665f};
inline const float kNoRate[3] = {0.0f, 0.0f, 0.0f};

// A 3-D fix at (lat, lon) with speed and course; the course counts as valid above 0.1 m/s.
inline gnss_fix_t fix_at(uint64_t t_us, double lat, double lon, float speed, float course)
{
    gnss_fix_t f;
    std::memset(&f, 0, sizeof(f));
    f.t_us = t_us;
    f.fix_quality = 1;
    f.num_sv = 9;
    f.lat_e7 = static_cast<int32_t>(std::lround(lat * 1e7));
    f.lon_e7 = static_cast<int32_t>(std::lround(lon * 1e7));
    f.alt_msl_mm = 50000;
    f.geoid_sep_mm = -30000;
    f.hdop_valid = true;
    f.hdop = 0.9f;
    f.vel_valid = true;
    f.speed_mps = speed;
    f.course_deg = course;
    f.course_valid = speed > 0.1f;
    return f;
}

// One 5 ms epoch of a car driving north on a level road: t advances, the speed u follows accel
// (never below zero: the car stops, it does not reverse) and north_m by the trapezoid rule.
// Returns the longitudinal acceleration the car has in this step (0 while it stands).
inline double straight_step(uint64_t &t, double &u, double &north_m, double accel)
{
    t += 5000;
    const double u0 = u;
    u = std::max(0.0, u + accel * 0.005);
    north_m += 0.5 * (u0 + u) * 0.005;
    return u > 0.0 || accel > 0.0 ? accel : 0.0;
}

}  // namespace nav_fixtures

#endif
