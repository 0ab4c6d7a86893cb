#include "record/record.h"

#include <math.h>
#include <string.h>

#include "hal/err.h"

/* ---- little-endian writer / reader ---- */

typedef struct rbuf { const uint8_t *p; size_t n, len; bool under; } rbuf_t;

static uint64_t r_u(rbuf_t *r, size_t n)
{
    if (r->under || n > r->len - r->n) {
        r->under = true;
        return 0;
    }
    uint64_t v = 0;
    for (size_t i = 0; i < n; i++) {
        v |= (uint64_t)r->p[r->n + i] << (8u * i);
    }
    r->n += n;
    return v;
}

static float r_f32(rbuf_t *r)
{
    uint32_t u = (uint32_t)r_u(r, 4);
    float f;
    memcpy(&f, &u, 4);
    return f;
}

static double r_f64(rbuf_t *r)
{
    uint64_t u = r_u(r, 8);
    double f;
    memcpy(&f, &u, 8);
    return f;
}

static void r_f32s(rbuf_t *r, float *v, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        v[i] = r_f32(r);
    }
}

/* ---- encoder: direct little-endian stores after one length check ----
 * record_encode runs inside a 200 Hz epoch (the store queues the record in the epoch the recorder
 * finishes it), so it writes each field with shifts into 32-bit words instead of byte loops and a
 * memcpy call per field (the byte-wise writer cost ~98,000 ARM instructions for a full record; see
 * docs/performance.md). The byte format is unchanged. */

static uint8_t *put_u8(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)v;
    return p + 1;
}

static uint8_t *put_u16(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
    return p + 2;
}

static uint8_t *put_u32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
    p[2] = (uint8_t)(v >> 16);
    p[3] = (uint8_t)(v >> 24);
    return p + 4;
}

static uint8_t *put_u64(uint8_t *p, uint64_t v)
{
    p = put_u32(p, (uint32_t)v);
    return put_u32(p, (uint32_t)(v >> 32));
}

static uint8_t *put_f32(uint8_t *p, float f)
{
    uint32_t u;
    memcpy(&u, &f, 4);
    return put_u32(p, u);
}

static uint8_t *put_f64(uint8_t *p, double f)
{
    uint64_t u;
    memcpy(&u, &f, 8);
    return put_u64(p, u);
}

static uint8_t *put_f32s(uint8_t *p, const float *v, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        p = put_f32(p, v[i]);
    }
    return p;
}

/* Bytes of everything but the raw window, in the order record_encode writes them. */
#define RECORD_FIXED_BYTES                                                                           \
    (6u * 1u + 2u * 2u + 4u + 3u * 8u + 2u + 4u * 1u + 4u + 2u * 8u + 10u * 4u + 4u +                \
     2u * RECORD_PULSE_N * 4u + 3u * RECORD_PRE_N * 4u + 2u * RECORD_PRE_N * 4u + 2u * 4u + 16u + 4u + \
     3u * 2u + RECORD_EXT_BYTES)
#define RECORD_EXT_BYTES 4u  /* format 3: gaps, reset cause, 2 reserved */
#define RECORD_RAW_BYTES 14u

_Static_assert(RECORD_FIXED_BYTES + RECORD_RAW_MAX * RECORD_RAW_BYTES <= RECORD_MAX_BYTES,
               "RECORD_MAX_BYTES too small for the encoded record");

static uint8_t *put_raw(uint8_t *p, const record_raw_t *raw, size_t n)
{
#if defined(__BYTE_ORDER__) && defined(__ORDER_LITTLE_ENDIAN__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
    /* record_raw_t is seven 16-bit fields without padding: on a little-endian core its memory
     * image is the encoded form, so the window is one copy. */
    _Static_assert(sizeof(record_raw_t) == RECORD_RAW_BYTES, "record_raw_t has padding");
    memcpy(p, raw, n * RECORD_RAW_BYTES);
    return p + n * RECORD_RAW_BYTES;
#else
    for (size_t i = 0; i < n; i++) {
        for (size_t k = 0; k < 3; k++) {
            p = put_u16(p, (uint16_t)raw[i].accel[k]);
        }
        for (size_t k = 0; k < 3; k++) {
            p = put_u16(p, (uint16_t)raw[i].gyro[k]);
        }
        p = put_u16(p, raw[i].flags);
    }
    return p;
#endif
}

