/*
 * Replay: the log's records drive the host board's virtual clock, register models and UART, and the
 * unchanged firmware application runs one epoch per IMU record (docs/log-format.md, "Replay semantics").
 */
#include "replay.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "app/app.h"
#include "console/console.h"
#include "hal_host/host_board.h"
#include "log/ibb_log.h"
#include "record/msd.h"
#include "replay_feed.h"
#include "writers.h"

#define MAX_EVENTS 4096u

typedef struct track_pt { double lat, lon; float h; } track_pt_t;

typedef struct sim {
    const replay_options_t *opt;
    sim_faults_t faults;
    host_board_t *hb;
    ibb_app_t *app;
    replay_feed_t feed;  /* header, clock, models and record counters (replay_feed.c) */
    bool fatal;
    char fatal_msg[512];
    out_file_t track;
    out_file_t nmea;             /* --nmea: track.nmea */
    uint64_t nmea_period_us, nmea_next_us;
    uint32_t nmea_epochs, nmea_errors;
    /* results */
    deltav_event_t *events;
    nav_output_t *events_nav;
    long *events_seq;            /* journal sequence number of the event's record, -1 if none */
    char (*events_msd)[2 * MSD_MAX_BYTES + 1]; /* eCall MSD of the record, hex ("" if none) */
    uint32_t n_events, dropped_events;
    track_pt_t *pts;
    size_t n_pts, cap_pts;
    double state_s[4];
    uint32_t diag_lines;
    uint64_t file_size;
    uint64_t fed;
    double next_progress;
    bool have_key;              /* --key-file */
    uint8_t key[CONSOLE_KEY_LEN];
} sim_t;

static void on_nav(void *ctx, const nav_output_t *n)
{
    sim_t *s = ctx;
    write_track_row(s->track.f, n);
    if (s->nmea.f != NULL && n->t_us >= s->nmea_next_us) {
        /* the first nav output at or after each multiple of 1/nmea_hz s of log time */
        s->nmea_next_us = (n->t_us / s->nmea_period_us + 1u) * s->nmea_period_us;
        const nav_t *nv = &s->app->nav;
        if (write_nmea_epoch(s->nmea.f, n, nv->have_fix ? &nv->last_fix : NULL) == 0) {
            s->nmea_epochs++;
        } else {
            s->nmea_errors++;
        }
    }
    if ((unsigned)n->state < 4u) {
        s->state_s[n->state] += s->feed.out_period_s;
    }
    if (n->state != NAV_STATE_NONE) {
        if (s->n_pts == s->cap_pts) {
            size_t nc = s->cap_pts ? s->cap_pts * 2 : 4096;
            track_pt_t *p = realloc(s->pts, nc * sizeof(*p));
            if (p == NULL) {
                return; /* geojson gets a shorter line; track.csv is complete */
            }
            s->pts = p;
            s->cap_pts = nc;
        }
        s->pts[s->n_pts].lat = n->lat_deg;
        s->pts[s->n_pts].lon = n->lon_deg;
        s->pts[s->n_pts].h = n->h_m;
        s->n_pts++;
    }
}

static void on_event(void *ctx, const deltav_event_t *ev, const nav_output_t *at_t0)
{
    sim_t *s = ctx;
    if (s->n_events >= MAX_EVENTS) {
        s->dropped_events++;
        return;
    }
    s->events[s->n_events] = *ev;
    s->events_nav[s->n_events] = *at_t0;
    s->events_seq[s->n_events] = -1;
    s->events_msd[s->n_events][0] = '\0';
    s->n_events++;
}

