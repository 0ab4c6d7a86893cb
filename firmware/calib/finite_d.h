/*
 * isfinite() of a double by its exponent bits. On the soft-double ARM images gcc expands
 * isfinite(double) into two library comparisons (unordered, then |x| <= DBL_MAX), ~30 B at each
 * of the calibration's dozen call sites; this is the same predicate (exponent field not all ones,
 * IEEE 754 binary64) in a few integer instructions.
 */
#ifndef IBB_CALIB_FINITE_D_H
#define IBB_CALIB_FINITE_D_H

#include <stdbool.h>
#include <stdint.h>
#include <string.h>

static inline bool ibb_finite_d(double x)
{
    uint64_t u;
    memcpy(&u, &x, sizeof(u));
    return (u & 0x7ff0000000000000ull) != 0x7ff0000000000000ull;
}

#endif
