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
        (void)con_error(c, "events: a calibration session is open (cal save or cal abort first)", NULL, NULL);
        return false;
    }
    if (c->app == NULL || !c->app->store_ok) {
        (void)con_error(c, "events: no record store on this unit (flash not mounted)", NULL, NULL);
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
    if (rc != IBB_OK) {
        cl_str(&l, "entry ");
        cl_u32(&l, i);
        cl_str(&l, ": unreadable (");
        cl_str(&l, ibb_strerror(rc));
        cl_str(&l, ")");
    } else {
        char sum[CONSOLE_OUT_LINE];
        if (record_summary(&s_rec, sum, sizeof(sum)) > 0) {
            cl_str(&l, sum);
        } else {
            cl_str(&l, "#");
            cl_u32(&l, s_rec.seq);
            cl_str(&l, " (summary too long)");
        }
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
    cl_u32(&l, ss.records);
    cl_str(&l, ss.records == 1u ? " record" : " records");
    cl_str(&l, ", ");
    cl_u32(&l, ss.capacity_left);
    cl_str(&l, " bytes free");
    if (ss.full) {
        cl_str(&l, ", STORE FULL (");
        cl_u32(&l, ss.dropped_full);
        cl_str(&l, " records not stored)");
    }
    if (ss.torn != 0u || ss.corrupt != 0u) {
        cl_str(&l, ", ");
        cl_u32(&l, ss.torn);
        cl_str(&l, " incomplete, ");
        cl_u32(&l, ss.corrupt);
        cl_str(&l, " corrupt entries seen at boot");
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
        return con_error(c, what, ": N is the record number `events` lists, got ", arg);
    }
    const store_t *st = &c->app->store;
    const uint32_t n = store_count(st);
    for (uint32_t i = 0; i < n && i < STORE_INDEX_MAX; i++) {
        if (st->index[i].seq == seq) {
            const int rc = store_read(st, i, &s_rec, s_buf, sizeof(s_buf));
            if (rc != IBB_OK) {
                return con_error(c, what, ": the record fails its check: ", ibb_strerror(rc));
            }
            return (int)i;
        }
    }
    return con_error(c, what, ": no record #", arg);
}

static void fix_list(con_line_t *l, const float *v, unsigned from, unsigned to, unsigned dec)
{
    for (unsigned k = from; k < to; k++) {
        cl_char(l, ' ');
        cl_fix(l, v[k], dec);
    }
}

static bool event_more(console_t *c)
{
    const ibb_record_t *r = &s_rec;
    const uint16_t i = c->more_i++;
    con_line_t l;
    cl_init(&l);
    char sum[CONSOLE_OUT_LINE];
    switch (i) {
    case 0:
        if (record_summary(r, sum, sizeof(sum)) > 0) {
            cl_str(&l, sum);
        }
        break;
    case 1:
        cl_str(&l, "  time zero ");
        cl_fix(&l, (float)(r->t0_us / 1000u) * 1e-3f, 3);
        cl_str(&l, " s device clock; UTC ");
        if (r->flags & RECORD_F_UTC_VALID) {
            cl_u32(&l, r->utc_year);
            cl_char(&l, '-');
            cl_u32(&l, r->utc_month);
            cl_char(&l, '-');
            cl_u32(&l, r->utc_day);
            cl_char(&l, ' ');
            cl_u32(&l, r->utc_hour);
            cl_char(&l, ':');
            cl_u32(&l, r->utc_min);
            cl_char(&l, ':');
            cl_fix(&l, r->utc_sec, 2);
        } else {
            cl_str(&l, "unknown");
        }
        cl_str(&l, "; since previous ");
        cl_fix(&l, r->since_prev_s, 1);
        cl_str(&l, " s");
        break;
    case 2:
        cl_str(&l, "  position ");
        cl_fix(&l, (float)r->lat_deg, 6);
        cl_char(&l, ' ');
        cl_fix(&l, (float)r->lon_deg, 6);
        cl_str(&l, " (float display; event export has full precision) h ");
        cl_fix(&l, r->h_m, 1);
        cl_str(&l, " m, sigma_h ");
        cl_fix(&l, r->sigma_h_m, 1);
        cl_str(&l, " m, heading ");
        cl_fix(&l, r->heading_deg, 1);
        cl_str(&l, " deg, speed ");
        cl_fix(&l, r->speed_mps, 2);
        cl_str(&l, " m/s");
        break;
    case 3:
        cl_str(&l, "  delta-V lon ");
        cl_fix(&l, r->dv_lon_kmh, 2);
        cl_str(&l, " lat ");
        cl_fix(&l, r->dv_lat_kmh, 2);
        cl_str(&l, " vert ");
        cl_fix(&l, r->dv_vert_kmh, 2);
        cl_str(&l, " km/h; max ");
        cl_fix(&l, r->max_dv_kmh, 2);
        cl_str(&l, " km/h at ");
        cl_fix(&l, r->max_dv_ms, 0);
        cl_str(&l, " ms; clipped samples ");
        cl_u32(&l, r->clipped_samples);
        break;
    case 4:
        cl_str(&l, "  pulse lon (km/h, 0..250 ms /10 ms):");
        fix_list(&l, r->pulse_lon_kmh, 0, RECORD_PULSE_N, 1);
        break;
    case 5:
        cl_str(&l, "  pulse lat (km/h, 0..250 ms /10 ms):");
        fix_list(&l, r->pulse_lat_kmh, 0, RECORD_PULSE_N, 1);
        break;
    case 6:
        cl_str(&l, "  pre-crash speed (m/s, 2 Hz, oldest first):");
        fix_list(&l, r->pre_speed_mps, 0, r->pre_n <= RECORD_PRE_N ? r->pre_n : RECORD_PRE_N, 2);
        break;
    case 7:
        cl_str(&l, "  pre-crash accel (m/s^2):");
        fix_list(&l, r->pre_accel_mps2, 0, r->pre_n <= RECORD_PRE_N ? r->pre_n : RECORD_PRE_N, 2);
        break;
    case 8:
        cl_str(&l, "  pre-crash yaw rate (deg/s):");
        fix_list(&l, r->pre_yaw_rate_dps, 0, r->pre_n <= RECORD_PRE_N ? r->pre_n : RECORD_PRE_N, 2);
        break;
    default:
        cl_str(&l, "  raw window ");
        cl_u32(&l, r->raw_n);
        cl_str(&l, " samples at ");
        cl_u32(&l, r->raw_hz);
        cl_str(&l, " Hz (");
        cl_u32(&l, r->raw_pre);
        cl_str(&l, " before time zero; event export has them); ");
        cl_str(&l, (r->flags & RECORD_F_COMPLETE) ? "complete" : "PARTIAL");
        cl_str(&l, (r->flags & RECORD_F_LOCKED) ? ", locked" : "");
        cl_str(&l, "; firmware ");
        cl_strn(&l, r->fw_version, sizeof(r->fw_version));
        cl_str(&l, ", calibration id ");
        cl_u32(&l, r->cal_id);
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
