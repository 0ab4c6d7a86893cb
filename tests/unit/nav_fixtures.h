// Shared by the navigator's tests (nav_test, nav_robust_test, nav_temp_test): a receiver fix built
// from numbers, and the inputs of an IMU at rest and level.
#ifndef IBB_TESTS_NAV_FIXTURES_H
#define IBB_TESTS_NAV_FIXTURES_H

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

}  // namespace nav_fixtures

#endif
