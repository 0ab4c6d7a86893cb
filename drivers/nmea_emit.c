/*
 * NMEA 0183 encoder (drivers/include/drivers/nmea_emit.h): GGA, RMC, GST of the fused solution.
 * Fixed point by hand: every number is scaled to an integer, rounded half away from zero, and
 * written digit by digit, so no printf (and no floating-point printf) is needed on the board.
 */
#include "drivers/nmea_emit.h"

#include "hal/err.h"

/* ---------------------------------------------------------------------- character output ---- */

typedef struct emit_buf {
    char *s;
    size_t n;
    bool over; /* more than NMEA_EMIT_MAX_LEN characters were asked for */
} emit_buf_t;

static void put_c(emit_buf_t *b, char c)
{
    if (b->n >= NMEA_EMIT_MAX_LEN) {
        b->over = true;
        return;
    }
    b->s[b->n++] = c;
}

static void put_s(emit_buf_t *b, const char *s)
{
    while (*s != '\0') {
        put_c(b, *s++);
    }
}

/* Unsigned integer with at least min_digits digits (leading zeros). */
static void put_u(emit_buf_t *b, uint32_t v, unsigned min_digits)
{
    char tmp[12];
    unsigned k = 0;
    do {
        tmp[k++] = (char)('0' + v % 10u);
        v /= 10u;
    } while (v != 0u && k < sizeof(tmp));
    while (k < min_digits && k < sizeof(tmp)) {
        tmp[k++] = '0';
    }
    while (k > 0u) {
        put_c(b, tmp[--k]);
    }
}

/* A scaled integer as fixed point: v / 10^decimals with exactly `decimals` fraction digits. */
static void put_fixed(emit_buf_t *b, int32_t v, unsigned decimals)
{
    uint32_t p10 = 1u;
    for (unsigned i = 0; i < decimals; i++) {
        p10 *= 10u;
    }
    uint32_t mag = v < 0 ? (uint32_t)(-(int64_t)v) : (uint32_t)v;
    if (v < 0) {
        put_c(b, '-');
    }
    put_u(b, mag / p10, 1u);
    if (decimals > 0u) {
        put_c(b, '.');
        put_u(b, mag % p10, decimals);
    }
}

static bool finite_f(float v)
{
    return v == v && v - v == 0.0f; /* false for NaN and +-inf, without <math.h> */
}

static bool finite_d(double v)
{
    return v == v && v - v == 0.0;
}

/* Clamps: the physical ranges drivers/nmea.c accepts (its plausibility limits), so a sentence this
 * encoder writes is never one a checking reader refuses; the fields' widths are within them. */
#define EMIT_DOP_MAX 9999             /* 99.99, hundredths (u-blox's "no solution"); at least 0.01 */
#define EMIT_ALT_MIN_DM (-10000)      /* -1000.0 m .. 50 000.0 m, tenths */
#define EMIT_ALT_MAX_DM 500000
#define EMIT_GEOID_MAX_DM 2000        /* +-200.0 m, tenths */
#define EMIT_SPEED_MAX_MKN 1000000    /* 1000.000 kn, thousandths */

/* round(v * mul), half away from zero, clamped to [-lim, lim]. v must be finite. */
static int32_t scale_f(float v, float mul, int32_t lim)
{
    float x = v * mul;
    const bool neg = x < 0.0f;
    if (neg) {
        x = -x;
    }
    int32_t r;
    if (x >= (float)lim) {
        r = lim;
    } else {
        r = (int32_t)x;
        if (x - (float)r >= 0.5f) {
            r++;
        }
        if (r > lim) {
            r = lim;
        }
    }
    return neg ? -r : r;
}

/* -------------------------------------------------------------------------------- fields ---- */

static bool is_leap(uint32_t y)
{
    return (y % 4u == 0u && y % 100u != 0u) || y % 400u == 0u;
}

static uint8_t days_in_month(uint32_t y, uint32_t m)
{
    static const uint8_t k_days[12] = {31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31};
    return (uint8_t)(m == 2u && is_leap(y) ? 29u : k_days[m - 1u]);
}

