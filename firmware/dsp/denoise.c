/* Wavelet de-noising. See denoise.h. */
#include "dsp/denoise.h"

#include <math.h>
#include <string.h>

#include "hal/err.h"

int wl_thresh_from_name(const char *name, wl_thresh_t *out)
{
    if (name != NULL && strcmp(name, "hard") == 0) {
        *out = WL_THRESH_HARD;
        return IBB_OK;
    }
    if (name != NULL && strcmp(name, "soft") == 0) {
        *out = WL_THRESH_SOFT;
        return IBB_OK;
    }
    return IBB_EINVAL;
}

/* k-th smallest of v[0..n-1] (quickselect, Hoare partition; v reordered so that every element
 * before position k is <= v[k] and every element after is >= v[k]). Terminates on NaN too. */
static float select_kth(float *v, long n, long k)
{
    long lo = 0, hi = n - 1;
    while (hi > lo) {
        const float pivot = v[lo + (hi - lo) / 2];
        long i = lo, j = hi;
        while (i <= j) {
            while (v[i] < pivot) {
                i++;
            }
            while (v[j] > pivot) {
                j--;
            }
            if (i <= j) {
                const float t = v[i];
                v[i] = v[j];
                v[j] = t;
                i++;
                j--;
            }
        }
        if (k <= j) {
            hi = j;
        } else if (k >= i) {
            lo = i;
        } else {
            return v[k];
        }
    }
    return v[k];
}

float wl_median_abs(float *v, size_t n)
{
    if (n == 0) {
        return 0.0f;
    }
    for (size_t i = 0; i < n; i++) {
        v[i] = fabsf(v[i]);
    }
    const float hi = select_kth(v, (long)n, (long)(n / 2));
    if (n % 2 == 1) {
        return hi;
    }
    /* the lower middle is the largest value below position n/2 after the selection */
    float lo = v[0];
    for (size_t i = 1; i < n / 2; i++) {
        if (v[i] > lo) {
            lo = v[i];
        }
    }
    return 0.5f * (lo + hi);
}

float wl_mad_sigma(const float *x, size_t n, float *scratch)
{
    const size_t m = n / 2;
    for (size_t i = 0; i < m; i++) {
        scratch[i] = x[2 * i + 1]; /* cD_1 sits at the odd positions */
    }
    return wl_median_abs(scratch, m) / 0.6745f;
}

float wl_universal_threshold(float sigma, size_t n)
{
    return n > 1 ? sigma * sqrtf(2.0f * logf((float)n)) : 0.0f;
}

void wl_threshold(float *x, size_t n, int levels, float thr, wl_thresh_t mode)
{
    for (int b = 1; b <= levels; b++) {
        size_t first, stride, count;
        wl_band(n, levels, b, &first, &stride, &count);
        for (size_t i = 0; i < count; i++) {
            float *c = &x[first + i * stride];
            const float a = fabsf(*c);
            if (a < thr) {
                *c = 0.0f;
            } else if (mode == WL_THRESH_SOFT) {
                *c = (*c > 0.0f) ? a - thr : thr - a;
            }
        }
    }
}

int wl_denoise(wl_kind_t w, float *x, size_t n, int levels, wl_thresh_t mode, float sigma_fixed, float *scratch,
               float *sigma_out, float *thr_out)
{
    if (x == NULL || (mode != WL_THRESH_HARD && mode != WL_THRESH_SOFT) || (!(sigma_fixed > 0.0f) && scratch == NULL)) {
        return IBB_EINVAL;
    }
    int rc = wl_forward(w, x, n, levels);
    if (rc != IBB_OK) {
        return rc;
    }
    const float sigma = sigma_fixed > 0.0f ? sigma_fixed : wl_mad_sigma(x, n, scratch);
    const float thr = wl_universal_threshold(sigma, n);
    wl_threshold(x, n, levels, thr, mode);
    rc = wl_inverse(w, x, n, levels);
    if (sigma_out != NULL) {
        *sigma_out = sigma;
    }
    if (thr_out != NULL) {
        *thr_out = thr;
    }
    return rc;
}
