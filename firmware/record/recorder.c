#include "record/recorder.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

#include "hal/err.h"
#include "log/ibb_log.h"
#include "util/ibb_math.h"

#define NO_POS 0x7FFFFFFF
#define RAD_TO_DEG 57.29577951f

/* ---- the retained block (recorder.h) ---- */

uint32_t recorder_retain_layout(void)
{
    /* version, then the sizes that place every retained field: another build whose recorder or
     * record differs is refused even if its magic and CRCs are right */
    return (RECORDER_RETAIN_VERSION << 24) ^ ((uint32_t)sizeof(recorder_t) << 8) ^ (uint32_t)sizeof(ibb_record_t) ^
           ((uint32_t)RECORD_RAW_MAX << 16);
}

/* rec without seq (the store's, kept in the block), raw_n and the raw window:
 * [event_no, raw_n) + [raw_pre, raw) + [fw_version, end) */
static uint32_t rec_crc(const ibb_record_t *rec)
{
    const uint8_t *b = (const uint8_t *)rec;
    const size_t from = offsetof(ibb_record_t, event_no);
    uint32_t c = ibb_crc32(0u, b + from, offsetof(ibb_record_t, raw_n) - from);
    c = ibb_crc32(c, b + offsetof(ibb_record_t, raw_pre), offsetof(ibb_record_t, raw) - offsetof(ibb_record_t, raw_pre));
    return ibb_crc32(c, b + offsetof(ibb_record_t, fw_version), sizeof(ibb_record_t) - offsetof(ibb_record_t, fw_version));
}

static uint32_t retain_crc(const recorder_retain_t *k)
{
    return ibb_crc32(0u, (const uint8_t *)k, offsetof(recorder_retain_t, crc));
}

static void seal_block(recorder_t *r)
{
    r->retain.magic = RECORDER_RETAIN_MAGIC;
    r->retain.layout = recorder_retain_layout();
    r->retain.seq++;
    r->retain.crc = retain_crc(&r->retain);
}

void recorder_retain_seal(recorder_t *r)
{
    r->retain.raw_n = r->rec.raw_n;
    r->retain.post_left = r->post_left;
    r->retain.rec_crc = rec_crc(&r->rec);
    r->retain.raw_crc = ibb_crc32(0u, (const uint8_t *)r->rec.raw, (size_t)r->rec.raw_n * sizeof(record_raw_t));
    seal_block(r);
}

/* The record's fields changed, not the raw window (whose CRC is kept up to date per sample). */
static void reseal_fields(recorder_t *r)
{
    r->retain.post_left = r->post_left;
    r->retain.rec_crc = rec_crc(&r->rec);
    seal_block(r);
}

static void retain_state(recorder_t *r, recorder_retain_state_t st)
{
    r->retain.state = (uint8_t)st;
    reseal_fields(r);
}

void recorder_progress(recorder_t *r, const deltav_event_t *partial)
{
    if (!r->capturing || r->have_event || r->retain.state != RECORDER_RETAIN_CAPTURING) {
        return;
    }
    ibb_record_t *rec = &r->rec;
    rec->event_no = (uint16_t)partial->event_no;
    rec->crash_no = (uint16_t)partial->crash_no;
    rec->mode = partial->mode;
    rec->tier = partial->tier;
    rec->t0_us = partial->t0_us;
    rec->trigger_us = partial->trigger_us;
    rec->end_us = partial->end_us;
    rec->dv_lon_kmh = partial->dv_lon_kmh;
    rec->dv_lat_kmh = partial->dv_lat_kmh;
    rec->dv_vert_kmh = partial->dv_vert_kmh;
    rec->max_dv_kmh = partial->max_dv_kmh;
    rec->max_dv_ms = partial->max_dv_ms;
    rec->since_prev_s = partial->since_prev_s;
    rec->clipped_samples = partial->clipped_samples;
    rec->gaps = partial->gaps;
    memcpy(rec->pulse_lon_kmh, partial->pulse_lon_kmh, sizeof(rec->pulse_lon_kmh));
    memcpy(rec->pulse_lat_kmh, partial->pulse_lat_kmh, sizeof(rec->pulse_lat_kmh));
    r->retain.triggered = 1u;
    reseal_fields(r);
}

void recorder_queued(recorder_t *r, uint32_t store_seq)
{
    r->retain.store_seq = store_seq;
    r->retain.state = (uint8_t)RECORDER_RETAIN_QUEUED;
    reseal_fields(r); /* the store set RECORD_F_LOCKED (rec->seq is not under the CRC) */
}

void recorder_committed(recorder_t *r)
{
    memset(&r->retain, 0, sizeof(r->retain));
}

int recorder_retained_check(const recorder_t *r)
{
    const recorder_retain_t *k = &r->retain;
    if (k->magic != RECORDER_RETAIN_MAGIC) {
        return IBB_ENOENT;
    }
    if (k->layout != recorder_retain_layout()) {
        return IBB_ENOTSUP;
    }
    if (retain_crc(k) != k->crc || k->raw_n > RECORD_RAW_MAX || k->state > RECORDER_RETAIN_QUEUED) {
        return IBB_EBADMSG;
    }
    const ibb_record_t *rec = &r->rec;
    if (rec_crc(rec) != k->rec_crc ||
        ibb_crc32(0u, (const uint8_t *)rec->raw, (size_t)k->raw_n * sizeof(record_raw_t)) != k->raw_crc ||
        rec->raw_pre > k->raw_n || rec->pre_n > RECORD_PRE_N) {
        return IBB_EBADMSG;
    }
    if (k->state == RECORDER_RETAIN_NONE || (k->state == RECORDER_RETAIN_CAPTURING && k->triggered == 0u)) {
        return IBB_ENOENT; /* a time zero that the detector never confirmed is no event */
    }
    return IBB_OK;
}

