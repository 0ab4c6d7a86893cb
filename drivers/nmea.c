/*
 * Streaming NMEA 0183 parser (minmea-like: one pass over the fields, no heap, no sscanf).
 *
 * Framing (nmea_feed): a sentence starts at '$' and ends at CR or LF. Bytes outside a sentence
 * are ignored (UBX frames, '#' comment lines of captures, line noise). Inside a sentence:
 *  - '$' restarts: the unfinished sentence is rejected as NMEA_REJ_TRUNCATED;
 *  - a byte outside 0x20..0x7E rejects the sentence (NMEA_REJ_BAD_CHAR) and the parser waits
 *    for the next '$' (a UBX frame starting mid-sentence ends up here too);
 *  - more than NMEA_MAX_LEN characters rejects the sentence whole (NMEA_REJ_TOO_LONG), and the
 *    parser skips to the next '$': a long sentence is never cut into a valid-looking one.
 * Validation (nmea_parse): '*hh' required (NMEA_REJ_MISSING_CHECKSUM), XOR of the bytes between
 * '$' and '*' (NMEA_REJ_CHECKSUM), then the fields of the known types. A malformed field (bad
 * digits, minutes >= 60, a hemisphere that is not N/S/E/W, fewer fields than the type has) is
 * NMEA_REJ_BAD_FIELD, and so is a value outside its plausible range (hour > 23, minute > 59,
 * second > 60 (60: a leap second), latitude > 90, longitude > 180, a negative speed or one above
 * 1000 kn, a course outside 0..360, a DOP that is <= 0 or above 99.99, GGA quality > 8, an altitude
 * outside -1 km .. 50 km, a geoid separation beyond +-200 m, a negative or huge GST sigma, VTG knots
 * and km/h that disagree by more than their printing steps): an XOR
 * checksum lets two flips of the same bit through, so every accepted field is range-checked.
 * An EMPTY field is not an error, it only leaves its group not valid.
 * Unknown sentence types and talkers are accepted with type NMEA_UNKNOWN.
 *
 * Angles: ddmm.mmmmm to 1e-7 degrees with integer arithmetic only (minutes scaled by 10^k for k
 * fraction digits, then * 1e7 / (60 * 10^k), rounded half up), so "4002.10513" gives exactly
 * 400350855 and no float rounding can move a position.
 */
#include "drivers/nmea.h"

#include <stddef.h>
#include <string.h>

#define MAX_FIELDS 24
#define KNOT_MPS 0.514444444f /* 1852 m / 3600 s */

/* Plausibility limits of decoded fields (a field outside them is NMEA_REJ_BAD_FIELD: the checksum
 * is only an XOR, and two flips of the same bit in one sentence keep it valid). */
#define SPEED_MAX_KN 1000.0f     /* above the receivers' 515 m/s (1001 kn) export limit: nothing real */
#define DOP_MAX 99.99f           /* u-blox prints 99.99 for "no solution" */
#define ALT_MIN_MM (-1000000)    /* -1000 m .. 50 000 m (the u-blox 7 operational altitude limit) */
#define ALT_MAX_MM 50000000
#define GEOID_SEP_MAX_MM 200000  /* the geoid lies within -107 .. +86 m of the ellipsoid */
#define SIGMA_MAX_M 100000.0f    /* GST error estimates */
#define FIX_QUALITY_MAX 8u       /* GGA: 0..8 (8 = simulation) */
#define VTG_AGREE_MPS 0.05f      /* VTG knots and km/h fields: 0.1 kn and 0.1 km/h printed steps */

typedef struct field {
    const char *s;
    size_t n;
} field_t;

/* ---------------------------------------------------------------- small field decoders ---- */

static bool is_digit(char c)
{
    return c >= '0' && c <= '9';
}

static int hex_val(char c)
{
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    return -1;
}

