/*
 * The parameter table behind `params`, `params get NAME`, `params set NAME VALUE`.
 * Each entry has a range (and, for sensor ranges, the set of values the chip supports), whether
 * changing it needs authentication, and an apply function that refuses a change that cannot be
 * made now (an event being measured, the raw stream running). Values live in the application's
 * configuration in RAM: they are not persisted across a reboot (docs/console.md).
 */
#include <math.h>
#include <stddef.h>
#include <string.h>

#include "app/app.h"
#include "console/console_int.h"
#include "hal/err.h"

/* ---- delta-V trigger: re-initialised with the new configuration, event numbering kept ---- */

static const char *apply_deltav(ibb_app_t *app, const deltav_config_t *nc)
{
    if (app->deltav.phase != DELTAV_IDLE) {
        return "busy: measuring a collision pulse; retry in a second";
    }
    const deltav_t old = app->deltav;
    if (deltav_init(&app->deltav, nc) != IBB_OK) {
        app->deltav = old;
        return "rejected: window longer than the ring, or t0 window above the trigger window";
    }
    app->deltav.events = old.events;
    app->deltav.crashes = old.crashes;
    app->deltav.last_t0_us = old.last_t0_us;
    app->deltav.have_prev = old.have_prev;
    app->cfg.deltav = *nc;
    return NULL;
}

/* The delta-V parameters are float fields of deltav_config_t: one getter and one setter through
 * the field's offset (console_param_t.dv_off) instead of a pair of functions per field. */
#define DV(field) ((uint8_t)offsetof(deltav_config_t, field))

static float dv_get(const ibb_app_t *app, const console_param_t *p)
{
    float v;
    memcpy(&v, (const uint8_t *)&app->cfg.deltav + p->dv_off, sizeof(v));
    return v;
}

static const char *dv_set(ibb_app_t *app, const console_param_t *p, float v)
{
    deltav_config_t nc = app->cfg.deltav;
    memcpy((uint8_t *)&nc + p->dv_off, &v, sizeof(v));
    return apply_deltav(app, &nc);
}

/* ---- navigation output rate ---- */

static float get_track_hz(const ibb_app_t *app)
{
    return app->cfg.nav_output_decim != 0u ? (float)app->cfg.epoch_hz / (float)app->cfg.nav_output_decim : 0.0f;
}

static const char *set_track_hz(ibb_app_t *app, console_t *c, float v)
{
    (void)c;
    const float d = (float)app->cfg.epoch_hz / v + 0.5f; /* rounded by the truncation below */
    if (!(d >= 1.0f && d < 65536.0f)) {
        return "not reachable from the epoch rate";
    }
    app->cfg.nav_output_decim = (uint16_t)d;
    return NULL;
}

/* ---- sensor ranges: the chip is re-configured at once (a few bus transactions, once) ---- */

static const uint16_t k_accel_g[] = {2, 4, 8, 16};
static const uint16_t k_gyro_dps[] = {250, 500, 2000};

static float get_accel_range(const ibb_app_t *app)
{
    static const float g[] = {2.0f, 4.0f, 8.0f, 16.0f};
    return (unsigned)app->cfg.accel_fs < 4u ? g[app->cfg.accel_fs] : 0.0f;
}

static const char *set_accel_range(ibb_app_t *app, console_t *c, float v)
{
    if (c->streaming || app->cfg.stream_raw_log) {
        return "stop the raw log first: its header states the range";
    }
    lsm303_accel_fs_t fs;
    if (lsm303dlhc_accel_fs_from_g((unsigned)v, &fs) != IBB_OK) {
        return "the LSM303DLHC has 2, 4, 8 and 16 g";
    }
    const lsm303_accel_fs_t old = app->lsm_cfg.accel_fs;
    app->lsm_cfg.accel_fs = fs;
    uint8_t ids[2];
    if (lsm303dlhc_init(&app->lsm, &app->lsm_cfg, ids) != IBB_OK) {
        app->lsm_cfg.accel_fs = old;
        (void)lsm303dlhc_init(&app->lsm, &app->lsm_cfg, ids);
        return "the accelerometer refused the range (previous one restored)";
    }
    app->cfg.accel_fs = fs;
    return NULL;
}

