#include "record/recorder.h"

#include <math.h>
#include <string.h>

#include "hal/err.h"

#define NO_POS 0x7FFFFFFF
#define RAD_TO_DEG 57.29577951f

void recorder_config_default(recorder_config_t *c)
{
    memset(c, 0, sizeof(*c));
    c->epoch_hz = 200;
    c->raw_pre = 50;
    c->raw_post = 100;
}

int recorder_init(recorder_t *r, const recorder_config_t *c)
{
    if (c->epoch_hz < 2u || (uint32_t)c->raw_pre + c->raw_post > RECORD_RAW_MAX || c->raw_pre == 0u ||
        c->raw_pre > RECORDER_RAW_PRE_MAX) {
        return IBB_EINVAL;
    }
    memset(r, 0, sizeof(*r));
    r->cfg = *c;
    r->decim = (uint16_t)(c->epoch_hz / 2u);
    return IBB_OK;
}

static int32_t deg_e7(double deg, bool ok)
{
    if (!ok || !isfinite(deg) || fabs(deg) > 180.0) {
        return NO_POS;
    }
    return (int32_t)lround(deg * 1e7);
}

void recorder_epoch(recorder_t *r, const ibb_log_imu_t *imu, float lin_lon_mps2, float yaw_rate_rads,
                    const nav_output_t *nav)
{
    record_raw_t s;
    memcpy(s.accel, imu->accel, sizeof(s.accel));
    memcpy(s.gyro, imu->gyro, sizeof(s.gyro));
    s.flags = imu->flags;
    r->raw[r->raw_head] = s;
    r->raw_head = (uint16_t)((r->raw_head + 1u) % RECORDER_RAW_PRE_MAX);
    if (r->raw_filled < RECORDER_RAW_PRE_MAX) {
        r->raw_filled++;
    }
    if (r->capturing && r->post_left > 0u) {
        r->rec.raw[r->rec.raw_n++] = s;
        r->post_left--;
        if (r->post_left == 0u && r->have_event) {
            r->capturing = false;
            r->ready = true;
        }
    }
    if (++r->count >= r->decim) {
        r->count = 0;
        recorder_pre_t p;
        const bool pos = nav->state != NAV_STATE_NONE;
        p.speed_mps = nav->speed_mps;
        p.accel_mps2 = lin_lon_mps2;
        p.yaw_rate_dps = yaw_rate_rads * RAD_TO_DEG;
        p.lat_e7 = deg_e7(nav->lat_deg, pos);
        p.lon_e7 = deg_e7(nav->lon_deg, pos);
        r->pre[r->pre_head] = p;
        r->pre_head = (uint16_t)((r->pre_head + 1u) % RECORD_PRE_N);
        if (r->pre_filled < RECORD_PRE_N) {
            r->pre_filled++;
        }
    }
}

static void fill_nav(ibb_record_t *rec, const nav_output_t *n)
{
    rec->nav_state = (uint8_t)n->state;
    rec->lat_deg = n->lat_deg;
    rec->lon_deg = n->lon_deg;
    rec->h_m = n->h_m;
    rec->sigma_h_m = n->sigma_h_m;
    rec->heading_deg = n->yaw_deg;
    rec->speed_mps = n->speed_mps;
    if (n->utc_valid) {
        rec->flags |= RECORD_F_UTC_VALID;
        rec->utc_year = n->utc_year;
        rec->utc_month = n->utc_month;
        rec->utc_day = n->utc_day;
        rec->utc_hour = n->utc_hour;
        rec->utc_min = n->utc_min;
        rec->utc_sec = n->utc_sec;
    }
}

static void finalize(recorder_t *r)
{
    r->capturing = false;
    r->ready = true;
}

