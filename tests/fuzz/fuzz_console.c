/*
 * libFuzzer target: the serial console (firmware/console: line editor, tokenizer, command dispatcher
 * and every command's argument parsing) inside the firmware application on the host board, the way
 * a technician's terminal reaches it. The input is typed at the console UART in chunks whose sizes
 * come from the input (1..64 bytes per epoch, so lines straddle polls), with one epoch of the
 * application per chunk; afterwards a raw stream, if one was started, is stopped with `stream off`
 * and the console must become idle again.
 *
 * Findings: any crash or sanitizer report; a poll that hands the UART more than CONSOLE_TX_PER_POLL
 * bytes or a single write longer than that; an output-queue index out of its ring; a console that
 * is still busy 4000 epochs (20 s of device time) after its last input.
 *
 * The board has a key store in memory (empty at the start of every input, so `key provision` and
 * then `auth` are reachable; a response the fuzzer guesses right is not expected), a reboot hook
 * that re-initialises the application as cmd_console.c does, and a 1 ms lockout base so lockouts
 * do not silence the rest of an input. Every input starts from a fresh board and application.
 */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "app/app.h"
#include "console/console.h"
#include "hal/err.h"
#include "hal_host/host_board.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

typedef struct rig {
    host_board_t hb;
    ibb_app_t app;
    ibb_app_config_t cfg;
    const uint8_t *rx;
    size_t rx_len;
    size_t poll_tx;        /* bytes written during the current epoch */
    size_t total_tx;
    bool have_key;
    uint8_t key[CONSOLE_KEY_LEN];
    bool reboot_due;
    uint64_t t_us;
} rig_t;

static rig_t g_rig;

static int u_read(void *ctx, uint8_t *buf, size_t max)
{
    rig_t *r = ctx;
    const size_t n = r->rx_len < max ? r->rx_len : max;
    if (n == 0u) {
        return 0;
    }
    memcpy(buf, r->rx, n);
    r->rx += n;
    r->rx_len -= n;
    return (int)n;
}

static int u_write(void *ctx, const uint8_t *buf, size_t len)
{
    rig_t *r = ctx;
    (void)buf;
    if (len > CONSOLE_TX_PER_POLL) {
        abort(); /* one write larger than a poll's budget */
    }
    r->poll_tx += len;
    r->total_tx += len;
    return (int)len;
}

static void h_reboot(void *ctx)
{
    ((rig_t *)ctx)->reboot_due = true; /* done between epochs, as the board's main loop would */
}

static int h_load(void *ctx, uint8_t k[CONSOLE_KEY_LEN])
{
    rig_t *r = ctx;
    if (!r->have_key) {
        return IBB_ENOENT;
    }
    memcpy(k, r->key, CONSOLE_KEY_LEN);
    return IBB_OK;
}

static int h_store(void *ctx, const uint8_t k[CONSOLE_KEY_LEN])
{
    rig_t *r = ctx;
    if (r->have_key) {
        return IBB_EBUSY; /* the console refuses a second key before asking */
    }
    memcpy(r->key, k, CONSOLE_KEY_LEN);
    r->have_key = true;
    return IBB_OK;
}

static int h_random(void *ctx, uint8_t *buf, size_t n)
{
    (void)ctx;
    for (size_t i = 0; i < n; i++) {
        buf[i] = (uint8_t)(0x5Au ^ i); /* deterministic: a fuzz run must be reproducible */
    }
    return IBB_OK;
}

static void start_app(rig_t *r)
{
    r->hb.hal.console.read = u_read;
    r->hb.hal.console.write = u_write;
    r->hb.hal.console.ctx = r;
    if (ibb_app_init(&r->app, &r->hb.hal, &r->cfg, NULL) != IBB_OK) {
        abort(); /* the healthy host board must come up */
    }
    const console_hooks_t h = {
        .reboot = h_reboot,
        .key_load = h_load,
        .key_store = h_store,
        .random = h_random,
        .reset_cause = "fuzz",
        .lockout_base_ms = 1u,
        .ctx = r,
    };
    console_set_hooks(&r->app.console, &h);
}

static void epoch(rig_t *r)
{
    static const float g[3] = {0.0f, 0.0f, -9.80665f}, w[3] = {0.0f, 0.0f, 0.0f}, m[3] = {20.0f, -5.0f, 45.0f};
    host_lsm303_set_accel(&r->hb, g);
    host_lsm303_set_mag(&r->hb, m);
    host_l3gd20_set_rate(&r->hb, w);
    host_clock_set_us(&r->hb, r->t_us);
    r->poll_tx = 0;
    (void)ibb_app_epoch(&r->app);
    if (r->poll_tx > CONSOLE_TX_PER_POLL) {
        abort(); /* the per-poll output bound of console.h */
    }
    const console_t *c = &r->app.console;
    if (c->head >= CONSOLE_OUTQ || c->tail >= CONSOLE_OUTQ || c->len > CONSOLE_LINE_MAX) {
        abort();
    }
    if (r->reboot_due) {
        r->reboot_due = false;
        start_app(r);
    }
    r->t_us += 5000u;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    rig_t *r = &g_rig;
    memset(r, 0, sizeof(*r));
    host_board_init(&r->hb);
    ibb_app_config_default(&r->cfg);
    r->cfg.gnss_configure = false;
    strcpy(r->cfg.device_id, "fuzz");
    start_app(r);
    epoch(r);
    /* The first byte sets the chunking; the rest is typed. */
    const uint8_t step = size > 0u ? (uint8_t)(1u + data[0] % 64u) : 1u;
    const uint8_t *p = size > 0u ? data + 1 : data;
    size_t left = size > 0u ? size - 1u : 0u;
    unsigned stalled = 0;
    while (left > 0u) {
        if (stalled > 4000u) {
            abort(); /* the console stopped reading its input for 20 s of device time */
        }
        const size_t n = left < step ? left : step;
        r->rx = p;
        r->rx_len = n;
        epoch(r);
        /* What the console did not read this epoch stays queued for the next one. */
        const size_t used = n - r->rx_len;
        p += used;
        left -= used;
        stalled = used == 0u ? stalled + 1u : 0u;
    }
    static const uint8_t off[] = "\x03\rstream off\r";
    if (r->app.console.streaming) {
        r->rx = off;
        r->rx_len = sizeof(off) - 1u;
    }
    for (int k = 0; k < 4000; k++) {
        epoch(r);
        if (r->rx_len == 0u && console_idle(&r->app.console)) {
            return 0;
        }
    }
    abort(); /* still busy 20 s of device time after the input ended */
}