ibb_record_t *recorder_recover(recorder_t *r, const recorder_config_t *c, uint8_t reset_cause, uint32_t *store_seq)
{
    *store_seq = 0u;
    if (recorder_retained_check(r) != IBB_OK) {
        return NULL;
    }
    ibb_record_t *rec = &r->rec;
    if (r->retain.state == RECORDER_RETAIN_QUEUED) {
        *store_seq = r->retain.store_seq;
    }
    rec->raw_n = r->retain.raw_n;
    /* pulse slots the event did not reach hold the last value (deltav's rule at an event's end) */
    float last_lon = 0.0f, last_lat = 0.0f;
    for (uint32_t i = 0; i < RECORD_PULSE_N; i++) {
        if (!isfinite(rec->pulse_lon_kmh[i]) || !isfinite(rec->pulse_lat_kmh[i])) {
            rec->pulse_lon_kmh[i] = last_lon;
            rec->pulse_lat_kmh[i] = last_lat;
        }
        last_lon = rec->pulse_lon_kmh[i];
        last_lat = rec->pulse_lat_kmh[i];
    }
    rec->seq = 0u;
    rec->flags = (uint8_t)(rec->flags & ~RECORD_F_COMPLETE);
    if (rec->pre_n == RECORD_PRE_N && rec->raw_n == (uint16_t)(c->raw_pre + c->raw_post) &&
        rec->end_us != 0u && r->retain.state != RECORDER_RETAIN_CAPTURING) {
        rec->flags |= RECORD_F_COMPLETE; /* it was finished before the reset, only not yet in flash */
    }
    rec->flags |= RECORD_F_RECOVERED;
    rec->reset_cause = reset_cause == RECORD_RESET_NONE ? (uint8_t)RECORD_RESET_UNKNOWN : reset_cause;
    return rec;
}

void recorder_config_default(recorder_config_t *c)
{
    memset(c, 0, sizeof(*c));
    c->epoch_hz = 200;
    c->raw_pre = 50;
    c->raw_post = 100;
}

int recorder_config_check(const recorder_config_t *c)
{
    if (c->epoch_hz < 2u || (uint32_t)c->raw_pre + c->raw_post > RECORD_RAW_MAX || c->raw_pre == 0u ||
        c->raw_pre > RECORDER_RAW_PRE_MAX) {
        return IBB_EINVAL;
    }
    return IBB_OK;
}

int recorder_init(recorder_t *r, const recorder_config_t *c)
{
    if (recorder_config_check(c) != IBB_OK) {
        return IBB_EINVAL;
    }
    memset(r, 0, sizeof(*r));
    r->cfg = *c;
    r->decim = (uint16_t)(c->epoch_hz / 2u);
    return IBB_OK;
}

int recorder_restart(recorder_t *r, const recorder_config_t *c)
{
    if (recorder_config_check(c) != IBB_OK) {
        return IBB_EINVAL;
    }
    uint8_t *b = (uint8_t *)r;
    const size_t a = offsetof(recorder_t, cfg), z = offsetof(recorder_t, rec), e = z + sizeof(r->rec);
    memset(b + a, 0, z - a);
    memset(b + e, 0, sizeof(*r) - e);
    r->cfg = *c;
    r->decim = (uint16_t)(c->epoch_hz / 2u);
    return IBB_OK;
}

static int32_t deg_e7(double deg, bool ok)
{
    if (!ok || !isfinite(deg) || fabs(deg) > 180.0) {
        return NO_POS;
    }
    return ibb_lround_i32(deg * 1e7);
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
            r->retain.state = RECORDER_RETAIN_READY;
        }
        /* 14 more bytes under the raw CRC (the rest of the record is unchanged) */
        r->retain.raw_crc = ibb_crc32(r->retain.raw_crc, (const uint8_t *)&r->rec.raw[r->rec.raw_n - 1u], sizeof(s));
        r->retain.raw_n = r->rec.raw_n;
        r->retain.post_left = r->post_left;
        seal_block(r);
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
    retain_state(r, RECORDER_RETAIN_READY);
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
    r->retain.seq = 0u;
    r->retain.store_seq = 0u;
    r->retain.triggered = 0u;
    r->retain.state = (uint8_t)RECORDER_RETAIN_CAPTURING;
    recorder_retain_seal(r); /* the raw window before time zero enters the raw CRC here */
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
    rec->gaps = ev->gaps;
    if (ev->clipped_samples > 0u) {
        rec->flags |= RECORD_F_CLIPPED;
    }
    memcpy(rec->pulse_lon_kmh, ev->pulse_lon_kmh, sizeof(rec->pulse_lon_kmh));
    memcpy(rec->pulse_lat_kmh, ev->pulse_lat_kmh, sizeof(rec->pulse_lat_kmh));
    r->have_event = true;
    r->retain.triggered = 1u;
    if (r->post_left == 0u) {
        finalize(r);
    } else {
        reseal_fields(r);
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
    /* Not resealed here (the flags changed): the caller says recorder_queued() or
     * recorder_committed() in the same epoch; until then the block does not match (refused). */
    return rec;
}