/* The fix's UTC rounded to centiseconds, with the carry into the date applied. */
typedef struct emit_utc {
    bool time_valid, date_valid;
    uint32_t tod_cs; /* < 8 640 000 */
    uint32_t year, month, day;
} emit_utc_t;

static int resolve_utc(const nmea_emit_fix_t *f, emit_utc_t *u)
{
    u->time_valid = f->time_valid;
    u->date_valid = f->date_valid;
    u->tod_cs = 0;
    u->year = f->year;
    u->month = f->month;
    u->day = f->day;
    if (f->date_valid && (f->month < 1u || f->month > 12u || f->day < 1u ||
                          f->day > days_in_month(f->year, f->month) || f->year > 9999u)) {
        return IBB_EINVAL;
    }
    if (!f->time_valid) {
        return IBB_OK;
    }
    const uint32_t cs = f->tod_ms / 10u + (f->tod_ms % 10u >= 5u ? 1u : 0u);
    const uint32_t carry = cs / 8640000u;
    if (carry > NMEA_EMIT_MAX_CARRY_DAYS) {
        return IBB_ERANGE;
    }
    u->tod_cs = cs % 8640000u;
    if (f->date_valid) {
        for (uint32_t k = 0; k < carry; k++) {
            if (++u->day > days_in_month(u->year, u->month)) {
                u->day = 1u;
                if (++u->month > 12u) {
                    u->month = 1u;
                    u->year++;
                }
            }
        }
    }
    return IBB_OK;
}

/* hhmmss.ss, or nothing when the time is not known. */
static void put_time(emit_buf_t *b, const emit_utc_t *u)
{
    if (!u->time_valid) {
        return;
    }
    const uint32_t s = u->tod_cs / 100u;
    put_u(b, s / 3600u, 2u);
    put_u(b, s / 60u % 60u, 2u);
    put_u(b, s % 60u, 2u);
    put_c(b, '.');
    put_u(b, u->tod_cs % 100u, 2u);
}

/* ddmmyy, or nothing. */
static void put_date(emit_buf_t *b, const emit_utc_t *u)
{
    if (!u->date_valid) {
        return;
    }
    put_u(b, u->day, 2u);
    put_u(b, u->month, 2u);
    put_u(b, u->year % 100u, 2u);
}

/* (d)ddmm.mmmmm,H: the angle in units of 1e-5 arc-minute, rounded once from the double. */
static void put_angle(emit_buf_t *b, double deg, unsigned deg_digits, char pos, char neg)
{
    const bool is_neg = deg < 0.0;
    const double mag = is_neg ? -deg : deg;
    const double x = mag * 6.0e6; /* <= 1.08e9: fits uint32 */
    uint32_t units = (uint32_t)x;
    if (x - (double)units >= 0.5) {
        units++;
    }
    put_u(b, units / 6000000u, deg_digits);
    const uint32_t rem = units % 6000000u;
    put_u(b, rem / 100000u, 2u);
    put_c(b, '.');
    put_u(b, rem % 100000u, 5u);
    put_c(b, ',');
    put_c(b, is_neg && units != 0u ? neg : pos);
}

static bool has_position(const nmea_emit_fix_t *f)
{
    return f->mode == NMEA_EMIT_GNSS || f->mode == NMEA_EMIT_DR || f->mode == NMEA_EMIT_DR_UNTRUSTED;
}

