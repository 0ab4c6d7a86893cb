#include "writers.h"

#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "fmt_fixed.h"

int out_open(out_file_t *o, const char *dir, const char *name)
{
    memset(o, 0, sizeof(*o));
    int n = snprintf(o->path, sizeof(o->path), "%s/%s", dir, name);
    if (n < 0 || (size_t)n >= sizeof(o->path)) {
        fprintf(stderr, "ibb-sim: %s/%s: path too long\n", dir, name);
        return -1;
    }
    snprintf(o->part, sizeof(o->part), "%s.part", o->path);
    o->f = fopen(o->part, "w");
    if (o->f == NULL) {
        fprintf(stderr, "ibb-sim: %s: cannot create: %s\n", o->part, strerror(errno));
        return -1;
    }
    return 0;
}

int out_commit(out_file_t *o)
{
    if (o->f == NULL) {
        return -1;
    }
    int bad = ferror(o->f);
    if (fclose(o->f) != 0) {
        bad = 1;
    }
    o->f = NULL;
    if (bad) {
        fprintf(stderr, "ibb-sim: %s: write failed: %s\n", o->part, strerror(errno));
        remove(o->part);
        return -1;
    }
    if (rename(o->part, o->path) != 0) {
        fprintf(stderr, "ibb-sim: %s: cannot rename into place: %s\n", o->path, strerror(errno));
        remove(o->part);
        return -1;
    }
    return 0;
}

void out_abort(out_file_t *o)
{
    if (o->f != NULL) {
        fclose(o->f);
        o->f = NULL;
        remove(o->part);
    }
}

void json_num(FILE *f, double v, int decimals)
{
    if (!isfinite(v)) {
        fputs("null", f);
    } else {
        fprintf(f, "%.*f", decimals, v);
    }
}

void json_string(FILE *f, const char *s)
{
    fputc('"', f);
    for (; *s != '\0'; s++) {
        unsigned char c = (unsigned char)*s;
        if (c == '"' || c == '\\') {
            fputc('\\', f);
            fputc((int)c, f);
        } else if (c < 0x20) {
            fprintf(f, "\\u%04x", c);
        } else {
            fputc((int)c, f);
        }
    }
    fputc('"', f);
}

void write_track_header(FILE *f)
{
    fputs("t_s,lat_deg,lon_deg,h_m,vn_mps,ve_mps,vd_mps,roll_deg,pitch_deg,yaw_deg,speed_mps,sigma_h_m,sigma_v_m,"
          "sigma_n_m,sigma_e_m,sigma_d_m,state\n",
          f);
}

/* The formatted text of one number (printf's "%.*f", host_sim/fmt_fixed.h) at p; returns the end. The
 * caller leaves FMT_FIXED_MAX_LEN + 1 bytes free at p. */
static char *put_fixed(char *p, double v, int decimals)
{
    return p + fmt_fixed(p, FMT_FIXED_MAX_LEN + 1u, v, decimals);
}

static char *put_str(char *p, const char *s)
{
    const size_t n = strlen(s);
    memcpy(p, s, n);
    return p + n;
}

void write_track_row(FILE *f, const nav_output_t *n)
{
    /* The row as fprintf("%.6f,%.9f,%.9f,%.3f,...,%s\n") wrote it, built in one buffer and written once:
     * 16 numbers of at most FMT_FIXED_MAX_LEN characters, 16 separators, the state name. A write
     * error sets the stream's error flag as fprintf did (out_commit checks it). */
    char line[16 * (FMT_FIXED_MAX_LEN + 1) + 64];
    const char *state = nav_state_str(n->state);
    char *p = put_fixed(line, (double)n->t_us * 1e-6, 6);
    *p++ = ',';
    if (n->state == NAV_STATE_NONE) {
        p = put_str(p, ",,,,,,");
        p = put_fixed(p, (double)n->roll_deg, 3);
        *p++ = ',';
        p = put_fixed(p, (double)n->pitch_deg, 3);
        p = put_str(p, ",,,,,,,,");
    } else {
        const float v3[13] = { n->h_m,       n->vel_ned_mps[0], n->vel_ned_mps[1], n->vel_ned_mps[2], n->roll_deg,
                               n->pitch_deg, n->yaw_deg,        n->speed_mps,      n->sigma_h_m,      n->sigma_v_m,
                               n->sigma_n_m, n->sigma_e_m,      n->sigma_d_m };
        p = put_fixed(p, n->lat_deg, 9);
        *p++ = ',';
        p = put_fixed(p, n->lon_deg, 9);
        *p++ = ',';
        for (unsigned i = 0; i < 13u; i++) {
            p = put_fixed(p, (double)v3[i], 3);
            *p++ = ',';
        }
    }
    p = put_str(p, state);
    *p++ = '\n';
    (void)fwrite(line, 1, (size_t)(p - line), f);
}

