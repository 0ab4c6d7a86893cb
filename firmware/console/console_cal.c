/*
 * Calibration mode of the console: `cal accel` / `cal gyro` / `cal mag` drive a calibration
 * session (calib/calib_session.h) with every epoch's raw sample, tell the operator what happened
 * (still period measured, orientation captured, which orientations are still missing), `cal solve`
 * fits and prints the parameters with their standard deviations and the residual before and after,
 * and `cal save` (authenticated) puts them in use.
 *
 * The three sessions are one procedure (turn the unit from orientation to orientation, holding each
 * still >= 2 s); they differ in what is fitted and saved:
 *   cal accel  the accelerometer (eq. 5-7, against normal gravity at the site), and the gyro bias
 *   cal gyro   the gyro bias, and the gyro scale factors / misalignments from the rotations between
 *              the orientations when an accelerometer calibration is in use (the gravity directions
 *              it gives are the reference); they are applied only when their sigmas say they beat
 *              identity (calib_session.h)
 *   cal mag    the magnetometer's hard iron (B) and soft iron (SF, M) from the orientations' mean
 *              fields, against FIELD_UT when given, else the field magnitude from the data
 * The magnetometer reaches the session through console_sample_mag(), called by the application
 * before console_sample() in each epoch.
 *
 * `cal save` puts the parameters in the running configuration at once (a raw log started afterwards
 * carries them in its header) and writes them to the calibration flash store (calib/calib_store.h),
 * one flash operation per epoch; a power cut during the save leaves the previous record valid. The
 * record (version 2) carries, per triad, the parameters' standard deviations and the residual
 * before/after (accelerometer: norm error against gravity; magnetometer: against the field
 * magnitude, which is stored too; gyro: bias sigmas, and the scale/misalignment sigmas and turn
 * direction error when they were applied, CALIB_REC_GYRO_SM). It keeps the other sensors'
 * parameters in use and their stored statistics, the latter only while those parameters are still
 * the stored ones (after `cal reset` they read "not available"). `cal show` prints the stored
 * record triad by triad (n/a where a statistic is not available). Loading the stored
 * record at boot is the application's start-up (not done by the console). A page erase stops the
 * STM32F303's CPU for 20-40 ms, so the save costs a few missed epochs: it is an operator action
 * with the unit on the bench, stated in docs/console.md.
 */
#include <math.h>
#include <stddef.h>
#include <string.h>

#include "app/app.h"
#include "calib/calib.h"
#include "calib/calib_session.h"
#include "calib/calib_store.h"
#include "console/console_int.h"
#include "hal/err.h"

#define DEG2RAD_D 0.017453292519943295

/* One session per device (sizeof in docs/calibration.md), too large for the application struct;
 * it lives in the console's shared scratch (console_int.h). */
#define s_session (g_console_scratch.cal.session)
#define s_result (g_console_scratch.cal.result)
#define s_owner g_console_cal_owner

console_scratch_t g_console_scratch;
console_t *g_console_cal_owner;

/* The flash save in progress (it outlives the session, which is released at `cal save`, and
 * takes the session's place in the scratch). */
#define s_saver (g_console_scratch.save)
#define s_saver_owner g_console_save_owner
console_t *g_console_save_owner;
/* this epoch's magnetometer sample (console_sample_mag), consumed by console_sample */
static float s_mag_ut[3];
static bool s_mag_fresh;
/* the "still missing" line is due at the next still interval */
static bool s_missing_due;
/* the accelerometer calibration the gyro session measures gravity directions with */
static ibb_triad_cal_t s_accel_cal;

__attribute__((noinline)) static void release(console_t *c)
{
    c->cal_active = false;
    c->cal_solved = false;
    if (s_owner == c) {
        s_owner = NULL;
    }
}

static int emit_str(console_t *c, con_line_t *l, const char *s)
{
    cl_str(l, s);
    return con_emit(c, l);
}

static void missing_line(console_t *c, const char *lead)
{
    int idx[6];
    const int shown = calib_session_missing(&s_session, idx, 6);
    const int n = calib_session_uncaptured(&s_session);
    con_line_t l;
    cl_init(&l);
    cl_fmt(&l, "%s%s", lead, shown <= 0 ? "none" : "");
    for (int i = 0; i < shown; i++) {
        cl_fmt(&l, "%s%s", i == 0 ? "" : ", ", calib_canonical_name(idx[i]));
    }
    if (n > 6) {
        cl_fmt(&l, ", ... (%u in all)", (unsigned)n);
    }
    (void)con_emit(c, &l);
}

