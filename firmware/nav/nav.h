/*
 * Navigation: a loosely coupled GNSS/INS error-state EKF (paper section 3.2, improved).
 *
 *   ins.c    strapdown mechanization in NED (quaternion, coning/sculling, Earth and transport
 *            rate, normal gravity); position as float offsets from a double origin (nav_t)
 *   ekf.c    17 error states (position, velocity, attitude, gyro bias, accel bias, gyro bias
 *            temperature coefficients of body y and z), closed loop,
 *            block-sparse covariance propagation, sparse sequential updates, chi-square gating
 *   align.c  standstill detector, tilt from averaged static specific force, magnetic heading
 *   nav.c    this facade: alignment (tilt at standstill, heading from the GNSS course once moving),
 *            GNSS position/velocity fusion with GST sigmas (HDOP fallback) and receiver latency,
 *            zero-velocity / zero-rate updates at standstill, the non-holonomic constraint while
 *            driving (with the estimated residual mounting pitch/yaw), health check and re-alignment,
 *            receiver checks (impossible speed, unreachable or inconsistent fixes), a receiver-only
 *            mode when the IMU is lost, output state machine.
 * docs/navigation.md describes the filter, its tuning and the measured figures.
 */
#ifndef IBB_NAV_H
#define IBB_NAV_H

#include <stdbool.h>
#include <stdint.h>

#include "drivers/ublox.h"
#include "nav/align.h"
#include "nav/ekf.h"
#include "nav/ins.h"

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
    /* added by the EKF (navigation issue) */
    float sigma_n_m, sigma_e_m, sigma_d_m; /* 1-sigma position, NED */
    bool aligned;              /* INS aligned and the EKF running */
    bool healthy;              /* covariance and state finite (false: re-aligning after a reset) */
    bool imu_ok;               /* false: no valid IMU sample for more than NAV_IMU_LOST_EPOCHS: GNSS-only mode */
    /* residual IMU-to-vehicle mounting the header's mount_c_vb did not remove (estimated online):
     * ZYX Euler pitch and yaw of R = C_vb_true * C_vb_header^T, and the seconds of driving it is from */
    float mount_pitch_deg, mount_yaw_deg, mount_s;
} nav_output_t;

/* Tuning and installation (const after nav_init_config; defaults in nav_config_default). */
typedef struct nav_config {
    float lever_b[3];          /* GNSS antenna position in the vehicle frame, m */
    float gnss_latency_s;      /* mean delay from the receiver's fix epoch to the last sentence, when
                                * the driver cannot time the sentences (gnss_fix_t.burst_us 0) */
    float gnss_out_delay_s;    /* receiver's delay from the fix epoch to its first byte (the mean
                                * latency is this plus the measured transmission) */
    ekf_noise_t noise;
    nav_still_cfg_t still;
    float zupt_sigma_mps, zaru_sigma_rads;
    float nhc_sigma_lat_mps, nhc_sigma_vert_mps; /* vertical: while the receiver's fixes are fresh */
    float nhc_sigma_vert_dr_mps; /* vertical, dead reckoning (no fresh fix) */
    float nhc_susp_rad_per_mps2; /* body pitch on the suspension per m/s^2 of longitudinal acceleration: the
                                  * vertical NHC sigma grows by speed x this x |a_x| (the sprung body does
                                  * not point along the wheels' velocity while it accelerates) */
    float chi2_pos, chi2_vel, chi2_nhc; /* gates (0 = off) */
    float gnss_h_scale, gnss_v_scale; /* receiver sigmas are multiplied by these (1: as reported) */
    uint16_t pos_reject_reset;  /* consecutive rejected fixes after which position/velocity are reset */
    uint16_t vel_reject_reset;  /* likewise for rejected velocities */
    float align_speed_mps;     /* GNSS speed above which the course gives the heading */
    float rebase_m;            /* re-base the origin beyond this horizontal offset */
    float output_tau_s;        /* a correction > 1 m reaches the output over this time (0 = at once) */
    bool estimate_mount;       /* estimate the residual mounting pitch and yaw and apply it to the NHC */
    float mount_tau_s;         /* memory of that estimate, in seconds of qualifying driving */
    float max_speed_mps;       /* a fix reporting a faster speed is refused outright */
    bool use_temp;             /* drive the gyro bias temperature coefficients (ekf.h) with nav_set_temp_c */
    float kt_sigma0;           /* their initial 1-sigma, rad/s per degC */
    float temp_tau_s;          /* low-pass of the sensor temperature (quantised to 1/8 degC) */
    uint8_t cov_decim;         /* covariance propagation every N epochs */
    uint8_t aid_decim;         /* ZUPT / ZARU / NHC every N epochs */
} nav_config_t;

typedef struct nav_stats {
    uint32_t fixes_used, fixes_rejected; /* position fixes fused / refused (range or gate) */
    uint32_t pos_gated, vel_gated, nhc_gated, zupt_gated; /* chi-square rejections */
    uint32_t zupts, nhcs, pos_resets, filter_resets, alignments;
    uint32_t bad_samples;      /* non-finite IMU samples skipped */
    uint32_t imu_lost;         /* times the IMU was declared lost (GNSS-only mode entered) */
    uint32_t speed_rejected;   /* fixes refused for an impossible speed (> max_speed_mps) */
    uint32_t jump_rejected;    /* fixes refused as unreachable from the last accepted fix */
    uint32_t far_resets;       /* an unreachable position believed after a consistent run of fixes */
    uint32_t mount_updates;    /* NHC epochs that refined the mounting estimate */
    uint32_t standstill_realigns; /* re-alignments at rest of a filter that contradicted a standing car */
    uint32_t diverged_resets;  /* persistent-rejection resets with the velocity > 5 m/s off: accel bias restarted */
} nav_stats_t;

