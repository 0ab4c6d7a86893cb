/*
 * Strapdown inertial mechanization in a local level NED frame (paper eq. 8), float32.
 *
 * Frames: navigation frame n = NED at the current position; body frame b = the vehicle frame the
 * application hands over (x forward, y right, z down; the mounting rotation is applied by app.c).
 * Attitude is the quaternion q_nb (body -> NED, Hamilton, w x y z). Position is a float offset in
 * metres (N, E, D) from a double-precision geodetic origin that nav.c keeps and re-bases.
 *
 * One step per 200 Hz epoch from rate-form samples (rad/s, m/s^2):
 *   dtheta_k = (w_k - b_g) dt,  dv_k = (f_k - b_a) dt
 *   coning   : alpha = dtheta_k + 1/12 dtheta_{k-1} x dtheta_k
 *   sculling : dv_b  = dv_k + 1/2 dtheta_k x dv_k + 1/12 (dtheta_{k-1} x dv_k + dv_{k-1} x dtheta_k)
 *   attitude : q <- q(-w_in^n dt) * q * q(alpha)          (w_in = w_ie + w_en), applied as
 *              q <- q * q(alpha - C_nb^T w_in^n dt) (same to second order, see ins.c)
 *   velocity : v <- v + C_nb dv_b - 1/2 (w_in dt) x (C_nb dv_b) + (g^n - (2 w_ie + w_en) x v) dt
 *   position : p <- p + (v_old + v_new) dt / 2
 * with WGS-84 radii, normal gravity (Somigliana plus the second-order height term) and the Earth
 * and transport rates evaluated at the current position (ins_earth_update).
 */
#ifndef IBB_NAV_INS_H
#define IBB_NAV_INS_H

#include <stdbool.h>

#ifdef __cplusplus
extern "C" {
#endif

#define INS_OMEGA_IE 7.292115e-5f /* Earth rotation rate, rad/s */

typedef struct ins_state {
    float p[3];        /* NED offset from the origin, m */
    float v[3];        /* NED velocity, m/s */
    float q[4];        /* q_nb, w x y z */
    float bg[3];       /* gyro bias estimate, rad/s (body) */
    float ba[3];       /* accelerometer bias estimate, m/s^2 (body) */
    float gp[2];       /* receiver position error estimate x_r, N and E, in units of the fix sigma (ekf.h) */
    float kt[2];       /* gyro bias temperature coefficient estimate, body y and z, rad/s per degC (ekf.h) */
    float dth_prev[3]; /* previous epoch's angle and velocity increments (coning/sculling) */
    float dv_prev[3];
    bool have_prev;
} ins_state_t;

/* Earth quantities at the current position (refreshed by the caller, e.g. every epoch). */
typedef struct ins_earth {
    float lat_rad, h_m;
    float rm_h, rn_h;  /* meridian and prime-vertical radii plus height, m */
    float w_ie[3];     /* Earth rate in NED, rad/s */
    float w_en[3];     /* transport rate in NED, rad/s */
    float g[3];        /* normal gravity in NED, m/s^2 (down positive) */
} ins_earth_t;

/* Magnitude of normal gravity at geodetic latitude and ellipsoidal height. */
float ins_normal_gravity(float lat_rad, float h_m);
void ins_earth_update(ins_earth_t *e, float lat_rad, float h_m, const float v_ned[3]);
/* One mechanization step. fn_out (optional) receives the specific force in NED (m/s^2) for the
 * covariance propagation; wb_out (optional) the bias-compensated body rate. */
void ins_mechanize(ins_state_t *s, const ins_earth_t *e, const float f_b[3], const float w_b[3], float dt,
                   float fn_out[3], float wb_out[3]);

/* Small helpers shared by the navigation modules. */
void ins_quat_to_dcm(const float q[4], float c[9]); /* C_nb, row-major */
void ins_quat_mul(const float a[4], const float b[4], float out[4]);
void ins_quat_normalize(float q[4]);
/* Quaternion of a rotation vector (exact: axis-angle). */
void ins_quat_from_rotvec(const float r[3], float q[4]);
/* ZYX Euler angles (roll, pitch, yaw) from q_nb and back, radians. */
void ins_quat_to_euler(const float q[4], float *roll, float *pitch, float *yaw);
void ins_quat_from_euler(float roll, float pitch, float yaw, float q[4]);
void ins_cross(const float a[3], const float b[3], float out[3]);

#ifdef __cplusplus
}
#endif
#endif
