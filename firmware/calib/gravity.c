#include "calib/gravity.h"

#include <math.h>

#include "util/ibb_math.h"

/* WGS-84 (NIMA TR8350.2 tables 3.1-3.4); GRS80's equatorial gravity differs by 0.15 ppm */
#define G_EQUATOR 9.7803253359
#define K_SOMIGLIANA 0.00193185265241
#define A_SEMI 6378137.0
#define F_FLAT (1.0 / 298.257223563)
#define E2 (F_FLAT * (2.0 - F_FLAT))
#define M_RATIO 0.00344978650684

double calib_normal_gravity(double lat_rad, double h_m)
{
    const double s = ibb_sin(lat_rad);
    const double s2 = s * s;
    const double g0 = G_EQUATOR * (1.0 + K_SOMIGLIANA * s2) / sqrt(1.0 - E2 * s2);
    return g0 * (1.0 - 2.0 / A_SEMI * (1.0 + F_FLAT + M_RATIO - 2.0 * F_FLAT * s2) * h_m +
                 3.0 * h_m * h_m / (A_SEMI * A_SEMI));
}