void write_coord3(FILE *f, const char *pre, double lon_deg, double lat_deg, double h_m, const char *sep,
                  const char *post)
{
    char buf[3 * (FMT_FIXED_MAX_LEN + 1) + 64];
    char *p = put_str(buf, pre);
    p = put_fixed(p, lon_deg, 9);
    p = put_str(p, sep);
    p = put_fixed(p, lat_deg, 9);
    p = put_str(p, sep);
    p = put_fixed(p, h_m, 2);
    p = put_str(p, post);
    (void)fwrite(buf, 1, (size_t)(p - buf), f);
}

/* Below this horizontal speed the course over ground is left empty: the direction of a velocity of
 * a few cm/s is noise. */
#define NMEA_COURSE_MIN_MPS 0.1

void nmea_fix_from_nav(const nav_output_t *n, const gnss_fix_t *last_fix, nmea_emit_fix_t *out)
{
    memset(out, 0, sizeof(*out));
    switch (n->state) {
    case NAV_STATE_GNSS: out->mode = NMEA_EMIT_GNSS; break;
    case NAV_STATE_DR: out->mode = NMEA_EMIT_DR; break;
    case NAV_STATE_DEGRADED: out->mode = NMEA_EMIT_DR_UNTRUSTED; break;
    default: out->mode = NMEA_EMIT_NOFIX; break;
    }
    if (n->utc_valid && isfinite(n->utc_sec) && n->utc_sec >= 0.0f) {
        /* the navigator's UTC is the last fix's time plus the time since it (seconds may pass 60) */
        const double ms = (double)n->utc_hour * 3600000.0 + (double)n->utc_min * 60000.0 +
                          floor((double)n->utc_sec * 1000.0 + 0.5);
        if (ms < 4.0e9) {
            out->time_valid = true;
            out->tod_ms = (uint32_t)ms;
            out->date_valid = true;
            out->year = n->utc_year;
            out->month = n->utc_month;
            out->day = n->utc_day;
        }
    }
    if (out->mode == NMEA_EMIT_NOFIX) {
        return;
    }
    out->lat_deg = n->lat_deg;
    out->lon_deg = n->lon_deg;
    const bool sep = last_fix != NULL && last_fix->alt_valid;
    out->geoid_valid = sep;
    out->geoid_sep_m = sep ? (float)last_fix->geoid_sep_mm * 1e-3f : 0.0f;
    out->alt_valid = true;
    out->alt_msl_m = n->h_m - out->geoid_sep_m; /* h_m is ellipsoidal: alt_msl + geoid separation */
    if (last_fix != NULL) {
        /* the last fix's satellites in every state with a position: gpsd drops the position of a
         * GGA that reports 0 satellites (gpsd 3.22: TPV mode 1), which would hide dead reckoning */
        out->num_sv = last_fix->num_sv;
        if (n->state == NAV_STATE_GNSS) {
            out->hdop_valid = last_fix->hdop_valid;
            out->hdop = last_fix->hdop;
        }
    }
    const double vn = (double)n->vel_ned_mps[0], ve = (double)n->vel_ned_mps[1];
    const double sp = sqrt(vn * vn + ve * ve);
    out->speed_valid = true;
    out->speed_mps = (float)sp;
    if (sp >= NMEA_COURSE_MIN_MPS) {
        double c = atan2(ve, vn) * 180.0 / 3.14159265358979323846;
        out->course_valid = true;
        out->course_deg = (float)(c < 0.0 ? c + 360.0 : c);
    }
    out->sigma_valid = true;
    out->sigma_n_m = n->sigma_n_m;
    out->sigma_e_m = n->sigma_e_m;
    out->sigma_d_m = n->sigma_d_m;
}