static void progress_line(console_t *c)
{
    calib_progress_t p;
    calib_session_progress(&s_session, &p);
    con_line_t l;
    cl_init(&l);
    if (p.phase == CALIB_PHASE_INIT) {
        cl_fmt(&l, "cal: keep still: %1 s left", &p.init_left_s);
    } else {
        cl_fmt(&l, "cal: %u orientations (%u distinct of 26", (unsigned)p.poses, (unsigned)p.canonical_captured);
        bool ready = p.ready;
        if (c->cal_kind == 'm') { /* the field directions decide, not the gravity ones */
            cl_fmt(&l, ", %u with mag", (unsigned)s_session.n_mag);
            calib_observability_t o;
            ready = s_session.n_mag >= s_session.cfg.min_orientations &&
                    calib_check_observability_f((const float(*)[3])s_session.p_mag, s_session.n_mag,
                                                CALIB_DILUTION_LIMIT, &s_session.work.u.obs, &o) == IBB_OK &&
                    o.ok;
        }
        cl_str(&l, "), ");
        if (p.is_static) {
            cl_fmt(&l, "static now for %1 s", &p.static_s);
        } else {
            cl_str(&l, "moving");
        }
        cl_str(&l, ready ? "; ready: cal solve" : "; not enough yet");
    }
    (void)con_emit(c, &l);
}

void console_sample_mag(console_t *c, const float mag_ut[3], bool ok)
{
    if (c->cal_active && s_owner == c && ok) {
        memcpy(s_mag_ut, mag_ut, sizeof(s_mag_ut));
        s_mag_fresh = true;
    }
}

/* The note each session event raises (calib_event_t order); the lines are written by
 * console_cal_notes when the queue has room, so that a full queue delays them, never drops them. */
static const uint16_t k_ev_note[] = {
    0u, CON_NOTE_CAL_NOISE | CON_NOTE_CAL_WANTED, CON_NOTE_CAL_MOVED, 0u, CON_NOTE_CAL_CAPT, CON_NOTE_CAL_SHORT,
    CON_NOTE_CAL_FULL,
};

void console_sample(console_t *c, const float accel_mps2[3], const float gyro_rads[3], bool ok)
{
    const bool mag = s_mag_fresh;
    s_mag_fresh = false;
    if (!c->cal_active || s_owner != c || !ok) {
        return;
    }
    c->cal_samples++;
    const int ev = calib_session_feed(&s_session, accel_mps2, gyro_rads, mag ? s_mag_ut : NULL);
    if (ev < 0 || ev >= (int)(sizeof(k_ev_note) / sizeof(k_ev_note[0]))) {
        return;
    }
    c->notes |= k_ev_note[ev];
    if (ev == CALIB_EV_CAPTURED) {
        s_missing_due = true;
    } else if (ev == CALIB_EV_STATIC && s_missing_due) {
        /* the progress (an observability check, ~1e5 instructions on the M4, two for cal mag) and
         * the suggestions (~7e5) wait until the unit is still again: a capture is reported when
         * the unit starts to turn, and a stall then would lose gyro samples of the rotation */
        s_missing_due = false;
        c->notes |= CON_NOTE_CAL_PROGRESS | CON_NOTE_CAL_MISSING;
    }
}

/* one-line notes (bit order of CON_NOTE_CAL_*, from CON_NOTE_CAL_MOVED) */
static const char *const k_note_msg[] = {
    "cal: moved; still period restarts",
    "cal: noise measured; hold each orientation still >= 2 s",
    NULL, /* wanted */
    NULL, /* captured */
    "cal: not held still >= 2 s; ignored",
    "cal: no room for more orientations: cal solve",
};

void console_cal_notes(console_t *c)
{
    if ((c->notes & CON_NOTES_CAL) != 0u && (!c->cal_active || s_owner != c)) {
        c->notes &= (uint16_t)~CON_NOTES_CAL; /* the session ended: nothing left to tell */
    }
    for (unsigned b = 0; b < 8u && (c->notes & CON_NOTES_CAL) != 0u; b++) {
        const uint16_t bit = (uint16_t)(CON_NOTE_CAL_MOVED << b);
        while ((c->notes & bit) != 0u && con_room(c)) {
            con_line_t l;
            cl_init(&l);
            if (bit == CON_NOTE_CAL_CAPT) {
                /* one line per orientation not yet reported */
                const int k = c->cal_told;
                if (k >= s_session.n_poses) {
                    c->notes &= (uint16_t)~bit;
                    break;
                }
                c->cal_told++;
                (void)con_fmt(c, "cal: captured orientation %u (%s%s)", (unsigned)(k + 1),
                              s_session.p_canon[k] >= 0 ? calib_canonical_name(s_session.p_canon[k])
                                                        : "between canonical ones",
                              (c->cal_kind == 'm' && s_session.p_mag_idx[k] < 0) ? "; NO magnetometer samples" : "");
                continue;
            }
            c->notes &= (uint16_t)~bit;
            if (bit == CON_NOTE_CAL_WANTED) {
                missing_line(c, "cal: orientations wanted first: ");
            } else if (bit == CON_NOTE_CAL_PROGRESS) {
                progress_line(c);
            } else if (bit == CON_NOTE_CAL_MISSING) {
                missing_line(c, c->cal_kind == 'm' ? "cal: still missing (and vary the heading): "
                                                   : "cal: still missing: ");
            } else {
                (void)emit_str(c, &l, k_note_msg[b]);
            }
        }
    }
    if ((c->notes & CON_NOTE_SAVE) && con_room(c)) {
        c->notes &= (uint16_t)~CON_NOTE_SAVE;
        if (c->save_rc == 0) {
            (void)con_puts(c, "cal: saved to flash (loaded at boot)");
        } else {
            (void)con_err(c, "cal save: flash write failed (%s); previous record kept", ibb_strerror(c->save_rc));
        }
        c->prompt_due = true;
    }
}

