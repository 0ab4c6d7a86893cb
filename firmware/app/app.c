/*
 * The firmware main loop body (see app.h). The order inside an epoch:
 *   1. epoch bookkeeping (missed epochs from the monotonic clock),
 *   2. sensor reads through the drivers (raw counts),
 *   3. GNSS bytes drained from the UART and parsed,
 *   4. raw native-log frames (counts and UART bytes, before calibration),
 *   5. counts -> SI -> calibration -> mounting rotation into the vehicle frame,
 *   6. navigation predict / GNSS update,
 *   7. collision detector (delta-V or the paper's rule) on the gravity-compensated acceleration
 *      (no de-noising delay on this path: it sees the calibrated samples of this epoch), event
 *      record capture, and at most one flash operation of the record store (docs/collision.md),
 *   8. outputs.
 */
#include "app/app.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

#include "calib/calib.h"
#include "calib/calib_store.h"
#include "hal/err.h"

#define APP_UART_CHUNK 256u
#define APP_UART_MAX_PER_EPOCH 2048u

static const float k_identity3[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};

void ibb_app_config_default(ibb_app_config_t *cfg)
{
    memset(cfg, 0, sizeof(*cfg));
    cfg->epoch_hz = 200;
    /* +-8 g: a low-speed crash pulse of a few km/h over ~100 ms reaches several g and clips +-2 g
     * (algorithms.md section 4); 4 mg per 12-bit count is still fine for navigation. */
    cfg->accel_fs = LSM303_ACCEL_FS_8G;
    cfg->accel_odr_hz = 400;
    cfg->accel_hr = true;
    cfg->mag_gain = LSM303_MAG_GN_1_3;
    cfg->mag_odr_dhz = 2200;
    cfg->gyro_fs = L3GD20_FS_500DPS;
    cfg->gyro_odr_hz = 380;
    memcpy(cfg->mount_c_vb, k_identity3, sizeof(k_identity3));
    cfg->cal_id = 0;
    calib_identity(&cfg->cal_accel);
    calib_identity(&cfg->cal_gyro);
    calib_identity(&cfg->cal_mag);
    cfg->stream_raw_log = false;
    cfg->nav_output_decim = 20;
    detector_config_default(&cfg->detector, 200.0f);
    cfg->deltav = cfg->detector.deltav;
    recorder_config_default(&cfg->recorder);
    cfg->store_records = true;
    cfg->gnss_configure = true;
    ublox_config_default(&cfg->gnss_cfg);
}

static unsigned accel_fs_g(lsm303_accel_fs_t fs)
{
    static const unsigned g[] = {2, 4, 8, 16};
    return (unsigned)fs < 4u ? g[fs] : 0u;
}

static unsigned gyro_fs_dps(l3gd20_fs_t fs)
{
    static const unsigned d[] = {250, 500, 2000};
    return (unsigned)fs < 3u ? d[fs] : 0u;
}

void ibb_app_log_header(const ibb_app_config_t *cfg, ibb_log_header_t *h)
{
    memset(h, 0, sizeof(*h)); /* every field is set below (ibb_log_header_default's would all be overwritten) */
    const char *v = "ibb " IBB_FW_VERSION;
    for (size_t i = 0; v[i] != '\0' && i < sizeof(h->fw_version) - 1u; i++) {
        h->fw_version[i] = v[i];
    }
    memcpy(h->device_id, cfg->device_id, sizeof(h->device_id));
    h->epoch_hz = cfg->epoch_hz;
    h->accel_fs_g = (uint8_t)accel_fs_g(cfg->accel_fs);
    h->accel_flags = cfg->accel_hr ? 1u : 0u;
    h->accel_odr_hz = cfg->accel_odr_hz;
    h->gyro_fs_dps = (uint16_t)gyro_fs_dps(cfg->gyro_fs);
    h->gyro_odr_hz = cfg->gyro_odr_hz;
    h->mag_gain_code = (uint8_t)cfg->mag_gain;
    h->mag_odr_dhz = cfg->mag_odr_dhz;
    h->flags = IBB_HDR_MAG_PRESENT | IBB_HDR_TEMP_PRESENT | IBB_HDR_GNSS_PRESENT;
    memcpy(h->mount_c_vb, cfg->mount_c_vb, sizeof(h->mount_c_vb));
    h->cal_id = cfg->cal_id;
    h->cal_accel = cfg->cal_accel;
    h->cal_gyro = cfg->cal_gyro;
    h->cal_mag = cfg->cal_mag;
}

