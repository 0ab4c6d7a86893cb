/*
 * The replay semantics of docs/log-format.md, shared by ibb-sim (host_sim/replay.c) and the QEMU
 * image (hal/qemu_m4): one native-log record at a time drives the host board's clock, register
 * models and UART. When an IMU record has been applied the caller runs ibb_app_epoch() itself, so
 * that a runner can put markers around exactly the firmware's epoch (instruction counting).
 * Plain C, no OS calls, no heap: it builds for x86 and for arm-none-eabi alike.
 */
#ifndef IBB_SIM_REPLAY_FEED_H
#define IBB_SIM_REPLAY_FEED_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "app/app.h"
#include "hal_host/host_board.h"
#include "log/ibb_log.h"

typedef struct replay_feed {
    host_board_t *hb;
    ibb_app_t *app;
    ibb_app_sinks_t sinks;   /* handed to ibb_app_init when the HEADER arrives */
    double track_hz;         /* nav output rate asked for (ibb-sim --track-hz) */
    ibb_app_config_t cfg;
    ibb_log_header_t hdr;
    bool have_header;
    int init_rc;             /* ibb_app_init's result (the replay goes on with what works) */
    float accel_scale, gyro_scale, mag_scale[3];
    double out_period_s;     /* seconds between nav outputs */
    uint64_t cur_us, first_t_us, last_t_us;
    bool have_time;
    uint32_t rec_imu, rec_uart, rec_note, rec_header, time_reversals;
    uint32_t flags_new_seen;
    /* Optional hooks (ibb-sim's fault injection, host_sim/faults.h); NULL in the QEMU image.
     * on_boot runs after the board reset, before the firmware probes the chips; on_epoch runs before
     * each IMU record is applied, may move the device clock (*clock_us) and returns false to drop
     * the epoch (the firmware then sees a missed epoch). */
    void (*on_boot)(void *ctx, host_board_t *hb);
    bool (*on_epoch)(void *ctx, host_board_t *hb, uint64_t t_us, uint64_t *clock_us);
    void *hook_ctx;
    /* Optional: adjust the configuration built from the HEADER before ibb_app_init (ibb-sim's
     * --detector). */
    void (*on_config)(void *ctx, ibb_app_config_t *cfg);
    void *config_ctx;
} replay_feed_t;

enum {
    REPLAY_FEED_NONE = 0,   /* record consumed, nothing for the caller to do */
    REPLAY_FEED_EPOCH = 1,  /* an IMU record was applied: call ibb_app_epoch(f->app) now */
    REPLAY_FEED_HEADER = 2, /* the HEADER configured and initialised the app (see init_rc) */
};

void replay_feed_init(replay_feed_t *f, host_board_t *hb, ibb_app_t *app, const ibb_app_sinks_t *sinks,
                      double track_hz);
/* Apply one record. Returns a REPLAY_FEED_* value, or -1 for a fatal problem of the log with *msg
 * set to a one-line static description. */
int replay_feed_record(replay_feed_t *f, uint8_t type, const uint8_t *payload, size_t len, const char **msg);

#endif