/* The finished record of an event (after store_append: seq is set when it was queued). */
static void on_event_record(void *ctx, const ibb_record_t *rec)
{
    sim_t *s = ctx;
    for (uint32_t k = s->n_events; k > 0; k--) {
        const uint32_t i = k - 1u;
        if (s->events[i].event_no != rec->event_no) {
            continue;
        }
        s->events_seq[i] = (rec->flags & RECORD_F_LOCKED) != 0u ? (long)rec->seq : -1;
        msd_vehicle_t v;
        memset(&v, 0, sizeof(v));
        memcpy(v.vin, "00000000000000000", 18); /* unknown VIN: a fleet operator configures it */
        v.vehicle_type = 1;                      /* passenger vehicle class M1 */
        v.passengers = -1;
        msd_fields_t mf;
        uint8_t msd[MSD_MAX_BYTES];
        int n = -1;
        if (msd_from_record(rec, &v, (uint8_t)(rec->event_no & 0xFFu), &mf) == IBB_OK) {
            n = msd_encode(&mf, msd, sizeof(msd));
        }
        s->events_msd[i][0] = '\0';
        for (int b = 0; b < n; b++) {
            snprintf(&s->events_msd[i][2 * b], 3, "%02x", msd[b]);
        }
        return;
    }
}

static const char *trigger_name(const deltav_event_t *ev)
{
    return detector_mode_str((detector_mode_t)ev->mode);
}

static double trigger_kmh(const sim_t *s, const deltav_event_t *ev)
{
    return ev->mode == DETECTOR_PAPER ? NAN : (double)s->app->deltav.cfg.trigger_kmh;
}

static void on_config(void *ctx, ibb_app_config_t *cfg)
{
    const sim_t *s = ctx;
    if (s->opt->detector >= 0) {
        cfg->detector.mode = (detector_mode_t)s->opt->detector;
    }
}

static void on_diag(void *ctx, int err, const char *what)
{
    sim_t *s = ctx;
    /* Driver errors are counted in the app's stats; print only the first few. */
    if (s->diag_lines < 10) {
        fprintf(stderr, "ibb-sim: firmware: %s (%s)\n", what, ibb_strerror(err));
    } else if (s->diag_lines == 10) {
        fprintf(stderr, "ibb-sim: firmware: further diagnostics suppressed (counted in summary.json)\n");
    }
    s->diag_lines++;
}

static void set_fatal(sim_t *s, uint64_t off, const char *msg)
{
    if (!s->fatal) {
        s->fatal = true;
        snprintf(s->fatal_msg, sizeof(s->fatal_msg), "ibb-sim: %s: offset %llu: %s", s->opt->log_path,
                 (unsigned long long)off, msg);
    }
}

static void on_record(void *user, uint8_t type, const uint8_t *p, size_t len, uint64_t off)
{
    sim_t *s = user;
    if (s->fatal) {
        return;
    }
    const char *msg = NULL;
    const int rc = replay_feed_record(&s->feed, type, p, len, &msg);
    if (rc < 0) {
        set_fatal(s, off, msg);
    } else if (rc == REPLAY_FEED_HEADER && s->have_key) {
        record_mac_set_key(&s->app->store.mac, s->key); /* --key-file: records carry the chain tag */
    }
    if (rc == REPLAY_FEED_HEADER && s->feed.init_rc != IBB_OK) {
        fprintf(stderr, "ibb-sim: %s: firmware init reported %s; replaying with what works\n", s->opt->log_path,
                ibb_strerror(s->feed.init_rc));
    } else if (rc == REPLAY_FEED_EPOCH) {
        (void)ibb_app_epoch(s->app);
    }
}

/* --key-file: the device key as 64 hex digits (as ibb-sim console --key-file). */
static int read_key(sim_t *s, const char *path)
{
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        fprintf(stderr, "ibb-sim: %s: %s\n", path, strerror(errno));
        return -1;
    }
    char text[80] = {0};
    const size_t n = fread(text, 1, sizeof(text) - 1u, f);
    fclose(f);
    size_t len = n;
    while (len > 0u && (text[len - 1u] == '\n' || text[len - 1u] == '\r' || text[len - 1u] == ' ')) {
        text[--len] = '\0';
    }
    if (len != 2u * CONSOLE_KEY_LEN || console_parse_hex(text, s->key, CONSOLE_KEY_LEN) != IBB_OK) {
        fprintf(stderr, "ibb-sim: %s: expected the device key as 64 hex digits\n", path);
        return -1;
    }
    s->have_key = true;
    return 0;
}

