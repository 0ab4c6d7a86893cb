/* `status`: one line per topic, generated across polls. Everything comes from ibb_app_t. */
#include <string.h>

#include "app/app.h"
#include "console/console_int.h"
#include "hal/err.h"

static bool cal_is_identity(const ibb_triad_cal_t *t)
{
    for (int i = 0; i < 3; i++) {
        if (t->sf[i] != 1.0f || t->m[i] != 0.0f || t->b[i] != 0.0f) {
            return false;
        }
    }
    return true;
}

static void seconds(con_line_t *l, uint64_t us, unsigned dec)
{
    cl_u64(l, us / 1000000u);
    if (dec > 0u) {
        cl_char(l, '.');
        uint32_t frac = (uint32_t)(us % 1000000u);
        uint32_t div = 100000u;
        for (unsigned i = 0; i < dec && i < 6u; i++) {
            cl_char(l, (char)('0' + (frac / div) % 10u));
            div /= 10u;
        }
    }
    cl_str(l, " s");
}

static void line_fw(console_t *c, con_line_t *l)
{
    const ibb_app_t *a = c->app;
    cl_str(l, "firmware: ibb " IBB_FW_VERSION "  board: ");
    cl_str(l, a->board != NULL && a->board->name != NULL ? a->board->name : "?");
    cl_str(l, "  device: ");
    cl_strn(l, a->cfg.device_id, sizeof(a->cfg.device_id));
    if (a->cfg.device_id[0] == '\0') {
        cl_str(l, "(none)");
    }
    cl_str(l, "  reset cause: ");
    cl_str(l, c->hooks.reset_cause != NULL ? c->hooks.reset_cause : "unknown");
}

static void line_epochs(console_t *c, con_line_t *l)
{
    const ibb_app_t *a = c->app;
    cl_str(l, "epochs: ");
    cl_u32(l, a->stats.epochs);
    cl_str(l, "  missed: ");
    cl_u32(l, a->stats.missed_epochs);
    cl_str(l, "  rate: ");
    if (c->rate_hz > 0.0f) {
        cl_fix(l, c->rate_hz, 1);
        cl_str(l, " Hz measured");
    } else {
        cl_str(l, "(measuring)");
    }
    cl_str(l, ", ");
    cl_u32(l, a->cfg.epoch_hz);
    cl_str(l, " Hz nominal  clock: ");
    seconds(l, c->now_us, 3);
}

static void line_accel(console_t *c, con_line_t *l)
{
    static const unsigned g[] = {2, 4, 8, 16};
    const ibb_app_t *a = c->app;
    cl_str(l, "accel: LSM303DLHC ");
    cl_str(l, a->lsm.accel_ready ? "found" : "NOT FOUND");
    cl_str(l, "  +-");
    cl_u32(l, (unsigned)a->cfg.accel_fs < 4u ? g[a->cfg.accel_fs] : 0u);
    cl_str(l, " g @ ");
    cl_u32(l, a->cfg.accel_odr_hz);
    cl_str(l, " Hz  errors: ");
    cl_u32(l, a->stats.accel_errors);
    cl_str(l, "  stale: ");
    cl_u32(l, a->stats.accel_stale);
    cl_str(l, "  clipped: ");
    cl_u32(l, a->stats.clipped_accel_samples);
}

/* The magnetometer is a separate part of the same package: it can be missing on its own. */
static void line_mag(console_t *c, con_line_t *l)
{
    const ibb_app_t *a = c->app;
    cl_str(l, "mag: LSM303DLHC ");
    cl_str(l, a->lsm.mag_ready ? "found" : "NOT FOUND");
    cl_str(l, "  gain ");
    cl_u32(l, (uint32_t)a->cfg.mag_gain);
    cl_str(l, " @ ");
    cl_fix(l, (float)a->cfg.mag_odr_dhz * 0.1f, 1);
    cl_str(l, " Hz  errors: ");
    cl_u32(l, a->stats.mag_errors);
    cl_str(l, "  stale: ");
    cl_u32(l, a->stats.mag_stale);
}

static void line_gyro(console_t *c, con_line_t *l)
{
    static const unsigned d[] = {250, 500, 2000};
    const ibb_app_t *a = c->app;
    cl_str(l, "gyro: L3GD20 ");
    cl_str(l, a->gyro.ready ? "found" : "NOT FOUND");
    cl_str(l, "  ");
    cl_u32(l, (unsigned)a->cfg.gyro_fs < 3u ? d[a->cfg.gyro_fs] : 0u);
    cl_str(l, " dps @ ");
    cl_u32(l, a->cfg.gyro_odr_hz);
    cl_str(l, " Hz  errors: ");
    cl_u32(l, a->stats.gyro_errors);
    cl_str(l, "  stale: ");
    cl_u32(l, a->stats.gyro_stale);
}

