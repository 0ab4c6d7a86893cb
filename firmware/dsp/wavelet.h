/*
 * Lifting-scheme discrete wavelet transform, multi-level, in place on a caller's fixed-size float
 * buffer, with pywt.wavedec(..., mode='periodization') conventions (circular boundary,
 * orthonormal / pywt normalisation, pywt's sample and sign conventions). Wavelets:
 *   haar     d = xo - xe; s = xe + d/2;                  cA = sqrt2 s, cD = -d/sqrt2
 *   bior2.2  LeGall 5/3: d = xo - (xe[n] + xe[n+1])/2; s = xe + (d[n-1] + d[n])/4; same scaling
 *   db2      Daubechies-Sweldens "D4" (4 taps): 3 lifting steps
 *   db4      8 taps: 5 lifting steps
 * The db2/db4 steps come from the Euclidean algorithm on pywt's polyphase matrix (a search over
 * the division choices, keeping the best-conditioned factorisation: largest |constant| 2.46 for
 * db4); they reproduce pywt to 1e-15 in double. Each step is a table row (predict: d += sum c_j
 * s[n + o_j], update: s += sum c_j d[n + o_j], indices modulo the channel length).
 *
 * Layout: after wl_forward(x, n, L) the buffer holds the coefficients interleaved in place
 * (level l works on stride 2^(l-1)): cA_L at x[k 2^L], cD_l at x[2^(l-1) + k 2^l]. wl_band()
 * gives the position of each pywt band; wl_pack() copies them out in pywt.wavedec order
 * [cA_L, cD_L, ..., cD_1]. n must be a multiple of 2^L.
 */
#ifndef IBB_DSP_WAVELET_H
#define IBB_DSP_WAVELET_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

#define WL_MAX_LEVELS 12

typedef enum wl_kind { WL_HAAR = 0, WL_DB2, WL_DB4, WL_BIOR22, WL_KIND_COUNT } wl_kind_t;

/* "haar", "db1", "db2", "d4", "db4", "bior2.2", "legall53" -> kind. IBB_EINVAL if unknown. */
int wl_from_name(const char *name, wl_kind_t *out);
/* pywt's name of a kind ("haar", "db2", "db4", "bior2.2"). */
const char *wl_name(wl_kind_t w);

/* IBB_EINVAL unless 1 <= levels <= WL_MAX_LEVELS, n > 0 and n divisible by 2^levels. */
int wl_check(size_t n, int levels);
int wl_forward(wl_kind_t w, float *x, size_t n, int levels);
int wl_inverse(wl_kind_t w, float *x, size_t n, int levels);

/* Band b of the pywt order (0 = cA_L, 1 = cD_L, ..., L = cD_1): first index, stride, count. */
void wl_band(size_t n, int levels, int band, size_t *first, size_t *stride, size_t *count);
/* Copy the interleaved coefficients out in pywt.wavedec order (out has n floats), and back. */
void wl_pack(const float *x, size_t n, int levels, float *out);
void wl_unpack(const float *in, size_t n, int levels, float *x);

#ifdef __cplusplus
}
#endif
#endif
