#include "record/record.h"

#include <math.h>
#include <string.h>

#include "hal/err.h"

/* ---- the byte format as a table ----
 * The encoded record is runs of same-width little-endian fields of ibb_record_t (record.h); each
 * run is one table entry (member offset, width, count), so the encoder and the decoder are two
 * loops over the same tables instead of a call per field (-1 KB of flash on the Cortex-M4). The
 * members of one run are adjacent in the struct (checked below). Values go through integers of
 * their width, so the bytes do not depend on the host's endianness. */

typedef struct rec_run {
    uint16_t off;
    uint8_t width; /* 1, 2, 4 or 8 bytes */
    uint8_t n;
} rec_run_t;

#define RUN(m, w, n) {(uint16_t)offsetof(ibb_record_t, m), (w), (n)}
#define ADJ(a, b, w) _Static_assert(offsetof(ibb_record_t, b) == offsetof(ibb_record_t, a) + (w), #a " " #b)
ADJ(mode, tier, 1);
ADJ(tier, nav_state, 1);
ADJ(nav_state, flags, 1);
ADJ(event_no, crash_no, 2);
ADJ(t0_us, trigger_us, 8);
ADJ(trigger_us, end_us, 8);
ADJ(utc_month, utc_day, 1);
ADJ(utc_day, utc_hour, 1);
ADJ(utc_hour, utc_min, 1);
ADJ(lat_deg, lon_deg, 8);
ADJ(h_m, sigma_h_m, 4);
ADJ(sigma_h_m, heading_deg, 4);
ADJ(heading_deg, speed_mps, 4);
ADJ(speed_mps, dv_lon_kmh, 4);
ADJ(dv_lon_kmh, dv_lat_kmh, 4);
ADJ(dv_lat_kmh, dv_vert_kmh, 4);
ADJ(dv_vert_kmh, max_dv_kmh, 4);
ADJ(max_dv_kmh, max_dv_ms, 4);
ADJ(max_dv_ms, since_prev_s, 4);
ADJ(pulse_lon_kmh, pulse_lat_kmh, 4u * RECORD_PULSE_N);
ADJ(pre_speed_mps, pre_accel_mps2, 4u * RECORD_PRE_N);
ADJ(pre_accel_mps2, pre_yaw_rate_dps, 4u * RECORD_PRE_N);
ADJ(accel_mps2_per_count, gyro_rads_per_count, 4);
ADJ(raw_n, raw_pre, 2);
ADJ(gaps, reset_cause, 1);

/* From mode (after the format byte) to the pre-crash positions. */
static const rec_run_t k_head[] = {
    RUN(mode, 1, 4),        RUN(pre_n, 1, 1),          RUN(event_no, 2, 2),
    RUN(seq, 4, 1),         RUN(t0_us, 8, 3),          RUN(utc_year, 2, 1),
    RUN(utc_month, 1, 4),   RUN(utc_sec, 4, 1),        RUN(lat_deg, 8, 2),
    RUN(h_m, 4, 10),        RUN(clipped_samples, 4, 1), RUN(pulse_lon_kmh, 4, 2u * RECORD_PULSE_N),
    RUN(pre_speed_mps, 4, 3u * RECORD_PRE_N),
};
/* After the pre-crash positions (lat, lon interleaved), up to the raw window. */
static const rec_run_t k_tail[] = {
    RUN(accel_mps2_per_count, 4, 2), RUN(fw_version, 1, sizeof(((ibb_record_t *)0)->fw_version)),
    RUN(cal_id, 4, 1),               RUN(raw_hz, 2, 1),
    RUN(raw_n, 2, 2),
};
/* After the raw window (format 3; then 2 reserved zero bytes). */
static const rec_run_t k_ext[] = {RUN(gaps, 1, 2)};

#define N_RUNS(t) (sizeof(t) / sizeof((t)[0]))

/* Bytes of everything but the raw window, in the order record_encode writes them. */
#define RECORD_FIXED_BYTES                                                                           \
    (6u * 1u + 2u * 2u + 4u + 3u * 8u + 2u + 4u * 1u + 4u + 2u * 8u + 10u * 4u + 4u +                \
     2u * RECORD_PULSE_N * 4u + 3u * RECORD_PRE_N * 4u + 2u * RECORD_PRE_N * 4u + 2u * 4u + 16u + 4u + \
     3u * 2u + RECORD_EXT_BYTES)
#define RECORD_EXT_BYTES 4u  /* format 3: gaps, reset cause, 2 reserved */
#define RECORD_RAW_BYTES 14u