int ibb_app_config_from_header(ibb_app_config_t *cfg, const ibb_log_header_t *h)
{
    lsm303_accel_fs_t afs;
    l3gd20_fs_t gfs;
    if (h->epoch_hz == 0 || h->epoch_hz > 1000) {
        return IBB_EINVAL;
    }
    if (lsm303dlhc_accel_fs_from_g(h->accel_fs_g, &afs) != IBB_OK) {
        return IBB_EINVAL;
    }
    if (l3gd20_fs_from_dps(h->gyro_fs_dps, &gfs) != IBB_OK) {
        return IBB_EINVAL;
    }
    if (h->mag_gain_code > 7) {
        return IBB_EINVAL;
    }
    if (calib_check(&h->cal_accel) != IBB_OK || calib_check(&h->cal_gyro) != IBB_OK ||
        calib_check(&h->cal_mag) != IBB_OK) {
        return IBB_EINVAL;
    }
    cfg->epoch_hz = h->epoch_hz;
    cfg->accel_fs = afs;
    cfg->accel_hr = (h->accel_flags & 1u) != 0;
    cfg->accel_odr_hz = h->accel_odr_hz;
    cfg->gyro_fs = gfs;
    cfg->gyro_odr_hz = h->gyro_odr_hz;
    cfg->mag_gain = h->mag_gain_code != 0 ? (lsm303_mag_gain_t)h->mag_gain_code : LSM303_MAG_GN_1_3;
    cfg->mag_odr_dhz = h->mag_odr_dhz;
    memcpy(cfg->mount_c_vb, h->mount_c_vb, sizeof(cfg->mount_c_vb));
    cfg->cal_id = h->cal_id;
    cfg->cal_accel = h->cal_accel;
    cfg->cal_gyro = h->cal_gyro;
    cfg->cal_mag = h->cal_mag;
    memcpy(cfg->device_id, h->device_id, sizeof(cfg->device_id));
    cfg->deltav.epoch_hz = (float)h->epoch_hz;
    cfg->detector.deltav.epoch_hz = (float)h->epoch_hz;
    cfg->detector.paper.epoch_hz = (float)h->epoch_hz;
    cfg->recorder.epoch_hz = h->epoch_hz;
    return IBB_OK;
}

static void diag(const ibb_app_t *app, int err, const char *what)
{
    if (app->sinks.diag != NULL) {
        app->sinks.diag(app->sinks.ctx, err, what);
    }
}

static void emit_frame(ibb_app_t *app, const uint8_t *frame, int len)
{
    if (len > 0 && app->sinks.raw_log != NULL) {
        app->sinks.raw_log(app->sinks.ctx, frame, (size_t)len);
    }
    if (len > 0) {
        console_raw_frame(&app->console, frame, (size_t)len); /* only while `stream raw` is on */
    }
}

/* Event records go to the flash region's start; the last two pages stay for calibration (the
 * STM32 layout: 28 KB events + 4 KB calibration, docs/flashing.md). Mounting only reads. */
static void mount_store(ibb_app_t *app)
{
    const hal_flash_t *f = &app->board->flash;
    if (f->read == NULL || f->program == NULL || f->erase_page == NULL || f->page_size == 0u ||
        f->size < 4u * f->page_size) {
        return;
    }
    store_config_t sc;
    sc.flash = f;
    sc.offset = 0;
    sc.size = (f->size / f->page_size - 2u) * f->page_size;
    sc.chunk_bytes = 32;
    sc.reserve_bytes = RECORD_MAX_BYTES + STORE_HDR + STORE_TRL;
    const int rc = store_mount(&app->store, &sc);
    if (rc != IBB_OK) {
        diag(app, rc, "record: flash store mount failed; records are not kept");
        return;
    }
    app->store_ok = true;
}

/* The record chain (record/record_mac.h) is keyed with the device key once the board's key store
 * has one (console `key provision`); until then records are stored untagged (format 1). Tried only
 * when a record is about to be stored. */
static void key_record_chain(ibb_app_t *app)
{
    const console_hooks_t *h = &app->console.hooks;
    if (app->store.mac.keyed || h->key_load == NULL) {
        return;
    }
    uint8_t key[CONSOLE_KEY_LEN];
    if (h->key_load(h->ctx, key) == IBB_OK) {
        record_mac_set_key(&app->store.mac, key);
    }
    secure_zero(key, sizeof(key));
}

