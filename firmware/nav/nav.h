/*
 * Navigation output and the navigation filter's interface.
 *
 * PARTIAL (Foundation): nav.c is a GNSS-driven navigator. Between fixes and through outages it
 * dead-reckons in 2-D: heading from the z gyro, speed from the last GNSS speed plus the
 * gravity-compensated longitudinal acceleration; its standard deviation grows with a simple
 * error model (see nav.c). No attitude filter, no bias estimation: that is the EKF's job. It is the seam the
 * GPS/INS EKF (the navigation issue) replaces; the output struct and the state names are the contract.
 */
#ifndef IBB_NAV_H
#define IBB_NAV_H

#include <stdbool.h>
#include <stdint.h>

#include "drivers/ublox.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum {
    NAV_STATE_NONE = 0,     /* no position yet */
    NAV_STATE_GNSS = 1,     /* last GNSS fix fresh (< 1.5 s) */
    NAV_STATE_DR = 2,       /* dead reckoning through a GNSS gap */
    NAV_STATE_DEGRADED = 3  /* dead reckoning too long to be trusted (sigma_h > 150 m) */
} nav_state_t;

const char *nav_state_str(nav_state_t s);

typedef struct nav_output {
    uint64_t t_us;
    nav_state_t state;
    double lat_deg, lon_deg;   /* output conversion only (10 Hz), not the hot path */
    float h_m;                 /* ellipsoidal height */
    float vel_ned_mps[3];
    float speed_mps;
    float roll_deg, pitch_deg, yaw_deg;
    float sigma_h_m, sigma_v_m;
    bool utc_valid;
    uint16_t utc_year; uint8_t utc_month, utc_day, utc_hour, utc_min;
    float utc_sec;
} nav_output_t;

typedef struct nav {
    /* gravity tracker: slow low-pass of specific force in the vehicle frame */
    float g_lp[3];
    bool g_init;
    bool hold_gravity;         /* frozen while a collision pulse is being measured */
    float lin_acc[3];          /* last specific force minus the gravity estimate, m/s^2 */
    float speed_mps;           /* along-track speed used by dead reckoning */
    float yaw_rate_rads;
    bool have_origin;
    double origin_lat_rad, origin_lon_rad; /* re-based origin: positions are float offsets */
    float origin_h_m;
    float pos_ned_m[3];
    float vel_ned_mps[3];
    float yaw_rad;
    float sigma_h_m, sigma_v_m;
    uint64_t last_fix_us, last_update_us;
    bool have_fix;
    nav_state_t state;
    gnss_fix_t last_fix;
    uint32_t fixes_used, fixes_rejected;
} nav_t;

void nav_init(nav_t *n);
/* One IMU epoch (rates and specific force in the vehicle frame, SI). */
void nav_predict(nav_t *n, uint64_t t_us, const float accel_mps2[3], const float rate_rads[3]);
/* A GNSS fix. Returns 0 if used, IBB_EINVAL if rejected (no fix / absurd values). */
int nav_gnss_update(nav_t *n, const gnss_fix_t *fix);
void nav_get_output(const nav_t *n, uint64_t t_us, nav_output_t *out);
/* Gravity-compensated acceleration of the last epoch in the vehicle frame (m/s^2). */
void nav_linear_accel(const nav_t *n, float out[3]);
/* Freeze the gravity estimate (true) while a pulse is measured, so it is not absorbed. */
void nav_hold_gravity(nav_t *n, bool hold);

#ifdef __cplusplus
}
#endif
#endif