/* Checks common to every sentence; resolves the time. */
static int check_fix(const nmea_emit_fix_t *f, char *buf, size_t cap, emit_utc_t *u)
{
    if (buf != NULL && cap > 0u) {
        buf[0] = '\0';
    }
    if (f == NULL || buf == NULL) {
        return IBB_EINVAL;
    }
    if (cap < NMEA_EMIT_BUF_LEN) {
        return IBB_ENOSPC;
    }
    if ((unsigned)f->mode > (unsigned)NMEA_EMIT_DR_UNTRUSTED) {
        return IBB_EINVAL;
    }
    if (has_position(f)) {
        if (!finite_d(f->lat_deg) || !finite_d(f->lon_deg) || f->lat_deg > 90.0 || f->lat_deg < -90.0 ||
            f->lon_deg > 180.0 || f->lon_deg < -180.0) {
            return IBB_EINVAL;
        }
        if ((f->alt_valid && !finite_f(f->alt_msl_m)) || (f->geoid_valid && !finite_f(f->geoid_sep_m)) ||
            (f->hdop_valid && !finite_f(f->hdop)) || (f->speed_valid && !finite_f(f->speed_mps)) ||
            (f->course_valid && (!finite_f(f->course_deg) || f->course_deg > 1.0e6f || f->course_deg < -1.0e6f)) ||
            (f->sigma_valid &&
             (!finite_f(f->sigma_n_m) || !finite_f(f->sigma_e_m) || !finite_f(f->sigma_d_m)))) {
            return IBB_EINVAL;
        }
    }
    return resolve_utc(f, u);
}

static const char k_hex[] = "0123456789ABCDEF";

uint8_t nmea_emit_checksum(const char *s)
{
    uint8_t ck = 0;
    if (s == NULL) {
        return 0;
    }
    if (*s == '$') {
        s++;
    }
    for (; *s != '\0' && *s != '*'; s++) {
        ck ^= (uint8_t)*s;
    }
    return ck;
}

/* "*hh\r\n" and the NUL; returns the length or IBB_ERANGE when the sentence grew too long. */
static int finish(emit_buf_t *b)
{
    b->s[b->n < NMEA_EMIT_MAX_LEN ? b->n : NMEA_EMIT_MAX_LEN] = '\0';
    const uint8_t ck = nmea_emit_checksum(b->s);
    put_c(b, '*');
    put_c(b, k_hex[ck >> 4]);
    put_c(b, k_hex[ck & 0x0Fu]);
    put_c(b, '\r');
    put_c(b, '\n');
    if (b->over) {
        b->s[0] = '\0';
        return IBB_ERANGE; /* cannot happen with the clamps above; never a truncated sentence */
    }
    b->s[b->n] = '\0';
    return (int)b->n;
}

/* lat,N|S,lon,E|W (GGA and RMC), or the four fields empty without a position */
static void put_position(emit_buf_t *b, const nmea_emit_fix_t *f, bool pos)
{
    if (pos) {
        put_angle(b, f->lat_deg, 2u, 'N', 'S');
        put_c(b, ',');
        put_angle(b, f->lon_deg, 3u, 'E', 'W');
    } else {
        put_s(b, ",,,");
    }
}

/* ------------------------------------------------------------------------------ sentences ---- */

/* The sentence head shared by every sentence: the fix checked (its UTC in u), "$GNxxx,", the
 * UTC time and the comma after it. */
static int begin(const nmea_emit_fix_t *f, char *buf, size_t cap, const char *head, emit_buf_t *b,
                 emit_utc_t *u)
{
    const int rc = check_fix(f, buf, cap, u);
    if (rc != IBB_OK) {
        return rc;
    }
    *b = (emit_buf_t){buf, 0, false};
    put_s(b, head);
    put_time(b, u);
    put_c(b, ',');
    return IBB_OK;
}

