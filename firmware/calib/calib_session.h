/*
 * A calibration session as a state machine a console (or ibb-sim calibrate, or a test) drives:
 *
 *     calib_session_default_config(&cfg); cfg.lat_rad = ...; cfg.h_m = ...;
 *     calib_session_init(&s, &cfg);
 *     every epoch: ev = calib_session_feed(&s, accel_mps2, gyro_rads, mag_ut_or_NULL); // raw SI
 *                  (ev says when the initial still period ended, when an orientation was captured)
 *     calib_session_progress(&s, &p);        // phase, orientations captured, static now, ready
 *     calib_session_missing(&s, idx, 6);     // canonical orientations still missing, most useful first
 *     calib_session_solve(&s, &result);      // accelerometer and magnetometer fits, gyro bias (and
 *                                            // scale/misalignment), or which parameters cannot be
 *                                            // determined yet
 *
 * Static detection (imu_tk's scheme, Tedaldi et al. 2014): the accelerometer's variance over a
 * sliding window (sum of the three axes' variances, default 0.25 s) is compared with k times the
 * variance measured over an initial still period (default 5 s, k = 3). The accelerometer alone
 * cannot see a slow turn (a 0.25 s window misses rotations below ~6 deg/s at 3 mg noise), which
 * would put rotation rate into the gyro bias, so a window is static only if also the gyro's
 * window mean stays within (k+1)^2 times its expected scatter ((k+1)^2 sigma_g^2 / W summed over
 * the axes, about 0.4 deg/s for the L3GD20) of the initial period's mean. A run of static windows
 * lasting at least min_static_s (default 2 s) becomes one orientation, averaged over exactly its
 * static samples (the window that saw motion start is taken out again). The initial period is
 * restarted when its window variances spread by more than 10x (the unit was moved).
 *
 * Gyroscope: the bias is the mean rate over all static samples (its sigma from the spread of the
 * per-orientation means). The Earth rate (7.3e-5 rad/s, below the L3GD20's 0.03 dps/sqrt(Hz)
 * noise) is not modelled: it averages out over well-spread orientations and is left in
 * otherwise. Gyro scale factors and misalignments: only when the caller gives the accelerometer
 * calibration in use (config.accel_cal): the gyro is integrated over each motion between captured
 * orientations (paused while the window is static; at the static -> moving transition the
 * window's older samples are integrated first, since the motion began inside it), with the mean
 * rate of the orientation it starts from subtracted, and each turn goes into gyro_rot.h's normal
 * equations against the calibrated gravity directions as soon as it ends. Otherwise they stay 1
 * and 0. See docs/calibration.md.
 *
 * Magnetometer (optional, calib_session_feed's mag argument): every orientation also keeps the
 * mean field reading of its static samples, and the solve fits the same triad model (hard iron B,
 * soft iron SF and M) on those means with the same dog leg and observability check, against the
 * local field magnitude: config.mag_field_ut when given (e.g. from a geomagnetic model for the
 * site), otherwise the data's own magnitude with the scale factors' product held at 1 (the overall
 * gain of a norm fit is not observable: multiplying every SF and the magnitude by one factor leaves
 * the cost unchanged, so a 10th "magnitude" parameter would make J^T J singular).
 *
 * Memory (float32 where precision allows): the ring keeps the last CALIB_RING samples as int16 at
 * fixed resolutions far below the sensors' noise (accel 1/2048 m/s^2, gyro 1/4096 rad/s, mag 1/64
 * uT: quantisation 0.05 mg, 0.014 deg/s, 0.016 uT against 3 mg, 0.4 deg/s, 0.25 uT of noise per
 * sample); the running sums of a static interval are exact integer sums of those counts (2000
 * samples of ~9.8 m/s^2 summed in float32 would lose ~0.1 mg, the size of the bias precision we
 * are after; the same sums in double were exact too, and are what the integers give back); the orientation means
 * are float32 (1e-7 relative: 1 ug). The solver's and the observability check's matrices live in
 * the session's work (no large stack frames). Everything is fixed-size (sizeof(calib_session_t)
 * in docs/calibration.md), meant to be allocated once (static) by the console, which may share it
 * with buffers idle during calibration.
 */
#ifndef IBB_CALIB_SESSION_H
#define IBB_CALIB_SESSION_H

#include <stdbool.h>
#include <stdint.h>

#include "calib/calib_fit.h"
#include "calib/gyro_rot.h"

