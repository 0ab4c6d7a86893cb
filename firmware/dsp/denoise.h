/*
 * Wavelet de-noising (Donoho-Johnstone VisuShrink), on the in-place layout of wavelet.h:
 * sigma = median(|cD_1|) / 0.6745 (the finest details are mostly noise), universal threshold
 * T = sigma sqrt(2 ln N), hard (keep |c| >= T, else 0, as pywt.threshold 'hard') or soft
 * (sign(c) max(|c| - T, 0)) thresholding of every detail band, approximation kept, inverse.
 * Equals the same recipe written with pywt.wavedec / pywt.threshold / pywt.waverec.
 *
 * Which to use (algorithms.md section 1, measured there with pywt on 200 Hz IMU noise): hard
 * thresholding lowers the RMSE of white noise (2.14 -> 1.52 mg at 2.2 mg), soft raises it.
 */
#ifndef IBB_DSP_DENOISE_H
#define IBB_DSP_DENOISE_H

#include <stddef.h>

#include "dsp/wavelet.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum wl_thresh { WL_THRESH_HARD = 0, WL_THRESH_SOFT } wl_thresh_t;

/* "hard" / "soft". IBB_EINVAL otherwise. */
int wl_thresh_from_name(const char *name, wl_thresh_t *out);

/* Median of |v[0..n-1]| (numpy convention: mean of the two middle values for even n).
 * v is reordered and overwritten with absolute values. n >= 1. */
float wl_median_abs(float *v, size_t n);

/* MAD noise estimate from cD_1 of a forward-transformed buffer; scratch holds n/2 floats. */
float wl_mad_sigma(const float *x, size_t n, float *scratch);

/* sigma sqrt(2 ln n) */
float wl_universal_threshold(float sigma, size_t n);

/* Threshold every detail band of a forward-transformed buffer (cA_L untouched). */
void wl_threshold(float *x, size_t n, int levels, float thr, wl_thresh_t mode);

/* Forward, threshold, inverse in place. sigma_fixed > 0 replaces the MAD estimate (a known
 * sensor noise); scratch holds n/2 floats (unused with sigma_fixed). sigma_out / thr_out may be
 * NULL. Returns 0 or IBB_EINVAL. */
int wl_denoise(wl_kind_t w, float *x, size_t n, int levels, wl_thresh_t mode, float sigma_fixed, float *scratch,
               float *sigma_out, float *thr_out);

#ifdef __cplusplus
}
#endif
#endif
