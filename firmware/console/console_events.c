/*
 * Event records on the console (read-only, open to anyone at the console, docs/security.md):
 *   events              one line per stored record (the journal's sequence number first)
 *   event N             record #N in readable lines
 *   event export N      record #N's stored bytes in hex on one line (`record HEX`, sent in pieces);
 *                       tools/ibb-console prints them as record_to_json's JSON object (the
 *                       rendering is the PC's job: it kept record_to_json, ~1.5 KB, off the device)
 * N is the journal sequence number `events` prints (stable across reboots, unlike the event number
 * since boot). Records are read from flash (store_read checks the CRC) one per poll; the scratch
 * buffers are statics here (a record is ~2.7 KB, too large for the 8 KB stack).
 */
#include <string.h>

#include "app/app.h"
#include "console/console_int.h"
#include "hal/err.h"
#include "record/record.h"
#include "record/store.h"

#define HEX_PIECE 60u /* bytes of the record per line-sized step (120 hex digits) */

/* In the console's shared scratch (console_int.h). */
#define s_rec (g_console_scratch.ev.rec)
#define s_buf (g_console_scratch.ev.buf)
#define s_buf_len (g_console_scratch.ev.len)

static bool have_store(console_t *c)
{
    if (g_console_cal_owner != NULL) {
        (void)con_err(c, "events: a calibration session is open (cal save or cal abort first)");
        return false;
    }
    if (g_console_save_owner != NULL) {
        (void)con_err(c, "events: a calibration is being saved; retry");
        return false;
    }
    if (c->app == NULL || !c->app->store_ok) {
        (void)con_err(c, "events: no record store (flash not mounted)");
        return false;
    }
    return true;
}

static bool events_more(console_t *c)
{
    const store_t *st = &c->app->store;
    const uint32_t n = store_count(st);
    const uint32_t i = c->more_i++;
    if (i >= n) {
        return true;
    }
    con_line_t l;
    cl_init(&l);
    cl_str(&l, "  ");
    const int rc = store_read(st, i, &s_rec, s_buf, sizeof(s_buf));
    char sum[CONSOLE_OUT_LINE];
    if (rc != IBB_OK) {
        cl_fmt(&l, "entry %u: unreadable (%s)", i, ibb_strerror(rc));
    } else if (record_summary(&s_rec, sum, sizeof(sum)) > 0) {
        cl_str(&l, sum);
    } else {
        cl_fmt(&l, "#%u (summary too long)", s_rec.seq);
    }
    (void)con_emit(c, &l);
    return c->more_i >= n;
}

static int cmd_events(console_t *c, int argc, char **argv)
{
    (void)argc;
    (void)argv;
    if (!have_store(c)) {
        return IBB_EINVAL;
    }
    store_status_t ss;
    store_get_status(&c->app->store, &ss);
    con_line_t l;
    cl_init(&l);
    cl_fmt(&l, "%u record%s, %u bytes free", (unsigned)ss.records, ss.records == 1u ? "" : "s",
           (unsigned)ss.capacity_left);
    if (ss.full) {
        cl_fmt(&l, ", STORE FULL (%u records not stored)", (unsigned)ss.dropped_full);
    }
    if (ss.torn != 0u || ss.corrupt != 0u) {
        cl_fmt(&l, ", %u incomplete, %u corrupt entries seen at boot", (unsigned)ss.torn, (unsigned)ss.corrupt);
    }
    if (ss.busy) {
        cl_str(&l, ", writing");
    }
    (void)con_emit(c, &l);
    if (store_count(&c->app->store) > 0u) {
        con_continue(c, events_more, 0);
    }
    return IBB_OK;
}

/* Finds journal sequence number argv[0]; reads it into s_rec. Returns its index or negative. */
static int find_record(console_t *c, const char *arg, const char *what)
{
    if (!have_store(c)) {
        return IBB_EINVAL;
    }
    uint32_t seq;
    if (console_parse_u32(arg, &seq) != IBB_OK) {
        return con_err(c, "%s: N is the record number `events` lists, got %s", what, arg);
    }
    const store_t *st = &c->app->store;
    const uint32_t n = store_count(st);
    for (uint32_t i = 0; i < n && i < STORE_INDEX_MAX; i++) {
        if (st->index[i].seq == seq) {
            const int rc = store_read(st, i, &s_rec, s_buf, sizeof(s_buf));
            if (rc != IBB_OK) {
                return con_err(c, "%s: the record fails its check: %s", what, ibb_strerror(rc));
            }
            return (int)i;
        }
    }
    return con_err(c, "%s: no record #%s", what, arg);
}

static void fix_list(con_line_t *l, const char *head, const float *v, unsigned n, unsigned dec)
{
    cl_str(l, head);
    for (unsigned k = 0; k < n; k++) {
        cl_char(l, ' ');
        cl_fix(l, v[k], dec);
    }
}