static int kind_index(char kind)
{
    return kind == 'a' ? 0 : (kind == 'g' ? 1 : 2);
}

static int cal_start(console_t *c, int argc, char **argv, char kind)
{
    ibb_app_t *app = c->app;
    if (app == NULL) {
        return con_err(c, "cal: no application");
    }
    if (s_owner != NULL && s_owner != c) {
        return con_err(c, "cal: a session runs on another console");
    }
    if (s_saver_owner != NULL) {
        return con_err(c, "cal: a save is still being written; retry");
    }
    calib_session_config_t cfg;
    calib_session_default_config(&cfg);
    cfg.rate_hz = (float)app->cfg.epoch_hz;
    const char *site = "default (give LAT_DEG H_M for this site)";
    float lat_deg = 45.0f, h_m = 0.0f; /* shown; calib_session_default_config's site */
    double lat_src_deg = 45.0;        /* the same site, converted once below */
    if (kind == 'm') {
        float f = 0.0f;
        if (argc == 1 && (console_parse_float(argv[0], &f) != IBB_OK || !(f >= 10.0f && f <= 100.0f))) {
            return con_err(c, "cal: FIELD_UT: local field in uT, 10 .. 100");
        }
        cfg.mag_field_ut = f;
        site = f > 0.0f ? " uT as given" : " magnitude from the data";
    } else if (argc == 2) {
        if (console_parse_float(argv[0], &lat_deg) != IBB_OK || !(lat_deg >= -90.0f && lat_deg <= 90.0f)) {
            return con_err(c, "cal: LAT_DEG: latitude in deg, -90 .. 90");
        }
        if (console_parse_float(argv[1], &h_m) != IBB_OK || !(h_m >= -500.0f && h_m <= 9000.0f)) {
            return con_err(c, "cal: H_M: height in m, -500 .. 9000");
        }
        lat_src_deg = (double)lat_deg;
        site = "as given";
    } else if (argc == 1) {
        return con_err(c, "usage: cal %s [LAT_DEG H_M]", kind == 'a' ? "accel" : "gyro");
    } else if (app->last_nav.state != NAV_STATE_NONE) {
        lat_src_deg = app->last_nav.lat_deg;
        lat_deg = (float)app->last_nav.lat_deg;
        h_m = app->last_nav.h_m;
        site = "from the navigator";
    }
    cfg.lat_rad = lat_src_deg * DEG2RAD_D; /* 45 deg: the default's own value, bit for bit */
    cfg.h_m = (double)h_m;
    bool rot = false;
    if (kind == 'g' && calib_check(&app->cfg.cal_accel) == IBB_OK) {
        s_accel_cal = app->cfg.cal_accel;
        rot = !con_cal_is_identity(&s_accel_cal);
        cfg.accel_cal = rot ? &s_accel_cal : NULL;
    }
    if (calib_session_init(&s_session, &cfg) != IBB_OK) {
        return con_err(c, "cal: the session rejects this configuration");
    }
    s_owner = c;
    s_mag_fresh = false;
    s_missing_due = false;
    c->notes &= (uint16_t)~CON_NOTES_CAL;
    c->cal_told = 0;
    c->cal_active = true;
    c->cal_solved = false;
    c->cal_kind = kind;
    c->cal_samples = 0;
    con_line_t l;
    cl_init(&l);
    if (kind == 'm') {
        cl_str(&l, "cal mag: field");
        if (cfg.mag_field_ut > 0.0f) {
            cl_fmt(&l, " %2", &cfg.mag_field_ut);
        }
    } else {
        cl_fmt(&l, "cal %s: %ssite lat %4 deg, h %0 m, ", kind == 'a' ? "accel" : "gyro",
               kind == 'a' ? "" : (rot ? "bias, scale, misalignment; " : "bias only (cal accel first); "), &lat_deg,
               &h_m);
    }
    (void)emit_str(c, &l, site);
    return con_fmt(c,
                   "cal: keep still %0 s (noise), then >= %u orientations%s; progress: cal status",
                   &cfg.init_static_s, (unsigned)cfg.min_orientations, kind == 'm' ? " at varied headings" : "");
}