int record_encode(const ibb_record_t *r, uint8_t *out, size_t cap)
{
    if (r->raw_n > RECORD_RAW_MAX || r->raw_pre > r->raw_n || r->pre_n > RECORD_PRE_N) {
        return IBB_EINVAL;
    }
    const size_t total = RECORD_FIXED_BYTES + (size_t)r->raw_n * RECORD_RAW_BYTES;
    if (total > cap) {
        return IBB_ENOSPC;
    }
    uint8_t *p = out;
    p = put_u8(p, RECORD_FORMAT);
    p = put_u8(p, r->mode);
    p = put_u8(p, r->tier);
    p = put_u8(p, r->nav_state);
    p = put_u8(p, r->flags);
    p = put_u8(p, r->pre_n);
    p = put_u16(p, r->event_no);
    p = put_u16(p, r->crash_no);
    p = put_u32(p, r->seq);
    p = put_u64(p, r->t0_us);
    p = put_u64(p, r->trigger_us);
    p = put_u64(p, r->end_us);
    p = put_u16(p, r->utc_year);
    p = put_u8(p, r->utc_month);
    p = put_u8(p, r->utc_day);
    p = put_u8(p, r->utc_hour);
    p = put_u8(p, r->utc_min);
    p = put_f32(p, r->utc_sec);
    p = put_f64(p, r->lat_deg);
    p = put_f64(p, r->lon_deg);
    const float misc[] = {r->h_m, r->sigma_h_m, r->heading_deg, r->speed_mps, r->dv_lon_kmh, r->dv_lat_kmh,
                          r->dv_vert_kmh, r->max_dv_kmh, r->max_dv_ms, r->since_prev_s};
    p = put_f32s(p, misc, sizeof(misc) / sizeof(misc[0]));
    p = put_u32(p, r->clipped_samples);
    p = put_f32s(p, r->pulse_lon_kmh, RECORD_PULSE_N);
    p = put_f32s(p, r->pulse_lat_kmh, RECORD_PULSE_N);
    p = put_f32s(p, r->pre_speed_mps, RECORD_PRE_N);
    p = put_f32s(p, r->pre_accel_mps2, RECORD_PRE_N);
    p = put_f32s(p, r->pre_yaw_rate_dps, RECORD_PRE_N);
    for (size_t i = 0; i < RECORD_PRE_N; i++) {
        p = put_u32(p, (uint32_t)r->pre_lat_e7[i]);
        p = put_u32(p, (uint32_t)r->pre_lon_e7[i]);
    }
    p = put_f32(p, r->accel_mps2_per_count);
    p = put_f32(p, r->gyro_rads_per_count);
    memcpy(p, r->fw_version, sizeof(r->fw_version));
    p += sizeof(r->fw_version);
    p = put_u32(p, r->cal_id);
    p = put_u16(p, r->raw_hz);
    p = put_u16(p, r->raw_n);
    p = put_u16(p, r->raw_pre);
    p = put_raw(p, r->raw, r->raw_n);
    p = put_u8(p, r->gaps);
    p = put_u8(p, r->reset_cause);
    p = put_u16(p, 0u);
    return (size_t)(p - out) == total ? (int)total : IBB_EINVAL;
}