/* Valid IMU samples missing for more than this many epochs: the IMU is lost (GNSS-only mode). */
#define NAV_IMU_LOST_EPOCHS 20u

typedef struct nav {
    nav_config_t cfg;
    /* gravity tracker (before alignment): slow low-pass of the specific force */
    float g_lp[3];
    bool g_init;
    uint32_t g_epochs;         /* epochs since the tracker (re)started */
    bool hold_gravity;         /* a collision pulse is being measured: no constraints, no re-alignment */
    float lin_acc[3];          /* last gravity-compensated acceleration, vehicle frame, m/s^2 */
    /* geodetic origin (double: float32 latitude has ~0.4 m steps) and the INS/EKF */
    bool have_origin;
    double origin_lat_rad, origin_lon_rad;
    float origin_h_m;
    ins_state_t ins;
    ins_earth_t earth;
    ekf_t ekf;
    /* alignment */
    nav_still_t still;
    bool tilt_ready, aligned, tilt_static;
    float tilt_q[4];           /* attitude before the heading is known (yaw arbitrary) */
    float tilt_q_static[4];    /* ... at the end of the last static average */
    float bg0[3];              /* gyro bias from the static average */
    float f_acc[3], w_acc[3];
    uint32_t n_acc;
    bool was_still;
    /* accumulators: covariance propagation and aiding */
    float fn_acc[3], rate_acc, dt_cov;
    uint8_t n_cov, n_aid;
    float w_aid[3];
    uint8_t n_aid_still;
    float out_offset[3];       /* output smoothing offset, NED, m (decays with output_tau_s) */
    float acc_n[3];            /* low-passed NED acceleration (latency compensation of velocity) */
    float w_last[3];           /* last bias-compensated rate */
    /* GNSS */
    bool have_fix;
    gnss_fix_t last_fix;
    float fix_ned[3];          /* last fix, NED offset */
    float fix_sigma_h, fix_sigma_v;
    float fix_v_ne[2];         /* the last fix's horizontal velocity (its own, or from the fix before) */
    bool fix_v_ok;
    uint64_t last_fix_us, last_update_us;
    float last_fix_tau_s;      /* the latency applied to the last accepted fix (its UTC is that much older) */
    float latency_s;           /* the mean latency in use */
    bool have_burst;           /* latency_s is averaged from the driver's burst times */
    bool have_tod;
    int64_t tod_offset_us;     /* EMA of (arrival time - UTC time of day), microseconds */
    uint16_t pos_rejected_run, vel_rejected_run;
    /* consistency of rejected fixes: the previous rejected fix (position, time, velocity) */
    float rej_ned[3], rej_v[2];
    uint64_t rej_us;
    /* fixes unreachable from the last accepted one: a run of mutually consistent ones (geodetic) */
    double far_lat_rad, far_lon_rad;
    uint64_t far_us;
    uint16_t far_run;
    uint16_t imu_bad_run;      /* consecutive epochs without a valid IMU sample */
    uint64_t rx_standing_us;   /* latest fix (accepted or gated) reporting a standing car */
    uint16_t contra_epochs;    /* quiet IMU + standing receiver + moving filter, consecutive epochs */
    bool imu_lost;
    /* residual mounting estimate (see nav_output_t) */
    float mount_pitch_rad, mount_yaw_rad, mount_s;
    float mreg[10];            /* regression sums: n, x, x^2, x^3, x^4, y, xy, z, xz, x^2 z (forgotten) */
    float la_sum[3];           /* vehicle-frame acceleration summed over the aiding interval: x, z gravity-
                                * compensated; y the raw specific force (the mounting yaw, nav.c) */
    /* IMU temperature (nav_set_temp_c): low-passed, and its value at the last propagation */
    bool have_temp, temp_new;
    float temp_in_c, temp_lp_c, temp_prop_c;
    uint16_t temp_age;         /* epochs since the last temperature (more than 200, 1 s: not used) */
    nav_state_t state;
    bool healthy;
    nav_stats_t stats;
    uint32_t fixes_used, fixes_rejected; /* kept for the foundation's users (= stats) */
} nav_t;

void nav_config_default(nav_config_t *cfg);
/* nav_init with a given configuration (nav_init uses nav_config_default). */
void nav_init_config(nav_t *n, const nav_config_t *cfg);

void nav_init(nav_t *n);
/* One IMU epoch (rates and specific force in the vehicle frame, SI). */
void nav_predict(nav_t *n, uint64_t t_us, const float accel_mps2[3], const float rate_rads[3]);
/* The IMU temperature of this epoch (degC; only differences matter: any constant offset is fine).
 * Call before nav_predict of the same epoch. Without it the temperature states are not used. */
void nav_set_temp_c(nav_t *n, float temp_c);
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
