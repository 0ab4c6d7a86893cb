/* Deterministic elementary functions (see ibb_math.h for the method and the accuracy). */
#include "util/ibb_math.h"

#include <math.h>
#include <stdbool.h>
#include <stdint.h>
#include <string.h>

/* pi/2 = SF_P1 + SF_P2 + SF_P3: SF_P1 has 8 significant bits and SF_P2 11, so j * SF_P1 and
 * j * SF_P2 are exact in float for j < 2^13 (|x| <= 8192). */
#define SF_P1 1.5703125f
#define SF_P2 4.837512969970703125e-4f
#define SF_P3 7.54979012640433e-8f
#define SF_TWO_OVER_PI 0.636619746685028f
#define SF_DIRECT_MAX 8192.0f

/* pi/2 = SD_P1 + SD_P2 + SD_P3 in double: SD_P1 has 31 significant bits and SD_P2 32, exact
 * products for j < 2^21 (|x| <= 2^20 after rounding). */
#define SD_P1 1.57079632673412561417
#define SD_P2 6.07710050630396597660e-11
#define SD_P3 2.02226624879595063154e-21
#define SD_TWO_OVER_PI 0.636619772367581382433

/* ln 2 = LN2_HI + LN2_LO; LN2_HI has 15 significant bits (k * LN2_HI exact for |k| <= 2^9). */
#define LN2_HI 0.693145751953125f
#define LN2_LO 1.42860676533018704504e-6f
#define LOG2E 1.44269502162933349609f
#define EXPF_MAX 88.72283f   /* above: +inf */
#define EXPF_MIN -103.972f   /* below: 0 (the result would be below half the smallest subnormal) */

#define PI_HI 3.14159274101257324219f
#define PI_LO -8.74227765734758577310e-8f
#define PIO2_HI 1.57079637050628662109f
#define PIO2_LO -4.37113882867379288655e-8f
#define PI6_HI 5.23598790168762207031e-1f
#define PI6_LO -1.45704630583054495219e-8f
#define SQRT3 1.73205077648162841797f
#define TAN_PI12 2.67949193716049194336e-1f

static float abs_f(float x)
{
    return x < 0.0f ? -x : x;
}

static bool neg_f(float x)
{
    uint32_t u;
    memcpy(&u, &x, sizeof(u));
    return (u >> 31) != 0u;
}

/* ---- float sin / cos ----------------------------------------------------------------------- */

/* sin(y) for |y| <= pi/4 (+ rounding): Taylor to y^11 (the y^13 term is below 7e-12). */
static float sin_kernel(float y)
{
    const float z = y * y;
    const float p = -1.6666667163e-1f +
                    z * (8.3333337680e-3f + z * (-1.9841270114e-4f + z * (2.7557319223e-6f + z * -2.5052108385e-8f)));
    return y + y * z * p;
}

/* cos(y) for |y| <= pi/4: Taylor to y^12 (the y^14 term is below 4e-13). */
static float cos_kernel(float y)
{
    const float z = y * y;
    const float p = 4.1666667908e-2f +
                    z * (-1.3888889225e-3f + z * (2.4801587642e-5f + z * (-2.7557319223e-7f + z * 2.0876756988e-9f)));
    return (1.0f - 0.5f * z) + z * z * p;
}

/* |x| = j * pi/2 + y with |y| <= pi/4 (about); returns j mod 4. ax is finite and >= 0. */
static uint32_t reduce_f(float ax, float *y)
{
    if (ax <= SF_DIRECT_MAX) {
        const int32_t j = (int32_t)(ax * SF_TWO_OVER_PI + 0.5f);
        const float fj = (float)j;
        *y = ((ax - fj * SF_P1) - fj * SF_P2) - fj * SF_P3;
        return (uint32_t)j & 3u;
    }
    /* Large arguments: the same reduction in double (exact products up to |x| = 2^20). */
    const double d = (double)ax;
    const int64_t j = (int64_t)(d * SD_TWO_OVER_PI + 0.5);
    const double dj = (double)j;
    *y = (float)(((d - dj * SD_P1) - dj * SD_P2) - dj * SD_P3);
    return (uint32_t)((uint64_t)j & 3u);
}

