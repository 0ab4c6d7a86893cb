/*
 * Applying a triad calibration (paper eq. 5): X = M SF^-1 (X~ - B), with the upper-triangular
 * misalignment M = [[1, -Mz, My], [0, 1, -Mx], [0, 0, 1]] of eq. 4. Estimating the parameters
 * (Powell's dog leg, static-interval detection) is the calibration issue's work; this file is the
 * part every sample goes through.
 */
#ifndef IBB_CALIB_H
#define IBB_CALIB_H

#include "log/ibb_log.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Identity: SF = 1, M = 0, B = 0. */
void calib_identity(ibb_triad_cal_t *c);
/* Returns IBB_EINVAL when a scale factor is not a finite value in [0.5, 2]. */
int calib_check(const ibb_triad_cal_t *c);
void calib_apply(const ibb_triad_cal_t *c, const float raw[3], float out[3]);

#ifdef __cplusplus
}
#endif
#endif