/* A finished (or recovered) record into the store's queue, keyed into the chain first: counted
 * stored and marked queued in the recorder, or counted dropped and released (diagnostic `refused`).
 * The store's result. */
static int store_record(ibb_app_t *app, ibb_record_t *r, const char *refused)
{
    key_record_chain(app);
    const int rc = store_append(&app->store, r);
    if (rc == IBB_OK) {
        app->stats.records_stored++;
        recorder_queued(&app->recorder, r->seq);
    } else {
        app->stats.records_dropped++;
        recorder_committed(&app->recorder); /* dropped: nothing left to keep */
        diag(app, rc, refused);
    }
    return rc;
}

/* The delta-V event being measured after its trigger, as the detector will report it (numbered by
 * detector_number_preview, as the detector will number it), sealed into the recorder each epoch so a reset
 * before its end keeps what was measured (recorder_progress). */
static void retain_progress(ibb_app_t *app)
{
    const detector_t *d = &app->detector;
    deltav_event_t ev = d->dv->cur;
    deltav_current(d->dv, &ev.dv_lon_kmh, &ev.dv_lat_kmh);
    ev.dv_vert_kmh = d->dv->cum[2];
    ev.mode = DETECTOR_DELTA_V;
    ev.tier = ev.max_dv_kmh >= d->cfg.tier_kmh ? 0u : 1u;
    detector_number_preview(d, &ev);
    recorder_progress(&app->recorder, &ev);
}

/* Collision detection, event capture and the record store, once per epoch (after nav_predict). */
static void collision_epoch(ibb_app_t *app, const ibb_log_imu_t *rec, uint64_t now_us, const float lin[3],
                            const float a_v[3], const float w_v[3])
{
    recorder_epoch(&app->recorder, rec, lin[0], w_v[2], &app->last_nav);
    detector_input_t in;
    memcpy(in.lin_acc_mps2, lin, sizeof(in.lin_acc_mps2));
    in.t_us = now_us;
    in.specific_force_mps2 = sqrtf(a_v[0] * a_v[0] + a_v[1] * a_v[1] + a_v[2] * a_v[2]);
    in.yaw_rate_rads = w_v[2];
    in.speed_mps = app->last_nav.speed_mps;
    in.clipped = (rec->flags & IBB_IMU_ACCEL_CLIP) != 0;
    detector_status_t st;
    deltav_event_t ev;
    const int done = detector_update(&app->detector, &in, &st, &ev);
    if (st.t0_now) {
        nav_get_output(&app->nav, now_us, &app->nav_at_t0); /* position at time zero */
        recorder_t0(&app->recorder, &app->nav_at_t0);
    }
    nav_hold_gravity(&app->nav, st.measuring);
    if (st.triggered_now) {
        const hal_gpio_t *g = &app->board->gpio;
        if (g->write != NULL) {
            (void)g->write(g->ctx, HAL_LINE_LED_EVENT, 1);
        }
    }
    if (done == 1) {
        app->stats.events++;
        if (app->sinks.event != NULL) {
            app->sinks.event(app->sinks.ctx, &ev, &app->nav_at_t0);
        }
        recorder_event(&app->recorder, &ev, &app->nav_at_t0);
    } else if (app->detector.cfg.mode == DETECTOR_DELTA_V && app->detector.dv->phase == DELTAV_TRIGGERED &&
               !app->detector.veto_cur) {
        retain_progress(app);
    }
    /* The store queues one record; a record finished while the previous one is still being
     * written waits in the recorder (taken in a later epoch). */
    ibb_record_t *r = (app->store_ok && !store_can_append(&app->store)) ? NULL : recorder_take(&app->recorder);
    if (r != NULL && app->store_ok) {
        (void)store_record(app, r, "record: store queue full, record dropped");
    } else if (r != NULL) {
        recorder_committed(&app->recorder); /* no store: the record goes to the sink only */
    }
    if (r != NULL && app->sinks.record != NULL) {
        app->sinks.record(app->sinks.ctx, r);
    }
    if (!app->store_ok) {
        return;
    }
    app->quiet_epochs = (st.measuring || done == 1) ? 0u : app->quiet_epochs + 1u;
    /* One flash operation at most; erases only after 5 s without collision activity. */
    const int rc = store_step(&app->store, app->quiet_epochs >= 5u * app->cfg.epoch_hz);
    if (rc < 0 && rc != app->store_last_err) {
        diag(app, rc, rc == IBB_ENOSPC ? "record: event store full, record not kept (earlier records are locked)"
                                       : "record: flash operation failed");
    }
    if (rc < 0) {
        app->store_last_err = rc;
    }
    if (app->recorder.retain.state == RECORDER_RETAIN_QUEUED && store_idle(&app->store)) {
        recorder_committed(&app->recorder); /* in flash (or dropped by a full store) */
    }
}