/* sin(|x|) (odd: the sign of x applied) or, with q_add 1 and odd false, cos(x): cos(t) = sin(t + pi/2),
 * one quadrant further. The quadrant q of sin: 0 sin_kernel, 1 cos_kernel, 2 -sin_kernel, 3 -cos_kernel. */
static float sincos_q(float x, uint32_t q_add, bool odd)
{
    if (!isfinite(x)) {
        return x - x; /* NaN for +-inf and NaN */
    }
    float y;
    const uint32_t q = (reduce_f(abs_f(x), &y) + q_add) & 3u;
    const float k = (q & 1u) ? cos_kernel(y) : sin_kernel(y);
    const float r = (q & 2u) ? -k : k;
    return (odd && neg_f(x)) ? -r : r;
}

void ibb_sincosf(float x, float *s, float *c)
{
    *s = sincos_q(x, 0u, true);
    *c = sincos_q(x, 1u, false);
}

float ibb_sinf(float x)
{
    return sincos_q(x, 0u, true);
}

float ibb_cosf(float x)
{
    return sincos_q(x, 1u, false);
}

/* ---- float exp ----------------------------------------------------------------------------- */

/* 2^k for -126 <= k <= 127, from its bits. */
static float pow2i(int32_t k)
{
    const uint32_t bits = (uint32_t)(k + 127) << 23;
    float f;
    memcpy(&f, &bits, sizeof(f));
    return f;
}

float ibb_expf(float x)
{
    if (x != x) {
        return x;
    }
    if (x > EXPF_MAX) {
        return INFINITY;
    }
    if (x < EXPF_MIN) {
        return 0.0f;
    }
    /* x = k ln2 + r, |r| <= ln2/2 (about); e^r by Taylor to r^8 (the r^9 term is below 2e-10). */
    const int32_t k = (int32_t)(x * LOG2E + (x < 0.0f ? -0.5f : 0.5f));
    const float fk = (float)k;
    const float r = (x - fk * LN2_HI) - fk * LN2_LO;
    const float p =
        5.0000000000e-1f +
        r * (1.6666667163e-1f +
             r * (4.1666667908e-2f + r * (8.3333337680e-3f + r * (1.3888889225e-3f + r * (1.9841270114e-4f + r * 2.4801587642e-5f)))));
    const float e = 1.0f + (r + r * r * p);
    /* e * 2^k as e * 2^k1 * 2^k2 with k1 = k / 2: both factors are normal floats for every k here
     * (-150 .. 128), and only the last product rounds (to a subnormal below -87.34). */
    const int32_t k1 = k / 2, k2 = k - k1;
    return e * pow2i(k1) * pow2i(k2);
}

/* ---- float atan2 --------------------------------------------------------------------------- */

/* atan(t) for 0 <= t <= 1: above tan(pi/12), atan(t) = pi/6 + atan(u), u = (sqrt3 t - 1) / (t + sqrt3),
 * |u| <= tan(pi/12); Taylor to u^15 (the u^17 term is below 1e-11). */
static float atan01(float t)
{
    float base_hi = 0.0f, base_lo = 0.0f, u = t;
    if (t > TAN_PI12) {
        u = (t * SQRT3 - 1.0f) / (t + SQRT3);
        base_hi = PI6_HI;
        base_lo = PI6_LO;
    }
    const float z = u * u;
    const float p =
        -3.3333334327e-1f +
        z * (2.0000000298e-1f +
             z * (-1.4285714924e-1f + z * (1.1111111194e-1f + z * (-9.0909093618e-2f + z * (7.6923079789e-2f + z * -6.6666670144e-2f)))));
    const float a = u + u * z * p;
    return base_hi + (a + base_lo);
}