_Static_assert(RECORD_FIXED_BYTES + RECORD_RAW_MAX * RECORD_RAW_BYTES <= RECORD_MAX_BYTES,
               "RECORD_MAX_BYTES too small for the encoded record");
_Static_assert(sizeof(record_raw_t) == RECORD_RAW_BYTES, "record_raw_t has padding");

static uint8_t *put_le(uint8_t *p, uint32_t v, unsigned width)
{
    for (unsigned b = 0; b < width; b++) {
        *p++ = (uint8_t)(v >> (8u * b));
    }
    return p;
}

static uint32_t get_le(const uint8_t *p, unsigned width)
{
    uint32_t v = 0;
    for (unsigned b = 0; b < width; b++) {
        v |= (uint32_t)p[b] << (8u * b);
    }
    return v;
}

/* One value of a run: an 8-byte one as its low and its high 32-bit halves. */
static uint8_t *put_value(uint8_t *p, const uint8_t *m, unsigned width)
{
    uint8_t u8v;
    uint16_t u16v;
    uint32_t u32v;
    uint64_t u64v;
    switch (width) {
    case 1u: memcpy(&u8v, m, 1); return put_le(p, u8v, 1u);
    case 2u: memcpy(&u16v, m, 2); return put_le(p, u16v, 2u);
    case 4u: memcpy(&u32v, m, 4); return put_le(p, u32v, 4u);
    default:
        memcpy(&u64v, m, 8);
        p = put_le(p, (uint32_t)u64v, 4u);
        return put_le(p, (uint32_t)(u64v >> 32), 4u);
    }
}

static void get_value(uint8_t *m, const uint8_t *p, unsigned width)
{
    const uint32_t lo = get_le(p, width < 4u ? width : 4u);
    const uint8_t u8v = (uint8_t)lo;
    const uint16_t u16v = (uint16_t)lo;
    uint64_t u64v;
    switch (width) {
    case 1u: memcpy(m, &u8v, 1); break;
    case 2u: memcpy(m, &u16v, 2); break;
    case 4u: memcpy(m, &lo, 4); break;
    default:
        u64v = (uint64_t)lo | ((uint64_t)get_le(p + 4, 4u) << 32);
        memcpy(m, &u64v, 8);
        break;
    }
}

static uint8_t *put_runs(uint8_t *p, const ibb_record_t *r, const rec_run_t *t, size_t nt)
{
    for (size_t i = 0; i < nt; i++) {
        const uint8_t *m = (const uint8_t *)r + t[i].off;
        for (unsigned k = 0; k < t[i].n; k++, m += t[i].width) {
            p = put_value(p, m, t[i].width);
        }
    }
    return p;
}

static const uint8_t *get_runs(const uint8_t *p, ibb_record_t *r, const rec_run_t *t, size_t nt)
{
    for (size_t i = 0; i < nt; i++) {
        uint8_t *m = (uint8_t *)r + t[i].off;
        for (unsigned k = 0; k < t[i].n; k++, m += t[i].width, p += t[i].width) {
            get_value(m, p, t[i].width);
        }
    }
    return p;
}

/* The raw window: seven 16-bit fields per sample. record_encode runs inside a 200 Hz epoch (the
 * store queues the record in the epoch the recorder finishes it): on a little-endian core the
 * window's memory image is its encoded form, one copy. */
static uint8_t *put_raw(uint8_t *p, const record_raw_t *raw, size_t n)
{
#if defined(__BYTE_ORDER__) && defined(__ORDER_LITTLE_ENDIAN__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
    memcpy(p, raw, n * RECORD_RAW_BYTES);
    return p + n * RECORD_RAW_BYTES;
#else
    const uint8_t *m = (const uint8_t *)raw;
    for (size_t i = 0; i < n * 7u; i++, m += 2) {
        p = put_value(p, m, 2u);
    }
    return p;
#endif
}

/* The pre-crash positions: lat, lon of each sample in turn. */
static uint8_t *put_pre_pos(uint8_t *p, const ibb_record_t *r)
{
    for (size_t i = 0; i < RECORD_PRE_N; i++) {
        p = put_le(p, (uint32_t)r->pre_lat_e7[i], 4u);
        p = put_le(p, (uint32_t)r->pre_lon_e7[i], 4u);
    }
    return p;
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
    *p++ = RECORD_FORMAT;
    p = put_runs(p, r, k_head, N_RUNS(k_head));
    p = put_pre_pos(p, r);
    p = put_runs(p, r, k_tail, N_RUNS(k_tail));
    p = put_raw(p, r->raw, r->raw_n);
    p = put_runs(p, r, k_ext, N_RUNS(k_ext));
    p = put_le(p, 0u, 2u);
    return (size_t)(p - out) == total ? (int)total : IBB_EINVAL;
}

