/*
 * Local normal gravity, the accelerometer calibration's reference magnitude (paper 4.2: "calculated
 * using the gravity model"). WGS-84 Somigliana formula on the ellipsoid and the NIMA
 * TR8350.2 eq. 4-3 second-order height correction, the same model as tools/ibb/scenario/earth.py:
 *   g0 = ge (1 + k sin^2 lat) / sqrt(1 - e^2 sin^2 lat)
 *   g  = g0 [1 - 2/a (1 + f + m - 2 f sin^2 lat) h + 3 h^2 / a^2]
 * Between the equator and the poles g varies by 0.5 % (9.780 to 9.832 m/s^2); a calibration
 * against the constant 9.81 would put up to 2600 ppm of error into the scale factors.
 */
#ifndef IBB_CALIB_GRAVITY_H
#define IBB_CALIB_GRAVITY_H

#ifdef __cplusplus
extern "C" {
#endif

/* lat in radians (geodetic, -pi/2 .. pi/2; beyond them clamped), h in metres above the ellipsoid. Double: used once per session, and
 * the 1e-6-level agreement with the oracle needs the reference to better than float32. */
double calib_normal_gravity(double lat_rad, double h_m);

#ifdef __cplusplus
}
#endif
#endif