int nmea_emit_gga(const nmea_emit_fix_t *f, char *buf, size_t cap)
{
    emit_buf_t b;
    emit_utc_t u;
    const int rc = begin(f, buf, cap, "$GNGGA,", &b, &u);
    if (rc != IBB_OK) {
        return rc;
    }
    const bool pos = has_position(f);
    /* $GNGGA,time,lat,N,lon,E,quality,numsv,hdop,alt,M,sep,M,age,station */
    put_position(&b, f, pos);
    put_c(&b, ',');
    put_c(&b, f->mode == NMEA_EMIT_GNSS ? '1' : pos ? '6' : '0');
    put_c(&b, ',');
    put_u(&b, pos ? (f->num_sv > 99u ? 99u : f->num_sv) : 0u, 2u);
    put_c(&b, ',');
    if (pos && f->hdop_valid) {
        const int32_t h = scale_f(f->hdop, 100.0f, EMIT_DOP_MAX);
        put_fixed(&b, h < 1 ? 1 : h, 2u);
    }
    put_c(&b, ',');
    if (pos && f->alt_valid) {
        const int32_t a = scale_f(f->alt_msl_m, 10.0f, EMIT_ALT_MAX_DM);
        put_fixed(&b, a < EMIT_ALT_MIN_DM ? EMIT_ALT_MIN_DM : a, 1u);
        put_s(&b, ",M,");
    } else {
        put_s(&b, ",,");
    }
    if (pos && f->geoid_valid) {
        put_fixed(&b, scale_f(f->geoid_sep_m, 10.0f, EMIT_GEOID_MAX_DM), 1u);
        put_s(&b, ",M,,");
    } else {
        put_s(&b, ",,,");
    }
    return finish(&b);
}

int nmea_emit_rmc(const nmea_emit_fix_t *f, char *buf, size_t cap)
{
    emit_buf_t b;
    emit_utc_t u;
    const int rc = begin(f, buf, cap, "$GNRMC,", &b, &u);
    if (rc != IBB_OK) {
        return rc;
    }
    const bool pos = has_position(f);
    /* $GNRMC,time,status,lat,N,lon,E,knots,course,ddmmyy,magvar,E,mode */
    put_c(&b, f->mode == NMEA_EMIT_GNSS || f->mode == NMEA_EMIT_DR ? 'A' : 'V');
    put_c(&b, ',');
    put_position(&b, f, pos);
    put_c(&b, ',');
    if (pos && f->speed_valid) {
        /* knots = m/s * 3600 / 1852 */
        put_fixed(&b, scale_f(f->speed_mps < 0.0f ? 0.0f : f->speed_mps, 1000.0f * 3600.0f / 1852.0f, EMIT_SPEED_MAX_MKN), 3u);
    }
    put_c(&b, ',');
    if (pos && f->course_valid) {
        float c = f->course_deg;
        /* wrap into [0, 360): a finite float far from the range is reduced by whole turns first */
        if (c >= 360.0f || c < 0.0f) {
            const int32_t turns = (int32_t)(c / 360.0f);
            c -= (float)turns * 360.0f;
            if (c < 0.0f) {
                c += 360.0f;
            }
        }
        int32_t cc = scale_f(c, 100.0f, 36000);
        if (cc >= 36000) {
            cc = 0; /* 359.996 rounds to 360.00, which is 0.00 */
        }
        put_fixed(&b, cc, 2u);
    }
    put_c(&b, ',');
    put_date(&b, &u);
    put_s(&b, ",,,");
    put_c(&b, f->mode == NMEA_EMIT_GNSS ? 'A' : pos ? 'E' : 'N');
    return finish(&b);
}

int nmea_emit_gst(const nmea_emit_fix_t *f, char *buf, size_t cap)
{
    /* $GNGST,time,rms,smaj,smin,orient,sigma_lat,sigma_lon,sigma_alt: the filter has no range
     * residuals (rms) and the output carries no N/E correlation (ellipse): those stay empty. */
    emit_buf_t b;
    emit_utc_t u;
    const int rc = begin(f, buf, cap, "$GNGST,", &b, &u);
    if (rc != IBB_OK) {
        return rc;
    }
    put_s(&b, ",,,,");
    if (has_position(f) && f->sigma_valid) {
        put_fixed(&b, scale_f(f->sigma_n_m < 0.0f ? 0.0f : f->sigma_n_m, 100.0f, 9999999), 2u);
        put_c(&b, ',');
        put_fixed(&b, scale_f(f->sigma_e_m < 0.0f ? 0.0f : f->sigma_e_m, 100.0f, 9999999), 2u);
        put_c(&b, ',');
        put_fixed(&b, scale_f(f->sigma_d_m < 0.0f ? 0.0f : f->sigma_d_m, 100.0f, 9999999), 2u);
    } else {
        put_s(&b, ",,");
    }
    return finish(&b);
}