int record_decode(const uint8_t *in, size_t len, ibb_record_t *r)
{
    memset(r, 0, sizeof(*r));
    /* Formats 2 and 4 are 1 and 3 followed by the chain tag (record_mac.h), not decoded here. */
    if (len > 32u && RECORD_FORMAT_HAS_MAC(in[0])) {
        len -= 32u;
    }
    rbuf_t b = {in, 0, len, false};
    const uint64_t fmt = r_u(&b, 1);
    if (fmt < RECORD_FORMAT_V1 || fmt > RECORD_FORMAT_MAC) {
        return IBB_EBADMSG;
    }
    r->mode = (uint8_t)r_u(&b, 1);
    r->tier = (uint8_t)r_u(&b, 1);
    r->nav_state = (uint8_t)r_u(&b, 1);
    r->flags = (uint8_t)r_u(&b, 1);
    r->pre_n = (uint8_t)r_u(&b, 1);
    r->event_no = (uint16_t)r_u(&b, 2);
    r->crash_no = (uint16_t)r_u(&b, 2);
    r->seq = (uint32_t)r_u(&b, 4);
    r->t0_us = r_u(&b, 8);
    r->trigger_us = r_u(&b, 8);
    r->end_us = r_u(&b, 8);
    r->utc_year = (uint16_t)r_u(&b, 2);
    r->utc_month = (uint8_t)r_u(&b, 1);
    r->utc_day = (uint8_t)r_u(&b, 1);
    r->utc_hour = (uint8_t)r_u(&b, 1);
    r->utc_min = (uint8_t)r_u(&b, 1);
    r->utc_sec = r_f32(&b);
    r->lat_deg = r_f64(&b);
    r->lon_deg = r_f64(&b);
    float misc[10];
    r_f32s(&b, misc, 10);
    r->h_m = misc[0];
    r->sigma_h_m = misc[1];
    r->heading_deg = misc[2];
    r->speed_mps = misc[3];
    r->dv_lon_kmh = misc[4];
    r->dv_lat_kmh = misc[5];
    r->dv_vert_kmh = misc[6];
    r->max_dv_kmh = misc[7];
    r->max_dv_ms = misc[8];
    r->since_prev_s = misc[9];
    r->clipped_samples = (uint32_t)r_u(&b, 4);
    r_f32s(&b, r->pulse_lon_kmh, RECORD_PULSE_N);
    r_f32s(&b, r->pulse_lat_kmh, RECORD_PULSE_N);
    r_f32s(&b, r->pre_speed_mps, RECORD_PRE_N);
    r_f32s(&b, r->pre_accel_mps2, RECORD_PRE_N);
    r_f32s(&b, r->pre_yaw_rate_dps, RECORD_PRE_N);
    for (size_t i = 0; i < RECORD_PRE_N; i++) {
        r->pre_lat_e7[i] = (int32_t)(uint32_t)r_u(&b, 4);
        r->pre_lon_e7[i] = (int32_t)(uint32_t)r_u(&b, 4);
    }
    r->accel_mps2_per_count = r_f32(&b);
    r->gyro_rads_per_count = r_f32(&b);
    if (!b.under && b.len - b.n >= sizeof(r->fw_version)) {
        memcpy(r->fw_version, b.p + b.n, sizeof(r->fw_version));
        b.n += sizeof(r->fw_version);
    } else {
        b.under = true;
    }
    r->fw_version[sizeof(r->fw_version) - 1u] = '\0';
    r->cal_id = (uint32_t)r_u(&b, 4);
    r->raw_hz = (uint16_t)r_u(&b, 2);
    r->raw_n = (uint16_t)r_u(&b, 2);
    r->raw_pre = (uint16_t)r_u(&b, 2);
    if (b.under || r->raw_n > RECORD_RAW_MAX || r->raw_pre > r->raw_n || r->pre_n > RECORD_PRE_N) {
        return IBB_EBADMSG;
    }
    for (size_t i = 0; i < r->raw_n; i++) {
        for (size_t k = 0; k < 3; k++) {
            r->raw[i].accel[k] = (int16_t)(uint16_t)r_u(&b, 2);
        }
        for (size_t k = 0; k < 3; k++) {
            r->raw[i].gyro[k] = (int16_t)(uint16_t)r_u(&b, 2);
        }
        r->raw[i].flags = (uint16_t)r_u(&b, 2);
    }
    if (fmt >= RECORD_FORMAT) {
        r->gaps = (uint8_t)r_u(&b, 1);
        r->reset_cause = (uint8_t)r_u(&b, 1);
        (void)r_u(&b, 2); /* reserved */
    }
    if (b.under || b.n != len) {
        return IBB_EBADMSG;
    }
    return IBB_OK;
}