static int cmd_cal_accel(console_t *c, int argc, char **argv)
{
    return cal_start(c, argc, argv, 'a');
}

static int cmd_cal_gyro(console_t *c, int argc, char **argv)
{
    return cal_start(c, argc, argv, 'g');
}

static int cmd_cal_mag(console_t *c, int argc, char **argv)
{
    return cal_start(c, argc, argv, 'm');
}

static bool session_here(console_t *c)
{
    if (!c->cal_active || s_owner != c) {
        (void)con_err(c, "cal: no session (cal accel/gyro/mag)");
        return false;
    }
    return true;
}

static int cmd_cal_status(console_t *c, int argc, char **argv)
{
    (void)argc;
    (void)argv;
    if (!session_here(c)) {
        return IBB_EINVAL;
    }
    progress_line(c);
    missing_line(c, "cal: still missing: ");
    return IBB_OK;
}

static int cmd_cal_abort(console_t *c, int argc, char **argv)
{
    (void)argc;
    (void)argv;
    if (!session_here(c)) {
        return IBB_EINVAL;
    }
    release(c);
    return con_puts(c, "ok: session ended, nothing changed");
}

/* ---- results, one line per poll ---- */

static const char *const k_stop_name[] = {"none", "gradient", "residual", "step", "trust radius", "iteration limit"};

/* value +- sigma with a scale and decimals */
__attribute__((noinline)) static void val_sigma(con_line_t *l, float v, float s, float scale, unsigned dec)
{
    cl_fix(l, v * scale, dec);
    cl_str(l, " +- ");
    cl_fix(l, s * scale, dec);
}

/* the fitted triad: 'a' accelerometer, 'm' magnetometer */
static const calib_fit_result_t *shown_fit(const console_t *c)
{
    return c->cal_kind == 'm' ? &s_result.mag : &s_result.accel;
}

/* "LEAD NAME = v +- s UNIT" of parameter j (SF, M in mrad, B in bunit with bdec decimals) */
static void param_line(con_line_t *l, const char *lead, int j, double v, double sg, const char *bunit, unsigned bdec)
{
    const int grp = j / 3;
    cl_fmt(l, "%s%s = ", lead, calib_param_name(j));
    val_sigma(l, (float)v, (float)sg, grp == 1 ? 1e3f : 1.0f, grp == 0 ? 6u : (grp == 1 ? 4u : bdec));
    cl_str(l, grp == 0 ? "" : (grp == 1 ? " mrad" : bunit));
}

/* lines 0 .. CALIB_NPAR + 1 of a triad fit; false past them */
static bool triad_line(console_t *c, con_line_t *l, unsigned i)
{
    const calib_fit_result_t *f = shown_fit(c);
    const bool mag = c->cal_kind == 'm';
    const char *unit = mag ? " uT" : " m/s^2";
    if (i == 0u) {
        const float ref = (float)f->ref;
        cl_fmt(l, mag ? "cal: magnetometer from %u orientations against the field %3" :
                        "cal: accelerometer from %u orientations against gravity %5",
               (unsigned)f->n, &ref);
        cl_fmt(l, "%s; dog leg %u iterations, stopped on %s", unit, (unsigned)f->solver.iterations,
               (unsigned)f->solver.stop < 6u ? k_stop_name[f->solver.stop] : "?");
    } else if (i <= CALIB_NPAR) {
        const int j = (int)i - 1;
        param_line(l, "  ", j, f->zeta[j], f->sigma[j], unit, mag ? 3u : 5u);
    } else if (i == CALIB_NPAR + 1u) {
        const float rb = (float)f->rms_before, ra = (float)f->rms_after, mx = (float)f->max_after;
        cl_fmt(l, "  residual |f| - %s RMS: before %5%s, after %5 (max %5)", mag ? "F" : "g", &rb, unit, &ra, &mx);
    } else {
        return false;
    }
    return true;
}