/* --store-dump: finish the record being written, then the event-record region of the board's flash
 * as it is (the journal of firmware/record/store.h), written to a temporary file and renamed. */
static int write_store_dump(sim_t *s, const char *path)
{
    for (int k = 0; k < 100000 && store_step(&s->app->store, false) > 0; k++) {
    }
    if (!s->app->store_ok) {
        fprintf(stderr, "ibb-sim: --store-dump: the firmware has no record store\n");
        return -1;
    }
    char tmp[4096];
    if (snprintf(tmp, sizeof(tmp), "%s.part", path) >= (int)sizeof(tmp)) {
        fprintf(stderr, "ibb-sim: %s: path too long\n", path);
        return -1;
    }
    FILE *f = fopen(tmp, "wb");
    if (f == NULL) {
        fprintf(stderr, "ibb-sim: %s: %s\n", tmp, strerror(errno));
        return -1;
    }
    const store_config_t *c = &s->app->store.cfg;
    const int ok = fwrite(s->hb->flash + c->offset, 1, c->size, f) == c->size;
    if (fclose(f) != 0 || !ok || rename(tmp, path) != 0) {
        fprintf(stderr, "ibb-sim: %s: cannot write the store dump: %s\n", path, strerror(errno));
        (void)remove(tmp);
        return -1;
    }
    return 0;
}

static int write_events(sim_t *s)
{
    out_file_t o;
    if (out_open(&o, s->opt->out_dir, "events.json") != 0) {
        return -1;
    }
    fputs("[", o.f);
    for (uint32_t i = 0; i < s->n_events; i++) {
        fputs(i ? ",\n" : "\n", o.f);
        write_event_json_ex(o.f, &s->events[i], &s->events_nav[i], trigger_name(&s->events[i]),
                            trigger_kmh(s, &s->events[i]), s->events_seq[i],
                            s->events_msd[i][0] ? s->events_msd[i] : NULL, "  ");
    }
    fputs(s->n_events ? "\n]\n" : "]\n", o.f);
    return out_commit(&o);
}

static int write_geojson(sim_t *s)
{
    out_file_t o;
    if (out_open(&o, s->opt->out_dir, "track.geojson") != 0) {
        return -1;
    }
    FILE *f = o.f;
    fputs("{\"type\": \"FeatureCollection\", \"features\": [\n", f);
    fputs("{\"type\": \"Feature\", \"properties\": {\"name\": \"track\"}, \"geometry\": {\"type\": \"LineString\", "
          "\"coordinates\": [",
          f);
    for (size_t i = 0; i < s->n_pts; i++) {
        write_coord3(f, i ? ", [" : "[", s->pts[i].lon, s->pts[i].lat, (double)s->pts[i].h, ", ", "]");
    }
    fputs("]}}", f);
    for (uint32_t i = 0; i < s->n_events; i++) {
        const nav_output_t *n = &s->events_nav[i];
        if (n->state == NAV_STATE_NONE) {
            continue;
        }
        fprintf(f, ",\n{\"type\": \"Feature\", \"geometry\": {\"type\": \"Point\", \"coordinates\": [%.9f, %.9f, "
                   "%.2f]}, \"properties\":\n",
                n->lon_deg, n->lat_deg, (double)n->h_m);
        write_event_json_ex(f, &s->events[i], n, trigger_name(&s->events[i]), trigger_kmh(s, &s->events[i]),
                            s->events_seq[i], s->events_msd[i][0] ? s->events_msd[i] : NULL, "");
        fputs("}", f);
    }
    fputs("\n]}\n", f);
    return out_commit(&o);
}