const char *record_reset_cause_name(uint8_t cause)
{
    switch (cause) {
    case RECORD_RESET_NONE: return "none";
    case RECORD_RESET_WATCHDOG: return "watchdog";
    case RECORD_RESET_FAULT: return "fault";
    case RECORD_RESET_SOFTWARE: return "software";
    case RECORD_RESET_PIN: return "pin";
    case RECORD_RESET_POWER_ON: return "power-on";
    default: return "unknown";
    }
}

/* ---- text output without printf (newlib-nano has no float printf by default) ---- */

typedef struct tbuf { char *p; size_t n, cap; bool over; } tbuf_t;

static void t_str(tbuf_t *t, const char *s)
{
    for (; *s != '\0'; s++) {
        if (t->n + 1u >= t->cap) {
            t->over = true;
            return;
        }
        t->p[t->n++] = *s;
    }
}

static void t_int(tbuf_t *t, int64_t v)
{
    char tmp[24];
    int i = 0;
    uint64_t u = v < 0 ? (uint64_t)(-(v + 1)) + 1u : (uint64_t)v;
    do {
        tmp[i++] = (char)('0' + (int)(u % 10u));
        u /= 10u;
    } while (u != 0u && i < 22);
    if (v < 0) {
        tmp[i++] = '-';
    }
    char out[24];
    for (int k = 0; k < i; k++) {
        out[k] = tmp[i - 1 - k];
    }
    out[i] = '\0';
    t_str(t, out);
}

/* Fixed-point number with `dec` decimals; "null" for a non-finite value. double: the latitude
 * needs 9 significant decimals. */
static void t_fix(tbuf_t *t, double v, int dec)
{
    if (!isfinite(v) || fabs(v) > 9.0e15) {
        t_str(t, "null");
        return;
    }
    int64_t scale = 1;
    for (int i = 0; i < dec; i++) {
        scale *= 10;
    }
    const double sv = v * (double)scale;
    if (fabs(sv) > 9.0e18) {
        /* v fits but v * 10^dec does not fit an int64 (a damaged or forged record): no number to print */
        t_str(t, "null");
        return;
    }
    const int64_t q = (int64_t)(sv < 0.0 ? sv - 0.5 : sv + 0.5);
    const uint64_t aq = q < 0 ? (uint64_t)(-q) : (uint64_t)q;
    if (q < 0) {
        t_str(t, "-");
    }
    t_int(t, (int64_t)(aq / (uint64_t)scale));
    if (dec > 0) {
        char frac[24];
        uint64_t f = aq % (uint64_t)scale;
        for (int i = dec - 1; i >= 0; i--) {
            frac[i] = (char)('0' + (int)(f % 10u));
            f /= 10u;
        }
        frac[dec] = '\0';
        t_str(t, ".");
        t_str(t, frac);
    }
}

static void t_key(tbuf_t *t, const char *k)
{
    t_str(t, ",\"");
    t_str(t, k);
    t_str(t, "\":");
}

static void t_farr(tbuf_t *t, const char *k, const float *v, size_t n, int dec)
{
    t_key(t, k);
    t_str(t, "[");
    for (size_t i = 0; i < n; i++) {
        if (i) {
            t_str(t, ",");
        }
        t_fix(t, (double)v[i], dec);
    }
    t_str(t, "]");
}

static const char *mode_name(uint8_t m)
{
    return m == 1u ? "paper" : "delta_v";
}