/* gyro lines: bias, then (cal gyro) scale/misalignment */
static bool gyro_line(console_t *c, con_line_t *l, unsigned i)
{
    const gyro_fit_t *g = &s_result.gyro_rot;
    if (i == 0u) {
        cl_str(l, "  gyro bias = ");
        for (int k = 0; k < 3; k++) {
            cl_str(l, k ? ", " : "");
            val_sigma(l, s_result.gyro.b[k], s_result.gyro_bias_sigma[k], 1e3f, 4);
        }
        cl_str(l, " mrad/s");
        return true;
    }
    if (c->cal_kind != 'g') {
        return false;
    }
    if (i == 1u) {
        cl_fmt(l, "  gyro rotations: %u used", (unsigned)g->segments);
        if (g->ok) {
            const float rb = (float)(g->rms_before * 1e3), ra = (float)(g->rms_after * 1e3);
            cl_fmt(l, ", direction error RMS %2 -> %2 mrad; %s", &rb, &ra,
                   s_result.gyro_rot_applied ? "applied" : "NOT applied (sigmas too large)");
        } else {
            cl_str(l, "; scale/misalignment not determined");
        }
        return true;
    }
    if (i > 7u || !g->ok) {
        return false;
    }
    const int j = (int)i - 2;
    param_line(l, "  gyro ", j, j < 3 ? 1.0 + g->p[j] : g->p[j], g->sigma[j], "", 0u);
    return true;
}

static const char k_kind_name[3][14] = {"accelerometer", "gyro", "magnetometer"};

static bool result_more(console_t *c)
{
    con_line_t l;
    cl_init(&l);
    const unsigned i = c->more_i++;
    /* cal accel: triad + gyro bias; cal gyro: gyro lines only; cal mag: triad */
    const unsigned nt = c->cal_kind == 'g' ? 0u : CALIB_NPAR + 2u;
    bool more;
    if (i < nt) {
        more = triad_line(c, &l, i);
    } else {
        more = c->cal_kind != 'm' && gyro_line(c, &l, i - nt);
    }
    if (!more) {
        cl_fmt(&l, "cal: cal save (needs auth) puts these %s parameters in use",
               k_kind_name[kind_index(c->cal_kind)]);
    }
    (void)con_emit(c, &l);
    return !more;
}

static int solve_error(console_t *c, int rc, const calib_fit_result_t *f)
{
    con_line_t l;
    cl_init(&l);
    cl_str(&l, "error: cal solve: ");
    if (rc == IBB_ENOENT) {
        cl_str(&l, "no magnetometer samples reached the session");
    } else if (rc == IBB_EAGAIN) {
        cl_fmt(&l, "%u orientations, at least %u needed", (unsigned)f->n, (unsigned)s_session.cfg.min_orientations);
    } else {
        cl_str(&l, "cannot determine");
        for (int j = 0; j < CALIB_NPAR; j++) {
            if (f->obs.undetermined & (1u << j)) {
                cl_fmt(&l, " %s", calib_param_name(j));
            }
        }
        if (f->obs.undetermined == 0u) {
            cl_str(&l, " a plausible solution (check the orientations)");
        }
    }
    (void)con_emit(c, &l);
    if (rc != IBB_ENOENT) {
        missing_line(c, rc == IBB_EAGAIN ? "cal: still missing: " : "cal: add orientations: ");
    }
    c->errors++;
    return rc;
}

static int cmd_cal_solve(console_t *c, int argc, char **argv)
{
    (void)argc;
    (void)argv;
    if (!session_here(c)) {
        return IBB_EINVAL;
    }
    (void)calib_session_flush(&s_session);
    c->cal_told = (uint16_t)s_session.n_poses; /* a pose the flush closes is not announced (as before) */
    int rc = calib_session_solve(&s_session, &s_result);
    if (c->cal_kind == 'm') {
        rc = s_result.mag_rc;
    } else if (c->cal_kind == 'g' && rc != IBB_EAGAIN) {
        rc = IBB_OK; /* the gyro needs the orientations, not this session's accelerometer fit */
    }
    if (rc == IBB_EAGAIN || rc == IBB_ERANGE || rc == IBB_ENOENT) {
        return solve_error(c, rc, shown_fit(c));
    }
    if (rc != IBB_OK) {
        return con_err(c, "cal solve: failed: %s", ibb_strerror(rc));
    }
    c->cal_solved = true;
    con_continue(c, result_more, 0);
    return IBB_OK;
}

static void copy_sigma(float *dst, const double *src, int n)
{
    for (int j = 0; j < n; j++) {
        dst[j] = (float)src[j];
    }
}

static void nan_fill(float *dst, int n)
{
    for (int j = 0; j < n; j++) {
        dst[j] = NAN;
    }
}

static bool triad_same(const ibb_triad_cal_t *a, const ibb_triad_cal_t *b)
{
    return memcmp(a, b, sizeof(*a)) == 0;
}

/* The record's statistics describe its parameters: a triad whose parameters in use are not the
 * stored ones (cal reset, a configured calibration) loses them ("not available"). */
