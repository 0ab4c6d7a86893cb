/*
 * Calibration mode of the console: `cal accel` / `cal gyro` drive a calibration session
 * (calib/calib_session.h) with every epoch's raw sample, tell the operator what happened
 * (still period measured, orientation captured, which orientations are still missing), `cal solve`
 * fits and prints the parameters with their standard deviations and the residual before and after,
 * and `cal save` (authenticated) puts them in use.
 *
 * `cal save` puts the parameters in the running configuration at once (a raw log started afterwards
 * carries them in its header) and writes them to the calibration flash store (calib/calib_store.h),
 * one flash operation per epoch; a power cut during the save leaves the previous record valid.
 * Loading the stored record at boot is the application's start-up (not done by the console).
 * A page erase stops the STM32F303's CPU for 20-40 ms, so the save costs a few missed epochs: it is
 * an operator action with the unit on the bench, stated in docs/console.md.
 * `cal mag` is not offered: the session has no magnetometer fit. Gyro scale factors and misalignments are not estimated (calib_session.h says
 * why); `cal gyro` saves the gyro bias only.
 */
#include <math.h>
#include <string.h>

#include "app/app.h"
#include "calib/calib.h"
#include "calib/calib_session.h"
#include "calib/calib_store.h"
#include "console/console_int.h"
#include "hal/err.h"

#define DEG2RAD_D 0.017453292519943295

/* One session per device: ~10 KB (calib_session.h), too large for the application struct; it
 * lives in the console's shared scratch (console_int.h). */
#define s_session (g_console_scratch.cal.session)
#define s_result (g_console_scratch.cal.result)
#define s_owner g_console_cal_owner

console_scratch_t g_console_scratch;
console_t *g_console_cal_owner;

/* The flash save in progress (it outlives the session, which is released at `cal save`). */
static calib_store_save_t s_saver;
static console_t *s_saver_owner;

static void release(console_t *c)
{
    c->cal_active = false;
    c->cal_solved = false;
    if (s_owner == c) {
        s_owner = NULL;
    }
}

static void cal_line2(console_t *c, const char *a, const char *b)
{
    con_line_t l;
    cl_init(&l);
    cl_str(&l, a);
    if (b != NULL) {
        cl_str(&l, b);
    }
    (void)con_emit(c, &l);
}

static void missing_line(console_t *c, const char *lead)
{
    int idx[CALIB_N_CANONICAL];
    const int n = calib_session_missing(&s_session, idx, CALIB_N_CANONICAL);
    con_line_t l;
    cl_init(&l);
    cl_str(&l, lead);
    if (n <= 0) {
        cl_str(&l, "none");
    }
    for (int i = 0; i < n && i < 6; i++) {
        cl_str(&l, i == 0 ? "" : ", ");
        cl_str(&l, calib_canonical_name(idx[i]));
    }
    if (n > 6) {
        cl_str(&l, ", ... (");
        cl_u32(&l, (uint32_t)n);
        cl_str(&l, " in all)");
    }
    (void)con_emit(c, &l);
}

static void progress_line(console_t *c)
{
    calib_progress_t p;
    calib_session_progress(&s_session, &p);
    con_line_t l;
    cl_init(&l);
    cl_str(&l, "cal: ");
    if (p.phase == CALIB_PHASE_INIT) {
        cl_str(&l, "keep the unit still: ");
        cl_fix(&l, p.init_left_s, 1);
        cl_str(&l, " s of the still period left");
    } else {
        cl_u32(&l, (uint32_t)p.poses);
        cl_str(&l, " orientations (");
        cl_u32(&l, (uint32_t)p.canonical_captured);
        cl_str(&l, " distinct of 26), ");
        cl_str(&l, p.is_static ? "static now for " : "moving");
        if (p.is_static) {
            cl_fix(&l, p.static_s, 1);
            cl_str(&l, " s");
        }
        cl_str(&l, p.ready ? "; ready: cal solve" : "; not enough yet");
    }
    (void)con_emit(c, &l);
}