static float get_gyro_range(const ibb_app_t *app)
{
    static const float d[] = {250.0f, 500.0f, 2000.0f};
    return (unsigned)app->cfg.gyro_fs < 3u ? d[app->cfg.gyro_fs] : 0.0f;
}

static const char *set_gyro_range(ibb_app_t *app, console_t *c, float v)
{
    if (c->streaming || app->cfg.stream_raw_log) {
        return "stop the raw log first: its header states the range";
    }
    l3gd20_fs_t fs;
    if (l3gd20_fs_from_dps((unsigned)v, &fs) != IBB_OK) {
        return "the L3GD20 has 250, 500 and 2000 dps";
    }
    const l3gd20_fs_t old = app->gyro_cfg.fs;
    app->gyro_cfg.fs = fs;
    uint8_t id;
    if (l3gd20_init(&app->gyro, &app->gyro_cfg, &id) != IBB_OK) {
        app->gyro_cfg.fs = old;
        (void)l3gd20_init(&app->gyro, &app->gyro_cfg, &id);
        return "the gyroscope refused the range (previous one restored)";
    }
    app->cfg.gyro_fs = fs;
    return NULL;
}

static const console_param_t k_params[] = {
    {"trigger_kmh", "km/h", "delta-V trigger threshold", 2.0f, 50.0f,
     NULL, NULL, NULL, 2, false, true, 0, DV(trigger_kmh)},
    {"trigger_window_ms", "ms", "trigger window (Part 563: 150)", 20.0f, 300.0f,
     NULL, NULL, NULL, 0, false, true, 0, DV(trigger_window_ms)},
    {"t0_kmh", "km/h", "time zero delta-V", 0.1f, 5.0f,
     NULL, NULL, NULL, 2, false, true, 0, DV(t0_kmh)},
    {"t0_window_ms", "ms", "t0 and end window (Part 563: 20)", 5.0f, 100.0f,
     NULL, NULL, NULL, 0, false, true, 0, DV(t0_window_ms)},
    {"end_kmh", "km/h", "end of event delta-V", 0.1f, 5.0f,
     NULL, NULL, NULL, 2, false, true, 0, DV(end_kmh)},
    {"max_event_ms", "ms", "longest event", 100.0f, 1000.0f,
     NULL, NULL, NULL, 0, false, true, 0, DV(max_event_ms)},
    {"multi_event_s", "s", "one crash within this", 0.5f, 60.0f,
     NULL, NULL, NULL, 1, false, true, 0, DV(multi_event_s)},
    {"accel_range_g", "g", "accelerometer full scale", 2.0f, 16.0f,
     k_accel_g, get_accel_range, set_accel_range, 0, true, true, (uint8_t)(sizeof(k_accel_g) / sizeof(k_accel_g[0])), 0},
    {"gyro_range_dps", "dps", "gyroscope full scale", 250.0f, 2000.0f,
     k_gyro_dps, get_gyro_range, set_gyro_range, 0, true, true, (uint8_t)(sizeof(k_gyro_dps) / sizeof(k_gyro_dps[0])), 0},
    {"track_hz", "Hz", "track rate (epoch rate / N)", 0.1f, 200.0f,
     NULL, get_track_hz, set_track_hz, 2, false, false, 0, 0},
};

const console_param_t *console_params(size_t *n)
{
    *n = sizeof(k_params) / sizeof(k_params[0]);
    return k_params;
}

const console_param_t *console_param_find(const char *name)
{
    for (size_t i = 0; i < sizeof(k_params) / sizeof(k_params[0]); i++) {
        if (strcmp(k_params[i].name, name) == 0) {
            return &k_params[i];
        }
    }
    return NULL;
}

static void param_line(con_line_t *l, const ibb_app_t *app, const console_param_t *p)
{
    cl_fmt(l, "%s = ", p->name);
    cl_fix(l, p->get != NULL ? p->get(app) : dv_get(app, p), p->decimals);
    cl_fmt(l, " %s", p->unit);
}

