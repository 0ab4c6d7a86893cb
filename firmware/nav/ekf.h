/*
 * 19-state error-state EKF around the strapdown INS (ins.h), closed loop, float32.
 *
 * Error state dx = x_hat - x (estimate minus truth), in this order:
 *   0-2  dp    position error, NED, m
 *   3-5  dv    velocity error, NED, m/s
 *   6-8  phi   attitude error, NED, rad:  C_hat = (I - [phi x]) C_true
 *   9-11 dbg   gyro bias error, body, rad/s (the bias at the current temperature)
 *   12-14 dba  accelerometer bias error, body, m/s^2
 *   15-16 dk   error of the gyro bias temperature coefficient of body axes y and z, rad/s per degC
 *   17-18 dx_r error of the receiver's correlated position error, north and east, in units of the
 *              fix's own sigma (unitless): the receiver's error is EKF_GP_FRAC * sigma_fix * x_r + white
 *
 * Continuous error model (biases as random walks, the gyro bias also following the temperature):
 *   dp'  = dv
 *   dv'  = [f^n x] phi - C_nb dba
 *   phi' = C_nb dbg
 *   dbg' = T' E dk + w_g,  dba' = w_a,  dk' = 0,  dx_r' = -dx_r / tau_r + w_r  (unit variance)
 * with T' the rate of change of the (low-passed) sensor temperature and E (3x2) selecting body y and
 * z: b_g = b_g0 + k (T - T_ref) differentiated, so only temperature differences enter (the LSM303DLHC
 * offset is unreliable) and T_ref drops out. The nominal bias moves by k_hat dT with every propagation
 * (ekf_temp_drift). Only y (pitch) and z (yaw) have a coefficient: a roll-axis bias tilts gravity into
 * the lateral axis, which the lateral non-holonomic constraint observes directly; pitch and yaw are
 * what dead reckoning in a tunnel loses (docs/navigation.md). Without a temperature dT = 0: the dk
 * states stay uncorrelated and untouched, and the other 15 evolve exactly as in the 15-state filter.
 * The receiver's position error is correlated over tens of seconds to minutes (satellite geometry,
 * atmosphere, multipath) while its Doppler velocity is not: taking the fixes as white noise makes the
 * filter follow that slow error; with x_r the velocity (GNSS and INS) carries the position and the
 * fixes pin its long-run mean. x_r is a unit process scaled by the sigma each fix reports (GST, else
 * HDOP), so a receiver that says it got worse (reacquisition, canyon) scales its correlated error
 * with it. Position fixes: H gets EKF_GP_FRAC * sigma on x_r (N, E), R = (1 - EKF_GP_FRAC^2) sigma^2.
 * The Earth-rate and transport-rate couplings (-[w_in x] phi, -(2 w_ie + w_en) x dv) are left out
 * of F: they are below 1.5e-4 1/s for a car, against the 1e-2 deg/s class gyro bias they sit next to.
 * Phi = I + F dt over the propagation interval; Phi P Phi^T is computed by 3x3 blocks on the
 * non-zero blocks of F only (about 1300 multiply-adds instead of 9800 for the dense product), in
 * place, then symmetrised exactly (mirror of the upper triangle).
 *
 * Measurements are fused one scalar at a time (R diagonal, so this equals the batch update):
 *   s = h P h^T + r,  K = P h^T / s,  dx += K (y - h dx),  P -= (P h^T)(P h^T)^T / s
 * with h sparse (index list). After every measurement the error estimate is injected into the
 * nominal state and reset to zero (closed loop). A vector measurement is first gated as a whole:
 * y^T (H P H^T + R)^-1 y > chi2_max rejects it (returns IBB_ERANGE, nothing is changed).
 * Covariance hygiene: P is kept exactly symmetric, diagonal entries are floored at EKF_P_FLOOR
 * (counted in `repairs`), and ekf_healthy() tells whether P and the state are finite and bounded.
 */
#ifndef IBB_NAV_EKF_H
#define IBB_NAV_EKF_H

#include <stdbool.h>
#include <stdint.h>

#include "nav/ins.h"

