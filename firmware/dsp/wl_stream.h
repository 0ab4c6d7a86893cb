/*
 * Streaming wavelet de-noiser for one channel: consumes one sample per epoch and emits one
 * de-noised sample with a fixed, known delay. It keeps the last `window` samples (a power of two,
 * at most WLS_MAX_WINDOW), de-noises the whole window every epoch (denoise.h: forward lifting
 * transform, MAD or fixed sigma, universal threshold, inverse) and outputs the sample `delay`
 * epochs before the newest: output(t) estimates input(t - delay).
 *
 * The trade-off is the delay: the transform is circular (periodization), so samples near the
 * window's ends are mixed with the other end; a sample in the middle of the window
 * (delay = window / 2) is de-noised best, the newest (delay 0) worst. Measured on the static-cal
 * scenario's accelerometer noise (3.35 mg RMS, ./tools/bench calibration): RMSE 5.33 mg at delay
 * 0 (worse than raw), 2.70 at 8, 1.39 at 16, 1.33 at 32. The defaults (window 64, delay 16, db4,
 * 3 levels, hard) put the output 80 ms behind the input at 200 Hz. A causal
 * filter bank (algorithms.md section 1) would add (2^L - 1)(F - 1) samples: 245 ms for db4 with
 * L = 3. Neither is acceptable for a crash trigger: the collision stage must run on the
 * undelayed calibrated samples (docs/calibration.md says which stage uses which signal).
 *
 * Before the window has filled, the output is the raw input delayed by the same amount (the
 * oldest sample while fewer than delay samples exist), so the delay never changes.
 * Cost per sample: one forward + inverse transform of the window and a median of window/2
 * values (about 4k float operations for 64 samples with db4, 3 levels).
 */
#ifndef IBB_DSP_WL_STREAM_H
#define IBB_DSP_WL_STREAM_H

#include <stdbool.h>
#include <stdint.h>

#include "dsp/denoise.h"

#ifdef __cplusplus
extern "C" {
#endif

#define WLS_MAX_WINDOW 128

typedef struct wls_config {
    wl_kind_t wavelet;
    uint16_t window;      /* power of two, 2^levels <= window <= WLS_MAX_WINDOW */
    uint8_t levels;
    wl_thresh_t mode;
    uint16_t delay;       /* epochs, < window */
    float sigma;          /* > 0: fixed noise sigma (known sensor noise); 0: MAD per window */
} wls_config_t;

typedef struct wls {
    wls_config_t cfg;
    float ring[WLS_MAX_WINDOW];
    float work[WLS_MAX_WINDOW];
    float scratch[WLS_MAX_WINDOW / 2];
    uint16_t head;        /* next write position */
    uint32_t count;       /* samples pushed (saturates at window) */
    float last_sigma, last_thr;
} wls_t;

/* db4, window 64, 3 levels, hard, delay 16, MAD sigma. */
void wls_default_config(wls_config_t *cfg);
/* IBB_EINVAL for a bad configuration. */
int wls_init(wls_t *s, const wls_config_t *cfg);
/* Push one sample; *out is the de-noised sample of `delay` epochs ago. Returns 1 when *out is
 * de-noised, 0 while the window is still filling (delayed raw), IBB_EINVAL for a non-finite x
 * (not pushed; *out is the previous output position's raw value). */
int wls_push(wls_t *s, float x, float *out);
/* The configured delay in seconds at rate_hz. */
float wls_delay_s(const wls_t *s, float rate_hz);

#ifdef __cplusplus
}
#endif
#endif