static void line_gnss(console_t *c, con_line_t *l)
{
    const ibb_app_t *a = c->app;
    cl_str(l, "gnss: ");
    cl_str(l, a->gnss.sentences > 0u ? "receiver talking" : "NO DATA");
    cl_str(l, "  sentences: ");
    cl_u32(l, a->gnss.sentences);
    cl_str(l, "  rejected: ");
    cl_u32(l, a->gnss.rejected);
    cl_str(l, "  fixes used: ");
    cl_u32(l, a->stats.gnss_fixes);
    cl_str(l, "  errors: ");
    cl_u32(l, a->stats.gnss_errors);
}

static void line_fix(console_t *c, con_line_t *l)
{
    const ibb_app_t *a = c->app;
    cl_str(l, "fix: ");
    if (!a->nav.have_fix) {
        cl_str(l, "none yet");
    } else {
        const gnss_fix_t *f = &a->nav.last_fix;
        cl_str(l, "quality ");
        cl_u32(l, f->fix_quality);
        cl_str(l, ", ");
        cl_u32(l, f->num_sv);
        cl_str(l, " satellites");
        if (f->hdop_valid) {
            cl_str(l, ", hdop ");
            cl_fix(l, f->hdop, 1);
        }
        cl_str(l, ", ");
        cl_fix(l, c->now_us >= a->nav.last_fix_us ? (float)((c->now_us - a->nav.last_fix_us) / 1000u) * 1e-3f : 0.0f,
               1);
        cl_str(l, " s ago");
    }
    cl_str(l, "  navigation: ");
    cl_str(l, nav_state_str(a->last_nav.state));
    if (a->last_nav.state != NAV_STATE_NONE) {
        cl_str(l, " (sigma_h ");
        cl_fix(l, a->last_nav.sigma_h_m, 1);
        cl_str(l, " m, speed ");
        cl_fix(l, a->last_nav.speed_mps, 2);
        cl_str(l, " m/s)");
    }
}

static void line_cal(console_t *c, con_line_t *l)
{
    const ibb_app_t *a = c->app;
    cl_str(l, "calibration: id ");
    cl_u32(l, a->cfg.cal_id);
    cl_str(l, "  accel ");
    cl_str(l, cal_is_identity(&a->cfg.cal_accel) ? "identity" : "calibrated");
    cl_str(l, ", gyro ");
    cl_str(l, cal_is_identity(&a->cfg.cal_gyro) ? "identity" : "calibrated");
    cl_str(l, ", mag ");
    cl_str(l, cal_is_identity(&a->cfg.cal_mag) ? "identity" : "calibrated");
}

static void line_events(console_t *c, con_line_t *l)
{
    const ibb_app_t *a = c->app;
    cl_str(l, "events since boot: ");
    cl_u32(l, a->stats.events);
    cl_str(l, "  trigger: ");
    cl_str(l, a->deltav.phase == DELTAV_IDLE ? "idle" : a->deltav.phase == DELTAV_ARMED ? "armed" : "TRIGGERED");
}

static void line_console(console_t *c, con_line_t *l)
{
    cl_str(l, "console: ");
    cl_str(l, c->authed ? "authenticated" : "not authenticated");
    if (c->now_us < c->locked_until_us) {
        cl_str(l, " (auth locked out)");
    }
    cl_str(l, "  raw stream: ");
    cl_str(l, c->app->cfg.stream_raw_log ? "on" : "off");
    cl_str(l, "  lines: ");
    cl_u32(l, c->lines);
    cl_str(l, "  errors: ");
    cl_u32(l, c->errors);
    cl_str(l, "  dropped: ");
    cl_u32(l, c->text_dropped);
}

typedef void (*status_line_fn)(console_t *c, con_line_t *l);
static const status_line_fn k_lines[] = {line_fw,   line_epochs, line_accel,  line_mag,    line_gyro,   line_gnss,
                                         line_fix,  line_cal,    line_events, line_console};

static bool status_more(console_t *c)
{
    const size_t n = sizeof(k_lines) / sizeof(k_lines[0]);
    if (c->more_i >= n) {
        return true;
    }
    con_line_t l;
    cl_init(&l);
    k_lines[c->more_i++](c, &l);
    (void)con_emit(c, &l);
    return c->more_i >= n;
}

int cmd_status(console_t *c, int argc, char **argv)
{
    (void)argc;
    (void)argv;
    if (c->app == NULL) {
        return con_error(c, "status: no application", NULL, NULL);
    }
    con_continue(c, status_more, 0);
    return IBB_OK;
}