int write_nmea_epoch(FILE *f, const nav_output_t *n, const gnss_fix_t *last_fix)
{
    nmea_emit_fix_t e;
    nmea_fix_from_nav(n, last_fix, &e);
    char rmc[NMEA_EMIT_BUF_LEN], gga[NMEA_EMIT_BUF_LEN], gst[NMEA_EMIT_BUF_LEN];
    int rc = nmea_emit_rmc(&e, rmc, sizeof(rmc));
    if (rc >= 0) {
        rc = nmea_emit_gga(&e, gga, sizeof(gga));
    }
    if (rc >= 0) {
        rc = nmea_emit_gst(&e, gst, sizeof(gst));
    }
    if (rc < 0) {
        return rc;
    }
    fputs(rmc, f);
    fputs(gga, f);
    fputs(gst, f);
    return 0;
}

/* Days from 1970-01-01 of a civil date (proleptic Gregorian), and back. */
static int64_t days_from_civil(int64_t y, unsigned m, unsigned d)
{
    y -= m <= 2;
    const int64_t era = (y >= 0 ? y : y - 399) / 400;
    const unsigned yoe = (unsigned)(y - era * 400);
    const unsigned doy = (153 * (m + (m > 2 ? -3 : 9)) + 2) / 5 + d - 1;
    const unsigned doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    return era * 146097 + (int64_t)doe - 719468;
}

static void civil_from_days(int64_t z, int64_t *y, unsigned *m, unsigned *d)
{
    z += 719468;
    const int64_t era = (z >= 0 ? z : z - 146096) / 146097;
    const unsigned doe = (unsigned)(z - era * 146097);
    const unsigned yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
    const unsigned doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    const unsigned mp = (5 * doy + 2) / 153;
    *d = doy - (153 * mp + 2) / 5 + 1;
    *m = mp < 10 ? mp + 3 : mp - 9;
    *y = (int64_t)yoe + era * 400 + (*m <= 2);
}

bool nav_utc_iso(const nav_output_t *n, char *buf, size_t cap)
{
    if (!n->utc_valid || n->utc_month < 1 || n->utc_month > 12 || n->utc_day < 1 || n->utc_day > 31) {
        return false;
    }
    double t = (double)days_from_civil(n->utc_year, n->utc_month, n->utc_day) * 86400.0 + n->utc_hour * 3600.0 +
               n->utc_min * 60.0 + (double)n->utc_sec;
    int64_t whole = (int64_t)floor(t);
    double frac = t - (double)whole;
    int64_t days = whole / 86400;
    int64_t sod = whole % 86400;
    int64_t y;
    unsigned m, d;
    civil_from_days(days, &y, &m, &d);
    int ms = (int)lround(frac * 1000.0);
    if (ms >= 1000) {
        ms = 999;
    }
    snprintf(buf, cap, "%04lld-%02u-%02uT%02d:%02d:%02d.%03dZ", (long long)y, m, d, (int)(sod / 3600),
             (int)(sod / 60 % 60), (int)(sod % 60), ms);
    return true;
}

static void json_pulse(FILE *f, const float *p)
{
    fputc('[', f);
    for (unsigned i = 0; i < DELTAV_PULSE_LEN; i++) {
        if (i) {
            fputs(", ", f);
        }
        json_num(f, (double)p[i], 2);
    }
    fputc(']', f);
}

void write_event_json(FILE *f, const deltav_event_t *ev, const nav_output_t *n, const char *trigger,
                      const char *ind)
{
    write_event_json_ex(f, ev, n, trigger, NAN, -1, NULL, ind);
}