/* Unsigned integer of all-digit field; false on anything else or overflow past 9 digits. */
static bool parse_uint(field_t f, uint32_t *out)
{
    if (f.n == 0 || f.n > 9) return false;
    uint32_t v = 0;
    for (size_t i = 0; i < f.n; i++) {
        if (!is_digit(f.s[i])) return false;
        v = v * 10u + (uint32_t)(f.s[i] - '0');
    }
    *out = v;
    return true;
}

/* Signed decimal "[-]123.456" as an integer scaled by 10^scale (rounded half away from zero
 * on extra digits). Accepts "12", "12.", ".5". */
static bool parse_scaled(field_t f, unsigned scale, int64_t *out)
{
    size_t i = 0;
    bool neg = false, any = false;
    if (i < f.n && (f.s[i] == '-' || f.s[i] == '+')) {
        neg = f.s[i] == '-';
        i++;
    }
    int64_t ip = 0;
    for (; i < f.n && is_digit(f.s[i]); i++) {
        if (ip > 100000000000LL) return false;
        ip = ip * 10 + (f.s[i] - '0');
        any = true;
    }
    int64_t frac = 0;
    unsigned k = 0;
    bool round_up = false;
    if (i < f.n && f.s[i] == '.') {
        i++;
        for (; i < f.n && is_digit(f.s[i]); i++) {
            if (k < scale) {
                frac = frac * 10 + (f.s[i] - '0');
                k++;
            } else if (k == scale) {
                round_up = f.s[i] >= '5';
                k++;
            }
            any = true;
        }
    }
    if (i != f.n || !any) return false;
    unsigned used = k > scale ? scale : k;
    for (unsigned j = used; j < scale; j++) frac *= 10;
    int64_t p10 = 1;
    for (unsigned j = 0; j < scale; j++) p10 *= 10;
    int64_t v = ip * p10 + frac + (round_up ? 1 : 0);
    *out = neg ? -v : v;
    return true;
}

static bool parse_float(field_t f, float *out)
{
    int64_t v;
    if (!parse_scaled(f, 4, &v)) return false;
    *out = (float)v * 1e-4f;
    return true;
}

/* hhmmss[.sss] */
static bool parse_time(field_t f, nmea_time_t *t)
{
    t->valid = false;
    if (f.n == 0) return true;
    if (f.n < 6) return false;
    for (size_t i = 0; i < 6; i++)
        if (!is_digit(f.s[i])) return false;
    unsigned h = (unsigned)(f.s[0] - '0') * 10u + (unsigned)(f.s[1] - '0');
    unsigned m = (unsigned)(f.s[2] - '0') * 10u + (unsigned)(f.s[3] - '0');
    unsigned s = (unsigned)(f.s[4] - '0') * 10u + (unsigned)(f.s[5] - '0');
    unsigned ms = 0;
    if (f.n > 6) {
        if (f.s[6] != '.') return false;
        unsigned mult = 100u;
        for (size_t i = 7; i < f.n; i++) {
            if (!is_digit(f.s[i])) return false;
            ms += (unsigned)(f.s[i] - '0') * mult;
            mult /= 10u;
        }
    }
    if (h > 23u || m > 59u || s > 60u) return false; /* 60: leap second */
    t->hour = (uint8_t)h;
    t->min = (uint8_t)m;
    t->sec = (uint8_t)s;
    t->ms = (uint16_t)ms;
    t->valid = true;
    return true;
}

/* ddmmyy */
static bool parse_date(field_t f, nmea_date_t *d)
{
    d->valid = false;
    if (f.n == 0) return true;
    uint32_t v;
    if (f.n != 6 || !parse_uint(f, &v)) return false;
    unsigned day = v / 10000u, mon = (v / 100u) % 100u, yy = v % 100u;
    if (day < 1u || day > 31u || mon < 1u || mon > 12u) return false;
    d->day = (uint8_t)day;
    d->month = (uint8_t)mon;
    d->year = (uint16_t)(yy < 80u ? 2000u + yy : 1900u + yy); /* two-digit year: 1980..2079 */
    d->valid = true;
    return true;
}