static void drop_stale_stats(calib_record_t *rec, const ibb_app_t *app)
{
    if (!triad_same(&rec->accel, &app->cfg.cal_accel)) {
        nan_fill(rec->accel_sigma, 9);
        rec->rms_before = rec->rms_after = rec->gravity = NAN;
        rec->poses = 0;
        rec->flags &= (uint16_t)~CALIB_REC_ACCEL;
    }
    if (!triad_same(&rec->gyro, &app->cfg.cal_gyro)) {
        nan_fill(rec->gyro_bias_sigma, 3);
        nan_fill(rec->gyro_sm_sigma, 6);
        rec->gyro_rot_rms_before_rad = rec->gyro_rot_rms_after_rad = NAN;
        rec->gyro_segments = 0;
        rec->flags &= (uint16_t)~(CALIB_REC_GYRO_BIAS | CALIB_REC_GYRO_SM);
    }
    if (!triad_same(&rec->mag, &app->cfg.cal_mag)) {
        nan_fill(rec->mag_sigma, 9);
        rec->mag_rms_before_ut = rec->mag_rms_after_ut = rec->mag_field_ut = NAN;
        rec->mag_poses = 0;
        rec->flags &= (uint16_t)~CALIB_REC_MAG;
    }
}

__attribute__((noinline)) static uint16_t count16(int n)
{
    return (uint16_t)(n < 0 ? 0 : (n > 65535 ? 65535 : n));
}

static int cmd_cal_save(console_t *c, int argc, char **argv)
{
    (void)argc;
    (void)argv;
    if (!session_here(c)) {
        return IBB_EINVAL;
    }
    if (!c->cal_solved) {
        return con_err(c, "cal save: nothing solved yet (cal solve)");
    }
    ibb_app_t *app = c->app;
    if (s_saver_owner != NULL) {
        return con_err(c, "cal: a save is still being written; retry");
    }
    const hal_flash_t *f = app->board != NULL ? &app->board->flash : NULL;
    calib_record_t rec;
    /* the stored statistics of the sensors not calibrated now are kept (when their parameters are
     * still those in use); the parameters are those in use */
    if (f == NULL || calib_store_load(f, calib_store_default_offset(f), &rec, NULL, NULL) != IBB_OK) {
        calib_record_init(&rec);
    }
    drop_stale_stats(&rec, app);
    rec.accel = app->cfg.cal_accel;
    rec.gyro = app->cfg.cal_gyro;
    rec.mag = app->cfg.cal_mag;
    const calib_fit_result_t *fit = shown_fit(c);
    if (c->cal_kind != 'g' && calib_check(&fit->cal) != IBB_OK) {
        return con_err(c, "cal save: implausible parameters; not applied");
    }
    if (c->cal_kind == 'a') {
        rec.accel = s_result.accel.cal;
        copy_sigma(rec.accel_sigma, s_result.accel.sigma, CALIB_NPAR);
        rec.rms_before = (float)s_result.accel.rms_before;
        rec.rms_after = (float)s_result.accel.rms_after;
        rec.gravity = (float)s_result.gravity;
        rec.poses = count16(s_result.accel.n);
        rec.flags |= CALIB_REC_ACCEL;
    } else if (c->cal_kind == 'm') {
        rec.mag = s_result.mag.cal;
        copy_sigma(rec.mag_sigma, s_result.mag.sigma, CALIB_NPAR);
        rec.mag_rms_before_ut = (float)s_result.mag.rms_before;
        rec.mag_rms_after_ut = (float)s_result.mag.rms_after;
        rec.mag_field_ut = (float)s_result.mag.ref;
        rec.mag_poses = count16(s_result.mag.n);
        rec.flags |= CALIB_REC_MAG;
    } else {
        /* scale/misalignment only when the session applied them (else those in use stay, with
         * their stored statistics) */
        if (s_result.gyro_rot_applied) {
            const gyro_fit_t *g = &s_result.gyro_rot;
            memcpy(rec.gyro.sf, s_result.gyro.sf, sizeof(rec.gyro.sf));
            memcpy(rec.gyro.m, s_result.gyro.m, sizeof(rec.gyro.m));
            copy_sigma(rec.gyro_sm_sigma, g->sigma, 6);
            rec.gyro_rot_rms_before_rad = (float)g->rms_before;
            rec.gyro_rot_rms_after_rad = (float)g->rms_after;
            rec.gyro_segments = count16(g->segments);
            rec.flags |= CALIB_REC_GYRO_SM;
        }
        memcpy(rec.gyro.b, s_result.gyro.b, sizeof(rec.gyro.b));
        memcpy(rec.gyro_bias_sigma, s_result.gyro_bias_sigma, sizeof(rec.gyro_bias_sigma));
        rec.flags |= CALIB_REC_GYRO_BIAS;
    }
    rec.cal_id = app->cfg.cal_id + 1u;
    app->cfg.cal_accel = rec.accel;
    app->cfg.cal_gyro = rec.gyro;
    app->cfg.cal_mag = rec.mag;
    app->cfg.cal_id = rec.cal_id;
    release(c);
    const int rc = f != NULL ? calib_store_save_begin(&s_saver, f, calib_store_default_offset(f), &rec) : IBB_EINVAL;
    if (rc == IBB_OK) {
        s_saver_owner = c;
        return con_fmt(c, "ok: calibration id %u in use; writing it to flash", app->cfg.cal_id);
    }
    return con_fmt(c, "ok: calibration id %u in use, NOT saved (no flash: %s)", app->cfg.cal_id,
                   ibb_strerror(rc));
}