#ifdef __cplusplus
extern "C" {
#endif

#define CALIB_WIN_MAX 64
/* L3GD20-class spread of an uncalibrated part (1 sigma): scale 1 %, misalignment 0.5 deg */
#define CALIB_GYRO_PRIOR_SF 0.01
#define CALIB_GYRO_PRIOR_M 0.0087
#define CALIB_RING 92   /* window + end guard + 1, samples (defaults 50 + 40) */
/* ring resolutions (per int16 count) */
#define CALIB_Q_ACC (1.0f / 2048.0f)  /* m/s^2: +-16 m/s^2 */
#define CALIB_Q_GYRO (1.0f / 4096.0f) /* rad/s: +-8 rad/s */
#define CALIB_Q_MAG (1.0f / 64.0f)    /* uT: +-512 uT */

typedef struct calib_session_config {
    float rate_hz;          /* samples per second fed (the epoch rate, 200) */
    float init_static_s;    /* initial still period that sets the threshold */
    float window_s;         /* sliding variance window (at most CALIB_WIN_MAX samples) */
    float threshold_k;      /* static when window variance < k * initial variance */
    float min_static_s;     /* shortest run that counts as an orientation */
    float classify_deg;     /* max angle to a canonical orientation for it to count as captured */
    float end_guard_s;      /* also dropped from the end of each static run (default 0.2 s): a turn
                               starts slowly, before the window sees it; window + guard must fit
                               in CALIB_RING samples */
    double lat_rad, h_m;    /* site, for the normal gravity reference */
    uint8_t min_orientations; /* solve refuses below this (default 12) */
    float mag_field_ut;     /* local field magnitude for the magnetometer fit; 0: from the data */
    /* Gyro scale/misalignment from the rotations between orientations (gyro_rot.h) need the
     * accelerometer calibration already in use (NULL: bias only). The gravity direction of each
     * orientation is then known when it is captured, and the rotation fit is accumulated segment
     * by segment (gyro_rot_acc_t; nothing kept per segment). */
    const ibb_triad_cal_t *accel_cal;
} calib_session_config_t;

typedef enum calib_phase {
    CALIB_PHASE_INIT = 0,   /* keep the unit still: measuring the noise */
    CALIB_PHASE_CAPTURE,    /* turn it from orientation to orientation */
    CALIB_PHASE_FULL        /* CALIB_MAX_POSES orientations: solve */
} calib_phase_t;

typedef enum calib_event {
    CALIB_EV_NONE = 0,
    CALIB_EV_INIT_DONE,     /* threshold set; capture begins */
    CALIB_EV_INIT_RESTART,  /* the unit moved during the initial period */
    CALIB_EV_STATIC,        /* a static run began */
    CALIB_EV_CAPTURED,      /* a static run ended long enough: new orientation (last_pose) */
    CALIB_EV_TOO_SHORT,     /* a static run ended too short (or implausible magnitude): ignored */
    CALIB_EV_FULL           /* no room for more orientations */
} calib_event_t;

typedef struct calib_pose {
    float acc[3];           /* mean specific force, m/s^2 (raw) */
    float mag[3];           /* mean field, uT (raw); valid when has_mag */
    uint32_t samples;
    bool has_mag;
    int8_t canonical;       /* calib_classify(), -1 if between canonical orientations */
} calib_pose_t;

typedef struct calib_progress {
    calib_phase_t phase;
    int poses;              /* orientations captured (not counting the pending one) */
    bool pending;           /* the orientation held now is already long enough: it counts in
                               ready, undetermined, captured_mask and missing, and becomes a
                               pose when the unit moves (or on flush/solve) */
    int canonical_captured; /* distinct canonical orientations among them */
    uint32_t captured_mask; /* bit i: canonical orientation i captured */
    bool is_static;         /* the current window is static */
    float static_s;         /* duration of the current static run */
    float init_left_s;      /* INIT: seconds of stillness still needed */
    bool ready;             /* enough orientations and all 9 parameters determined */
    uint16_t undetermined;  /* parameters not yet determined (bit j of zeta) */
    float threshold;        /* window-variance threshold, (m/s^2)^2 */
} calib_progress_t;

typedef struct calib_session_result {
    calib_fit_result_t accel;
    calib_fit_result_t mag; /* mag.ref: the field magnitude used, uT */
    int mag_rc;             /* the magnetometer fit: 0, IBB_ENOENT (no mag samples), IBB_EAGAIN
                               (too few orientations with mag), IBB_ERANGE (not observable /
                               implausible: mag.obs says which parameters) */
    ibb_triad_cal_t gyro;   /* bias; sf and m too when gyro_rot.ok (else 1 and 0) */
    gyro_fit_t gyro_rot;    /* scale/misalignment fit (config.accel_cal), ok false if not run */
    bool gyro_rot_applied;  /* gyro.sf / gyro.m hold it: every sigma below the spread of an
                               uncalibrated part (CALIB_GYRO_PRIOR_*), so it beats identity */
    float gyro_bias_sigma[3];
    double gravity;         /* reference magnitude used, m/s^2 */
} calib_session_result_t;

typedef struct calib_session {
    calib_session_config_t cfg;
    uint16_t win;           /* window, samples */
    uint32_t init_n, min_n; /* samples */
    int16_t ring[CALIB_RING][9]; /* accel, gyro, mag (mag[0] INT16_MIN: no mag sample) */
    uint16_t head, count;   /* count: samples in the ring (window = the newest win of them) */
    uint16_t guard;         /* end guard, samples */
    calib_phase_t phase;
    uint32_t init_seen;     /* samples since the initial period (re)started */
    double init_var_sum;
    uint32_t init_var_n;
    float init_var_min, init_var_max;
    float threshold;
    float last_var;
    int64_t init_g_sum[3], init_g_sq; /* gyro over the initial period: sums of the ring's counts and squares */
    float g_ref[3];         /* mean gyro rate of the initial period (bias + Earth rate) */
    float g_threshold;      /* (rad/s)^2 on |window mean rate - g_ref|^2 */
    bool is_static, in_run;
    /* sums of the ring's int16 counts of the running static interval: exact, and times the
     * resolution (a power of two) exactly the double sums of the quantised values */
    int64_t run_a[3], run_g[3], run_m[3];
    uint32_t run_n, run_mn;
    /* orientations: accel means (one spare row for the pending one), mag means of those that had
     * mag samples, packed */
    float p_acc[CALIB_MAX_POSES + 1][3];
    float p_mag[CALIB_MAX_POSES][3];
    uint16_t p_samples[CALIB_MAX_POSES];
    int8_t p_canon[CALIB_MAX_POSES];
    int8_t p_mag_idx[CALIB_MAX_POSES]; /* row of p_mag, -1 none */
    int n_poses, n_mag;
    /* gyro bias: sums over the orientations of n_k m_k, m_k, m_k^2 (m_k the mean rate of pose k) */
    double gb_wsum[3], gb_sum[3], gb_sq[3];
    uint32_t gb_total;
    uint32_t captured_mask;
    double gravity;
    gyro_rot_t rot;         /* rotation since the last captured orientation */
    float seg_bias[3];      /* rate subtracted while integrating: the last orientation's mean */
    float u_prev[3];        /* calibrated gravity direction of the last orientation (accel_cal) */
    gyro_rot_acc_t gacc;    /* the rotation fit's normal equations (accel_cal) */
    bool rot_active;
    int8_t rot_from;
    int n_segs;
    calib_fit_work_t work;  /* the solver's and the observability check's scratch */
} calib_session_t;

void calib_session_default_config(calib_session_config_t *cfg);
/* IBB_EINVAL for a bad configuration (rates, window longer than CALIB_WIN_MAX, latitude). */
int calib_session_init(calib_session_t *s, const calib_session_config_t *cfg);
/* One raw sample (m/s^2, rad/s, and uT or NULL when this epoch has no magnetometer sample).
 * Returns a calib_event_t (>= 0) or IBB_EINVAL for a non-finite sample (ignored). Constant time:
 * O(window) float operations. */
int calib_session_feed(calib_session_t *s, const float acc[3], const float gyro[3], const float *mag);
/* End the current static run as if motion began (used by solve; a console may call it on
 * "done"). Returns CALIB_EV_CAPTURED, CALIB_EV_TOO_SHORT or CALIB_EV_NONE. */
int calib_session_flush(calib_session_t *s);
/* (The session is not const here: the observability check uses its work area.) */
void calib_session_progress(calib_session_t *s, calib_progress_t *p);
/* Uncaptured canonical orientations, the most useful first. Returns the count written. Each
 * suggestion costs about 26 observability checks: ask for the few you show. */
int calib_session_missing(calib_session_t *s, int *out, int max_out);
/* How many canonical orientations are not captured yet (counting the one held now). */
int calib_session_uncaptured(const calib_session_t *s);
/* Orientation i (0 .. n_poses - 1) into *out; false when there is none. */
bool calib_session_pose(const calib_session_t *s, int i, calib_pose_t *out);
/* Solve. 0 ok; IBB_EAGAIN: fewer than min_orientations (result->accel.n says how many);
 * IBB_ERANGE: not observable (result->accel.obs.undetermined) or implausible solution. The
 * magnetometer fit's outcome is result->mag_rc, the gyro rotation fit's result->gyro_rot.ok (both
 * independent of the accelerometer's fit). */
int calib_session_solve(calib_session_t *s, calib_session_result_t *result);
/* "SFx".."Bz": the name of parameter j of zeta. */
const char *calib_param_name(int j);

#ifdef __cplusplus
}
#endif
#endif