/* (d)ddmm.mmmm with deg_digits integer degree digits, hemisphere letter pos/neg.
 * Returns false on a malformed field; *valid false when both fields are empty. */
static bool parse_angle(field_t f, field_t hemi, unsigned deg_digits, char pos, char neg, int32_t max_deg,
                        int32_t *out_e7, bool *valid)
{
    *valid = false;
    if (f.n == 0 && hemi.n == 0) return true;
    if (f.n == 0 || hemi.n != 1 || (hemi.s[0] != pos && hemi.s[0] != neg)) return false;
    size_t i = 0;
    int64_t deg = 0, minutes = 0;
    if (f.n < deg_digits + 2u) return false;
    for (; i < deg_digits; i++) {
        if (!is_digit(f.s[i])) return false;
        deg = deg * 10 + (f.s[i] - '0');
    }
    for (; i < deg_digits + 2u; i++) {
        if (!is_digit(f.s[i])) return false;
        minutes = minutes * 10 + (f.s[i] - '0');
    }
    int64_t frac = 0, p10 = 1;
    if (i < f.n) {
        if (f.s[i] != '.') return false;
        i++;
        for (; i < f.n; i++) {
            if (!is_digit(f.s[i])) return false;
            if (p10 < 1000000000LL) { /* up to 9 fraction digits of a minute: 1.85 um */
                frac = frac * 10 + (f.s[i] - '0');
                p10 *= 10;
            }
        }
    }
    if (minutes >= 60) return false;
    /* minutes * 10^k + frac < 60e9: times 1e7 < 6e17, inside int64 */
    int64_t min_scaled = minutes * p10 + frac;
    int64_t den = 60 * p10;
    int64_t e7 = deg * 10000000LL + (min_scaled * 10000000LL + den / 2) / den;
    if (e7 > (int64_t)max_deg * 10000000LL) return false;
    *out_e7 = (int32_t)(hemi.s[0] == neg ? -e7 : e7);
    *valid = true;
    return true;
}

/* ------------------------------------------------------------------- sentence decoders ---- */

/* lat,N,lon,E at fl[0..3] (GGA, RMC, GLL): both angles or neither. An invalid position leaves
 * lat_e7 / lon_e7 at the 0 that nmea_parse cleared them to (parse_angle writes only valid ones). */
static bool parse_pos(const field_t *fl, nmea_sentence_t *o)
{
    bool lat_ok, lon_ok;
    if (!parse_angle(fl[0], fl[1], 2, 'N', 'S', 90, &o->lat_e7, &lat_ok)) return false;
    if (!parse_angle(fl[2], fl[3], 3, 'E', 'W', 180, &o->lon_e7, &lon_ok)) return false;
    o->pos_valid = lat_ok;
    return lat_ok == lon_ok;
}

__attribute__((noinline)) static bool opt_float(field_t f, float *v, bool *valid)
{
    *valid = false;
    if (f.n == 0) return true;
    if (!parse_float(f, v)) return false;
    *valid = true;
    return true;
}

/* A dilution of precision: 0 < dop <= 99.99 (0 or negative is no DOP a receiver prints). */
static bool opt_dop(field_t f, float *v, bool *valid)
{
    if (!opt_float(f, v, valid)) return false;
    return !*valid || (*v > 0.0f && *v <= DOP_MAX);
}

/* A value that cannot be negative, up to max: a non-negative magnitude (speed, sigma). */
static bool opt_range(field_t f, float *v, bool *valid, float min, float max)
{
    if (!opt_float(f, v, valid)) return false;
    return !*valid || (*v >= min && *v <= max);
}

static bool opt_mm(field_t f, int32_t *mm, bool *valid)
{
    int64_t v;
    *valid = false;
    if (f.n == 0) return true;
    if (!parse_scaled(f, 3, &v) || v > INT32_MAX || v < INT32_MIN) return false;
    *mm = (int32_t)v;
    *valid = true;
    return true;
}

