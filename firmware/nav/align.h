/*
 * Standstill detection and initial alignment helpers.
 *
 * Standstill (nav_still_t): exponential moving averages (time constant tau) of the specific force
 * and rate vectors and of their squared norms give the variance of each over the last ~tau
 * seconds: var = E[|x|^2] - |E[x]|^2. The IMU is "still" when both standard deviations stay below
 * their thresholds for at least min_still_s. A car on a smooth road at constant speed can look still
 * to an IMU without vibration, so nav.c also requires a low GNSS speed (fresh fix) or a low filter
 * speed before it applies a zero-velocity update.
 *
 * Alignment (paper eq. 13-17): roll and pitch from the averaged static specific force (f = -g in
 * body axes at rest, z down); heading from the tilt-compensated magnetometer, or from the GNSS course
 * once the car moves (nav.c).
 */
#ifndef IBB_NAV_ALIGN_H
#define IBB_NAV_ALIGN_H

#include <stdbool.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef struct nav_still_cfg {
    float tau_s;        /* averaging time constant */
    float accel_std;    /* m/s^2 */
    float gyro_std;     /* rad/s */
    float min_still_s;  /* how long both must hold */
    float accel_drift;  /* m/s^2: the mean may not move further than this from its value at the
                         * start of the quiet run (a smooth, steady acceleration has no variance) */
    float gyro_drift;   /* rad/s, likewise for the rate (a steady turn) */
} nav_still_cfg_t;

typedef struct nav_still {
    float f_mean[3], f_sq;
    float w_mean[3], w_sq;
    float accel_std, gyro_std; /* last computed */
    float still_s;             /* time the thresholds have held */
    float f_ref[3], w_ref[3];  /* means at the start of the quiet run */
    uint32_t n;
    bool still;
} nav_still_t;

void nav_still_init(nav_still_t *d);
/* One epoch; returns d->still. */
bool nav_still_update(nav_still_t *d, const nav_still_cfg_t *cfg, const float f[3], const float w[3], float dt);

/* Roll and pitch (rad) from the mean specific force at rest (paper eq. 13-14 in the z-down body
 * frame: roll = atan2(-fy, -fz), pitch = atan2(fx, sqrt(fy^2 + fz^2))). Returns false when |f| is
 * not close to gravity (0.5 g .. 1.5 g). */
bool nav_align_tilt(const float f_mean[3], float *roll, float *pitch);
/* Tilt-compensated magnetic heading (paper eq. 15-17 in the z-down body frame), rad, clockwise from
 * magnetic north; add the declination for true north. Returns false when the horizontal field is
 * too weak (< 1 % of the total: near the magnetic poles or a disturbed sensor). */
bool nav_align_mag_heading(const float m_b[3], float roll, float pitch, float *heading);

#ifdef __cplusplus
}
#endif
#endif