/* track.kml (OGC KML 2.2) for map tools: the track as a LineString, one Placemark per event. */
static int write_kml(sim_t *s)
{
    out_file_t o;
    if (out_open(&o, s->opt->out_dir, "track.kml") != 0) {
        return -1;
    }
    FILE *f = o.f;
    fputs("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<kml xmlns=\"http://www.opengis.net/kml/2.2\">\n<Document>\n"
          "<name>Micro-iBB track</name>\n"
          "<Style id=\"track\"><LineStyle><color>ffff7f00</color><width>3</width></LineStyle></Style>\n"
          "<Placemark><name>track</name><styleUrl>#track</styleUrl><LineString><altitudeMode>clampToGround"
          "</altitudeMode><coordinates>\n",
          f);
    for (size_t i = 0; i < s->n_pts; i++) {
        write_coord3(f, "", s->pts[i].lon, s->pts[i].lat, (double)s->pts[i].h, ",", "\n");
    }
    fputs("</coordinates></LineString></Placemark>\n", f);
    for (uint32_t i = 0; i < s->n_events; i++) {
        const nav_output_t *n = &s->events_nav[i];
        const deltav_event_t *e = &s->events[i];
        if (n->state == NAV_STATE_NONE) {
            continue;
        }
        char utc[40];
        fprintf(f, "<Placemark><name>collision %u</name><description>t = %.3f s%s%s, delta-V %.1f km/h "
                   "(longitudinal %.1f, lateral %.1f), position %s, 1-sigma %.1f m</description>"
                   "<Point><coordinates>%.9f,%.9f,%.2f</coordinates></Point></Placemark>\n",
                (unsigned)e->event_no, (double)e->t0_us * 1e-6, nav_utc_iso(n, utc, sizeof(utc)) ? ", UTC " : "",
                nav_utc_iso(n, utc, sizeof(utc)) ? utc : "", (double)e->max_dv_kmh, (double)e->dv_lon_kmh,
                (double)e->dv_lat_kmh, nav_state_str(n->state), (double)n->sigma_h_m, n->lon_deg, n->lat_deg,
                (double)n->h_m);
    }
    fputs("</Document>\n</kml>\n", f);
    return out_commit(&o);
}

