/*
 * Capture of an event record while it happens: a 2 Hz pre-crash ring (speed, longitudinal
 * acceleration, yaw rate, position) and a full-rate raw IMU ring, frozen at time zero, the raw
 * window continued after time zero, then completed with the detector's event. Fixed size, no heap.
 *
 * Per epoch:  recorder_epoch()  (always, before the detector)
 *             recorder_t0()     when the detector reports a candidate time zero
 *             recorder_event()  when the detector completes an event
 *             recorder_take()   returns the finished record (then hand it to the store)
 */
#ifndef IBB_RECORDER_H
#define IBB_RECORDER_H

#include <stdbool.h>
#include <stdint.h>

#include "collision/deltav.h"
#include "log/ibb_log.h"
#include "nav/nav.h"
#include "record/record.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The full-rate ring holds only what can precede time zero (the samples after it go straight into
 * the record): 64 samples, 0.32 s at 200 Hz, 896 B instead of a ring of RECORD_RAW_MAX. */
#define RECORDER_RAW_PRE_MAX 64u

typedef struct recorder_config {
    uint16_t epoch_hz;          /* 200 */
    uint16_t raw_pre;           /* raw samples up to time zero (50: 0.25 s), at most RECORDER_RAW_PRE_MAX */
    uint16_t raw_post;          /* raw samples after time zero (100: 0.5 s); pre + post <= RECORD_RAW_MAX */
    float accel_mps2_per_count, gyro_rads_per_count;
    char fw_version[16];
    uint32_t cal_id;
} recorder_config_t;

typedef struct recorder_pre {
    float speed_mps, accel_mps2, yaw_rate_dps;
    int32_t lat_e7, lon_e7;
} recorder_pre_t;

typedef struct recorder {
    recorder_config_t cfg;
    uint16_t decim, count;
    recorder_pre_t pre[RECORD_PRE_N];
    uint16_t pre_head, pre_filled;
    record_raw_t raw[RECORDER_RAW_PRE_MAX];
    uint16_t raw_head, raw_filled;
    ibb_record_t rec;
    bool capturing, have_event, ready;
    uint16_t post_left;
} recorder_t;

void recorder_config_default(recorder_config_t *c);
int recorder_init(recorder_t *r, const recorder_config_t *c);
/* imu: this epoch's raw record; lin_lon: gravity-compensated longitudinal acceleration; nav: the
 * navigator's latest output (speed and position for the 2 Hz ring). */
void recorder_epoch(recorder_t *r, const ibb_log_imu_t *imu, float lin_lon_mps2, float yaw_rate_rads,
                    const nav_output_t *nav);
void recorder_t0(recorder_t *r, const nav_output_t *nav_at_t0);
void recorder_event(recorder_t *r, const deltav_event_t *ev, const nav_output_t *nav_at_t0);
/* The finished record, or NULL. The pointer is valid until the next recorder call. */
ibb_record_t *recorder_take(recorder_t *r);

#ifdef __cplusplus
}
#endif
#endif
