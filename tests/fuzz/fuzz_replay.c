/*
 * libFuzzer target: a whole native log through the replay path ibb-sim uses (host_sim/replay_feed.c:
 * header -> configuration -> drivers on the host board -> firmware epochs). Inputs are logs without the
 * 12-byte prologue. Checks: no crash, no sanitizer report, and every navigation output finite.
 */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>

#include "app/app.h"
#include "hal_host/host_board.h"
#include "log/ibb_log.h"
#include "replay_feed.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static host_board_t hb;
static ibb_app_t app;
static replay_feed_t feed;
static ibb_log_reader_t reader;

static void on_nav(void *ctx, const nav_output_t *n)
{
    (void)ctx;
    if (n->state != NAV_STATE_NONE && (!isfinite(n->lat_deg) || !isfinite(n->lon_deg) || !isfinite(n->h_m))) {
        abort();
    }
}

static void on_record(void *user, uint8_t type, const uint8_t *p, size_t len, uint64_t off)
{
    (void)user;
    (void)off;
    const char *msg;
    if (replay_feed_record(&feed, type, p, len, &msg) == 1) {
        (void)ibb_app_epoch(&app);
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    ibb_app_sinks_t sinks = {.nav = on_nav};
    replay_feed_init(&feed, &hb, &app, &sinks, 10.0);
    ibb_log_reader_init(&reader, IBB_LOG_FILE_HDR_LEN, on_record, NULL);
    ibb_log_reader_feed(&reader, data, size);
    ibb_log_reader_finish(&reader);
    return 0;
}