void console_sample(console_t *c, const float accel_mps2[3], const float gyro_rads[3], bool ok)
{
    if (!c->cal_active || s_owner != c || !ok) {
        return;
    }
    c->cal_samples++;
    const int ev = calib_session_feed(&s_session, accel_mps2, gyro_rads);
    switch (ev) {
    case CALIB_EV_INIT_DONE:
        cal_line2(c, "cal: still period measured; turn the unit to each orientation and hold it still >= 2 s", NULL);
        missing_line(c, "cal: orientations wanted first: ");
        break;
    case CALIB_EV_INIT_RESTART:
        cal_line2(c, "cal: the unit moved during the still period; keep it still (the period restarts)", NULL);
        break;
    case CALIB_EV_CAPTURED: {
        const calib_pose_t *pose = calib_session_pose(&s_session, s_session.n_poses - 1);
        con_line_t l;
        cl_init(&l);
        cl_str(&l, "cal: captured orientation ");
        cl_u32(&l, (uint32_t)s_session.n_poses);
        cl_str(&l, " (");
        cl_str(&l, pose != NULL && pose->canonical >= 0 ? calib_canonical_name(pose->canonical) : "between canonical ones");
        cl_str(&l, ")");
        (void)con_emit(c, &l);
        progress_line(c);
        missing_line(c, "cal: still missing: ");
        break;
    }
    case CALIB_EV_TOO_SHORT:
        cal_line2(c, "cal: that orientation was not held still long enough (>= 2 s); ignored", NULL);
        break;
    case CALIB_EV_FULL:
        cal_line2(c, "cal: no room for more orientations: cal solve", NULL);
        break;
    default:
        break;
    }
}

static int cal_start(console_t *c, int argc, char **argv, char kind)
{
    ibb_app_t *app = c->app;
    if (app == NULL) {
        return con_error(c, "cal: no application", NULL, NULL);
    }
    if (s_owner != NULL && s_owner != c) {
        return con_error(c, "cal: a session runs on another console", NULL, NULL);
    }
    calib_session_config_t cfg;
    calib_session_default_config(&cfg);
    cfg.rate_hz = (float)app->cfg.epoch_hz;
    const char *site = "default 45 deg, 0 m (give LAT_DEG H_M for this site)";
    if (argc == 2) {
        float lat, h;
        if (console_parse_float(argv[0], &lat) != IBB_OK || !(lat >= -90.0f && lat <= 90.0f)) {
            return con_error(c, "cal: LAT_DEG is a latitude in degrees, -90 .. 90", NULL, NULL);
        }
        if (console_parse_float(argv[1], &h) != IBB_OK || !(h >= -500.0f && h <= 9000.0f)) {
            return con_error(c, "cal: H_M is a height in metres, -500 .. 9000", NULL, NULL);
        }
        cfg.lat_rad = (double)lat * DEG2RAD_D;
        cfg.h_m = (double)h;
        site = "as given";
    } else if (argc == 1) {
        return con_error(c, "usage: cal ", kind == 'a' ? "accel" : "gyro", " [LAT_DEG H_M]");
    } else if (app->last_nav.state != NAV_STATE_NONE) {
        cfg.lat_rad = app->last_nav.lat_deg * DEG2RAD_D;
        cfg.h_m = (double)app->last_nav.h_m;
        site = "from the navigator";
    }
    if (calib_session_init(&s_session, &cfg) != IBB_OK) {
        return con_error(c, "cal: the session rejects this configuration", NULL, NULL);
    }
    s_owner = c;
    c->cal_active = true;
    c->cal_solved = false;
    c->cal_kind = kind;
    c->cal_samples = 0;
    con_line_t l;
    cl_init(&l);
    cl_str(&l, kind == 'a' ? "cal accel: " : "cal gyro (bias only): ");
    cl_str(&l, "site lat ");
    cl_fix(&l, (float)(cfg.lat_rad / DEG2RAD_D), 4);
    cl_str(&l, " deg, h ");
    cl_fix(&l, (float)cfg.h_m, 0);
    cl_str(&l, " m, ");
    cl_str(&l, site);
    (void)con_emit(c, &l);
    cl_init(&l);
    cl_str(&l, "cal: keep the unit still for ");
    cl_fix(&l, cfg.init_static_s, 0);
    cl_str(&l, " s (noise measurement), then at least ");
    cl_u32(&l, cfg.min_orientations);
    cl_str(&l, " orientations; cal status shows progress, cal abort stops");
    return con_emit(c, &l);
}

static int cmd_cal_accel(console_t *c, int argc, char **argv)
{
    return cal_start(c, argc, argv, 'a');
}

