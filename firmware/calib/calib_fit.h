/*
 * Multi-position calibration of one triad (paper eq. 5-7): from the averaged readings v_k of n
 * static orientations, find zeta = [SFx SFy SFz Mx My Mz Bx By Bz] (eq. 6) minimising
 *     sum_k ( ||f(v_k, zeta)||^2 - ref^2 )^2,   f(v, zeta) = M SF^-1 (v - B)   (eq. 7, eq. 5)
 * with Powell's dog leg (dogleg.h). ref is the local normal gravity for accelerometers
 * (gravity.h). Parameter standard deviations: s^2 (J^T J)^-1 with s^2 = SSR / (n - 9), the
 * residual variance at the solution.
 *
 * Observability: the norm cost sees a misalignment only through products of two axes (e.g. Mz
 * through v_x v_y), so orientations on the six faces alone leave Mx, My, Mz undetermined. The
 * check below works on the normalised information matrix of an ideal sensor at the measured
 * directions u_k: rows [-ux^2, -uy^2, -uz^2, -uy uz, ux uz, -ux uy, -ux, -uy, -uz] (d r / d zeta
 * over 2 ref^2, biases in units of ref). The dilution of parameter j is sqrt((A^-1)_jj); the set
 * is refused when a dilution exceeds the limit (default 30), and the parameters named as
 * undetermined are found by elimination: the worst-determined one is fixed (taken out of the
 * information matrix) and the rest re-checked until it is within the limit, so of two parameters
 * that act alike (Bz and SFz when the z axis never changes sign) one is named. With random
 * orientations that limit refuses 34 % of 9-orientation sets and 0.2 % of 12-orientation sets
 * (numpy, 2000 draws each); 26 canonical orientations give 0.73, faces + corners 1.06.
 *
 * The fit is the same for any triad measured against a known magnitude: the magnetometer (hard
 * iron B, soft iron SF and M) uses it with the local field magnitude as ref (calib_session.h).
 *
 * Memory: every matrix lives in the caller's calib_fit_work_t (the observability scratch shares
 * it with the solver's), so no matrix is on the stack (a fit's deepest stack on the Cortex-M4 is
 * 1.2 KB, the check's 0.3 KB). Readings are accepted as double (tools, tests) or float (the
 * session's compact storage); the fit is double, the observability check float32 (it only compares
 * dilutions with the limit).
 */
#ifndef IBB_CALIB_FIT_H
#define IBB_CALIB_FIT_H

#include <stdbool.h>
#include <stdint.h>

#include "calib/dogleg.h"
#include "log/ibb_log.h"

#ifdef __cplusplus
extern "C" {
#endif

#define CALIB_MAX_POSES DL_MAX_N
#define CALIB_NPAR 9
#define CALIB_DILUTION_LIMIT 30.0

/* The 26 canonical orientations (6 faces, 12 edges, 8 corners), in the order of
 * tools/ibb/scenario's cal_orientations(). Each is the body direction that points down. */
#define CALIB_N_CANONICAL 26
/* Unit "down" direction of canonical orientation i (body frame). */
void calib_canonical_down(int i, double down[3]);
/* Short name: "+Z" (lying flat, z down), "+X-Y" (the x-(-y) edge down), "+X+Y+Z" (a corner). */
const char *calib_canonical_name(int i);
/* Nearest canonical orientation to a mean specific force (the reading is -g * down), or -1 when
 * none is within max_angle_rad. */
int calib_classify(const double f[3], double max_angle_rad);

typedef struct calib_observability {
    bool ok;
    uint16_t undetermined;    /* bit j: parameter j of zeta is not determined (0 when ok) */
    float dilution[CALIB_NPAR];
    float max_dilution;       /* HUGE_VALF when the information matrix is singular */
} calib_observability_t;

/* Scratch of the observability check and the suggestions (two 9 x 9 matrices, float32). */
typedef struct calib_obs_work {
    float A[CALIB_NPAR * CALIB_NPAR];
    float B[CALIB_NPAR * CALIB_NPAR];
} calib_obs_work_t;

/* v: n mean readings (any scale; only their directions matter). IBB_EINVAL for n < 1 or bad input.
 * The _f variants take float readings. */
int calib_check_observability(const double (*v)[3], int n, double limit, calib_obs_work_t *w,
                              calib_observability_t *o);
int calib_check_observability_f(const float (*v)[3], int n, double limit, calib_obs_work_t *w,
                                calib_observability_t *o);

/* The uncaptured canonical orientations that would lower the worst dilution most, best first.
 * captured: bit i set for canonical orientations already in v. Returns the count written. */
int calib_suggest(const double (*v)[3], int n, uint32_t captured, calib_obs_work_t *w, int *out, int max_out);
int calib_suggest_f(const float (*v)[3], int n, uint32_t captured, calib_obs_work_t *w, int *out, int max_out);

typedef struct calib_fit_result {
    ibb_triad_cal_t cal;          /* float copy for calib_apply and the log header */
    double zeta[CALIB_NPAR];      /* SFx SFy SFz Mx My Mz Bx By Bz */
    double sigma[CALIB_NPAR];     /* standard deviations, same order and units */
    double ref;                   /* the magnitude fitted against, input units */
    double rms_before;            /* RMS of ||v_k|| - ref (uncorrected), input units */
    double rms_after;             /* RMS of ||f(v_k, zeta)|| - ref */
    double max_after;             /* max |.| of the same */
    double residual_sigma;        /* sqrt(SSR / (n - 9)) of the eq. 7 residuals, units^2 */
    int n;
    dl_result_t solver;
    calib_observability_t obs;
} calib_fit_result_t;

typedef struct calib_fit_work {
    union {
        dl_work_t dl;             /* the solve, then the covariance */
        calib_obs_work_t obs;     /* the observability check before it */
    } u;
    const double (*vd)[3];        /* the readings: one of the two is set */
    const float (*vf)[3];
    int n_poses;
    double ref;
} calib_fit_work_t;

/* The eq. 7 residuals and Jacobian at zeta (exposed for tests). r[n], J[n*9]. */
void calib_fit_residuals(const double (*v)[3], int n, double ref, const double zeta[CALIB_NPAR],
                         double *r, double *J);

/* Solve. Returns 0; IBB_EINVAL for n < 10, n > CALIB_MAX_POSES, ref <= 0 or non-finite input;
 * IBB_ERANGE when the set is not observable (out->obs says which parameters) or the solution
 * leaves the plausible range (calib_check); the result fields are filled as far as they go. */
int calib_fit_triad(const double (*v)[3], int n, double ref, const dl_options_t *opt,
                    calib_fit_work_t *w, calib_fit_result_t *out);
int calib_fit_triad_f(const float (*v)[3], int n, double ref, const dl_options_t *opt,
                      calib_fit_work_t *w, calib_fit_result_t *out);

/* RMS of the readings' magnitudes (a starting reference when the true one is not known). */
double calib_rms_norm_f(const float (*v)[3], int n);

/* Re-express a solved fit with the scale factors' product set to 1 (the sensor's nominal gain kept
 * on average): SF /= k, ref *= k with k = cbrt(SFx SFy SFz). M, B and the fit's quality are
 * unchanged (f = M SF^-1 (v - B) scales by k); the SF sigmas are scaled by 1/k, which ignores the
 * constraint's own effect on them (see docs/calibration.md). For a field magnitude not known. */
void calib_fit_unit_gain(calib_fit_result_t *r);

#ifdef __cplusplus
}
#endif
#endif
