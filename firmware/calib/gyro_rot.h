/*
 * Gyroscope scale factors and misalignments from the rotations between static orientations
 * (imu_tk's idea, Tedaldi et al. 2014): the gyro, integrated over the motion from orientation k to
 * k+1, must turn the (calibrated) gravity direction seen at k into the one seen at k+1.
 *
 * Linearised so that no samples need to be kept: with the calibrated rate w = (I + E) w' (w' the
 * bias-corrected raw rate, E = M SF^-1 - I ~ [[-sx, -Mz, My], [0, -sy, -Mx], [0, 0, -sz]] to first
 * order, SF = 1 + s), the segment's rotation is R ~ (I + [d]x) R' with R' the product of the raw
 * increments and d = sum_i P_i E a_i = G p (P_i the raw rotation up to step i, a_i = w'_i dt,
 * p = [sx sy sz Mx My Mz]). Each segment keeps R' (9 floats) and G (3 x 6): 108 bytes. With the
 * gravity directions u_k, u_k+1: [w]x G p = w - u_k, w = R' u_k+1 (3 rows per segment); p from
 * linear least squares, sigmas from the residual variance. The first-order error is about the
 * square of the parameter errors (1 % scale over a 90 deg turn: ~1e-4 rad).
 */
#ifndef IBB_CALIB_GYRO_ROT_H
#define IBB_CALIB_GYRO_ROT_H

#include <stdbool.h>
#include <stdint.h>

#include "log/ibb_log.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct calib_gyro_seg {
    float R[9];      /* raw rotation end -> start frame (row-major) */
    float G[18];     /* d = G p, 3 x 6 row-major */
    int8_t from, to; /* pose indices */
    float cos_angle; /* cosine of the rotation angle ((trace R - 1) / 2) */
} calib_gyro_seg_t;

typedef struct gyro_rot {
    float R[9];
    float G[18];
} gyro_rot_t;

void gyro_rot_reset(gyro_rot_t *g);
/* One bias-corrected raw rate sample (rad/s) over dt seconds. */
void gyro_rot_step(gyro_rot_t *g, const float w[3], float dt);

typedef struct gyro_fit {
    bool ok;
    double p[6];       /* sx sy sz Mx My Mz */
    double sigma[6];
    double rms_before; /* rad: |R' u_k+1 - u_k| with the raw gyro */
    double rms_after;  /* rad: with the fitted parameters (first order) */
    int segments;
} gyro_fit_t;

/* The normal equations of the fit, accumulated one segment at a time (so a session that knows
 * the calibrated gravity directions while it runs keeps no segments: 344 bytes instead of 116
 * per segment). */
typedef struct gyro_rot_acc {
    double A[36], b[6], yy;
    int used;
} gyro_rot_acc_t;

void gyro_rot_acc_reset(gyro_rot_acc_t *a);
/* One segment between unit gravity directions uf (start) and ut (end); skipped (false) when its
 * turn is below the angle whose cosine is max_cos (compared as cosines: no acos). */
bool gyro_rot_acc_add(gyro_rot_acc_t *a, const calib_gyro_seg_t *seg, const float uf[3], const float ut[3],
                      float max_cos);
/* Solve the accumulated equations: linear least squares, sigmas from the residual variance (2
 * independent rows per segment). IBB_ERANGE when the rotations do not determine all six
 * parameters (fewer than 3 usable segments, no rotation about some axis: a sigma above 0.05). */
int gyro_rot_acc_solve(const gyro_rot_acc_t *a, gyro_fit_t *out);

#ifdef __cplusplus
}
#endif
#endif