void console_cal_tick(console_t *c)
{
    if (s_saver_owner != c) {
        return;
    }
    const int rc = calib_store_save_step(&s_saver);
    if (rc == 1) {
        return;
    }
    s_saver_owner = NULL;
    c->save_rc = (int16_t)rc;
    c->notes |= CON_NOTE_SAVE; /* written by console_cal_notes when it fits */
}

/* `cal show` lines 5 .. 16: per stored triad (accel, gyro, mag) SF, M, B with their sigmas, then
 * the residual before/after; from the stored record r */
static void stored_triad_line(con_line_t *l, const calib_record_t *r, unsigned k)
{
    static const char tname[3][15] = {"  flash accel ", "  flash gyro  ", "  flash mag   "};
    static const char *const bunit[3] = {" m/s^2", " mrad/s", " uT"};
    /* where each triad's SF, M, B and their sigmas are in the record */
#define RO(f) (uint16_t) offsetof(calib_record_t, f)
    static const uint16_t k_val[3][3] = {{RO(accel.sf), RO(accel.m), RO(accel.b)},
                                         {RO(gyro.sf), RO(gyro.m), RO(gyro.b)},
                                         {RO(mag.sf), RO(mag.m), RO(mag.b)}};
    static const uint16_t k_sig[3][3] = {{RO(accel_sigma[0]), RO(accel_sigma[3]), RO(accel_sigma[6])},
                                         {RO(gyro_sm_sigma[0]), RO(gyro_sm_sigma[3]), RO(gyro_bias_sigma[0])},
                                         {RO(mag_sigma[0]), RO(mag_sigma[3]), RO(mag_sigma[6])}};
#undef RO
    const unsigned t = k / 4u, row = k % 4u;
    cl_str(l, tname[t]);
    if (row < 3u) {
        static const char rname[3][3] = {"SF", "M ", "B "};
        static const char k_f[4][13] = {"%s %6 +- %#6", "%s %4 +- %#4", "%s %3 +- %#3", "%s %5 +- %#5"};
        const uint8_t *base = (const uint8_t *)r;
        const float scale = row == 1u || (row == 2u && t == 1u) ? 1e3f : 1.0f;
        const char *f = k_f[row == 2u ? (t == 2u ? 2u : 3u) : row];
        for (unsigned j = 0; j < 3u; j++) {
            float v, sg;
            memcpy(&v, base + k_val[t][row] + 4u * j, sizeof(v));
            memcpy(&sg, base + k_sig[t][row] + 4u * j, sizeof(sg));
            v *= scale;
            sg *= scale;
            cl_fmt(l, f, j ? "," : rname[row], &v, &sg);
        }
        cl_str(l, row == 0u ? "" : (row == 1u ? " mrad" : bunit[t]));
        return;
    }
    if (t == 1u) {
        cl_str(l, (r->flags & CALIB_REC_GYRO_BIAS) ? "bias estimated; " : "bias not estimated; ");
        if (r->flags & CALIB_REC_GYRO_SM) {
            const float rb = r->gyro_rot_rms_before_rad * 1e3f, ra = r->gyro_rot_rms_after_rad * 1e3f;
            cl_fmt(l, "scale/misalignment from %u turns, direction error RMS: before %#2, after %#2 mrad",
                   (unsigned)r->gyro_segments, &rb, &ra);
        } else {
            cl_str(l, "scale/misalignment not estimated");
        }
        return;
    }
    const bool mag = t == 2u, cal = (r->flags & (mag ? CALIB_REC_MAG : CALIB_REC_ACCEL)) != 0u;
    cl_fmt(l, "%sresidual%s: before %#5, after %#5%s (%u orientations, ", cal ? "" : "(not calibrated) ",
           cal ? (mag ? " |f| - F RMS" : " |f| - g RMS") : "", mag ? &r->mag_rms_before_ut : &r->rms_before,
           mag ? &r->mag_rms_after_ut : &r->rms_after, bunit[t], mag ? (unsigned)r->mag_poses : (unsigned)r->poses);
    cl_fmt(l, mag ? "F %#3 uT)" : "g %#5)", mag ? &r->mag_field_ut : &r->gravity);
}

#define SHOW_STORED_LINES 12u