static void t_pad(tbuf_t *t, unsigned v, unsigned digits)
{
    char s[8];
    if (digits > 7u) {
        digits = 7u;
    }
    for (unsigned i = digits; i > 0u; i--) {
        s[i - 1u] = (char)('0' + (int)(v % 10u));
        v /= 10u;
    }
    s[digits] = '\0';
    t_str(t, s);
}

static void t_utc(tbuf_t *t, const ibb_record_t *r)
{
    if ((r->flags & RECORD_F_UTC_VALID) == 0u) {
        t_str(t, "null");
        return;
    }
    /* Clamped before the conversion: a NaN, negative or huge second (a damaged record) would make
     * the float-to-unsigned conversion undefined. */
    const double ms_d = (double)r->utc_sec * 1000.0 + 0.5;
    unsigned ms = 60999u;
    if (!(ms_d >= 0.0)) {
        ms = 0u;
    } else if (ms_d < 60999.0) {
        ms = (unsigned)ms_d;
    }
    t_str(t, "\"");
    t_pad(t, r->utc_year, 4);
    t_str(t, "-");
    t_pad(t, r->utc_month, 2);
    t_str(t, "-");
    t_pad(t, r->utc_day, 2);
    t_str(t, "T");
    t_pad(t, r->utc_hour, 2);
    t_str(t, ":");
    t_pad(t, r->utc_min, 2);
    t_str(t, ":");
    t_pad(t, ms / 1000u, 2);
    t_str(t, ".");
    t_pad(t, ms % 1000u, 3);
    t_str(t, "Z\"");
}

