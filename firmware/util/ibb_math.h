/*
 * Project-owned elementary functions for the firmware paths.
 *
 * Why: newlib (ARM) and glibc (x86) return a different last bit for 8-10 % of the arguments of
 * sinf/cosf/expf (docs/performance.md), so the same replay on the board and on the host drifted
 * apart in dead reckoning. These functions use only IEEE-754 +, -, *, / and integer conversions in
 * a fixed order (the build has -ffp-contract=off), so every target with IEEE round-to-nearest
 * single and double arithmetic (FPv4-SP + soft double on the Cortex-M4F, SSE on x86-64) computes
 * bit-identical results. They also keep the double-precision sin/cos of libm (its large-argument
 * reduction is ~5 KB of flash) out of the image.
 *
 * Method: Cody-Waite argument reduction with a split constant (pi/2 for sin/cos, ln 2 for exp),
 * a further pi/6 step for atan, then the Taylor series on the reduced interval, truncated where the
 * next term is below 1e-9 of the result (float) or 1e-19 (double). No tables but the series'
 * coefficients.
 * Accuracy, measured by tests/unit/util_math_test.cpp against the host's long double libm:
 *   ibb_sinf, ibb_cosf   <= 1.6 ulp where |result| > 1e-3, absolute error <= 1e-7 everywhere up to
 *                        |x| = 2^20 (|x| > 8192 is reduced in double); measured 1.57 ulp, 9.3e-8
 *   ibb_expf             <= 1 ulp from -103.97 to 88.72 (subnormal results below -87.34);
 *                        0 below, +inf above; measured 0.95 ulp
 *   ibb_atan2f           <= 2.6 ulp, absolute error <= 3e-7 rad; measured 2.52 ulp, 3.0e-7 rad;
 *                        signed zeros and infinities as C's atan2
 *   ibb_sin, ibb_cos     |x| <= 1e5: relative error <= 4e-16 (|result| > 1e-3), absolute <= 4e-16
 * NaN in gives NaN out; +-inf gives NaN for sin/cos.
 */
#ifndef IBB_UTIL_MATH_H
#define IBB_UTIL_MATH_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

float ibb_sinf(float x);
float ibb_cosf(float x);
void ibb_sincosf(float x, float *s, float *c);
float ibb_expf(float x);
float ibb_atan2f(float y, float x);
/* Double precision, for the geodetic conversions (latitude, longitude in radians). */
double ibb_sin(double x);
double ibb_cos(double x);
/* C's lround for |x| < 2^31 - 1 (the caller keeps it there): the nearest integer, halfway cases
 * away from zero; the libm version is 124 B of flash more. */
int32_t ibb_lround_i32(double x);
/* C's lroundf for 0 <= x < 2^32 (negative: 0; above or NaN: UINT32_MAX). */
uint32_t ibb_lroundf_u32(float x);

#ifdef __cplusplus
}
#endif
#endif
