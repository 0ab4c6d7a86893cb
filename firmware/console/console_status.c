/* `status`: one line per topic, generated across polls. Everything comes from ibb_app_t. */
#include <string.h>

#include "app/app.h"
#include "console/console_int.h"
#include "hal/err.h"

bool con_cal_is_identity(const ibb_triad_cal_t *t)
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

__attribute__((noinline)) static const char *found(bool ok)
{
    return ok ? "found" : "NOT FOUND";
}

static void line_fw(console_t *c, con_line_t *l)
{
    const ibb_app_t *a = c->app;
    cl_fmt(l, "firmware: ibb " IBB_FW_VERSION "  board: %s  device: ",
           a->board != NULL && a->board->name != NULL ? a->board->name : "?");
    cl_strn(l, a->cfg.device_id, sizeof(a->cfg.device_id));
    cl_fmt(l, "%s  reset cause: %s", a->cfg.device_id[0] == '\0' ? "(none)" : "",
           c->hooks.reset_cause != NULL ? c->hooks.reset_cause : "unknown");
}

static void line_epochs(console_t *c, con_line_t *l)
{
    const ibb_app_t *a = c->app;
    cl_fmt(l, "epochs: %u  missed: %u  rate: ", a->stats.epochs, a->stats.missed_epochs);
    if (c->rate_hz > 0.0f) {
        cl_fmt(l, "%1 Hz measured", &c->rate_hz);
    } else {
        cl_str(l, "(measuring)");
    }
    cl_fmt(l, ", %u Hz nominal  clock: ", a->cfg.epoch_hz);
    seconds(l, c->now_us, 3);
}

static void line_accel(console_t *c, con_line_t *l)
{
    static const uint8_t g[] = {2, 4, 8, 16};
    const ibb_app_t *a = c->app;
    cl_fmt(l, "accel: LSM303DLHC %s  +-%u g @ %u Hz  errors: %u  stale: %u  clipped: %u", found(a->lsm.accel_ready),
           (unsigned)a->cfg.accel_fs < 4u ? g[a->cfg.accel_fs] : 0u, a->cfg.accel_odr_hz, a->stats.accel_errors,
           a->stats.accel_stale, a->stats.clipped_accel_samples);
}

/* The magnetometer is a separate part of the same package: it can be missing on its own. */
static void line_mag(console_t *c, con_line_t *l)
{
    const ibb_app_t *a = c->app;
    const float odr_hz = (float)a->cfg.mag_odr_dhz * 0.1f;
    cl_fmt(l, "mag: LSM303DLHC %s  gain %u @ %1 Hz  errors: %u  stale: %u", found(a->lsm.mag_ready),
           (unsigned)a->cfg.mag_gain, &odr_hz, a->stats.mag_errors, a->stats.mag_stale);
}

static void line_gyro(console_t *c, con_line_t *l)
{
    static const uint16_t d[] = {250, 500, 2000};
    const ibb_app_t *a = c->app;
    cl_fmt(l, "gyro: L3GD20 %s  %u dps @ %u Hz  errors: %u  stale: %u", found(a->gyro.ready),
           (unsigned)a->cfg.gyro_fs < 3u ? d[a->cfg.gyro_fs] : 0u, a->cfg.gyro_odr_hz, a->stats.gyro_errors,
           a->stats.gyro_stale);
}

static void line_gnss(console_t *c, con_line_t *l)
{
    const ibb_app_t *a = c->app;
    cl_fmt(l, "gnss: %s  sentences: %u  rejected: %u  fixes used: %u  errors: %u",
           a->gnss.sentences > 0u ? "receiver talking" : "NO DATA", a->gnss.sentences, a->gnss.rejected,
           a->stats.gnss_fixes, a->stats.gnss_errors);
}

static void line_fix(console_t *c, con_line_t *l)
{
    const ibb_app_t *a = c->app;
    cl_str(l, "fix: ");
    if (!a->nav.have_fix) {
        cl_str(l, "none yet");
    } else {
        const gnss_fix_t *f = &a->nav.last_fix;
        cl_fmt(l, "quality %u, %u satellites", f->fix_quality, f->num_sv);
        if (f->hdop_valid) {
            cl_fmt(l, ", hdop %1", &f->hdop);
        }
        const float age_s =
            c->now_us >= a->nav.last_fix_us ? (float)((c->now_us - a->nav.last_fix_us) / 1000u) * 1e-3f : 0.0f;
        cl_fmt(l, ", %1 s ago", &age_s);
    }
    cl_fmt(l, "  navigation: %s", nav_state_str(a->last_nav.state));
    if (a->last_nav.state != NAV_STATE_NONE) {
        cl_fmt(l, " (sigma_h %1 m, speed %2 m/s)", &a->last_nav.sigma_h_m, &a->last_nav.speed_mps);
    }
}

static const char *cal_word(const ibb_triad_cal_t *t)
{
    return con_cal_is_identity(t) ? "identity" : "calibrated";
}

static void line_cal(console_t *c, con_line_t *l)
{
    const ibb_app_t *a = c->app;
    cl_fmt(l, "calibration: id %u  accel %s, gyro %s, mag %s", a->cfg.cal_id, cal_word(&a->cfg.cal_accel),
           cal_word(&a->cfg.cal_gyro), cal_word(&a->cfg.cal_mag));
}

static void line_events(console_t *c, con_line_t *l)
{
    const ibb_app_t *a = c->app;
    cl_fmt(l, "events since boot: %u  trigger: %s", a->stats.events,
           a->deltav.phase == DELTAV_IDLE ? "idle" : a->deltav.phase == DELTAV_ARMED ? "armed" : "TRIGGERED");
}

static void line_console(console_t *c, con_line_t *l)
{
    cl_fmt(l, "console: %s%s  raw stream: %s  lines: %u  errors: %u  dropped: %u",
           c->authed ? "authenticated" : "not authenticated", c->now_us < c->locked_until_us ? " (auth locked out)" : "",
           c->app->cfg.stream_raw_log ? "on" : "off", c->lines, c->errors, c->text_dropped);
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
        return con_err(c, "status: no application");
    }
    con_continue(c, status_more, 0);
    return IBB_OK;
}
