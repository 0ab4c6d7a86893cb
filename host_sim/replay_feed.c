/* Replay semantics shared by ibb-sim and the QEMU image: see replay_feed.h. */
#include "replay_feed.h"

#include <math.h>
#include <string.h>

void replay_feed_init(replay_feed_t *f, host_board_t *hb, ibb_app_t *app, const ibb_app_sinks_t *sinks,
                      double track_hz)
{
    memset(f, 0, sizeof(*f));
    f->hb = hb;
    f->app = app;
    if (sinks != NULL) {
        f->sinks = *sinks;
    }
    f->track_hz = track_hz > 0.0 ? track_hz : 10.0;
}

static int handle_header(replay_feed_t *f, const uint8_t *p, size_t len, const char **msg)
{
    if (f->have_header) {
        return REPLAY_FEED_NONE; /* a second header is ignored (counted as a header record) */
    }
    if (ibb_log_decode_header(p, len, &f->hdr) != IBB_OK) {
        *msg = "header record too short";
        return -1;
    }
    ibb_app_config_default(&f->cfg);
    if (ibb_app_config_from_header(&f->cfg, &f->hdr) != IBB_OK) {
        *msg = "header has unsupported ranges or an invalid calibration";
        return -1;
    }
    f->accel_scale = lsm303dlhc_accel_mps2_per_count(f->cfg.accel_fs);
    f->gyro_scale = l3gd20_rads_per_count(f->cfg.gyro_fs);
    lsm303dlhc_mag_ut_per_count(f->cfg.mag_gain, f->mag_scale);
    f->cfg.nav_output_decim = (uint16_t)fmax(1.0, floor((double)f->cfg.epoch_hz / f->track_hz + 0.5));
    f->out_period_s = (double)f->cfg.nav_output_decim / (double)f->cfg.epoch_hz;
    f->cfg.gnss_configure = false; /* a replayed receiver cannot acknowledge UBX configuration */
    if (f->on_config != NULL) {
        f->on_config(f->config_ctx, &f->cfg);
    }
    host_board_init(f->hb);
    if (f->on_boot != NULL) {
        f->on_boot(f->hook_ctx, f->hb);
    }
    f->init_rc = ibb_app_init(f->app, &f->hb->hal, &f->cfg, &f->sinks);
    f->have_header = true;
    return REPLAY_FEED_HEADER;
}

static int handle_imu(replay_feed_t *f, const uint8_t *p, size_t len, const char **msg)
{
    ibb_log_imu_t r;
    if (ibb_log_decode_imu(p, len, &r) != IBB_OK) {
        *msg = "IMU record of the wrong size";
        return -1;
    }
    f->rec_imu++;
    if (!f->have_time) {
        f->first_t_us = r.t_us;
        f->have_time = true;
    } else if (r.t_us < f->cur_us) {
        f->time_reversals++;
        r.t_us = f->cur_us;
    }
    f->cur_us = r.t_us;
    f->last_t_us = r.t_us;
    uint64_t clock_us = r.t_us;
    bool run = true;
    if (f->on_epoch != NULL) {
        run = f->on_epoch(f->hook_ctx, f->hb, r.t_us, &clock_us);
    }
    host_clock_set_us(f->hb, clock_us);
    const uint16_t any_new = IBB_IMU_ACCEL_NEW | IBB_IMU_GYRO_NEW | IBB_IMU_MAG_NEW;
    if (r.flags & any_new) {
        f->flags_new_seen++;
    }
    /* A log without any data-ready flags (old tools) is treated as "every sample new". */
    const bool legacy = f->flags_new_seen == 0 && f->rec_imu > 200;
    if (((r.flags & IBB_IMU_ACCEL_NEW) || legacy) && !(r.flags & IBB_IMU_ACCEL_ERR)) {
        float a[3] = {(float)r.accel[0] * f->accel_scale, (float)r.accel[1] * f->accel_scale,
                      (float)r.accel[2] * f->accel_scale};
        host_lsm303_set_accel(f->hb, a);
    }
    if (((r.flags & IBB_IMU_GYRO_NEW) || legacy) && !(r.flags & IBB_IMU_GYRO_ERR)) {
        float w[3] = {(float)r.gyro[0] * f->gyro_scale, (float)r.gyro[1] * f->gyro_scale,
                      (float)r.gyro[2] * f->gyro_scale};
        host_l3gd20_set_rate(f->hb, w);
    }
    if (((r.flags & IBB_IMU_MAG_NEW) || legacy) && !(r.flags & IBB_IMU_MAG_ERR)) {
        float m[3] = {(float)r.mag[0] * f->mag_scale[0], (float)r.mag[1] * f->mag_scale[1],
                      (float)r.mag[2] * f->mag_scale[2]};
        host_lsm303_set_mag(f->hb, m);
    }
    if (r.flags & IBB_IMU_TEMP_VALID) {
        host_lsm303_set_temp(f->hb, (float)r.temp / 8.0f);
    }
    return run ? REPLAY_FEED_EPOCH : REPLAY_FEED_NONE;
}

int replay_feed_record(replay_feed_t *f, uint8_t type, const uint8_t *p, size_t len, const char **msg)
{
    *msg = NULL;
    if (!f->have_header && type != IBB_REC_HEADER) {
        *msg = "first record is not a HEADER";
        return -1;
    }
    switch (type) {
    case IBB_REC_HEADER:
        f->rec_header++;
        return handle_header(f, p, len, msg);
    case IBB_REC_IMU:
        return handle_imu(f, p, len, msg);
    case IBB_REC_UART:
        if (len < 8) {
            *msg = "UART record too short";
            return -1;
        }
        f->rec_uart++;
        host_uart_push(f->hb, p + 8, len - 8);
        return REPLAY_FEED_NONE;
    case IBB_REC_NOTE:
        f->rec_note++;
        return REPLAY_FEED_NONE;
    default:
        return REPLAY_FEED_NONE;
    }
}