/* Boot: a configuration without a calibration (cal_id 0, e.g. the firmware defaults) takes the
 * one stored in flash (calib/calib_store.h, written by the console's `cal save`), so samples are
 * corrected with it and the native log header carries it. A log replay sets cal_id from its
 * header, and the host board's flash starts blank. */
static void load_stored_calibration(ibb_app_t *app)
{
    const hal_flash_t *f = &app->board->flash;
    if (app->cfg.cal_id != 0u || f->read == NULL) {
        return;
    }
    calib_record_t rec;
    const int rc = calib_store_load(f, calib_store_default_offset(f), &rec, NULL, NULL);
    if (rc == IBB_OK) {
        app->cfg.cal_id = rec.cal_id;
        app->cfg.cal_accel = rec.accel;
        app->cfg.cal_gyro = rec.gyro;
        app->cfg.cal_mag = rec.mag;
    } else if (rc != IBB_ENOENT && rc != IBB_EINVAL) {
        diag(app, rc, "calib: stored calibration unreadable; identity in use");
    }
}

/* The recorder's configuration of this boot (at init, and again at a recovery: not kept in RAM). */
static void recorder_config(const ibb_app_t *app, recorder_config_t *rcfg)
{
    *rcfg = app->cfg.recorder;
    rcfg->epoch_hz = app->cfg.epoch_hz;
    rcfg->accel_mps2_per_count = app->lsm.accel_mps2_per_count;
    rcfg->gyro_rads_per_count = app->gyro.rads_per_count;
    const char *fw = "ibb " IBB_FW_VERSION;
    memset(rcfg->fw_version, 0, sizeof(rcfg->fw_version));
    for (size_t i = 0; fw[i] != '\0' && i < sizeof(rcfg->fw_version) - 1u; i++) {
        rcfg->fw_version[i] = fw[i];
    }
    rcfg->cal_id = app->cfg.cal_id;
}

