/*
 * Streaming NMEA 0183 parser, fed byte by byte from the receiver UART. No heap.
 * A sentence is accepted only with a valid '*hh' checksum and at most NMEA_MAX_LEN characters
 * from '$' to the end of the checksum (the standard's 82 including CR LF); a longer one is
 * rejected whole, never truncated into a valid-looking sentence.
 */
#ifndef IBB_DRIVERS_NMEA_H
#define IBB_DRIVERS_NMEA_H

#include <stdbool.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define NMEA_MAX_LEN 82

typedef enum {
    NMEA_UNKNOWN = 0, NMEA_GGA, NMEA_RMC, NMEA_GSA, NMEA_GST, NMEA_VTG, NMEA_GSV, NMEA_ZDA, NMEA_TXT, NMEA_GLL
} nmea_type_t;

typedef enum {
    NMEA_REJ_NONE = 0, NMEA_REJ_CHECKSUM, NMEA_REJ_MISSING_CHECKSUM, NMEA_REJ_TOO_LONG,
    NMEA_REJ_BAD_CHAR, NMEA_REJ_BAD_FIELD, NMEA_REJ_TRUNCATED
} nmea_reject_t;

typedef struct nmea_time { uint8_t hour, min, sec; uint16_t ms; bool valid; } nmea_time_t;
typedef struct nmea_date { uint8_t day, month; uint16_t year; bool valid; } nmea_date_t;

/* Decoded fields; each group carries its own validity. Angles in 1e-7 degrees (int32, as
 * u-blox does) because float32 latitude has ~1 m steps. */
typedef struct nmea_sentence {
    nmea_type_t type;
    char talker[3];           /* "GP", "GN", "GL", ... */
    nmea_time_t time;
    nmea_date_t date;         /* RMC, ZDA */
    /* fix_quality .. hdop: the same members in the same layout as gnss_fix_t's (drivers/ublox.h),
     * so the u-blox driver merges a GGA with one copy */
    uint8_t fix_quality;      /* GGA: 0 none, 1 GPS, 2 DGPS, 4 RTK, 5 float, 6 DR */
    uint8_t num_sv;
    int32_t lat_e7, lon_e7;
    int32_t alt_msl_mm;       /* GGA */
    int32_t geoid_sep_mm;     /* GGA */
    bool hdop_valid;
    float hdop, pdop, vdop;   /* GGA (hdop), GSA */
    bool pos_valid;
    bool alt_valid;
    uint8_t gsa_fix_type;     /* GSA: 1 none, 2 2D, 3 3D */
    bool status_active;       /* RMC 'A' / GLL 'A' */
    bool speed_valid;
    float speed_mps;          /* RMC/VTG */
    bool course_valid;
    float course_deg;         /* RMC/VTG, true */
    bool dop_valid;           /* GSA: pdop, hdop and vdop all present */
    bool gst_valid;
    float gst_rms_m, gst_sigma_lat_m, gst_sigma_lon_m, gst_sigma_alt_m;
    char text[64];            /* TXT */
} nmea_sentence_t;

typedef struct nmea_parser {
    char buf[NMEA_MAX_LEN + 1];
    uint8_t len;
    bool in_sentence;
    bool overflow;
    uint32_t accepted, rejected, unknown;
    nmea_reject_t last_reject; /* why the last rejected sentence was rejected */
} nmea_parser_t;

void nmea_parser_init(nmea_parser_t *p);
/* Returns 1 when a sentence was completed and decoded into *out, 0 when more bytes are needed,
 * or a negative nmea_reject_t (-NMEA_REJ_*) when a sentence was rejected (counted in p). */
int nmea_feed(nmea_parser_t *p, uint8_t byte, nmea_sentence_t *out);
/* Drop a sentence in progress (counted as rejected): used by the u-blox demux when a UBX frame
 * starts in the middle of one. */
void nmea_parser_abort(nmea_parser_t *p);
/* Parse one complete sentence ("$...*hh", no CR LF needed). Same return convention. */
int nmea_parse(const char *s, nmea_sentence_t *out);
const char *nmea_reject_str(nmea_reject_t r);
const char *nmea_type_str(nmea_type_t t);

#ifdef __cplusplus
}
#endif
#endif