static bool opt_u8(field_t f, uint8_t *v)
{
    uint32_t u;
    if (f.n == 0) {
        *v = 0;
        return true;
    }
    if (!parse_uint(f, &u) || u > 255u) return false;
    *v = (uint8_t)u;
    return true;
}

static bool decode_gga(const field_t *fl, int nf, nmea_sentence_t *o)
{
    /* $--GGA,time,lat,N,lon,E,quality,numsv,hdop,alt,M,sep,M,age,station */
    if (nf < 15) return false;
    bool alt_ok, sep_ok;
    if (!parse_time(fl[1], &o->time)) return false;
    if (!parse_pos(fl + 2, o)) return false;
    if (!opt_u8(fl[6], &o->fix_quality) || !opt_u8(fl[7], &o->num_sv)) return false;
    if (o->fix_quality > FIX_QUALITY_MAX) return false;
    if (!opt_dop(fl[8], &o->hdop, &o->hdop_valid)) return false;
    if (!opt_mm(fl[9], &o->alt_msl_mm, &alt_ok) || !opt_mm(fl[11], &o->geoid_sep_mm, &sep_ok)) return false;
    if (alt_ok && (o->alt_msl_mm < ALT_MIN_MM || o->alt_msl_mm > ALT_MAX_MM)) return false;
    if (sep_ok && (o->geoid_sep_mm < -GEOID_SEP_MAX_MM || o->geoid_sep_mm > GEOID_SEP_MAX_MM)) return false;
    o->alt_valid = alt_ok;
    return true;
}

static bool speed_course(field_t knots, field_t course, nmea_sentence_t *o)
{
    float kn;
    if (!opt_range(knots, &kn, &o->speed_valid, 0.0f, SPEED_MAX_KN)) return false;
    if (o->speed_valid) o->speed_mps = kn * KNOT_MPS;
    if (!opt_range(course, &o->course_deg, &o->course_valid, 0.0f, 360.0f)) return false;
    return true;
}

static bool decode_rmc(const field_t *fl, int nf, nmea_sentence_t *o)
{
    /* $--RMC,time,status,lat,N,lon,E,knots,course,ddmmyy,magvar,E[,mode[,navstatus]] */
    if (nf < 12) return false;
    if (!parse_time(fl[1], &o->time)) return false;
    if (fl[2].n > 1 || (fl[2].n == 1 && fl[2].s[0] != 'A' && fl[2].s[0] != 'V')) return false;
    o->status_active = fl[2].n == 1 && fl[2].s[0] == 'A';
    if (!parse_pos(fl + 3, o)) return false;
    if (!speed_course(fl[7], fl[8], o)) return false;
    if (!parse_date(fl[9], &o->date)) return false;
    return true;
}

static bool decode_gsa(const field_t *fl, int nf, nmea_sentence_t *o)
{
    /* $--GSA,mode,fix,sv1..sv12,pdop,hdop,vdop[,systemid] */
    if (nf < 18) return false;
    if (!opt_u8(fl[2], &o->gsa_fix_type)) return false;
    for (int i = 3; i < 15; i++) {
        uint8_t sv;
        if (!opt_u8(fl[i], &sv)) return false;
    }
    bool pv, hv, vv;
    if (o->gsa_fix_type > 3u) return false;
    if (!opt_dop(fl[15], &o->pdop, &pv) || !opt_dop(fl[16], &o->hdop, &hv) || !opt_dop(fl[17], &o->vdop, &vv))
        return false;
    o->hdop_valid = hv;
    o->dop_valid = pv && hv && vv;
    return true;
}