static bool show_more(console_t *c)
{
    const ibb_app_t *app = c->app;
    const uint16_t i = c->more_i++;
    con_line_t l;
    cl_init(&l);
    if (i == 0u) {
        (void)con_fmt(c, "calibration id %u in use (X = M SF^-1 (X~ - B); M in mrad)", app->cfg.cal_id);
        return false;
    }
    if (i >= 4u) {
        /* the stored record, loaded again for each line (no copy kept); more_sel keeps the low
         * bits of its sequence so that a save completing meanwhile is noticed */
        const hal_flash_t *f = app->board != NULL ? &app->board->flash : NULL;
        calib_record_t rec;
        int slot = -1;
        uint32_t seq = 0;
        const int rc = f != NULL ? calib_store_load(f, calib_store_default_offset(f), &rec, &slot, &seq) : IBB_EINVAL;
        if (i > 4u) {
            if (rc != IBB_OK || (uint16_t)seq != c->more_sel) {
                (void)con_puts(c, "flash: record changed meanwhile; cal show again");
                return true;
            }
            stored_triad_line(&l, &rec, (unsigned)(i - 5u));
            (void)con_emit(c, &l);
            return i - 4u >= SHOW_STORED_LINES;
        }
        cl_str(&l, "flash: ");
        if (rc == IBB_OK) {
            c->more_sel = (uint16_t)seq;
            cl_fmt(&l, "calibration id %u stored (slot %u, sequence %u, %u orientations, residual %#5 m/s^2%s",
                   rec.cal_id, (unsigned)slot, seq, (unsigned)rec.poses, &rec.rms_after,
                   (rec.flags & CALIB_REC_MAG) ? ", mag calibrated)" : ")");
        } else if (rc == IBB_ENOENT) {
            cl_str(&l, "no stored calibration");
        } else {
            cl_fmt(&l, "cannot read the calibration store (%s)", ibb_strerror(rc));
        }
        if (s_saver_owner != NULL) {
            cl_str(&l, "; a save is being written");
        }
        (void)con_emit(c, &l);
        return rc != IBB_OK;
    }
    static const char names[3][11] = {"  accel SF", "  gyro  SF", "  mag   SF"};
    const ibb_triad_cal_t *t[3] = {&app->cfg.cal_accel, &app->cfg.cal_gyro, &app->cfg.cal_mag};
    const ibb_triad_cal_t *p = t[i - 1u];
    const float m_mrad[3] = {p->m[0] * 1e3f, p->m[1] * 1e3f, p->m[2] * 1e3f};
    cl_fmt(&l, "%s %6 %6 %6  M %4 %4 %4  B %5 %5 %5", names[i - 1u], &p->sf[0], &p->sf[1], &p->sf[2], &m_mrad[0],
           &m_mrad[1], &m_mrad[2], &p->b[0], &p->b[1], &p->b[2]);
    (void)con_emit(c, &l);
    return false;
}

static int cmd_cal_show(console_t *c, int argc, char **argv)
{
    (void)argc;
    (void)argv;
    if (c->app == NULL) {
        return con_err(c, "cal: no application");
    }
    con_continue(c, show_more, 0);
    return IBB_OK;
}

static int cmd_cal_reset(console_t *c, int argc, char **argv)
{
    (void)argc;
    (void)argv;
    ibb_app_t *app = c->app;
    if (app == NULL) {
        return con_err(c, "cal: no application");
    }
    calib_identity(&app->cfg.cal_accel);
    calib_identity(&app->cfg.cal_gyro);
    calib_identity(&app->cfg.cal_mag);
    app->cfg.cal_id = 0;
    return con_puts(c, "ok: identity calibration in use (id 0; RAM only)");
}

static const console_cmd_t k_cal_cmds[] = {
    {"cal accel", "[LAT_DEG H_M]", "accelerometer calibration", false, 0, 2,
     cmd_cal_accel},
    {"cal gyro", "[LAT_DEG H_M]", "gyroscope calibration", false, 0, 2,
     cmd_cal_gyro},
    {"cal mag", "[FIELD_UT]", "magnetometer calibration", false, 0, 1, cmd_cal_mag},
    {"cal status", "", "progress, missing orientations", false, 0, 0, cmd_cal_status},
    {"cal solve", "", "fit and print the parameters", false, 0, 0,
     cmd_cal_solve},
    {"cal save", "", "use and store the solved ones", true, 0, 0, cmd_cal_save},
    {"cal abort", "", "end the session, no change", false, 0, 0, cmd_cal_abort},
    {"cal show", "", "calibration in use, in flash", false, 0, 0, cmd_cal_show},
    {"cal reset", "", "identity calibration in use", true, 0, 0, cmd_cal_reset},
};

const console_cmd_t *console_cal_commands(size_t *n)
{
    *n = sizeof(k_cal_cmds) / sizeof(k_cal_cmds[0]);
    return k_cal_cmds;
}