void recorder_t0(recorder_t *r, const nav_output_t *nav_at_t0)
{
    if (r->capturing && r->have_event) {
        finalize(r); /* a second event within the first one's raw window: keep the first as it is */
        return;
    }
    if (r->ready) {
        return; /* not taken yet (the store is still writing the previous record): this time zero
                   is not recorded */
    }
    ibb_record_t *rec = &r->rec;
    memset(rec, 0, sizeof(*rec));
    fill_nav(rec, nav_at_t0);
    rec->pre_n = (uint8_t)r->pre_filled;
    for (uint16_t i = 0; i < r->pre_filled; i++) {
        const uint16_t j = (uint16_t)((r->pre_head + RECORD_PRE_N - r->pre_filled + i) % RECORD_PRE_N);
        rec->pre_speed_mps[i] = r->pre[j].speed_mps;
        rec->pre_accel_mps2[i] = r->pre[j].accel_mps2;
        rec->pre_yaw_rate_dps[i] = r->pre[j].yaw_rate_dps;
        rec->pre_lat_e7[i] = r->pre[j].lat_e7;
        rec->pre_lon_e7[i] = r->pre[j].lon_e7;
    }
    for (uint16_t i = r->pre_filled; i < RECORD_PRE_N; i++) {
        rec->pre_lat_e7[i] = NO_POS;
        rec->pre_lon_e7[i] = NO_POS;
    }
    const uint16_t n = r->raw_filled < r->cfg.raw_pre ? r->raw_filled : r->cfg.raw_pre;
    for (uint16_t i = 0; i < n; i++) {
        rec->raw[i] = r->raw[(r->raw_head + RECORDER_RAW_PRE_MAX - n + i) % RECORDER_RAW_PRE_MAX];
    }
    rec->raw_n = n;
    rec->raw_pre = n;
    rec->raw_hz = r->cfg.epoch_hz;
    rec->accel_mps2_per_count = r->cfg.accel_mps2_per_count;
    rec->gyro_rads_per_count = r->cfg.gyro_rads_per_count;
    memcpy(rec->fw_version, r->cfg.fw_version, sizeof(rec->fw_version));
    rec->fw_version[sizeof(rec->fw_version) - 1u] = '\0';
    rec->cal_id = r->cfg.cal_id;
    r->post_left = r->cfg.raw_post;
    r->capturing = true;
    r->have_event = false;
}

void recorder_event(recorder_t *r, const deltav_event_t *ev, const nav_output_t *nav_at_t0)
{
    if (!r->capturing || r->have_event) {
        if (r->ready) {
            return;
        }
        recorder_t0(r, nav_at_t0); /* no capture running: start one now (no post window yet) */
    }
    ibb_record_t *rec = &r->rec;
    rec->event_no = (uint16_t)ev->event_no;
    rec->crash_no = (uint16_t)ev->crash_no;
    rec->mode = ev->mode;
    rec->tier = ev->tier;
    rec->t0_us = ev->t0_us;
    rec->trigger_us = ev->trigger_us;
    rec->end_us = ev->end_us;
    rec->dv_lon_kmh = ev->dv_lon_kmh;
    rec->dv_lat_kmh = ev->dv_lat_kmh;
    rec->dv_vert_kmh = ev->dv_vert_kmh;
    rec->max_dv_kmh = ev->max_dv_kmh;
    rec->max_dv_ms = ev->max_dv_ms;
    rec->since_prev_s = ev->since_prev_s;
    rec->clipped_samples = ev->clipped_samples;
    if (ev->clipped_samples > 0u) {
        rec->flags |= RECORD_F_CLIPPED;
    }
    memcpy(rec->pulse_lon_kmh, ev->pulse_lon_kmh, sizeof(rec->pulse_lon_kmh));
    memcpy(rec->pulse_lat_kmh, ev->pulse_lat_kmh, sizeof(rec->pulse_lat_kmh));
    r->have_event = true;
    if (r->post_left == 0u) {
        finalize(r);
    }
}

ibb_record_t *recorder_take(recorder_t *r)
{
    if (!r->ready) {
        return NULL;
    }
    r->ready = false;
    ibb_record_t *rec = &r->rec;
    if (rec->pre_n == RECORD_PRE_N && rec->raw_n == (uint16_t)(r->cfg.raw_pre + r->cfg.raw_post) &&
        rec->end_us != 0u) {
        rec->flags |= RECORD_F_COMPLETE;
    }
    return rec;
}