static bool decode_gst(const field_t *fl, int nf, nmea_sentence_t *o)
{
    /* $--GST,time,rms,smaj,smin,orient,sigma_lat,sigma_lon,sigma_alt */
    if (nf < 9) return false;
    bool rv, a, b, c;
    if (!parse_time(fl[1], &o->time)) return false;
    if (!opt_range(fl[2], &o->gst_rms_m, &rv, 0.0f, SIGMA_MAX_M)) return false;
    for (int i = 3; i < 6; i++) { /* semi-major, semi-minor axis, orientation (0..360 deg) */
        float tmp;
        bool v;
        if (!opt_range(fl[i], &tmp, &v, 0.0f, i == 5 ? 360.0f : SIGMA_MAX_M)) return false;
    }
    if (!opt_range(fl[6], &o->gst_sigma_lat_m, &a, 0.0f, SIGMA_MAX_M) ||
        !opt_range(fl[7], &o->gst_sigma_lon_m, &b, 0.0f, SIGMA_MAX_M) ||
        !opt_range(fl[8], &o->gst_sigma_alt_m, &c, 0.0f, SIGMA_MAX_M))
        return false;
    o->gst_valid = a && b && c;
    return true;
}

static bool decode_vtg(const field_t *fl, int nf, nmea_sentence_t *o)
{
    /* $--VTG,course,T,course_mag,M,knots,N,kmh,K[,mode]. The pre-2.3 form without the unit
     * letters ($--VTG,course,course_mag,knots,kmh) is also accepted. */
    if (nf >= 9 && fl[2].n <= 1 && fl[4].n <= 1 && fl[6].n <= 1 && fl[8].n <= 1) {
        if (!speed_course(fl[5], fl[1], o)) return false;
        float kmh;
        bool kmh_valid;
        if (!opt_range(fl[7], &kmh, &kmh_valid, 0.0f, SPEED_MAX_KN * 1.852f)) return false;
        if (!o->speed_valid && kmh_valid) { /* km/h only */
            o->speed_valid = true;
            o->speed_mps = kmh / 3.6f;
        } else if (o->speed_valid && kmh_valid) {
            /* the same speed twice: they must agree (printing rounds each to its last decimal; a
             * damaged digit that the checksum missed does not) */
            const float d = kmh / 3.6f - o->speed_mps;
            if (d > VTG_AGREE_MPS + 0.005f * o->speed_mps || d < -(VTG_AGREE_MPS + 0.005f * o->speed_mps)) return false;
        }
        return true;
    }
    if (nf == 5) return speed_course(fl[3], fl[1], o);
    return false;
}

static bool decode_gsv(const field_t *fl, int nf, nmea_sentence_t *o)
{
    /* $--GSV,total,num,in_view{,prn,elev,azim,snr}[,signal]: only the counts are kept */
    if (nf < 4) return false;
    uint8_t total, num;
    if (!opt_u8(fl[1], &total) || !opt_u8(fl[2], &num) || !opt_u8(fl[3], &o->num_sv)) return false;
    for (int i = 4; i < nf; i++) { /* prn, elevation, azimuth (0..359), snr: digits or empty */
        uint32_t v;
        if (fl[i].n > 3 || (fl[i].n && !parse_uint(fl[i], &v))) return false;
    }
    return true;
}

static bool decode_zda(const field_t *fl, int nf, nmea_sentence_t *o)
{
    /* $--ZDA,time,dd,mm,yyyy,zone_h,zone_m */
    if (nf < 7) return false;
    if (!parse_time(fl[1], &o->time)) return false;
    o->date.valid = false;
    if (fl[2].n == 0 && fl[3].n == 0 && fl[4].n == 0) return true;
    uint32_t d, m, y;
    if (!parse_uint(fl[2], &d) || !parse_uint(fl[3], &m) || fl[4].n != 4 || !parse_uint(fl[4], &y)) return false;
    if (d < 1u || d > 31u || m < 1u || m > 12u) return false;
    o->date.day = (uint8_t)d;
    o->date.month = (uint8_t)m;
    o->date.year = (uint16_t)y;
    o->date.valid = true;
    return true;
}