static bool event_more(console_t *c)
{
    const ibb_record_t *r = &s_rec;
    const uint16_t i = c->more_i++;
    const unsigned pre_n = r->pre_n <= RECORD_PRE_N ? r->pre_n : RECORD_PRE_N;
    con_line_t l;
    cl_init(&l);
    char sum[CONSOLE_OUT_LINE];
    switch (i) {
    case 0:
        if (record_summary(r, sum, sizeof(sum)) > 0) {
            cl_str(&l, sum);
        }
        break;
    case 1: {
        const float t0_s = (float)(r->t0_us / 1000u) * 1e-3f;
        cl_fmt(&l, "  time zero %3 s device clock; UTC ", &t0_s);
        if (r->flags & RECORD_F_UTC_VALID) {
            cl_fmt(&l, "%u-%u-%u %u:%u:%2", r->utc_year, r->utc_month, r->utc_day, r->utc_hour, r->utc_min,
                   &r->utc_sec);
        } else {
            cl_str(&l, "unknown");
        }
        cl_fmt(&l, "; since previous %1 s", &r->since_prev_s);
        break;
    }
    case 2: {
        const float lat = (float)r->lat_deg, lon = (float)r->lon_deg;
        cl_fmt(&l, "  position %6 %6 h %1 m, sigma_h %1 m, heading %1 deg, speed %2 m/s",
               &lat, &lon, &r->h_m, &r->sigma_h_m, &r->heading_deg, &r->speed_mps);
        break;
    }
    case 3:
        cl_fmt(&l, "  delta-V lon %2 lat %2 vert %2 km/h; max %2 km/h at %0 ms; clipped samples %u", &r->dv_lon_kmh,
               &r->dv_lat_kmh, &r->dv_vert_kmh, &r->max_dv_kmh, &r->max_dv_ms, r->clipped_samples);
        break;
    case 4:
    case 5:
    case 6:
    case 7: {
        /* each pulse in two lines of 13 values (26 would not fit a line: it would end cut, "~") */
        const unsigned half = (i - 4u) & 1u, n0 = RECORD_PULSE_N / 2u;
        const float *v = (i < 6u ? r->pulse_lon_kmh : r->pulse_lat_kmh) + half * n0;
        cl_fmt(&l, "  pulse %s (km/h, %u..%u ms /10 ms):", i < 6u ? "lon" : "lat", half * n0 * 10u,
               (half * n0 + n0 - 1u) * 10u);
        fix_list(&l, "", v, half ? RECORD_PULSE_N - n0 : n0, 1);
        break;
    }
    case 8:
        fix_list(&l, "  pre-crash speed (m/s, 2 Hz, oldest first):", r->pre_speed_mps, pre_n, 2);
        break;
    case 9:
        fix_list(&l, "  pre-crash accel (m/s^2):", r->pre_accel_mps2, pre_n, 2);
        break;
    case 10:
        fix_list(&l, "  pre-crash yaw rate (deg/s):", r->pre_yaw_rate_dps, pre_n, 2);
        break;
    default:
        cl_fmt(&l, "  raw window %u samples at %u Hz (%u before time zero); %s%s; firmware ",
               r->raw_n, r->raw_hz, r->raw_pre, (r->flags & RECORD_F_COMPLETE) ? "complete" : "PARTIAL",
               (r->flags & RECORD_F_LOCKED) ? ", locked" : "");
        cl_strn(&l, r->fw_version, sizeof(r->fw_version));
        cl_fmt(&l, ", calibration id %u", r->cal_id);
        (void)con_emit(c, &l);
        return true;
    }
    (void)con_emit(c, &l);
    return false;
}

static int cmd_event(console_t *c, int argc, char **argv)
{
    (void)argc;
    if (find_record(c, argv[0], "event") < 0) {
        return IBB_EINVAL;
    }
    con_continue(c, event_more, 0);
    return IBB_OK;
}

/* The stored bytes (format, fields, the chain tag) as `record HEX`, in pieces of HEX_PIECE bytes
 * pushed without line ends, then CR LF: one line. */
static bool export_more(console_t *c)
{
    const uint32_t off = (uint32_t)c->more_i * HEX_PIECE;
    if (off >= s_buf_len) {
        (void)con_push_bytes(c, (const uint8_t *)"\r\n", 2);
        return true;
    }
    const uint32_t n = s_buf_len - off > HEX_PIECE ? HEX_PIECE : s_buf_len - off;
    con_line_t l;
    cl_init(&l);
    cl_str(&l, off == 0u ? "record " : "");
    cl_hex(&l, &s_buf[off], n);
    (void)con_push_bytes(c, (const uint8_t *)l.buf, l.n); /* fits: the poll checked con_room() */
    c->more_i++;
    return false;
}

static int cmd_event_export(console_t *c, int argc, char **argv)
{
    (void)argc;
    const int i = find_record(c, argv[0], "event export");
    if (i < 0) {
        return IBB_EINVAL;
    }
    s_buf_len = c->app->store.index[i].len; /* store_read left the checked bytes in s_buf */
    con_continue(c, export_more, 0);
    return IBB_OK;
}

static const console_cmd_t k_event_cmds[] = {
    {"events", "", "list the stored records (#N)", false, 0, 0, cmd_events},
    {"event export", "N", "record #N in hex (ibb-console: JSON)", false, 1, 1, cmd_event_export},
    {"event", "N", "print record #N", false, 1, 1, cmd_event},
};

const console_cmd_t *console_event_commands(size_t *n)
{
    *n = sizeof(k_event_cmds) / sizeof(k_event_cmds[0]);
    return k_event_cmds;
}
