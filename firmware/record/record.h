/*
 * The black-box event record (what is kept of a collision) and its byte format.
 *
 * Contents (issue "The event record"): trigger mode and tier, time zero / trigger / end on the
 * device clock and UTC, position (lat, lon, h), horizontal sigma and navigation state at time zero,
 * heading and speed, cumulative delta-V longitudinal and lateral 0-250 ms at 100 Hz, maximum
 * delta-V and its time, vertical delta-V, pre-crash speed / longitudinal acceleration / yaw rate
 * (and position, for the eCall recent locations) from -5 s to 0 at 2 Hz, the raw IMU counts at full
 * rate for a configurable span around time zero, the clipped-sample count, event and crash number,
 * time since the previous event, flags (complete record, UTC valid), firmware version and
 * calibration id.
 *
 * Byte format (record_encode/record_decode): little endian, fields in the order of the struct,
 * version RECORD_FORMAT; the raw window carries only raw_n samples. The journal (store.h) adds
 * sequence number, length and CRCs around it.
 */
#ifndef IBB_RECORD_H
#define IBB_RECORD_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "collision/deltav.h"
#include "nav/nav.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Formats: 1 and 2 (older firmware, still decoded): the fields up to the raw window; 2 adds the
 * chain tag. 3 and 4 (written now): the same, then 4 bytes after the raw window (gaps, reset cause,
 * 2 reserved zero bytes); 4 adds the chain tag. */
#define RECORD_FORMAT_V1 1u
#define RECORD_FORMAT_V1_MAC 2u
#define RECORD_FORMAT 3u
#define RECORD_FORMAT_MAC 4u      /* format 3 fields, then the 32-byte chain tag (record/record_mac.h) */
/* A format byte that carries the chain tag (2 or 4). */
#define RECORD_FORMAT_HAS_MAC(f) ((f) == RECORD_FORMAT_V1_MAC || (f) == RECORD_FORMAT_MAC)
#define RECORD_PRE_N 11u        /* -5.0 .. 0 s at 2 Hz */
#define RECORD_RAW_MAX 160u     /* raw IMU samples (0.8 s at 200 Hz) */
#define RECORD_PULSE_N DELTAV_PULSE_LEN

#define RECORD_F_COMPLETE 0x01u   /* pre-crash history, raw window and the event's end all captured */
#define RECORD_F_UTC_VALID 0x02u
#define RECORD_F_CLIPPED 0x04u    /* at least one clipped accelerometer sample during the event */
#define RECORD_F_LOCKED 0x08u     /* never overwritten (every record of this firmware is locked) */
#define RECORD_F_VETO 0x10u       /* reserved: not stored by this firmware */
#define RECORD_F_RECOVERED 0x20u  /* finished at boot from RAM kept over a watchdog / fault reset
                                     (recorder.h); reset_cause says which */

/* reset_cause of a recovered record (0 in every other record) */
#define RECORD_RESET_NONE 0u
#define RECORD_RESET_UNKNOWN 1u   /* the board did not say */
#define RECORD_RESET_WATCHDOG 2u
#define RECORD_RESET_FAULT 3u     /* fault handler's reset (HardFault, unexpected interrupt) */
#define RECORD_RESET_SOFTWARE 4u
#define RECORD_RESET_PIN 5u
#define RECORD_RESET_POWER_ON 6u  /* SRAM kept its content over a short dip (the CRCs matched) */

typedef struct record_raw {
    int16_t accel[3];   /* counts as read (ibb_log_imu_t) */
    int16_t gyro[3];
    uint16_t flags;     /* IBB_IMU_* */
} record_raw_t;

typedef struct ibb_record {
    uint32_t seq;                 /* journal sequence number (set by the store on write) */
    uint16_t event_no, crash_no;
    uint8_t mode, tier, nav_state, flags;
    uint64_t t0_us, trigger_us, end_us;
    uint16_t utc_year;
    uint8_t utc_month, utc_day, utc_hour, utc_min;
    float utc_sec;
    double lat_deg, lon_deg;      /* double: 1e-7 deg needs more than float's 24 bits */
    float h_m, sigma_h_m, heading_deg, speed_mps;
    float dv_lon_kmh, dv_lat_kmh, dv_vert_kmh, max_dv_kmh, max_dv_ms;
    float since_prev_s;
    uint32_t clipped_samples;
    float pulse_lon_kmh[RECORD_PULSE_N], pulse_lat_kmh[RECORD_PULSE_N];
    uint8_t pre_n;                /* valid pre-crash samples (the oldest first; the last is t0) */
    float pre_speed_mps[RECORD_PRE_N], pre_accel_mps2[RECORD_PRE_N], pre_yaw_rate_dps[RECORD_PRE_N];
    int32_t pre_lat_e7[RECORD_PRE_N], pre_lon_e7[RECORD_PRE_N]; /* 0x7FFFFFFF: no position */
    float accel_mps2_per_count, gyro_rads_per_count;
    uint16_t raw_n, raw_pre;      /* samples, and how many of them precede time zero */
    uint16_t raw_hz;
    record_raw_t raw[RECORD_RAW_MAX];
    char fw_version[16];
    uint32_t cal_id;
    uint8_t gaps;                 /* sample intervals not integrated (> max_gap_ms) in the event (format 3) */
    uint8_t reset_cause;          /* RECORD_RESET_*: set with RECORD_F_RECOVERED (format 3) */
} ibb_record_t;

/* Largest payload: 574 B of fields + the raw window + the chain tag of format 4 (record_mac.h). */
#define RECORD_MAX_BYTES (576u + RECORD_RAW_MAX * 14u + 32u)

/* Encode into out (cap bytes). Returns the length or IBB_ENOSPC / IBB_EINVAL. */
int record_encode(const ibb_record_t *r, uint8_t *out, size_t cap);
/* Decode; IBB_EBADMSG for a wrong format, length or field values. */
int record_decode(const uint8_t *in, size_t len, ibb_record_t *r);
/* JSON object of the record (the `event export N` output), NUL-terminated. Returns the length or
 * IBB_ENOSPC when cap is too small (the buffer then holds a truncated, unterminated text). */
int record_to_json(const ibb_record_t *r, char *out, size_t cap);
/* "none", "unknown", "watchdog", "fault", "software", "pin", "power-on". */
const char *record_reset_cause_name(uint8_t cause);
/* One line: "#seq event N crash C t0 ... dv ... km/h mode state lat lon complete|partial", then
 * " recovered after reset (CAUSE)" for a RECORD_F_RECOVERED record. */
int record_summary(const ibb_record_t *r, char *out, size_t cap);

#ifdef __cplusplus
}
#endif
#endif