static bool decode_txt(const field_t *fl, int nf, nmea_sentence_t *o)
{
    /* $--TXT,total,num,type,text: the text may contain commas, so it runs to the '*' */
    if (nf < 5) return false;
    size_t n = (size_t)(fl[nf - 1].s + fl[nf - 1].n - fl[4].s);
    if (n > sizeof o->text - 1u) n = sizeof o->text - 1u;
    memcpy(o->text, fl[4].s, n);
    o->text[n] = '\0';
    return true;
}

static bool decode_gll(const field_t *fl, int nf, nmea_sentence_t *o)
{
    /* $--GLL,lat,N,lon,E[,time,status[,mode]] */
    if (nf < 5) return false;
    if (!parse_pos(fl + 1, o)) return false;
    if (nf >= 7) {
        if (!parse_time(fl[5], &o->time)) return false;
        o->status_active = fl[6].n == 1 && fl[6].s[0] == 'A';
    }
    return true;
}

static const struct {
    char name[4];
    nmea_type_t type;
    bool (*decode)(const field_t *fl, int nf, nmea_sentence_t *o);
} k_types[] = {
    { "GGA", NMEA_GGA, decode_gga }, { "RMC", NMEA_RMC, decode_rmc }, { "GSA", NMEA_GSA, decode_gsa },
    { "GST", NMEA_GST, decode_gst }, { "VTG", NMEA_VTG, decode_vtg }, { "GSV", NMEA_GSV, decode_gsv },
    { "ZDA", NMEA_ZDA, decode_zda }, { "TXT", NMEA_TXT, decode_txt }, { "GLL", NMEA_GLL, decode_gll },
};

/* GPS, GNSS (combined), GLONASS, Galileo, BeiDou (GB and BD), QZSS. */
static const char k_talkers[][3] = { "GP", "GN", "GL", "GA", "GB", "BD", "GQ" };

/* ---------------------------------------------------------------------- public parse ---- */

int nmea_parse(const char *s, nmea_sentence_t *out)
{
    if (!s || !out) return -NMEA_REJ_BAD_FIELD;
    memset(out, 0, sizeof *out);
    if (s[0] != '$') return -NMEA_REJ_BAD_FIELD;
    size_t len = 0;
    while (s[len] && s[len] != '\r' && s[len] != '\n') {
        if (len >= NMEA_MAX_LEN) return -NMEA_REJ_TOO_LONG;
        len++;
    }
    for (size_t i = 0; s[len + i]; i++) /* only CR / LF may follow */
        if (s[len + i] != '\r' && s[len + i] != '\n') return -NMEA_REJ_BAD_CHAR;
    for (size_t i = 1; i < len; i++)
        if ((unsigned char)s[i] < 0x20u || (unsigned char)s[i] > 0x7Eu || s[i] == '$') return -NMEA_REJ_BAD_CHAR;

    const char *star = NULL;
    for (size_t i = 1; i < len; i++)
        if (s[i] == '*') star = &s[i];
    if (!star) return -NMEA_REJ_MISSING_CHECKSUM;
    size_t body = (size_t)(star - s); /* index of '*' */
    if (len - body - 1u < 2u) return -NMEA_REJ_TRUNCATED;
    if (len - body - 1u > 2u) return -NMEA_REJ_BAD_FIELD;
    int h1 = hex_val(star[1]), h2 = hex_val(star[2]);
    if (h1 < 0 || h2 < 0) return -NMEA_REJ_CHECKSUM;
    uint8_t ck = 0;
    for (size_t i = 1; i < body; i++) ck ^= (uint8_t)s[i];
    if (ck != (uint8_t)(h1 * 16 + h2)) return -NMEA_REJ_CHECKSUM;

    /* split "$ADDR,f1,f2...": fields point into s, between '$' and '*' */
    field_t fl[MAX_FIELDS];
    int nf = 0;
    const char *p = s + 1, *end = star;
    for (;;) {
        const char *c = p;
        while (c < end && *c != ',') c++;
        if (nf == MAX_FIELDS - 1) c = end; /* the last slot takes the rest (TXT text may have commas) */
        fl[nf++] = (field_t){ p, (size_t)(c - p) };
        if (c >= end) break;
        p = c + 1;
    }
    out->type = NMEA_UNKNOWN;
    const field_t addr = fl[0];
    if (addr.n == 0) return -NMEA_REJ_BAD_FIELD;
    if (addr.n != 5) return 1; /* proprietary ($PUBX, ...) or unusual: accepted as unknown */
    bool talker_ok = false;
    for (size_t i = 0; i < sizeof k_talkers / sizeof k_talkers[0]; i++)
        if (addr.s[0] == k_talkers[i][0] && addr.s[1] == k_talkers[i][1]) talker_ok = true;
    out->talker[0] = addr.s[0];
    out->talker[1] = addr.s[1];
    out->talker[2] = '\0';
    if (!talker_ok) return 1;
    for (size_t i = 0; i < sizeof k_types / sizeof k_types[0]; i++) {
        if (memcmp(addr.s + 2, k_types[i].name, 3) == 0) {
            out->type = k_types[i].type;
            if (!k_types[i].decode(fl, nf, out)) {
                nmea_type_t t = out->type;
                memset(out, 0, sizeof *out);
                out->type = t;
                return -NMEA_REJ_BAD_FIELD;
            }
            return 1;
        }
    }
    return 1;
}