int ibb_app_init(ibb_app_t *app, const hal_board_t *board, const ibb_app_config_t *cfg,
                 const ibb_app_sinks_t *sinks)
{
    /* An event kept over a reset (recorder.h) is kept only when the board asks for it and its seal
     * is right; everything else starts from zero as always. */
    const int retained = cfg->recover_event ? recorder_retained_check(&app->recorder) : 1;
    if (retained == IBB_OK) {
        uint8_t *b = (uint8_t *)app;
        const size_t off = offsetof(ibb_app_t, recorder), end = off + sizeof(app->recorder);
        memset(b, 0, off);
        memset(b + end, 0, sizeof(*app) - end);
    } else {
        memset(app, 0, sizeof(*app));
    }
    app->board = board;
    app->cfg = *cfg;
    if (sinks != NULL) {
        app->sinks = *sinks;
    }
    app->stats.retained = (int8_t)retained;
    if (retained == IBB_EBADMSG) {
        diag(app, retained, "record: retained RAM fails its CRC: refused");
    } else if (retained == IBB_ENOTSUP) {
        diag(app, retained, "record: retained RAM is of another firmware layout");
    }
    load_stored_calibration(app);
    console_init(&app->console, app, &board->console);
    if (cfg->epoch_hz == 0 || cfg->nav_output_decim == 0) {
        return IBB_EINVAL;
    }
    app->lsm_cfg.bus = &board->i2c;
    app->lsm_cfg.accel_fs = cfg->accel_fs;
    app->lsm_cfg.accel_odr_hz = cfg->accel_odr_hz;
    app->lsm_cfg.accel_hr = cfg->accel_hr;
    app->lsm_cfg.mag_gain = cfg->mag_gain;
    app->lsm_cfg.mag_odr_dhz = cfg->mag_odr_dhz;
    app->lsm_cfg.temp_enable = true;
    app->gyro_cfg.bus = &board->spi_gyro;
    app->gyro_cfg.fs = cfg->gyro_fs;
    app->gyro_cfg.odr_hz = cfg->gyro_odr_hz;
    app->gyro_cfg.use_fifo = false;

    int first_err = IBB_OK;
    uint8_t ids[2] = {0, 0};
    int rc = lsm303dlhc_init(&app->lsm, &app->lsm_cfg, ids);
    if (rc != IBB_OK) {
        /* the two parts are independent (drivers/lsm303dlhc.h): say which one is missing */
        if (!app->lsm.accel_ready) {
            app->stats.parts_missing |= IBB_APP_MISSING_ACCEL;
            diag(app, rc, ids[0] != 0x33u ? "lsm303dlhc: accelerometer identity mismatch (expected 0x33): no collision "
                                            "detection"
                                          : "lsm303dlhc: accelerometer init failed");
        }
        if (!app->lsm.mag_ready) {
            app->stats.parts_missing |= IBB_APP_MISSING_MAG;
            diag(app, rc, ids[1] != 0x3Cu ? "lsm303dlhc: magnetometer identity mismatch (expected 0x3C); the accelerometer "
                                            "is kept"
                                          : "lsm303dlhc: magnetometer init failed");
        }
        first_err = rc;
    }
    uint8_t gid = 0;
    rc = l3gd20_init(&app->gyro, &app->gyro_cfg, &gid);
    if (rc != IBB_OK) {
        app->stats.parts_missing |= IBB_APP_MISSING_GYRO;
        diag(app, rc, rc == IBB_ENODEV ? "l3gd20: identity mismatch (expected 0xD4): no gyro; collisions on the "
                                         "accelerometer alone"
                                       : "l3gd20: init failed");
        if (first_err == IBB_OK) {
            first_err = rc;
        }
    }
    /* one magnetometer sample lasts epoch_hz / ODR epochs; one more is allowed for the phase */
    {
        const uint32_t odr_dhz = cfg->mag_odr_dhz != 0u ? cfg->mag_odr_dhz : 1u;
        const uint32_t per = ((uint32_t)cfg->epoch_hz * 10u + odr_dhz - 1u) / odr_dhz;
        app->mag_max_epochs = (uint16_t)(per + 1u > 0xFFFFu ? 0xFFFFu : per + 1u);
    }
    ublox_init(&app->gnss, &board->gnss);
    app->gnss_cfg_reported = IBB_ENOENT;
    if (cfg->gnss_configure && board->gnss.write != NULL) {
        rc = ublox_configure_start(&app->gnss, &cfg->gnss_cfg, board->clock.now_us(board->clock.ctx));
        if (rc != IBB_OK) {
            diag(app, rc, "gnss: bad start-up configuration");
        }
    }
    nav_init(&app->nav);
    detector_config_t dcfg = cfg->detector;
    dcfg.deltav = cfg->deltav;
    rc = detector_init(&app->detector, &dcfg, &app->deltav);
    if (rc != IBB_OK) {
        diag(app, rc, "collision: bad detector configuration");
        return rc;
    }
    recorder_config_t rcfg;
    recorder_config(app, &rcfg);
    if (retained == IBB_OK) {
        rc = recorder_config_check(&rcfg); /* the retained event waits for ibb_app_recover() */
        app->recover_pending = rc == IBB_OK;
    } else {
        rc = recorder_init(&app->recorder, &rcfg);
    }
    if (rc != IBB_OK) {
        diag(app, rc, "record: bad recorder configuration");
        return rc;
    }
    if (cfg->store_records) {
        mount_store(app);
    }
    return first_err;
}

/* The retained event (ibb_app_recover, or the first epoch when the board did not call it). wait:
 * program it into flash now (boot time), else leave it queued for the epochs' store_step. */
#define APP_RECOVER_MAX_STEPS 4096u

