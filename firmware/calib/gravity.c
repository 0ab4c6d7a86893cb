#include "calib/gravity.h"

#include <math.h>

/* WGS-84 (NIMA TR8350.2 tables 3.1-3.4); GRS80's equatorial gravity differs by 0.15 ppm */
#define G_EQUATOR 9.7803253359
#define K_SOMIGLIANA 0.00193185265241
#define A_SEMI 6378137.0
#define F_FLAT (1.0 / 298.257223563)
#define E2 (F_FLAT * (2.0 - F_FLAT))
#define M_RATIO 0.00344978650684

/* sin^2 of a latitude by its Taylor series: on |x| <= pi/2 the 13 terms leave a truncation error
 * below 1e-22 and the sum's rounding is a few units of 1e-16, as good as a library sine here. The
 * image's only double sine was this one: the series is ~0.4 KB of flash less than ibb_sin's range
 * reduction and two kernels. Beyond +-90 deg (not a latitude) the argument is clamped. */
static double sin2_lat(double x)
{
    const double half_pi = 1.5707963267948966;
    x = fabs(x); /* sin^2 is even (the series' terms change sign exactly with x) */
    x = x > half_pi ? half_pi : x;
    const double x2 = x * x;
    double t = x, s = x;
    for (int k = 1; k <= 12; k++) {
        t *= -x2 / (double)((2 * k) * (2 * k + 1));
        s += t;
    }
    return s * s;
}

double calib_normal_gravity(double lat_rad, double h_m)
{
    const double s2 = sin2_lat(lat_rad);
    const double g0 = G_EQUATOR * (1.0 + K_SOMIGLIANA * s2) / sqrt(1.0 - E2 * s2);
    /* 1 - 2/a (1 + f + m - 2 f sin^2) h + 3 h^2 / a^2, its constants folded */
    const double k_h1 = 2.0 * (1.0 + F_FLAT + M_RATIO) / A_SEMI, k_h1s = 4.0 * F_FLAT / A_SEMI;
    const double k_h2 = 3.0 / (A_SEMI * A_SEMI);
    return g0 * (1.0 + h_m * (k_h2 * h_m - k_h1 + k_h1s * s2));
}
