/*
 * NMEA 0183 encoder for the fused navigation solution: GGA, RMC and GST sentences written into a
 * caller's buffer. Numbers in, one sentence out ("$GN...*hh\r\n", NUL-terminated); no heap, no
 * printf: every field is formatted as fixed point by hand, so the board needs no floating-point
 * printf. docs/outputs.md ("track.nmea") describes the fields exactly as written here.
 *
 * Talker "GN" (combined GNSS), not "GP" (GPS only): the solution combines the receiver's fixes
 * (GPS, or GPS + GLONASS on a u-blox 7, which then talks "GN" itself) with the inertial sensors, so
 * it is not a GPS-only position; "GN" is the talker NMEA 0183 gives a position from more than one
 * satellite system, and gpsd reads it (tools/tests/test_nmea_out.py).
 */
#ifndef IBB_DRIVERS_NMEA_EMIT_H
#define IBB_DRIVERS_NMEA_EMIT_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Longest sentence the standard allows, '$' to LF inclusive, and a buffer that holds it with its NUL. */
#define NMEA_EMIT_MAX_LEN 82
#define NMEA_EMIT_BUF_LEN (NMEA_EMIT_MAX_LEN + 1)

/* What the position is. Codes written (GGA quality / RMC status / RMC mode):
 *   NMEA_EMIT_NOFIX        0 / V / N   no position: position, speed and course fields empty
 *   NMEA_EMIT_GNSS         1 / A / A   autonomous: the filter with a fresh receiver fix
 *   NMEA_EMIT_DR           6 / A / E   estimated (dead reckoning) through a GNSS gap
 *   NMEA_EMIT_DR_UNTRUSTED 6 / V / E   dead reckoning for too long: still the estimate, flagged void */
typedef enum {
    NMEA_EMIT_NOFIX = 0,
    NMEA_EMIT_GNSS = 1,
    NMEA_EMIT_DR = 2,
    NMEA_EMIT_DR_UNTRUSTED = 3
} nmea_emit_mode_t;

typedef struct nmea_emit_fix {
    nmea_emit_mode_t mode;
    /* UTC: time of day in ms since 00:00 of the date; values of a day or more carry into the
     * following days (up to NMEA_EMIT_MAX_CARRY_DAYS), so "last fix time + elapsed" can be passed. */
    bool time_valid;
    uint32_t tod_ms;
    bool date_valid;
    uint16_t year;
    uint8_t month, day;
    /* Position (ignored in NMEA_EMIT_NOFIX). Double: the navigator's output is double (float32
     * latitude has ~1 m steps); used once per sentence, not on the 200 Hz path. */
    double lat_deg, lon_deg;
    bool alt_valid;
    float alt_msl_m;          /* above mean sea level (GGA) */
    bool geoid_valid;
    float geoid_sep_m;        /* geoid above the ellipsoid (GGA); h_ellipsoid = alt_msl + sep */
    uint8_t num_sv;           /* satellites used (GGA) */
    bool hdop_valid;
    float hdop;
    bool speed_valid;
    float speed_mps;          /* horizontal speed over ground (RMC, in knots) */
    bool course_valid;
    float course_deg;         /* course over ground, true, [0, 360) after wrapping (RMC) */
    bool sigma_valid;
    float sigma_n_m, sigma_e_m, sigma_d_m; /* 1-sigma position error, NED (GST lat/lon/alt) */
} nmea_emit_fix_t;

#define NMEA_EMIT_MAX_CARRY_DAYS 31u

/* Each returns the sentence length in characters (CR LF included, NUL excluded), or
 * IBB_ENOSPC when cap < NMEA_EMIT_BUF_LEN; IBB_EINVAL for a NULL pointer, an unknown mode, a
 * non-finite value in a field marked valid, a course beyond +-1e6 degrees, a latitude outside
 * [-90, 90], a longitude outside [-180, 180] or a date that is not a calendar date; IBB_ERANGE
 * when the time carries past NMEA_EMIT_MAX_CARRY_DAYS. Nothing usable is in buf after an error.
 * Values are clamped to the plausibility limits of drivers/nmea.c (so no checking reader refuses
 * them): altitude to [-1000.0, 50000.0] m, geoid separation to [-200.0, 200.0] m, HDOP to
 * [0.01, 99.99], satellites to 99, speed to 1000.000 kn, sigmas to 99999.99 m. */
int nmea_emit_gga(const nmea_emit_fix_t *f, char *buf, size_t cap);
int nmea_emit_rmc(const nmea_emit_fix_t *f, char *buf, size_t cap);
int nmea_emit_gst(const nmea_emit_fix_t *f, char *buf, size_t cap);

/* XOR of the characters between '$' and '*' (or the end) of s: the NMEA checksum. */
uint8_t nmea_emit_checksum(const char *s);

#ifdef __cplusplus
}
#endif
#endif