float ibb_atan2f(float y, float x)
{
    if (x != x || y != y) {
        return x + y;
    }
    const float ax = abs_f(x), ay = abs_f(y);
    const bool swap = ay > ax;
    const float num = swap ? ax : ay, den = swap ? ay : ax;
    float t;
    if (den == 0.0f) {
        t = 0.0f; /* both zero */
    } else if (isinf(den)) {
        t = isinf(num) ? 1.0f : 0.0f;
    } else {
        t = num / den;
    }
    float a = atan01(t);
    if (swap) {
        a = (PIO2_HI - a) + PIO2_LO;
    }
    if (neg_f(x)) {
        a = (PI_HI - a) + PI_LO;
    }
    return neg_f(y) ? -a : a;
}

/* ---- double sin / cos (geodetic conversions) ----------------------------------------------- */

/* Taylor coefficients of sin(y) / y - 1 in z = y^2 (to y^19; the y^21 term is below 1e-21) and of
 * (cos(y) - 1 + y^2/2) / y^4 (to y^20; the y^22 term is below 1e-22), highest order first for Horner. */
static const double k_sin_d[9] = {
    -8.22063524662432971696e-18, 2.81145725434552076320e-15, -7.64716373181981647590e-13,
    1.60590438368216145994e-10, -2.50521083854417187751e-8,  2.75573192239858906526e-6,
    -1.98412698412698412698e-4, 8.33333333333333333333e-3,   -1.66666666666666666667e-1,
};
static const double k_cos_d[9] = {
    4.11031762331216485848e-19, -1.56192069685862264622e-16, 4.77947733238738529744e-14,
    -1.14707455977297247139e-11, 2.08767569878680989792e-9,  -2.75573192239858906526e-7,
    2.48015873015873015873e-5,  -1.38888888888888888889e-3,  4.16666666666666666667e-2,
};

__attribute__((noinline)) static double horner_d(const double c[9], double z)
{
    double p = c[0];
    for (int i = 1; i < 9; i++) {
        p = c[i] + z * p;
    }
    return p;
}

/* sin (q even) or cos (q odd) of |y| <= pi/4, negated for q 2 and 3 */
static double kernel_d(double y, uint32_t q)
{
    const double z = y * y;
    double r;
    if (q & 1u) {
        r = (1.0 - 0.5 * z) + z * z * horner_d(k_cos_d, z);
    } else {
        r = y + y * z * horner_d(k_sin_d, z);
    }
    return (q & 2u) ? -r : r;
}

static uint32_t reduce_d(double ax, double *y)
{
    const int64_t j = (int64_t)(ax * SD_TWO_OVER_PI + 0.5);
    const double dj = (double)j;
    *y = ((ax - dj * SD_P1) - dj * SD_P2) - dj * SD_P3;
    return (uint32_t)((uint64_t)j & 3u);
}

/* as sincos_q, in double */
static double sincos_d(double x, uint32_t q_add, bool odd)
{
    if (!isfinite(x)) {
        return x - x;
    }
    const double ax = x < 0.0 ? -x : x;
    double y;
    const uint32_t q = (reduce_d(ax, &y) + q_add) & 3u;
    const double r = kernel_d(y, q);
    return (odd && x < 0.0) ? -r : r;
}

double ibb_sin(double x)
{
    return sincos_d(x, 0u, true);
}

double ibb_cos(double x)
{
    return sincos_d(x, 1u, false);
}

/* ---- rounding to an integer ------------------------------------------------------------------ */

int32_t ibb_lround_i32(double x)
{
    const int32_t t = (int32_t)x;  /* toward zero */
    const double f = x - (double)t; /* exact: the fraction */
    return f >= 0.5 ? t + 1 : (f <= -0.5 ? t - 1 : t);
}

uint32_t ibb_lroundf_u32(float x)
{
    if (!(x >= 0.0f)) {
        return x < 0.0f ? 0u : UINT32_MAX;
    }
    if (x >= 4294967296.0f) {
        return UINT32_MAX;
    }
    const uint32_t t = (uint32_t)x;
    return x - (float)t >= 0.5f && t != UINT32_MAX ? t + 1u : t; /* the fraction is exact below 2^24 */
}
