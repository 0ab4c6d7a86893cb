/*
 * Capture of an event record while it happens: a 2 Hz pre-crash ring (speed, longitudinal
 * acceleration, yaw rate, position) and a full-rate raw IMU ring, frozen at time zero, the raw
 * window continued after time zero, then completed with the detector's event. Fixed size, no heap.
 *
 * Per epoch:  recorder_epoch()  (always, before the detector)
 *             recorder_t0()     when the detector reports a candidate time zero
 *             recorder_event()  when the detector completes an event
 *             recorder_take()   returns the finished record (then hand it to the store)
 *
 * Kept across a reset (issue 8): from time zero until its record is committed to flash the event
 * exists only here. The recorder seals what is needed to finish it (the record being filled, the
 * number of raw samples, the capture state) with a small block (magic, layout, update sequence,
 * CRC-32s) at every change: at time zero, each raw sample after it (14 B more under the CRC), each
 * epoch of the delta-V measurement (recorder_progress) and at the event's end. A board whose
 * recorder lives in RAM that startup does not zero (.noinit) finds, after a watchdog or fault
 * reset, a block that recorder_retained_check() accepts; recorder_recover() then finishes the
 * record as the data allow (docs/robustness.md). Power-on garbage, a block cut half-way through an
 * update and a block of another firmware layout are refused. A power cut loses it (SRAM is not kept).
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

/* What the retained block says about the record in rec. */
typedef enum {
    RECORDER_RETAIN_NONE = 0,      /* nothing to keep (also: invalidated) */
    RECORDER_RETAIN_CAPTURING = 1, /* time zero seen, raw window and/or event still running */
    RECORDER_RETAIN_READY = 2,     /* finished, waiting to be taken (the store was busy) */
    RECORDER_RETAIN_QUEUED = 3,    /* handed to the store (store_seq), not known to be committed yet */
} recorder_retain_state_t;

#define RECORDER_RETAIN_MAGIC 0x4E544552u /* "RETN" */
#define RECORDER_RETAIN_VERSION 1u        /* bump when recorder_t or ibb_record_t change meaning */

/* The seal of the retained record. rec_crc covers rec except raw_n and the raw window (the
 * window is covered by raw_crc over raw[0 .. raw_n), extended per sample); crc covers this block
 * up to crc. layout ties it to this build's structure sizes and RECORDER_RETAIN_VERSION. */
typedef struct recorder_retain {
    uint32_t magic;
    uint32_t layout;
    uint32_t seq;               /* updates since time zero */
    uint32_t store_seq;         /* QUEUED: the store's sequence number of the record */
    uint16_t raw_n;             /* raw samples under raw_crc (the record's raw_n after recovery) */
    uint16_t post_left;
    uint8_t state;              /* recorder_retain_state_t */
    uint8_t triggered;          /* the detector decided it is an event (not only a candidate) */
    uint8_t reserved[2];
    uint32_t rec_crc, raw_crc;
    uint32_t crc;
} recorder_retain_t;

typedef struct recorder {
    recorder_retain_t retain;   /* first: a board keeps the whole recorder in .noinit */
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
/* IBB_OK or IBB_EINVAL (recorder_init's check). */
int recorder_config_check(const recorder_config_t *c);
int recorder_init(recorder_t *r, const recorder_config_t *c);
/* recorder_init for everything but the record and its retained block (after recorder_recover and
 * recorder_queued: the recovered record stays protected until recorder_committed). */
int recorder_restart(recorder_t *r, const recorder_config_t *c);
/* imu: this epoch's raw record; lin_lon: gravity-compensated longitudinal acceleration; nav: the
 * navigator's latest output (speed and position for the 2 Hz ring). */
void recorder_epoch(recorder_t *r, const ibb_log_imu_t *imu, float lin_lon_mps2, float yaw_rate_rads,
                    const nav_output_t *nav);
void recorder_t0(recorder_t *r, const nav_output_t *nav_at_t0);
void recorder_event(recorder_t *r, const deltav_event_t *ev, const nav_output_t *nav_at_t0);
/* The finished record, or NULL. The pointer is valid until the next recorder call. */
ibb_record_t *recorder_take(recorder_t *r);

/* ---- keeping the event across a reset ---- */
/* Each epoch of the delta-V measurement after its trigger (the detector's event in progress:
 * deltav_t.cur with the cumulative delta-V so far, numbered as the detector will number it): the
 * record gets the event's fields measured so far, so an interrupted event keeps them. */
void recorder_progress(recorder_t *r, const deltav_event_t *partial);
/* The taken record was queued in the store as store_seq (kept until recorder_committed). Call one
 * of these two right after recorder_take(): the take changed the record's flags, so the seal does
 * not match (a reset then loses the record) until one of them runs. */
void recorder_queued(recorder_t *r, uint32_t store_seq);
/* The record reached flash, or was dropped on purpose (no store, store full): nothing to keep. */
void recorder_committed(recorder_t *r);
/* The retained block of r as found (e.g. after a reset, before recorder_init): IBB_OK when it holds
 * an event to finish (a triggered capture, a finished or a queued record), IBB_ENOENT when it holds
 * none (no magic: power-on RAM or invalidated; or a time zero that never triggered), IBB_ENOTSUP for
 * a block of another firmware layout, IBB_EBADMSG when a CRC or a field is wrong (garbage, or a
 * reset in the middle of an update). Reads only. */
int recorder_retained_check(const recorder_t *r);
/* After recorder_retained_check() == IBB_OK: finish the retained record in place (raw window as
 * far as it was sealed, pulse slots not reached hold the last value as deltav does at an event's
 * end, end time 0 when the event had not ended) and mark it RECORD_F_RECOVERED with reset_cause
 * (record.h RECORD_RESET_*); c: the configuration of this boot (the retained cfg is not under the
 * CRC); RECORD_F_COMPLETE as the data say (an interrupted event lacks its end
 * or raw window, so it is false). *store_seq: the store's sequence number when it was already
 * queued (the caller checks whether that one reached flash), else 0. Returns the record, or NULL
 * when the block is not valid. Call recorder_init() afterwards (it invalidates the block). */
ibb_record_t *recorder_recover(recorder_t *r, const recorder_config_t *c, uint8_t reset_cause, uint32_t *store_seq);
/* Seal the current state (what every update does; public for the tests, which forge blocks). */
void recorder_retain_seal(recorder_t *r);
/* This build's layout word (RECORDER_RETAIN_VERSION and the structure sizes). */
uint32_t recorder_retain_layout(void);

#ifdef __cplusplus
}
#endif
#endif