static int write_summary(sim_t *s, const ibb_log_stats_t *st, double wall_s)
{
    out_file_t o;
    if (out_open(&o, s->opt->out_dir, "summary.json") != 0) {
        return -1;
    }
    FILE *f = o.f;
    const ibb_app_stats_t *a = &s->app->stats;
    const replay_feed_t *fd = &s->feed;
    double dur = fd->have_time ? (double)(fd->last_t_us - fd->first_t_us) * 1e-6 + 1.0 / fd->cfg.epoch_hz : 0.0;
    char fw[17];
    memcpy(fw, s->feed.hdr.fw_version, 16);
    fw[16] = '\0';
    fputs("{\n  \"log\": ", f);
    json_string(f, s->opt->log_path);
    fprintf(f, ",\n  \"format_version\": %u,\n  \"fw_version\": ", IBB_LOG_VERSION);
    json_string(f, fw);
    fputs(",\n  \"replay_fw_version\": ", f);
    json_string(f, "ibb " IBB_FW_VERSION);
    fprintf(f, ",\n  \"epochs\": %u,\n  \"duration_s\": %.3f,\n", (unsigned)a->epochs, dur);
    fprintf(f, "  \"records\": {\"header\": %u, \"imu\": %u, \"uart\": %u, \"note\": %u},\n", (unsigned)fd->rec_header,
            (unsigned)fd->rec_imu, (unsigned)fd->rec_uart, (unsigned)fd->rec_note);
    fprintf(f, "  \"bad_records\": %u,\n  \"skipped_bytes\": %llu,\n  \"unknown_records\": %u,\n",
            (unsigned)st->bad_records, (unsigned long long)st->skipped_bytes, (unsigned)st->unknown_records);
    fprintf(f, "  \"truncated\": %s,\n  \"first_error_offset\": ", st->truncated ? "true" : "false");
    if (st->first_error_offset < 0) {
        fputs("null", f);
    } else {
        fprintf(f, "%lld", (long long)st->first_error_offset);
    }
    fprintf(f, ",\n  \"time_reversals\": %u,\n  \"missed_epochs\": %u,\n", (unsigned)s->feed.time_reversals,
            (unsigned)a->missed_epochs);
    fprintf(f, "  \"gnss\": {\"fixes\": %u, \"sentences\": %u, \"rejected\": %u},\n", (unsigned)a->gnss_fixes,
            (unsigned)s->app->gnss.sentences, (unsigned)s->app->gnss.rejected);
    fprintf(f, "  \"sensor_errors\": {\"accel\": %u, \"gyro\": %u, \"mag\": %u},\n", (unsigned)a->accel_errors,
            (unsigned)a->gyro_errors, (unsigned)a->mag_errors);
    fprintf(f, "  \"stale_samples\": {\"accel\": %u, \"gyro\": %u, \"mag\": %u},\n", (unsigned)a->accel_stale,
            (unsigned)a->gyro_stale, (unsigned)a->mag_stale);
    fprintf(f, "  \"parts_missing\": [%s%s%s%s%s],\n", (a->parts_missing & IBB_APP_MISSING_ACCEL) ? "\"accel\"" : "",
            (a->parts_missing & IBB_APP_MISSING_ACCEL) && (a->parts_missing & (IBB_APP_MISSING_MAG | IBB_APP_MISSING_GYRO))
                ? ", "
                : "",
            (a->parts_missing & IBB_APP_MISSING_MAG) ? "\"mag\"" : "",
            (a->parts_missing & IBB_APP_MISSING_MAG) && (a->parts_missing & IBB_APP_MISSING_GYRO) ? ", " : "",
            (a->parts_missing & IBB_APP_MISSING_GYRO) ? "\"gyro\"" : "");
    fprintf(f, "  \"clipped_accel_samples\": %u,\n  \"events\": %u,\n  \"dropped_events\": %u,\n",
            (unsigned)a->clipped_accel_samples, (unsigned)s->n_events, (unsigned)s->dropped_events);
    {
        store_status_t ss;
        store_get_status(&s->app->store, &ss);
        fprintf(f, "  \"event_records\": {\"stored\": %u, \"dropped\": %u, \"in_flash\": %u, \"store_full\": %s, "
                   "\"flash_errors\": %u},\n",
                (unsigned)a->records_stored, (unsigned)(a->records_dropped + ss.dropped_full),
                (unsigned)ss.records, ss.full ? "true" : "false", (unsigned)ss.errors);
    }
    fprintf(f, "  \"nav_state_epochs\": {\"NONE\": %.1f, \"GNSS\": %.1f, \"DR\": %.1f, \"DEGRADED\": %.1f},\n",
            s->state_s[0], s->state_s[1], s->state_s[2], s->state_s[3]);
    {
        /* the navigator's own counters and its estimate of the residual mounting (docs/navigation.md) */
        const nav_t *nv = &s->app->nav;
        const nav_stats_t *ns = &nv->stats;
        nav_output_t last;
        nav_get_output(nv, nv->last_update_us, &last);
        fprintf(f, "  \"nav\": {\"imu_ok\": %s, \"mount_pitch_deg\": %.3f, \"mount_yaw_deg\": %.3f, \"mount_s\": %.1f,\n",
                last.imu_ok ? "true" : "false", last.mount_pitch_deg, last.mount_yaw_deg, last.mount_s);
        fprintf(f, "          \"fixes_used\": %u, \"fixes_rejected\": %u, \"pos_gated\": %u, \"vel_gated\": %u, "
                   "\"nhc_gated\": %u, \"zupt_gated\": %u,\n",
                (unsigned)ns->fixes_used, (unsigned)ns->fixes_rejected, (unsigned)ns->pos_gated,
                (unsigned)ns->vel_gated, (unsigned)ns->nhc_gated, (unsigned)ns->zupt_gated);
        fprintf(f, "          \"zupts\": %u, \"nhcs\": %u, \"pos_resets\": %u, \"filter_resets\": %u, \"alignments\": %u, "
                   "\"bad_samples\": %u,\n",
                (unsigned)ns->zupts, (unsigned)ns->nhcs, (unsigned)ns->pos_resets, (unsigned)ns->filter_resets,
                (unsigned)ns->alignments, (unsigned)ns->bad_samples);
        fprintf(f, "          \"imu_lost\": %u, \"speed_rejected\": %u, \"jump_rejected\": %u, \"far_resets\": %u, "
                   "\"mount_updates\": %u},\n",
                (unsigned)ns->imu_lost, (unsigned)ns->speed_rejected, (unsigned)ns->jump_rejected,
                (unsigned)ns->far_resets, (unsigned)ns->mount_updates);
    }
    fputs("  \"faults\": [", f);
    for (unsigned i = 0; i < s->faults.n; i++) {
        const sim_fault_t *ft = &s->faults.f[i];
        fprintf(f, "%s{\"name\": \"%s\", \"value\": %u, \"t0_s\": %.3f, \"t1_s\": ", i ? ", " : "",
                faults_name(ft->kind), (unsigned)ft->value, ft->t0_s);
        json_num(f, ft->t1_s, 3);
        fputs("}", f);
    }
    fputs("],\n  \"nmea\": ", f);
    if (s->opt->nmea) {
        fprintf(f, "{\"hz\": %g, \"epochs\": %u, \"errors\": %u}", s->opt->nmea_hz, (unsigned)s->nmea_epochs,
                (unsigned)s->nmea_errors);
    } else {
        fputs("null", f);
    }
    fprintf(f, ",\n  \"dropped_epochs\": %u,\n  \"late_epochs\": %u,\n", (unsigned)s->faults.dropped,
            (unsigned)s->faults.late);
    fprintf(f, "  \"wall_s\": %.3f,\n  \"realtime_factor\": ", wall_s);
    json_num(f, wall_s > 0 ? dur / wall_s : NAN, 1);
    fputs("\n}\n", f);
    return out_commit(&o);
}