#ifdef __cplusplus
extern "C" {
#endif

#define EKF_N 19
#define EKF_IP 0
#define EKF_IV 3
#define EKF_IA 6
#define EKF_IBG 9
#define EKF_IBA 12
#define EKF_IKT 15 /* temperature coefficients (EKF_NKT of them) */
#define EKF_NKT 2
#define EKF_IGP 17 /* receiver position error x_r, N and E (unit first-order Gauss-Markov) */
#define EKF_NGP 2
#define EKF_GP_FRAC 0.95f /* share of the fix sigma that is the correlated part (90 % of the variance) */
#define EKF_KT_AXIS0 1 /* first body axis with a coefficient (y; then z) */
#define EKF_P_FLOOR 1e-12f
#define EKF_ROW_MAX 8

/* Process noise (continuous densities). */
typedef struct ekf_noise {
    float vrw;        /* accelerometer velocity random walk, m/s/sqrt(s) */
    float arw;        /* gyro angle random walk, rad/sqrt(s) */
    float gyro_sf;    /* angle noise per rad/s of body rate (scale factor / misalignment), sqrt(s) */
    float bg_rw;      /* gyro bias random walk, rad/s/sqrt(s) */
    float ba_rw;      /* accelerometer bias random walk, m/s^2/sqrt(s) */
    float gp_tau_s;   /* correlation time of the receiver position error, s (> 0) */
} ekf_noise_t;

typedef struct ekf {
    float P[EKF_N][EKF_N];
    uint32_t updates, rejects, repairs;
} ekf_t;

/* One sparse measurement row h (non-zero entries only). */
typedef struct ekf_row {
    uint8_t n;
    uint8_t idx[EKF_ROW_MAX];
    float val[EKF_ROW_MAX];
} ekf_row_t;

void ekf_init_diag(ekf_t *k, const float sigma[EKF_N]);
/* P <- Phi P Phi^T + Q dt. c_nb row-major, fn the mean specific force in NED over dt, rate_mag
 * the body rate magnitude (for the scale-factor term), dtemp_c the change of the low-passed sensor
 * temperature over dt (degC; 0 without a temperature). */
void ekf_propagate(ekf_t *k, const float c_nb[9], const float fn[3], float rate_mag, float dt, float dtemp_c,
                   const ekf_noise_t *q);
/* The nominal side of the temperature model: s->bg (axes y, z) += s->kt * dtemp_c. Call with the
 * same dtemp_c as ekf_propagate. */
void ekf_temp_drift(ins_state_t *s, float dtemp_c);
/* The nominal side of the receiver error model: s->gp *= 1 - dt / tau (its expected decay). */
void ekf_gp_decay(ins_state_t *s, float dt, float tau_s);
/* The receiver error state when the position was just taken from a fix with north/east sigmas
 * sig: estimate 0, unit variance, and the fix's correlated error is in the position error too
 * (dp = e + w with e = EKF_GP_FRAC sig x_r and dx_r = -x_r: cov(dp, dx_r) = -EKF_GP_FRAC sig). */
void ekf_gp_restart(ekf_t *k, ins_state_t *s, const float sig[2]);
/* Chi-square statistic y^T (H P H^T + R)^-1 y of an m-row measurement (m <= 3); negative when S
 * is not positive definite. */
float ekf_chi2(const ekf_t *k, const ekf_row_t *rows, const float *y, const float *r, int m);
/* Sequential scalar updates of m rows into dx (dx accumulates; start it at zero). */
void ekf_update(ekf_t *k, const ekf_row_t *rows, const float *y, const float *r, int m, float dx[EKF_N]);
/* Inject dx into the nominal state (closed loop); dx is then zero. */
void ekf_inject(ins_state_t *s, float dx[EKF_N]);
bool ekf_healthy(const ekf_t *k, const ins_state_t *s);

/* Measurement models. Each returns IBB_OK when fused, IBB_ERANGE when gated out (chi2_max > 0),
 * IBB_EINVAL for unusable input. chi2_out (optional) receives the statistic. y = h(x_hat) - z. */

/* GNSS position: z = antenna position (NED offset) at t - latency_s; lever_b antenna in body. */
int ekf_fuse_gnss_pos(ekf_t *k, ins_state_t *s, const float z_ned[3], const float sigma[3],
                      const float lever_b[3], float latency_s, float chi2_max, float *chi2_out);
/* GNSS horizontal velocity (N, E) at t - latency_s; acc_n the current NED acceleration. */
int ekf_fuse_gnss_vel(ekf_t *k, ins_state_t *s, const float z_ne[2], float sigma, const float acc_n[3],
                      float latency_s, float chi2_max, float *chi2_out);
/* Zero velocity (standstill); chi2_max > 0 refuses a "standstill" that is motion. */
int ekf_fuse_zupt(ekf_t *k, ins_state_t *s, float sigma, float chi2_max);
/* Zero angular rate (standstill): w_meas_b the mean raw rate, w_true_b the rate the standing vehicle
 * has (Earth rate in body). Re-estimates the gyro bias. */
int ekf_fuse_zaru(ekf_t *k, ins_state_t *s, const float w_meas_b[3], const float w_true_b[3], float sigma);
/* Non-holonomic constraint: the vehicle's lateral (y) and vertical (z) velocity are zero. The vehicle
 * frame is R_vb times the body (filter) frame: r_vb (row-major) is the residual mounting rotation
 * the header's mount_c_vb did not remove (nav.c estimates it); NULL = identity. */
int ekf_fuse_nhc(ekf_t *k, ins_state_t *s, const float r_vb[9], float sigma_lat, float sigma_vert, float chi2_max,
                 float *chi2_out);

#ifdef __cplusplus
}
#endif
#endif