void write_event_json_ex(FILE *f, const deltav_event_t *ev, const nav_output_t *n, const char *trigger,
                         double trigger_kmh, long record_seq, const char *msd_hex, const char *ind)
{
    const bool pos = n->state != NAV_STATE_NONE;
    char utc[40];
    fprintf(f, "%s{\n", ind);
    fprintf(f, "%s  \"event_no\": %u,\n", ind, (unsigned)ev->event_no);
    fprintf(f, "%s  \"crash_no\": %u,\n", ind, (unsigned)ev->crash_no);
    fprintf(f, "%s  \"t_s\": %.3f,\n", ind, (double)ev->t0_us * 1e-6);
    fprintf(f, "%s  \"trigger_t_s\": %.3f,\n", ind, (double)ev->trigger_us * 1e-6);
    fprintf(f, "%s  \"end_t_s\": %.3f,\n", ind, (double)ev->end_us * 1e-6);
    fprintf(f, "%s  \"trigger\": ", ind);
    json_string(f, trigger);
    fprintf(f, ",\n%s  \"lat_deg\": ", ind);
    json_num(f, pos ? n->lat_deg : NAN, 9);
    fprintf(f, ",\n%s  \"lon_deg\": ", ind);
    json_num(f, pos ? n->lon_deg : NAN, 9);
    fprintf(f, ",\n%s  \"h_m\": ", ind);
    json_num(f, pos ? (double)n->h_m : NAN, 3);
    fprintf(f, ",\n%s  \"sigma_h_m\": ", ind);
    json_num(f, pos ? (double)n->sigma_h_m : NAN, 3);
    fprintf(f, ",\n%s  \"nav_state\": \"%s\",\n", ind, nav_state_str(n->state));
    fprintf(f, "%s  \"speed_kmh\": ", ind);
    json_num(f, pos ? (double)n->speed_mps * 3.6 : NAN, 2);
    fprintf(f, ",\n%s  \"heading_deg\": ", ind);
    json_num(f, pos ? (double)n->yaw_deg : NAN, 2);
    fprintf(f, ",\n%s  \"delta_v_kmh\": ", ind);
    json_num(f, (double)ev->max_dv_kmh, 2);
    fprintf(f, ",\n%s  \"delta_v_lon_kmh\": ", ind);
    json_num(f, (double)ev->dv_lon_kmh, 2);
    fprintf(f, ",\n%s  \"delta_v_lat_kmh\": ", ind);
    json_num(f, (double)ev->dv_lat_kmh, 2);
    fprintf(f, ",\n%s  \"max_delta_v_ms\": ", ind);
    json_num(f, (double)ev->max_dv_ms, 1);
    fprintf(f, ",\n%s  \"pulse_lon_kmh\": ", ind);
    json_pulse(f, ev->pulse_lon_kmh);
    fprintf(f, ",\n%s  \"pulse_lat_kmh\": ", ind);
    json_pulse(f, ev->pulse_lat_kmh);
    fprintf(f, ",\n%s  \"clipped_samples\": %u,\n", ind, (unsigned)ev->clipped_samples);
    fprintf(f, "%s  \"gaps\": %u,\n", ind, (unsigned)ev->gaps);
    fprintf(f, "%s  \"since_prev_s\": ", ind);
    json_num(f, ev->since_prev_s < 0.0f ? NAN : (double)ev->since_prev_s, 3);
    fprintf(f, ",\n%s  \"utc\": ", ind);
    if (nav_utc_iso(n, utc, sizeof(utc))) {
        json_string(f, utc);
    } else {
        fputs("null", f);
    }
    fprintf(f, ",\n%s  \"tier\": %u,\n%s  \"delta_v_vert_kmh\": ", ind, (unsigned)ev->tier, ind);
    json_num(f, (double)ev->dv_vert_kmh, 2);
    fprintf(f, ",\n%s  \"trigger_kmh\": ", ind);
    json_num(f, trigger_kmh, 2);
    fprintf(f, ",\n%s  \"record_seq\": ", ind);
    if (record_seq >= 0) {
        fprintf(f, "%ld", record_seq);
    } else {
        fputs("null", f);
    }
    fprintf(f, ",\n%s  \"msd_hex\": ", ind);
    if (msd_hex != NULL) {
        json_string(f, msd_hex);
    } else {
        fputs("null", f);
    }
    fprintf(f, "\n%s}", ind);
}