int record_decode(const uint8_t *in, size_t len, ibb_record_t *r)
{
    memset(r, 0, sizeof(*r));
    /* Formats 2 and 4 are 1 and 3 followed by the chain tag (record_mac.h), not decoded here. */
    if (len > 32u && RECORD_FORMAT_HAS_MAC(in[0])) {
        len -= 32u;
    }
    const size_t before_raw = RECORD_FIXED_BYTES - RECORD_EXT_BYTES;
    if (len < before_raw || in[0] < RECORD_FORMAT_V1 || in[0] > RECORD_FORMAT_MAC) {
        return IBB_EBADMSG;
    }
    const size_t ext = in[0] >= RECORD_FORMAT ? RECORD_EXT_BYTES : 0u;
    const uint8_t *p = get_runs(in + 1, r, k_head, N_RUNS(k_head));
    for (size_t i = 0; i < RECORD_PRE_N; i++, p += 8) {
        r->pre_lat_e7[i] = (int32_t)get_le(p, 4u);
        r->pre_lon_e7[i] = (int32_t)get_le(p + 4, 4u);
    }
    p = get_runs(p, r, k_tail, N_RUNS(k_tail));
    r->fw_version[sizeof(r->fw_version) - 1u] = '\0';
    if (r->raw_n > RECORD_RAW_MAX || r->raw_pre > r->raw_n || r->pre_n > RECORD_PRE_N ||
        len != before_raw + (size_t)r->raw_n * RECORD_RAW_BYTES + ext) {
        return IBB_EBADMSG;
    }
    uint8_t *m = (uint8_t *)r->raw;
    for (size_t i = 0; i < (size_t)r->raw_n * 7u; i++, m += 2, p += 2) {
        get_value(m, p, 2u);
    }
    if (ext != 0u) {
        (void)get_runs(p, r, k_ext, N_RUNS(k_ext)); /* then 2 reserved bytes */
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

static void t_farr(tbuf_t *t, const float *v, size_t n, int dec)
{
    t_str(t, "[");
    for (size_t i = 0; i < n; i++) {
        if (i) {
            t_str(t, ",");
        }
        t_fix(t, (double)v[i], dec);
    }
    t_str(t, "]");
}

static void t_quoted(tbuf_t *t, const char *s)
{
    t_str(t, "\"");
    t_str(t, s);
    t_str(t, "\"");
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

/* The JSON object as a table: one entry per key, in output order (the keys in k_json_keys, in the
 * same order), each with how its value is written (one loop instead of a call sequence per key). */
enum {
    J_U8, J_U16, J_U32,    /* integer of that width at off */
    J_US,                  /* uint64 microseconds, as seconds with 3 decimals */
    J_F32,                 /* float, arg decimals */
    J_F32_POS, J_F64_POS,  /* float / double, arg decimals; null without a navigation state */
    J_KMH,                 /* float m/s as km/h, 2 decimals */
    J_SINCE,               /* since_prev_s, 3 decimals; null when negative (no previous event) */
    J_PULSE,               /* RECORD_PULSE_N floats, 2 decimals */
    J_PRE,                 /* pre_n floats, 2 decimals */
    J_FLAG,                /* flags & arg: true / false */
    J_MODE, J_UTC, J_NAV, J_RESET, J_FW
};

typedef struct json_field {
    uint8_t kind, arg;
    uint16_t off;
} json_field_t;

#define JF(k, a, m) {(k), (a), (uint16_t)offsetof(ibb_record_t, m)}
static const json_field_t k_json[] = {
    JF(J_U32, 0, seq),           JF(J_U16, 0, event_no),        JF(J_U16, 0, crash_no),
    JF(J_MODE, 0, mode),         JF(J_U8, 0, tier),             JF(J_US, 0, t0_us),
    JF(J_US, 0, trigger_us),     JF(J_US, 0, end_us),           JF(J_UTC, 0, utc_sec),
    JF(J_NAV, 0, nav_state),     JF(J_F64_POS, 9, lat_deg),     JF(J_F64_POS, 9, lon_deg),
    JF(J_F32_POS, 3, h_m),       JF(J_F32_POS, 3, sigma_h_m),   JF(J_KMH, 2, speed_mps),
    JF(J_F32, 2, heading_deg),   JF(J_F32, 2, max_dv_kmh),      JF(J_F32, 2, dv_lon_kmh),
    JF(J_F32, 2, dv_lat_kmh),    JF(J_F32, 2, dv_vert_kmh),     JF(J_F32, 1, max_dv_ms),
    JF(J_PULSE, 2, pulse_lon_kmh), JF(J_PULSE, 2, pulse_lat_kmh), JF(J_PRE, 2, pre_speed_mps),
    JF(J_PRE, 2, pre_accel_mps2), JF(J_PRE, 2, pre_yaw_rate_dps), JF(J_U32, 0, clipped_samples),
    JF(J_SINCE, 3, since_prev_s), JF(J_FLAG, RECORD_F_COMPLETE, flags), JF(J_FLAG, RECORD_F_LOCKED, flags),
    JF(J_FLAG, RECORD_F_RECOVERED, flags), JF(J_RESET, 0, reset_cause), JF(J_U8, 0, gaps),
    JF(J_U16, 0, raw_n),         JF(J_U16, 0, raw_pre),         JF(J_FW, 0, fw_version),
    JF(J_U32, 0, cal_id),
};
static const char k_json_keys[] =
    "seq\0event_no\0crash_no\0trigger\0tier\0t_s\0trigger_t_s\0end_t_s\0utc\0nav_state\0lat_deg\0lon_deg\0"
    "h_m\0sigma_h_m\0speed_kmh\0heading_deg\0delta_v_kmh\0delta_v_lon_kmh\0delta_v_lat_kmh\0"
    "delta_v_vert_kmh\0max_delta_v_ms\0pulse_lon_kmh\0pulse_lat_kmh\0pre_speed_mps\0pre_accel_mps2\0"
    "pre_yaw_rate_dps\0clipped_samples\0since_prev_s\0complete\0locked\0recovered\0reset_cause\0gaps\0"
    "raw_samples\0raw_before_t0\0fw_version\0cal_id";

static void t_json_value(tbuf_t *t, const ibb_record_t *r, const json_field_t *f)
{
    const uint8_t *m = (const uint8_t *)r + f->off;
    const bool pos = r->nav_state != (uint8_t)NAV_STATE_NONE;
    const int dec = f->arg;
    uint16_t u16v;
    uint32_t u32v;
    uint64_t u64v;
    float fv;
    double dv;
    switch (f->kind) {
    case J_U8: t_int(t, *m); break;
    case J_U16: memcpy(&u16v, m, 2); t_int(t, u16v); break;
    case J_U32: memcpy(&u32v, m, 4); t_int(t, u32v); break;
    case J_US: memcpy(&u64v, m, 8); t_fix(t, (double)u64v * 1e-6, 3); break;
    case J_F32:
    case J_F32_POS:
    case J_KMH:
    case J_SINCE:
        memcpy(&fv, m, 4);
        dv = (double)fv;
        if ((f->kind == J_F32_POS && !pos) || (f->kind == J_SINCE && fv < 0.0f)) {
            dv = (double)NAN;
        } else if (f->kind == J_KMH) {
            dv *= 3.6;
        }
        t_fix(t, dv, dec);
        break;
    case J_F64_POS: memcpy(&dv, m, 8); t_fix(t, pos ? dv : (double)NAN, dec); break;
    case J_PULSE: t_farr(t, (const float *)(const void *)m, RECORD_PULSE_N, dec); break;
    case J_PRE: t_farr(t, (const float *)(const void *)m, r->pre_n, dec); break;
    case J_FLAG: t_str(t, (*m & f->arg) ? "true" : "false"); break;
    case J_MODE: t_quoted(t, mode_name(r->mode)); break;
    case J_UTC: t_utc(t, r); break;
    case J_NAV: t_quoted(t, nav_state_str((nav_state_t)r->nav_state)); break;
    case J_RESET: t_quoted(t, record_reset_cause_name(r->reset_cause)); break;
    default: { /* J_FW: printable characters only, no quote or backslash */
        char fw[sizeof(r->fw_version) + 1u];
        size_t k = 0;
        for (size_t i = 0; i < sizeof(r->fw_version) && r->fw_version[i] != '\0'; i++) {
            const char c = r->fw_version[i];
            if (c >= 0x20 && c < 0x7f && c != '"' && c != '\\') {
                fw[k++] = c;
            }
        }
        fw[k] = '\0';
        t_quoted(t, fw);
        break;
    }
    }
}

int record_to_json(const ibb_record_t *r, char *out, size_t cap)
{
    if (cap == 0u) {
        return IBB_ENOSPC;
    }
    tbuf_t t = {out, 0, cap, false};
    const char *key = k_json_keys;
    for (size_t i = 0; i < sizeof(k_json) / sizeof(k_json[0]); i++) {
        t_str(&t, i == 0u ? "{\"" : ",\"");
        t_str(&t, key);
        t_str(&t, "\":");
        t_json_value(&t, r, &k_json[i]);
        while (*key++ != '\0') {
        }
    }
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
