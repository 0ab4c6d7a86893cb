/*
 * printf("%.Nf") without printf, for ibb-sim's big outputs (track.csv, track.geojson, track.kml):
 * glibc's printf of a double with 9 decimals costs ~1,600 x86 instructions (arbitrary-precision
 * arithmetic), the row formatting was 12 % of a replay's instructions and the coordinate lists 7 %.
 *
 * fmt_fixed writes exactly the characters printf("%.*f", decimals, v) writes in the default
 * rounding mode (round to nearest): the decimal rounding of the EXACT binary value of v, a tie
 * (possible only when v * 10^decimals is exactly a half-integer) to even, and the sign whenever the
 * sign bit is set (so -0.0 and -0.0001 give "-0.000" as printf does). The exact value of a double
 * is m * 2^e with m < 2^53; for |v| < 1e9 and decimals <= 9, m * 10^decimals < 2^83 is held in 128
 * bits and the shift by -e rounds it exactly. Everything else (NaN, infinities, |v| >= 1e9, more
 * than 9 decimals, a compiler without 128-bit integers) goes to snprintf, so the output is printf's
 * in every case. tests/unit/host_sim_fmt_test.cpp compares it with snprintf on random and edge values.
 *
 * Header-only (static inline, C and C++) so that the unit test compiles the code ibb-sim runs.
 */
#ifndef IBB_SIM_FMT_FIXED_H
#define IBB_SIM_FMT_FIXED_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

/* Longest output of fmt_fixed for decimals <= 9: sign, 309 integer digits (DBL_MAX), point, 9
 * decimals ("-nan" and "-inf" are shorter). */
#define FMT_FIXED_MAX_LEN 320

/* v as printf("%.*f", decimals, v) into buf (cap bytes, NUL-terminated when cap > 0). Returns the
 * length printf would print (>= cap: truncated, as snprintf). */
static inline int fmt_fixed(char *buf, size_t cap, double v, int decimals)
{
#if defined(__SIZEOF_INT128__)
    static const uint64_t k_pow10[10] = { 1u,      10u,      100u,      1000u,      10000u,
                                          100000u, 1000000u, 10000000u, 100000000u, 1000000000u };
    const double a = v < 0.0 ? -v : v;
    if (decimals >= 0 && decimals <= 9 && a < 1e9 && cap > (size_t)(decimals + 12)) { /* NaN fails a < 1e9 */
        uint64_t bits;
        memcpy(&bits, &v, sizeof bits);
        const unsigned bexp = (unsigned)(bits >> 52) & 0x7FFu;
        const uint64_t frac = bits & ((UINT64_C(1) << 52) - 1u);
        const uint64_t m = bexp != 0u ? frac | (UINT64_C(1) << 52) : frac; /* subnormal: no hidden bit */
        const int e = bexp != 0u ? (int)bexp - 1075 : -1074;               /* |v| = m * 2^e */
        const uint64_t p10 = k_pow10[decimals];
        const unsigned __int128 x = (unsigned __int128)m * p10; /* < 2^53 * 2^30 */
        /* a < 1e9 < 2^30: e <= -23, so the value is x / 2^s with s = -e >= 23 */
        const unsigned s = (unsigned)-e;
        uint64_t q = 0u; /* s >= 100: x < 2^83 is below half of 2^s, rounds to zero */
        if (s < 100u) {
            const unsigned __int128 one = 1;
            const unsigned __int128 rem = x & ((one << s) - 1u), half = one << (s - 1u);
            q = (uint64_t)(x >> s); /* <= |v| * 10^decimals < 1e18: fits */
            if (rem > half || (rem == half && (q & 1u) != 0u)) {
                q++; /* round to nearest, a tie to even */
            }
        }
        uint64_t ip = q / p10, fp = q % p10;
        char tmp[32];
        int n = 0;
        do {
            tmp[n++] = (char)('0' + (int)(ip % 10u));
            ip /= 10u;
        } while (ip != 0u);
        char *p = buf;
        if ((bits >> 63) != 0u) {
            *p++ = '-';
        }
        while (n > 0) {
            *p++ = tmp[--n];
        }
        if (decimals > 0) {
            *p++ = '.';
            for (int i = decimals - 1; i >= 0; i--) {
                p[i] = (char)('0' + (int)(fp % 10u));
                fp /= 10u;
            }
            p += decimals;
        }
        *p = '\0';
        return (int)(p - buf); /* sign, <= 10 integer digits (a carry to 1e9), point: <= decimals + 12 < cap */
    }
#endif
    return snprintf(buf, cap, "%.*f", decimals, v);
}

#endif