/* ------------------------------------------------------------------------- streaming ---- */

void nmea_parser_init(nmea_parser_t *p)
{
    memset(p, 0, sizeof *p);
}

void nmea_parser_abort(nmea_parser_t *p)
{
    if (p->in_sentence) p->rejected++;
    p->in_sentence = false;
    p->len = 0;
    p->overflow = false;
}

__attribute__((noinline)) static int reject(nmea_parser_t *p, nmea_reject_t why)
{
    p->rejected++;
    p->in_sentence = false;
    p->len = 0;
    p->last_reject = why;
    return -(int)why;
}

int nmea_feed(nmea_parser_t *p, uint8_t byte, nmea_sentence_t *out)
{
    if (byte == '$') {
        int r = 0;
        if (p->in_sentence) r = reject(p, NMEA_REJ_TRUNCATED);
        p->in_sentence = true;
        p->overflow = false;
        p->buf[0] = '$';
        p->len = 1;
        return r;
    }
    if (!p->in_sentence) return 0;
    if (byte == '\r' || byte == '\n') {
        p->buf[p->len] = '\0';
        p->in_sentence = false;
        p->len = 0;
        int r = nmea_parse(p->buf, out);
        if (r < 0) {
            p->rejected++;
            p->last_reject = (nmea_reject_t)-r;
        } else if (out->type == NMEA_UNKNOWN) {
            p->unknown++;
        } else {
            p->accepted++;
        }
        return r;
    }
    if (byte < 0x20u || byte > 0x7Eu) return reject(p, NMEA_REJ_BAD_CHAR);
    if (p->len >= NMEA_MAX_LEN) {
        p->overflow = true;
        return reject(p, NMEA_REJ_TOO_LONG);
    }
    p->buf[p->len++] = (char)byte;
    return 0;
}

const char *nmea_reject_str(nmea_reject_t r)
{
    switch (r) {
    case NMEA_REJ_NONE: return "none";
    case NMEA_REJ_CHECKSUM: return "bad checksum";
    case NMEA_REJ_MISSING_CHECKSUM: return "missing checksum";
    case NMEA_REJ_TOO_LONG: return "sentence too long";
    case NMEA_REJ_BAD_CHAR: return "non-printable character";
    case NMEA_REJ_BAD_FIELD: return "malformed field";
    case NMEA_REJ_TRUNCATED: return "truncated sentence";
    default: return "unknown rejection";
    }
}

const char *nmea_type_str(nmea_type_t t)
{
    static const char *const names[] = { "unknown", "GGA", "RMC", "GSA", "GST", "VTG", "GSV", "ZDA", "TXT", "GLL" };
    if ((unsigned)t > NMEA_GLL) return "?";
    return names[t];
}
