/*
 * The firmware application: one call per 200 Hz epoch. It reads the sensors through the drivers,
 * optionally streams the raw native log, applies calibration, runs navigation and collision
 * detection, and hands its results to sinks. Every board (hal/stm32f303 main, hal/linux main,
 * host_sim's ibb-sim, the QEMU build) drives it the same way:
 *
 *     ibb_app_config_default(&cfg);            // then adjust ranges, calibration, mounting
 *     ibb_app_init(&app, &board, &cfg, &sinks); // probes and configures the chips
 *     every 5 ms: ibb_app_epoch(&app);
 *
 * An event across a reset (recorder.h): a board whose ibb_app_t is in RAM that startup does not
 * zero (.noinit) sets cfg.recover_event; ibb_app_init then keeps a valid retained event (magic,
 * layout, CRCs) instead of zeroing it, and ibb_app_recover(), called once after the board has set
 * its console hooks (the device key), finishes it and commits it to flash before returning. If the
 * board does not call it, the first epoch queues it instead (no flash wait in the epoch).
 *
 * No heap: ibb_app_t holds all state, sized at compile time.
 */
#ifndef IBB_APP_H
#define IBB_APP_H

#include <stdbool.h>
#include <stdint.h>

#include "drivers/l3gd20.h"
#include "drivers/lsm303dlhc.h"
#include "drivers/ublox.h"
#include "hal/hal.h"
#include "log/ibb_log.h"
#include "nav/nav.h"
#include "collision/deltav.h"
#include "collision/detector.h"
#include "console/console.h"
#include "record/recorder.h"
#include "record/store.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct ibb_app_config {
    uint16_t epoch_hz;                 /* 200 */
    lsm303_accel_fs_t accel_fs;
    uint16_t accel_odr_hz;
    bool accel_hr;
    lsm303_mag_gain_t mag_gain;
    uint16_t mag_odr_dhz;
    l3gd20_fs_t gyro_fs;
    uint16_t gyro_odr_hz;
    float mount_c_vb[9];               /* IMU body -> vehicle, row-major */
    uint32_t cal_id;
    ibb_triad_cal_t cal_accel, cal_gyro, cal_mag;
    bool stream_raw_log;               /* emit native-log frames through sinks.raw_log */
    uint16_t nav_output_decim;         /* nav output every N epochs (20 -> 10 Hz at 200 Hz) */
    deltav_config_t deltav;            /* the delta-V engine (trigger_kmh 4.5: the low-speed setting) */
    detector_config_t detector;        /* collision rule: mode, tier, paper thresholds, free-fall veto
                                          (its .deltav is not used: the field above is the engine's) */
    recorder_config_t recorder;        /* raw window span (epoch rate, scales, version, cal id set at init) */
    bool store_records;                /* keep event records in board->flash (store.h) */
    char device_id[16];
    bool gnss_configure;               /* run the UBX start-up sequence at init (off in replay: a
                                          replayed receiver cannot acknowledge) */
    ublox_config_t gnss_cfg;
    bool recover_event;                /* the app lives in .noinit: keep an event interrupted by a
                                          reset (off by default: memory a host test reuses is not
                                          the same board's) */
} ibb_app_config_t;

/* What the application reports. Any function pointer may be NULL. */
typedef struct ibb_app_sinks {
    void (*raw_log)(void *ctx, const uint8_t *frame, size_t len);
    void (*nav)(void *ctx, const nav_output_t *out);
    void (*event)(void *ctx, const deltav_event_t *ev, const nav_output_t *nav_at_t0);
    void (*diag)(void *ctx, int err, const char *what); /* driver / pipeline errors, one line */
    void *ctx;
    void (*record)(void *ctx, const ibb_record_t *rec); /* a finished event record (before storing) */
} ibb_app_sinks_t;