static void range_text(con_line_t *l, const console_param_t *p)
{
    if (p->choices != NULL) {
        cl_str(l, "one of");
        for (uint8_t i = 0; i < p->n_choices; i++) {
            cl_str(l, i == 0u ? " " : ", ");
            cl_u32(l, p->choices[i]);
        }
    } else {
        cl_fix(l, p->min, p->decimals);
        cl_str(l, " .. ");
        cl_fix(l, p->max, p->decimals);
    }
    cl_char(l, ' ');
    cl_str(l, p->unit);
}

static bool params_more(console_t *c)
{
    size_t n;
    const console_param_t *t = console_params(&n);
    if (c->more_i >= n) {
        return true;
    }
    const console_param_t *p = &t[c->more_i++];
    con_line_t l;
    cl_init(&l);
    cl_str(&l, "  ");
    param_line(&l, c->app, p);
    cl_pad(&l, 34);
    cl_str(&l, " [");
    range_text(&l, p);
    cl_fmt(&l, "%s] %s", p->needs_auth ? "; set needs auth" : "", p->help);
    (void)con_emit(c, &l);
    return c->more_i >= n;
}

int cmd_params(console_t *c, int argc, char **argv)
{
    (void)argc;
    (void)argv;
    if (c->app == NULL) {
        return con_err(c, "params: no application");
    }
    con_continue(c, params_more, 0);
    return IBB_OK;
}

static const console_param_t *lookup(console_t *c, const char *name)
{
    const console_param_t *p = console_param_find(name);
    if (p == NULL) {
        (void)con_err(c, "params: no parameter '%s' (params lists them)", name);
    }
    return p;
}

int cmd_params_get(console_t *c, int argc, char **argv)
{
    (void)argc;
    if (c->app == NULL) {
        return con_err(c, "params: no application");
    }
    const console_param_t *p = lookup(c, argv[0]);
    if (p == NULL) {
        return IBB_EINVAL;
    }
    con_line_t l;
    cl_init(&l);
    param_line(&l, c->app, p);
    return con_emit(c, &l);
}

int cmd_params_set(console_t *c, int argc, char **argv)
{
    (void)argc;
    if (c->app == NULL) {
        return con_err(c, "params: no application");
    }
    const console_param_t *p = lookup(c, argv[0]);
    if (p == NULL) {
        return IBB_EINVAL;
    }
    if (p->needs_auth && !c->authed) {
        return con_err(c, "'%s%s' needs authentication: run auth first (help auth)", "params set ", p->name);
    }
    float v;
    const int rc = console_parse_float(argv[1], &v);
    con_line_t l;
    cl_init(&l);
    cl_fmt(&l, "error: params set %s: ", p->name);
    if (rc != IBB_OK) {
        cl_str(&l, "'");
        cl_strn(&l, argv[1], 24);
        cl_str(&l, "' is not a number");
    } else if (p->integer && fabsf(v) < 8388608.0f && (float)(int32_t)v != v) {
        /* (below 2^23 a float with a fraction; above, every float is whole; no floorf: the console
         * was its only user) */
        cl_str(&l, "expected a whole number");
    } else if (!(v >= p->min && v <= p->max)) {
        cl_str(&l, "out of range (");
        range_text(&l, p);
        cl_char(&l, ')');
    } else {
        bool ok = p->choices == NULL;
        for (uint8_t i = 0; p->choices != NULL && i < p->n_choices; i++) {
            ok = ok || (float)p->choices[i] == v;
        }
        if (!ok) {
            cl_str(&l, "not supported (");
            range_text(&l, p);
            cl_char(&l, ')');
        } else {
            const char *why = p->set != NULL ? p->set(c->app, c, v) : dv_set(c->app, p, v);
            if (why == NULL) {
                cl_init(&l);
                cl_str(&l, "ok: ");
                param_line(&l, c->app, p);
                return con_emit(c, &l);
            }
            cl_str(&l, why);
        }
    }
    (void)con_emit(c, &l);
    c->errors++;
    return IBB_EINVAL;
}