static int cmd_cal_gyro(console_t *c, int argc, char **argv)
{
    return cal_start(c, argc, argv, 'g');
}

static bool session_here(console_t *c)
{
    if (!c->cal_active || s_owner != c) {
        (void)con_error(c, "cal: no session (cal accel or cal gyro starts one)", NULL, NULL);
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
    return con_puts(c, "ok: calibration session ended, nothing changed");
}

/* ---- results, one line per poll ---- */

static const char *stop_name(dl_stop_t s)
{
    switch (s) {
    case DL_STOP_GRADIENT: return "gradient";
    case DL_STOP_RESIDUAL: return "residual";
    case DL_STOP_STEP: return "step";
    case DL_STOP_RADIUS: return "trust radius";
    case DL_STOP_MAX_ITER: return "iteration limit";
    default: return "none";
    }
}

static bool result_more(console_t *c)
{
    const calib_fit_result_t *f = &s_result.accel;
    con_line_t l;
    cl_init(&l);
    const uint16_t i = c->more_i++;
    if (i == 0u) {
        cl_str(&l, "cal: accelerometer from ");
        cl_u32(&l, (uint32_t)f->n);
        cl_str(&l, " orientations against gravity ");
        cl_fix(&l, (float)s_result.gravity, 5);
        cl_str(&l, " m/s^2; dog leg ");
        cl_u32(&l, (uint32_t)f->solver.iterations);
        cl_str(&l, " iterations, stopped on ");
        cl_str(&l, stop_name(f->solver.stop));
    } else if (i <= CALIB_NPAR) {
        const int j = (int)i - 1;
        cl_str(&l, "  ");
        cl_str(&l, calib_param_name(j));
        cl_str(&l, " = ");
        if (j < 3) {
            cl_fix(&l, (float)f->zeta[j], 6);
            cl_str(&l, " +- ");
            cl_fix(&l, (float)f->sigma[j], 6);
        } else if (j < 6) {
            cl_fix(&l, (float)(f->zeta[j] * 1e3), 4);
            cl_str(&l, " +- ");
            cl_fix(&l, (float)(f->sigma[j] * 1e3), 4);
            cl_str(&l, " mrad");
        } else {
            cl_fix(&l, (float)f->zeta[j], 5);
            cl_str(&l, " +- ");
            cl_fix(&l, (float)f->sigma[j], 5);
            cl_str(&l, " m/s^2");
        }
    } else if (i == CALIB_NPAR + 1u) {
        cl_str(&l, "  residual |f| - g RMS: before ");
        cl_fix(&l, (float)f->rms_before, 5);
        cl_str(&l, " m/s^2, after ");
        cl_fix(&l, (float)f->rms_after, 5);
        cl_str(&l, " (max ");
        cl_fix(&l, (float)f->max_after, 5);
        cl_str(&l, ")");
    } else if (i == CALIB_NPAR + 2u) {
        cl_str(&l, "  gyro bias = ");
        for (int k = 0; k < 3; k++) {
            cl_str(&l, k ? ", " : "");
            cl_fix(&l, (float)(s_result.gyro.b[k] * 1e3f), 4);
            cl_str(&l, " +- ");
            cl_fix(&l, (float)(s_result.gyro_bias_sigma[k] * 1e3), 4);
        }
        cl_str(&l, " mrad/s");
    } else {
        cl_str(&l, c->cal_kind == 'a' ? "cal: review, then cal save (needs auth) puts the accelerometer parameters in use"
                                      : "cal: review, then cal save (needs auth) puts the gyro bias in use");
        (void)con_emit(c, &l);
        return true;
    }
    (void)con_emit(c, &l);
    return false;
}

static int cmd_cal_solve(console_t *c, int argc, char **argv)
{
    (void)argc;
    (void)argv;
    if (!session_here(c)) {
        return IBB_EINVAL;
    }
    (void)calib_session_flush(&s_session);
    const int rc = calib_session_solve(&s_session, &s_result);
    if (rc == IBB_EAGAIN) {
        con_line_t l;
        cl_init(&l);
        cl_str(&l, "error: cal solve: ");
        cl_u32(&l, (uint32_t)s_result.accel.n);
        cl_str(&l, " orientations, at least ");
        cl_u32(&l, s_session.cfg.min_orientations);
        cl_str(&l, " needed");
        (void)con_emit(c, &l);
        missing_line(c, "cal: still missing: ");
        c->errors++;
        return rc;
    }
    if (rc == IBB_ERANGE) {
        con_line_t l;
        cl_init(&l);
        cl_str(&l, "error: cal solve: cannot determine");
        for (int j = 0; j < CALIB_NPAR; j++) {
            if (s_result.accel.obs.undetermined & (1u << j)) {
                cl_char(&l, ' ');
                cl_str(&l, calib_param_name(j));
            }
        }
        if (s_result.accel.obs.undetermined == 0u) {
            cl_str(&l, " a plausible solution (check the orientations)");
        }
        (void)con_emit(c, &l);
        missing_line(c, "cal: add orientations: ");
        c->errors++;
        return rc;
    }
    if (rc != IBB_OK) {
        return con_error(c, "cal solve: failed: ", ibb_strerror(rc), NULL);
    }
    c->cal_solved = true;
    con_continue(c, result_more, 0);
    return IBB_OK;
}

static int cmd_cal_save(console_t *c, int argc, char **argv)
{
    (void)argc;
    (void)argv;
    if (!session_here(c)) {
        return IBB_EINVAL;
    }
    if (!c->cal_solved) {
        return con_error(c, "cal save: nothing solved yet (cal solve)", NULL, NULL);
    }
    ibb_app_t *app = c->app;
    if (s_saver_owner != NULL) {
        return con_error(c, "cal save: a save is still being written; try again in a moment", NULL, NULL);
    }
    calib_record_t rec;
    memset(&rec, 0, sizeof(rec));
    rec.accel = app->cfg.cal_accel;
    rec.gyro = app->cfg.cal_gyro;
    rec.mag = app->cfg.cal_mag;
    if (c->cal_kind == 'a') {
        if (calib_check(&s_result.accel.cal) != IBB_OK) {
            return con_error(c, "cal save: the parameters fail the plausibility check; not applied", NULL, NULL);
        }
        rec.accel = s_result.accel.cal;
        for (int j = 0; j < 9; j++) {
            rec.accel_sigma[j] = (float)s_result.accel.sigma[j];
        }
        rec.rms_before = (float)s_result.accel.rms_before;
        rec.rms_after = (float)s_result.accel.rms_after;
        rec.flags |= CALIB_REC_ACCEL;
    } else {
        for (int k = 0; k < 3; k++) {
            rec.gyro.b[k] = s_result.gyro.b[k];
            rec.gyro_bias_sigma[k] = (float)s_result.gyro_bias_sigma[k];
        }
        rec.flags |= CALIB_REC_GYRO_BIAS;
    }
    rec.gravity = (float)s_result.gravity;
    rec.poses = (uint16_t)s_result.accel.n;
    rec.cal_id = app->cfg.cal_id + 1u;
    app->cfg.cal_accel = rec.accel;
    app->cfg.cal_gyro = rec.gyro;
    app->cfg.cal_id = rec.cal_id;
    release(c);
    con_line_t l;
    cl_init(&l);
    cl_str(&l, "ok: calibration id ");
    cl_u32(&l, app->cfg.cal_id);
    const hal_flash_t *f = app->board != NULL ? &app->board->flash : NULL;
    const int rc = f != NULL ? calib_store_save_begin(&s_saver, f, calib_store_default_offset(f), &rec) : IBB_EINVAL;
    if (rc == IBB_OK) {
        s_saver_owner = c;
        cl_str(&l, " in use; writing it to flash");
    } else {
        cl_str(&l, " in use, NOT saved (this board has no calibration flash: ");
        cl_str(&l, ibb_strerror(rc));
        cl_char(&l, ')');
    }
    return con_emit(c, &l);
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
    if (rc == 0) {
        (void)con_puts(c, "cal: saved to flash (loaded at the next boot; the previous record stays as the fallback)");
    } else {
        (void)con_error(c, "cal save: the flash write failed (", ibb_strerror(rc),
                        "); the previous stored calibration stays valid");
    }
    c->prompt_due = true;
}

static bool show_more(console_t *c)
{
    const ibb_app_t *app = c->app;
    const uint16_t i = c->more_i++;
    con_line_t l;
    cl_init(&l);
    if (i == 0u) {
        cl_str(&l, "calibration id ");
        cl_u32(&l, app->cfg.cal_id);
        cl_str(&l, " in use (X = M SF^-1 (X~ - B); M in mrad)");
        (void)con_emit(c, &l);
        return false;
    }
    if (i == 4u) {
        const hal_flash_t *f = app->board != NULL ? &app->board->flash : NULL;
        calib_record_t rec;
        int slot = -1;
        uint32_t seq = 0;
        const int rc = f != NULL ? calib_store_load(f, calib_store_default_offset(f), &rec, &slot, &seq) : IBB_EINVAL;
        cl_str(&l, "flash: ");
        if (rc == IBB_OK) {
            cl_str(&l, "calibration id ");
            cl_u32(&l, rec.cal_id);
            cl_str(&l, " stored (slot ");
            cl_u32(&l, (uint32_t)slot);
            cl_str(&l, ", sequence ");
            cl_u32(&l, seq);
            cl_str(&l, ", ");
            cl_u32(&l, rec.poses);
            cl_str(&l, " orientations, residual ");
            cl_fix(&l, rec.rms_after, 5);
            cl_str(&l, " m/s^2)");
        } else if (rc == IBB_ENOENT) {
            cl_str(&l, "no stored calibration");
        } else {
            cl_str(&l, "cannot read the calibration store (");
            cl_str(&l, ibb_strerror(rc));
            cl_char(&l, ')');
        }
        if (s_saver_owner != NULL) {
            cl_str(&l, "; a save is being written");
        }
        (void)con_emit(c, &l);
        return true;
    }
    static const char *const names[3] = {"accel", "gyro ", "mag  "};
    const ibb_triad_cal_t *t[3] = {&app->cfg.cal_accel, &app->cfg.cal_gyro, &app->cfg.cal_mag};
    const ibb_triad_cal_t *p = t[i - 1u];
    cl_str(&l, "  ");
    cl_str(&l, names[i - 1u]);
    cl_str(&l, " SF");
    for (int k = 0; k < 3; k++) {
        cl_char(&l, ' ');
        cl_fix(&l, p->sf[k], 6);
    }
    cl_str(&l, "  M");
    for (int k = 0; k < 3; k++) {
        cl_char(&l, ' ');
        cl_fix(&l, p->m[k] * 1e3f, 4);
    }
    cl_str(&l, "  B");
    for (int k = 0; k < 3; k++) {
        cl_char(&l, ' ');
        cl_fix(&l, p->b[k], 5);
    }
    (void)con_emit(c, &l);
    return false;
}

static int cmd_cal_show(console_t *c, int argc, char **argv)
{
    (void)argc;
    (void)argv;
    if (c->app == NULL) {
        return con_error(c, "cal: no application", NULL, NULL);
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
        return con_error(c, "cal: no application", NULL, NULL);
    }
    calib_identity(&app->cfg.cal_accel);
    calib_identity(&app->cfg.cal_gyro);
    calib_identity(&app->cfg.cal_mag);
    app->cfg.cal_id = 0;
    return con_puts(c, "ok: identity calibration in use (id 0; RAM only)");
}

static const console_cmd_t k_cal_cmds[] = {
    {"cal accel", "[LAT_DEG H_M]", "start an accelerometer calibration (multi-position, guided)", false, 0, 2,
     cmd_cal_accel},
    {"cal gyro", "[LAT_DEG H_M]", "start a gyroscope bias calibration (static orientations)", false, 0, 2,
     cmd_cal_gyro},
    {"cal status", "", "progress of the session and the orientations still missing", false, 0, 0, cmd_cal_status},
    {"cal solve", "", "fit the parameters; prints them, their sigmas and the residual before/after", false, 0, 0,
     cmd_cal_solve},
    {"cal save", "", "put the solved parameters in use and store them in flash", true, 0, 0, cmd_cal_save},
    {"cal abort", "", "end the session without changing anything", false, 0, 0, cmd_cal_abort},
    {"cal show", "", "the calibration in use and the one stored in flash", false, 0, 0, cmd_cal_show},
    {"cal reset", "", "back to the identity calibration", true, 0, 0, cmd_cal_reset},
};

const console_cmd_t *console_cal_commands(size_t *n)
{
    *n = sizeof(k_cal_cmds) / sizeof(k_cal_cmds[0]);
    return k_cal_cmds;
}