static int recover_event(ibb_app_t *app, uint8_t reset_cause, bool wait)
{
    if (!app->recover_pending) {
        return 0;
    }
    app->recover_pending = false;
    uint32_t queued_seq = 0;
    recorder_config_t rcfg;
    recorder_config(app, &rcfg);
    ibb_record_t *r = recorder_recover(&app->recorder, &rcfg, reset_cause, &queued_seq);
    if (r != NULL && queued_seq != 0u && app->store_ok && store_has_seq(&app->store, queued_seq)) {
        r = NULL; /* it reached flash before the reset */
    }
    (void)recorder_restart(&app->recorder, &rcfg); /* the config was checked at init */
    if (r == NULL) {
        recorder_committed(&app->recorder);
        return 0;
    }
    app->stats.records_recovered++;
    int ret = 1;
    if (!app->store_ok) {
        if (app->sinks.record != NULL) {
            app->sinks.record(app->sinks.ctx, r);
        }
        recorder_committed(&app->recorder);
        diag(app, IBB_OK, "record: event cut by a reset recovered (no store: not kept)");
        return ret;
    }
    int rc = store_record(app, r, "record: recovered event refused by the store");
    if (rc != IBB_OK) {
        return rc;
    }
    if (app->sinks.record != NULL) {
        app->sinks.record(app->sinks.ctx, r); /* as in collision_epoch: after the store set its seq */
    }
    diag(app, IBB_OK, "record: event cut by a reset recovered, stored flagged recovered");
    for (uint32_t k = 0; wait && k < APP_RECOVER_MAX_STEPS && !store_idle(&app->store); k++) {
        rc = store_step(&app->store, true);
        if (rc < 0) {
            diag(app, rc, "record: writing the recovered event failed");
            ret = rc;
            break;
        }
    }
    if (store_idle(&app->store)) {
        recorder_committed(&app->recorder);
    }
    return ret;
}

int ibb_app_recover(ibb_app_t *app, uint8_t reset_cause)
{
    return recover_event(app, reset_cause, true);
}

/* The collision path's input: the navigator's gravity-compensated acceleration when it took this
 * epoch's sample; with the gyro missing the navigator skips the sample, so the accelerometer alone
 * is compensated with its own slow gravity estimate (a first-order low-pass, 2 s as the
 * navigator's before alignment), frozen while a pulse is measured; with no accelerometer there
 * is no acceleration to integrate (0: no event can be detected). */
#define APP_GRAVITY_TAU_S 2.0f

static void collision_input(ibb_app_t *app, bool accel_valid, bool gyro_valid, const float a_v[3], float lin[3])
{
    if (!accel_valid) {
        lin[0] = lin[1] = lin[2] = 0.0f;
        return;
    }
    const float dt_s = 1.0f / (float)app->cfg.epoch_hz;
    if (!app->g_fb_init) {
        memcpy(app->g_fb_mps2, a_v, sizeof(app->g_fb_mps2));
        app->g_fb_init = true;
    } else if (app->detector.dv->phase == DELTAV_IDLE) {
        const float k = dt_s / (APP_GRAVITY_TAU_S + dt_s);
        for (int i = 0; i < 3; i++) {
            app->g_fb_mps2[i] += k * (a_v[i] - app->g_fb_mps2[i]);
        }
    }
    if (gyro_valid) {
        nav_linear_accel(&app->nav, lin);
        return;
    }
    for (int i = 0; i < 3; i++) {
        lin[i] = a_v[i] - app->g_fb_mps2[i];
    }
}

static void rotate(const float c[9], const float in[3], float out[3])
{
    for (int r = 0; r < 3; r++) {
        out[r] = c[3 * r] * in[0] + c[3 * r + 1] * in[1] + c[3 * r + 2] * in[2];
    }
}

static void poll_gnss(ibb_app_t *app, uint64_t now_us)
{
    const hal_uart_t *u = &app->board->gnss;
    if (u->read == NULL) {
        return;
    }
    uint8_t buf[APP_UART_CHUNK];
    size_t total = 0;
    while (total < APP_UART_MAX_PER_EPOCH) {
        int n = u->read(u->ctx, buf, sizeof(buf));
        if (n < 0) {
            app->stats.gnss_errors++;
            diag(app, n, "gnss: uart read failed");
            return;
        }
        if (n == 0) {
            break;
        }
        total += (size_t)n;
        if (app->cfg.stream_raw_log) {
            uint8_t frame[APP_UART_CHUNK + 8u + IBB_LOG_FRAME_OVERHEAD];
            emit_frame(app, frame, ibb_log_encode_uart(now_us, buf, (size_t)n, frame, sizeof(frame)));
        }
        gnss_fix_t fix;
        if (ublox_feed(&app->gnss, buf, (size_t)n, now_us, &fix) == 1) {
            if (nav_gnss_update(&app->nav, &fix) == IBB_OK) {
                app->stats.gnss_fixes++;
            }
        }
    }
    if (total == 0) {
        /* start-up step timeouts, and an epoch whose last sentences were lost is closed once the
         * line has been quiet (drivers/ublox.h UBLOX_QUIET_CLOSE_US) */
        gnss_fix_t fix;
        if (ublox_feed(&app->gnss, NULL, 0, now_us, &fix) == 1 && nav_gnss_update(&app->nav, &fix) == IBB_OK) {
            app->stats.gnss_fixes++;
        }
    }
    const int st = ublox_configure_status(&app->gnss);
    if (st != app->gnss_cfg_reported && st != IBB_EBUSY) {
        app->gnss_cfg_reported = st;
        if (st == IBB_OK) {
            diag(app, IBB_OK, "gnss: receiver configured (baud, rate, messages acknowledged)");
        } else if (st != IBB_ENOENT) {
            diag(app, st, st == IBB_ENAK ? "gnss: receiver refused a configuration step (ACK-NAK)"
                                         : "gnss: receiver never acknowledged the start-up sequence");
        }
    }
}