int record_to_json(const ibb_record_t *r, char *out, size_t cap)
{
    if (cap == 0u) {
        return IBB_ENOSPC;
    }
    tbuf_t t = {out, 0, cap, false};
    const bool pos = r->nav_state != (uint8_t)NAV_STATE_NONE;
    t_str(&t, "{\"seq\":");
    t_int(&t, r->seq);
    t_key(&t, "event_no");
    t_int(&t, r->event_no);
    t_key(&t, "crash_no");
    t_int(&t, r->crash_no);
    t_key(&t, "trigger");
    t_str(&t, "\"");
    t_str(&t, mode_name(r->mode));
    t_str(&t, "\"");
    t_key(&t, "tier");
    t_int(&t, r->tier);
    t_key(&t, "t_s");
    t_fix(&t, (double)r->t0_us * 1e-6, 3);
    t_key(&t, "trigger_t_s");
    t_fix(&t, (double)r->trigger_us * 1e-6, 3);
    t_key(&t, "end_t_s");
    t_fix(&t, (double)r->end_us * 1e-6, 3);
    t_key(&t, "utc");
    t_utc(&t, r);
    t_key(&t, "nav_state");
    t_str(&t, "\"");
    t_str(&t, nav_state_str((nav_state_t)r->nav_state));
    t_str(&t, "\"");
    t_key(&t, "lat_deg");
    t_fix(&t, pos ? r->lat_deg : (double)NAN, 9);
    t_key(&t, "lon_deg");
    t_fix(&t, pos ? r->lon_deg : (double)NAN, 9);
    t_key(&t, "h_m");
    t_fix(&t, pos ? (double)r->h_m : (double)NAN, 3);
    t_key(&t, "sigma_h_m");
    t_fix(&t, pos ? (double)r->sigma_h_m : (double)NAN, 3);
    t_key(&t, "speed_kmh");
    t_fix(&t, (double)r->speed_mps * 3.6, 2);
    t_key(&t, "heading_deg");
    t_fix(&t, (double)r->heading_deg, 2);
    t_key(&t, "delta_v_kmh");
    t_fix(&t, (double)r->max_dv_kmh, 2);
    t_key(&t, "delta_v_lon_kmh");
    t_fix(&t, (double)r->dv_lon_kmh, 2);
    t_key(&t, "delta_v_lat_kmh");
    t_fix(&t, (double)r->dv_lat_kmh, 2);
    t_key(&t, "delta_v_vert_kmh");
    t_fix(&t, (double)r->dv_vert_kmh, 2);
    t_key(&t, "max_delta_v_ms");
    t_fix(&t, (double)r->max_dv_ms, 1);
    t_farr(&t, "pulse_lon_kmh", r->pulse_lon_kmh, RECORD_PULSE_N, 2);
    t_farr(&t, "pulse_lat_kmh", r->pulse_lat_kmh, RECORD_PULSE_N, 2);
    t_farr(&t, "pre_speed_mps", r->pre_speed_mps, r->pre_n, 2);
    t_farr(&t, "pre_accel_mps2", r->pre_accel_mps2, r->pre_n, 2);
    t_farr(&t, "pre_yaw_rate_dps", r->pre_yaw_rate_dps, r->pre_n, 2);
    t_key(&t, "clipped_samples");
    t_int(&t, r->clipped_samples);
    t_key(&t, "since_prev_s");
    t_fix(&t, r->since_prev_s < 0.0f ? (double)NAN : (double)r->since_prev_s, 3);
    t_key(&t, "complete");
    t_str(&t, (r->flags & RECORD_F_COMPLETE) ? "true" : "false");
    t_key(&t, "locked");
    t_str(&t, (r->flags & RECORD_F_LOCKED) ? "true" : "false");
    t_key(&t, "recovered");
    t_str(&t, (r->flags & RECORD_F_RECOVERED) ? "true" : "false");
    t_key(&t, "reset_cause");
    t_str(&t, "\"");
    t_str(&t, record_reset_cause_name(r->reset_cause));
    t_str(&t, "\"");
    t_key(&t, "gaps");
    t_int(&t, r->gaps);
    t_key(&t, "raw_samples");
    t_int(&t, r->raw_n);
    t_key(&t, "raw_before_t0");
    t_int(&t, r->raw_pre);
    t_key(&t, "fw_version");
    t_str(&t, "\"");
    char fw[sizeof(r->fw_version) + 1u];
    size_t k = 0;
    for (size_t i = 0; i < sizeof(r->fw_version) && r->fw_version[i] != '\0'; i++) {
        const char c = r->fw_version[i];
        if (c >= 0x20 && c < 0x7f && c != '"' && c != '\\') {
            fw[k++] = c;
        }
    }
    fw[k] = '\0';
    t_str(&t, fw);
    t_str(&t, "\"");
    t_key(&t, "cal_id");
    t_int(&t, r->cal_id);
    t_str(&t, "}");
    if (t.over) {
        return IBB_ENOSPC;
    }
    out[t.n] = '\0';
    return (int)t.n;
}

int record_summary(const ibb_record_t *r, char *out, size_t cap)
{
    if (cap == 0u) {
        return IBB_ENOSPC;
    }
    tbuf_t t = {out, 0, cap, false};
    t_str(&t, "#");
    t_int(&t, r->seq);
    t_str(&t, " event ");
    t_int(&t, r->event_no);
    t_str(&t, " crash ");
    t_int(&t, r->crash_no);
    t_str(&t, " t0 ");
    t_fix(&t, (double)r->t0_us * 1e-6, 3);
    t_str(&t, " s dv ");
    t_fix(&t, (double)r->max_dv_kmh, 1);
    t_str(&t, " km/h ");
    t_str(&t, mode_name(r->mode));
    t_str(&t, " ");
    t_str(&t, nav_state_str((nav_state_t)r->nav_state));
    t_str(&t, " ");
    t_fix(&t, r->lat_deg, 6);
    t_str(&t, " ");
    t_fix(&t, r->lon_deg, 6);
    t_str(&t, (r->flags & RECORD_F_COMPLETE) ? " complete" : " partial");
    if (r->flags & RECORD_F_RECOVERED) {
        t_str(&t, " recovered after reset (");
        t_str(&t, record_reset_cause_name(r->reset_cause));
        t_str(&t, ")");
    }
    if (t.over) {
        return IBB_ENOSPC;
    }
    out[t.n] = '\0';
    return (int)t.n;
}