typedef struct ibb_app_stats {
    uint32_t epochs;
    uint32_t missed_epochs;    /* epoch clock jumped by more than 1.5 periods */
    uint32_t accel_errors, gyro_errors, mag_errors, gnss_errors;
    uint32_t accel_stale, gyro_stale; /* epochs whose data did not update */
    uint32_t mag_stale;        /* epochs beyond what the magnetometer's ODR allows without a new sample */
    uint32_t accel_missing_epochs, gyro_missing_epochs; /* epochs run without that triad (NaN to nav) */
    uint8_t parts_missing;     /* IBB_APP_MISSING_*: parts refused at init (identity or configuration) */
    uint32_t gnss_fixes;
    uint32_t events;
    uint32_t clipped_accel_samples;
    uint32_t records_stored, records_dropped; /* event records queued to / refused by the store */
    uint32_t records_recovered; /* events finished after a reset from the retained RAM (0 or 1 per boot) */
    int8_t retained;           /* at init: the retained RAM's check (recorder_retained_check; 1: not looked at) */
} ibb_app_stats_t;

#define IBB_APP_MISSING_ACCEL 0x01u
#define IBB_APP_MISSING_MAG 0x02u
#define IBB_APP_MISSING_GYRO 0x04u

typedef struct ibb_app {
    const hal_board_t *board;
    ibb_app_config_t cfg;
    ibb_app_sinks_t sinks;
    lsm303dlhc_config_t lsm_cfg;
    lsm303dlhc_t lsm;
    l3gd20_config_t gyro_cfg;
    l3gd20_t gyro;
    ublox_t gnss;
    nav_t nav;
    deltav_t deltav;           /* the delta-V engine, run by the detector (detector_init) */
    detector_t detector;
    recorder_t recorder;
    store_t store;             /* event records in board->flash: events(), event N use store_read() */
    bool store_ok;
    uint32_t quiet_epochs;     /* epochs since the last collision activity (erases wait for 5 s) */
    int store_last_err;
    nav_output_t last_nav;
    nav_output_t nav_at_t0;    /* snapshot at the candidate's time zero */
    ibb_app_stats_t stats;
    uint64_t last_epoch_us;
    uint32_t mag_epochs_since_new; /* the frozen-magnetometer check */
    uint16_t mag_max_epochs;       /* epochs one magnetometer sample may last at its ODR (+1) */
    bool mag_frozen;               /* flagged while the magnetometer is stale beyond its ODR */
    bool g_fb_init;                /* accelerometer-only gravity estimate for the collision path */
    float g_fb_mps2[3];            /* (used when the gyro is missing: nav skips the sample then) */
    uint32_t seq;
    bool started;
    int gnss_cfg_reported;     /* last start-up status passed to diag */
    console_t console;         /* serial console on board->console, polled once per epoch */
    bool recover_pending;      /* recorder holds a retained event for ibb_app_recover() */
} ibb_app_t;

void ibb_app_config_default(ibb_app_config_t *cfg);
/* Fill a native-log header describing this configuration. */
void ibb_app_log_header(const ibb_app_config_t *cfg, ibb_log_header_t *h);
/* Apply a log header's ranges, mounting and calibration to a configuration (replay). */
int ibb_app_config_from_header(ibb_app_config_t *cfg, const ibb_log_header_t *h);
/* Probe and configure the chips. Returns 0, or the first driver error (the diag sink has the detail). */
int ibb_app_init(ibb_app_t *app, const hal_board_t *board, const ibb_app_config_t *cfg,
                 const ibb_app_sinks_t *sinks);
/* After ibb_app_init with cfg.recover_event and before the first epoch: an event interrupted by
 * the reset (kept in the retained recorder, checked at init) is finished, marked recovered with
 * reset_cause (record.h RECORD_RESET_*; RECORD_RESET_UNKNOWN when the board cannot tell) and
 * written to the record store, waiting for the flash (bounded: one record, a few hundred ms at
 * most; boot time, not the epoch). Returns 1 when a record was recovered, 0 when there was none
 * to recover (or it was already in flash), or a negative store error (diag has the detail). */
int ibb_app_recover(ibb_app_t *app, uint8_t reset_cause);
/* One epoch. Never blocks beyond the drivers' bus timeouts. Returns 0 or a negative error for an
 * epoch that had a sensor failure (the pipeline still ran on what it had). */
int ibb_app_epoch(ibb_app_t *app);

#ifdef __cplusplus
}
#endif
#endif