int ibb_app_epoch(ibb_app_t *app)
{
    const hal_clock_t *clk = &app->board->clock;
    const uint64_t now_us = clk->now_us(clk->ctx);
    const uint64_t period_us = 1000000u / app->cfg.epoch_hz;
    int ret = IBB_OK;
    if (app->recover_pending) {
        (void)recover_event(app, RECORD_RESET_UNKNOWN, false); /* queued: no flash wait here */
    }

    if (app->started && now_us > app->last_epoch_us + period_us + period_us / 2u) {
        /* rounded: with the wake-up jitter of a real loop a gap of two periods is often a few us
         * short, and truncating counted half of the single missed epochs as none */
        app->stats.missed_epochs += (uint32_t)((now_us - app->last_epoch_us + period_us / 2u) / period_us) - 1u;
    }
    app->started = true;
    app->last_epoch_us = now_us;
    app->stats.epochs++;

    ibb_log_imu_t rec;
    memset(&rec, 0, sizeof(rec));
    rec.t_us = now_us;
    rec.seq = app->seq++;

    uint16_t flags = 0; /* rec.flags, gathered in a register */
    lsm303dlhc_sample_t ls;
    memset(&ls, 0, sizeof(ls));
    int rc = lsm303dlhc_read(&app->lsm, &ls);
    if (rc != IBB_OK) {
        ret = rc;
        diag(app, rc, "lsm303dlhc: read failed");
    }
    /* The driver flags each part: a failed magnetometer must not cost the accelerometer sample. */
    const bool accel_ok = !(ls.flags & LSM303_F_ACCEL_ERR) && (rc == IBB_OK || (ls.flags & LSM303_F_MAG_ERR));
    const bool mag_ok = !(ls.flags & LSM303_F_MAG_ERR) && (rc == IBB_OK || (ls.flags & LSM303_F_ACCEL_ERR));
    if (!accel_ok) {
        app->stats.accel_errors++;
        flags |= IBB_IMU_ACCEL_ERR;
    } else {
        memcpy(rec.accel, ls.accel_raw, sizeof(rec.accel));
        if (ls.flags & LSM303_F_ACCEL_NEW) {
            flags |= IBB_IMU_ACCEL_NEW;
        } else {
            app->stats.accel_stale++;
        }
        if (ls.flags & LSM303_F_ACCEL_CLIP) {
            flags |= IBB_IMU_ACCEL_CLIP;
            app->stats.clipped_accel_samples++;
        }
    }
    if (!mag_ok) {
        app->stats.mag_errors++;
        flags |= IBB_IMU_MAG_ERR;
    } else {
        memcpy(rec.mag, ls.mag_raw, sizeof(rec.mag));
        if (ls.flags & LSM303_F_MAG_NEW) {
            flags |= IBB_IMU_MAG_NEW;
            app->mag_epochs_since_new = 0;
            app->mag_frozen = false;
        } else if (++app->mag_epochs_since_new > app->mag_max_epochs) {
            /* no new sample for longer than its ODR allows: a frozen magnetometer */
            app->stats.mag_stale++;
            if (!app->mag_frozen) {
                app->mag_frozen = true;
                diag(app, IBB_EIO, "lsm303dlhc: magnetometer frozen (no new samples)");
            }
        }
        if (ls.flags & LSM303_F_MAG_CLIP) {
            flags |= IBB_IMU_MAG_CLIP;
        }
    }
    if (ls.flags & LSM303_F_TEMP_VALID) {
        rec.temp = ls.temp_raw;
        flags |= IBB_IMU_TEMP_VALID;
        nav_set_temp_c(&app->nav, (float)ls.temp_raw / 8.0f);
    }

    l3gd20_sample_t gs;
    memset(&gs, 0, sizeof(gs));
    rc = l3gd20_read_latest(&app->gyro, &gs); /* gyro_cfg.use_fifo is false (ibb_app_init) */
    if (rc != IBB_OK) {
        app->stats.gyro_errors++;
        flags |= IBB_IMU_GYRO_ERR;
        diag(app, rc, "l3gd20: read failed");
        if (ret == IBB_OK) {
            ret = rc;
        }
    } else {
        memcpy(rec.gyro, gs.gyro_raw, sizeof(rec.gyro));
        if (gs.flags & L3GD20_F_NEW) {
            flags |= IBB_IMU_GYRO_NEW;
        } else {
            app->stats.gyro_stale++;
        }
        if (gs.flags & L3GD20_F_CLIP) {
            flags |= IBB_IMU_GYRO_CLIP;
        }
    }

    rec.flags = flags;
    if (app->cfg.stream_raw_log) {
        uint8_t frame[IBB_LOG_IMU_LEN + IBB_LOG_FRAME_OVERHEAD];
        emit_frame(app, frame, ibb_log_encode_imu(&rec, frame, sizeof(frame)));
    }

    poll_gnss(app, now_us);

    /* counts -> SI -> calibration -> vehicle frame */
    float a_b[3], w_b[3], a_cal[3], w_cal[3], a_v[3], w_v[3], m_ut[3];
    for (int i = 0; i < 3; i++) {
        a_b[i] = (float)rec.accel[i] * app->lsm.accel_mps2_per_count;
        w_b[i] = (float)rec.gyro[i] * app->gyro.rads_per_count;
        m_ut[i] = (float)rec.mag[i] * app->lsm.mag_ut_per_count[i];
    }
    /* a `cal mag` session's input (ignored otherwise): new samples only (a frozen part repeats its
     * last one), and a clipped field is no magnitude to fit */
    console_sample_mag(&app->console, m_ut,
                       (rec.flags & (IBB_IMU_MAG_ERR | IBB_IMU_MAG_CLIP | IBB_IMU_MAG_NEW)) == IBB_IMU_MAG_NEW);
    console_sample(&app->console, a_b, w_b, (rec.flags & (IBB_IMU_ACCEL_ERR | IBB_IMU_GYRO_ERR)) == 0u);
    calib_apply(&app->cfg.cal_accel, a_b, a_cal);
    calib_apply(&app->cfg.cal_gyro, w_b, w_cal);
    rotate(app->cfg.mount_c_vb, a_cal, a_v);
    rotate(app->cfg.mount_c_vb, w_cal, w_v);

    /* A triad that failed or is missing this epoch goes to the navigator as NaN (never as zeros,
     * which it would integrate as a real rate or force): nav skips the sample, and treats a lasting
     * run of them as "no IMU" (firmware/nav). */
    const bool accel_valid = (rec.flags & IBB_IMU_ACCEL_ERR) == 0u;
    const bool gyro_valid = (rec.flags & IBB_IMU_GYRO_ERR) == 0u;
    /* The collision path takes the same force (NaN without an accelerometer: no free-fall veto
     * either) and a zero rate without a gyro (the paper rule's yaw test cannot fire). */
    float a_nav[3], w_nav[3], w_det[3];
    for (int i = 0; i < 3; i++) {
        a_nav[i] = accel_valid ? a_v[i] : NAN;
        w_nav[i] = gyro_valid ? w_v[i] : NAN;
        w_det[i] = gyro_valid ? w_v[i] : 0.0f;
    }
    if (!accel_valid) {
        app->stats.accel_missing_epochs++;
    }
    if (!gyro_valid) {
        app->stats.gyro_missing_epochs++;
    }
    nav_predict(&app->nav, now_us, a_nav, w_nav);

    float lin[3];
    collision_input(app, accel_valid, gyro_valid, a_v, lin);
    collision_epoch(app, &rec, now_us, lin, a_nav, w_det);

    if (app->stats.epochs % app->cfg.nav_output_decim == 0u) {
        nav_get_output(&app->nav, now_us, &app->last_nav);
        if (app->sinks.nav != NULL) {
            app->sinks.nav(app->sinks.ctx, &app->last_nav);
        }
    }
    console_poll(&app->console, now_us); /* bounded: see console/console.h */
    return ret;
}