static double mono_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

static int ensure_dir(const char *dir)
{
    struct stat st;
    if (stat(dir, &st) == 0) {
        if (!S_ISDIR(st.st_mode)) {
            fprintf(stderr, "ibb-sim: %s: exists and is not a directory\n", dir);
            return -1;
        }
        return 0;
    }
    if (mkdir(dir, 0777) != 0) {
        fprintf(stderr, "ibb-sim: %s: cannot create directory: %s\n", dir, strerror(errno));
        return -1;
    }
    return 0;
}

/* The run's heap state (the event tables, the track points, the state itself); NULLs are fine. */
static void sim_free(sim_t *s)
{
    free(s->events);
    free(s->events_nav);
    free(s->events_seq);
    free(s->events_msd);
    free(s->pts);
    free(s);
}

int replay_run(const replay_options_t *opt)
{
    FILE *in = fopen(opt->log_path, "rb");
    if (in == NULL) {
        fprintf(stderr, "ibb-sim: %s: cannot open: %s\n", opt->log_path, strerror(errno));
        return 2;
    }
    struct stat st;
    uint64_t size = 0;
    if (fstat(fileno(in), &st) == 0) {
        if (S_ISDIR(st.st_mode)) {
            fprintf(stderr, "ibb-sim: %s: is a directory\n", opt->log_path);
            fclose(in);
            return 2;
        }
        size = (uint64_t)st.st_size;
    }
    uint8_t pro[IBB_LOG_FILE_HDR_LEN];
    size_t got = fread(pro, 1, sizeof(pro), in);
    if (got < IBB_LOG_MAGIC_LEN) {
        fprintf(stderr, "ibb-sim: %s: offset 0: %s\n", opt->log_path,
                got == 0 ? "empty file" : "too short for a native log");
        fclose(in);
        return 2;
    }
    uint16_t version = 0;
    int rc = ibb_log_check_prologue(pro, got, &version);
    if (rc == IBB_EBADMSG) {
        fprintf(stderr, "ibb-sim: %s: offset 0: bad magic (not a native .ibb log)\n", opt->log_path);
        fclose(in);
        return 2;
    }
    if (rc != IBB_OK) {
        if (got < IBB_LOG_FILE_HDR_LEN) {
            fprintf(stderr, "ibb-sim: %s: offset %zu: truncated file prologue\n", opt->log_path, got);
        } else {
            fprintf(stderr, "ibb-sim: %s: offset 8: unsupported version %u (this build reads %u)\n", opt->log_path,
                    (unsigned)version, IBB_LOG_VERSION);
        }
        fclose(in);
        return 2;
    }
    if (ensure_dir(opt->out_dir) != 0) {
        fclose(in);
        return 2;
    }

    static host_board_t hb;
    static ibb_app_t app;
    static ibb_log_reader_t reader;
    sim_t *s = calloc(1, sizeof(*s));
    if (s == NULL) {
        fclose(in);
        return 2;
    }
    s->opt = opt;
    if (opt->key_file != NULL && read_key(s, opt->key_file) != 0) {
        sim_free(s);
        fclose(in);
        return 2;
    }
    s->faults = opt->faults;
    s->hb = &hb;
    s->app = &app;
    const ibb_app_sinks_t sinks = {.nav = on_nav, .event = on_event, .diag = on_diag, .ctx = s,
                                   .record = on_event_record};
    replay_feed_init(&s->feed, &hb, &app, &sinks, opt->track_hz);
    s->feed.on_boot = faults_hook_boot;
    s->feed.on_epoch = faults_hook_epoch;
    s->feed.hook_ctx = &s->faults;
    s->feed.on_config = on_config;
    s->feed.config_ctx = s;
    s->file_size = size;
    s->events = calloc(MAX_EVENTS, sizeof(*s->events));
    s->events_nav = calloc(MAX_EVENTS, sizeof(*s->events_nav));
    s->events_seq = calloc(MAX_EVENTS, sizeof(*s->events_seq));
    s->events_msd = calloc(MAX_EVENTS, sizeof(*s->events_msd));
    if (s->events == NULL || s->events_nav == NULL || s->events_seq == NULL || s->events_msd == NULL || out_open(&s->track, opt->out_dir, "track.csv") != 0) {
        sim_free(s);
        fclose(in);
        return 2;
    }
    write_track_header(s->track.f);
    if (opt->nmea) {
        s->nmea_period_us = (uint64_t)llround(1e6 / opt->nmea_hz);
        if (s->nmea_period_us == 0u) {
            s->nmea_period_us = 1u;
        }
        if (out_open(&s->nmea, opt->out_dir, "track.nmea") != 0) {
            out_abort(&s->track);
            sim_free(s);
            fclose(in);
            return 2;
        }
    }

    const double t_start = mono_s();
    ibb_log_reader_init(&reader, IBB_LOG_FILE_HDR_LEN, on_record, s);
    static uint8_t chunk[1 << 16];
    size_t n;
    s->next_progress = 0.0;
    while (!s->fatal && (n = fread(chunk, 1, sizeof(chunk), in)) > 0) {
        ibb_log_reader_feed(&reader, chunk, n);
        s->fed += n;
        if (opt->progress && size > 0) {
            double frac = (double)(s->fed + IBB_LOG_FILE_HDR_LEN) / (double)size;
            if (frac >= s->next_progress) {
                fprintf(stderr, "\rreplay: %3.0f%%  t=%.0f s  events=%u", frac * 100.0,
                        (double)(s->feed.cur_us - s->feed.first_t_us) * 1e-6, (unsigned)s->n_events);
                s->next_progress = frac + 0.01;
            }
        }
    }
    const int read_err = ferror(in);
    fclose(in);
    if (opt->progress && size > 0) {
        fputs("\n", stderr);
    }
    ibb_log_reader_finish(&reader);
    const double wall = mono_s() - t_start;

    int status = 0;
    if (read_err) {
        fprintf(stderr, "ibb-sim: %s: read error: %s\n", opt->log_path, strerror(errno));
        out_abort(&s->track);
        out_abort(&s->nmea);
        status = 2;
    } else if (!s->fatal && !s->feed.have_header) {
        set_fatal(s, IBB_LOG_FILE_HDR_LEN, reader.stats.records == 0 ? "no valid record (no HEADER)" : "no HEADER");
    }
    if (s->fatal) {
        fprintf(stderr, "%s\n", s->fatal_msg);
        out_abort(&s->track);
        out_abort(&s->nmea);
        status = 2;
    }
    if (status == 0) {
        if (out_commit(&s->track) != 0 || (opt->nmea && out_commit(&s->nmea) != 0) || write_events(s) != 0 ||
            write_geojson(s) != 0 || write_kml(s) != 0 || write_summary(s, &reader.stats, wall) != 0 ||
            (opt->store_dump != NULL && write_store_dump(s, opt->store_dump) != 0)) {
            status = 2;
        }
    }
    if (status == 0) {
        const ibb_log_stats_t *ls = &reader.stats;
        if (ls->bad_records || ls->truncated) {
            fprintf(stderr, "ibb-sim: %s: offset %lld: %u corrupted record(s), %llu byte(s) skipped%s\n",
                    opt->log_path, (long long)ls->first_error_offset, (unsigned)ls->bad_records,
                    (unsigned long long)ls->skipped_bytes, ls->truncated ? ", file truncated" : "");
            if (opt->strict) {
                status = 1;
            }
        }
        if (!opt->quiet) {
            double dur = (double)(s->feed.last_t_us - s->feed.first_t_us) * 1e-6;
            printf("replayed %s: %u epochs, %.1f s of log in %.2f s (%.0fx real time)\n", opt->log_path,
                   (unsigned)app.stats.epochs, dur, wall, wall > 0 ? dur / wall : 0.0);
            printf("gnss fixes %u, time in dead reckoning %.1f s, collisions detected %u\n",
                   (unsigned)app.stats.gnss_fixes, s->state_s[NAV_STATE_DR] + s->state_s[NAV_STATE_DEGRADED],
                   (unsigned)s->n_events);
            for (uint32_t i = 0; i < s->n_events; i++) {
                const nav_output_t *nv = &s->events_nav[i];
                printf("  event %u at t=%.2f s: delta-V %.1f km/h, ", (unsigned)s->events[i].event_no,
                       (double)s->events[i].t0_us * 1e-6, (double)s->events[i].max_dv_kmh);
                if (nv->state != NAV_STATE_NONE) {
                    printf("%.6f, %.6f (+-%.1f m, %s)\n", nv->lat_deg, nv->lon_deg, (double)nv->sigma_h_m,
                           nav_state_str(nv->state));
                } else {
                    printf("no position\n");
                }
            }
            printf("outputs in %s: track.csv%s events.json track.geojson track.kml summary.json\n", opt->out_dir,
                   opt->nmea ? " track.nmea" : "");
            if (s->nmea_errors != 0u) {
                printf("track.nmea: %u epoch(s) not encodable, left out (summary.json nmea.errors)\n",
                       (unsigned)s->nmea_errors);
            }
        }
    }
    out_abort(&s->nmea); /* still open only when an earlier output failed */
    sim_free(s);
    return status;
}
