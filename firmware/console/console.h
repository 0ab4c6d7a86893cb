/*
 * The serial console: a line-based command interpreter over the board's console UART, for a
 * technician on a serial terminal (picocom, screen) or tools/ibb-console. docs/console.md lists the
 * commands; docs/security.md says what authentication protects.
 *
 * It runs inside the 200 Hz epoch (ibb_app_epoch calls console_poll once per epoch) and never
 * blocks it: each poll reads at most CONSOLE_RX_PER_POLL bytes, runs at most one command line,
 * produces at most CONSOLE_LINES_PER_POLL lines of a long answer and hands at most
 * CONSOLE_TX_PER_POLL bytes to the UART. Long answers (help, status, params) are generated a line at
 * a time across epochs through a fixed output queue. No heap: all state is in console_t.
 *
 * The console lives inside ibb_app_t (app.console); the board attaches what only it can provide
 * (reboot, key storage, an entropy source, the reset cause) with console_set_hooks().
 */
#ifndef IBB_CONSOLE_H
#define IBB_CONSOLE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "console/sha256.h"
#include "hal/hal.h"

#ifdef __cplusplus
extern "C" {
#endif

#define CONSOLE_LINE_MAX 120u        /* characters of one input line */
#define CONSOLE_MAX_ARGS 8u
#define CONSOLE_OUTQ 512u            /* output queue (text and raw-stream frames) */
#define CONSOLE_OUT_LINE 160u        /* longest output line */
#define CONSOLE_RX_PER_POLL 64u
#define CONSOLE_TX_PER_POLL 1024u
#define CONSOLE_LINES_PER_POLL 4u
/* Free queue bytes a command line waits for before it runs: the most any command answers at once
 * (two lines; longer answers are continuations, which wait for room line by line). */
#define CONSOLE_ANSWER_ROOM (2u * (CONSOLE_OUT_LINE + 2u))
#define CONSOLE_KEY_LEN 32u
#define CONSOLE_NONCE_LEN 32u
#define CONSOLE_LOCKOUT_BASE_MS 1000u     /* first failure: 1 s, then doubling */
#define CONSOLE_LOCKOUT_MAX_SHIFT 10u     /* at most base * 1024 (17 min with the default base) */
#define CONSOLE_CHALLENGE_TTL_US 60000000u /* a challenge is answerable for 60 s */
#define CONSOLE_SESSION_IDLE_US 600000000u /* 10 min without a command ends a session */
#define CONSOLE_PROMPT "ibb> "

struct ibb_app;
struct console;

/* What only the board can provide. Any function pointer may be NULL (the command then says the
 * board does not support it). */
typedef struct console_hooks {
    void (*reboot)(void *ctx);
    /* Device key storage: load returns IBB_OK with the key, IBB_ENOENT when none is provisioned. */
    int (*key_load)(void *ctx, uint8_t key[CONSOLE_KEY_LEN]);
    int (*key_store)(void *ctx, const uint8_t key[CONSOLE_KEY_LEN]);
    /* Hardware or OS entropy for challenges; returns IBB_OK. Without it the console draws on the
     * clock jitter of polls and of received bytes (see console_auth.c). */
    int (*random)(void *ctx, uint8_t *buf, size_t n);
    const char *reset_cause;     /* shown by status; NULL: "unknown" */
    uint32_t lockout_base_ms;    /* 0: CONSOLE_LOCKOUT_BASE_MS */
    void *ctx;
} console_hooks_t;

/* One command of the table. name is one or two words ("status", "params set"). */
typedef struct console_cmd {
    const char *name;
    const char *args;            /* usage of the arguments after the name, "" when none */
    const char *help;            /* one line */
    bool needs_auth;
    uint8_t min_args, max_args;
    int (*run)(struct console *c, int argc, char **argv); /* argv[0] = first argument after the name */
} console_cmd_t;

/* A long answer, continued across polls: emits at most one line per call, returns true when done. */
typedef bool (*console_more_fn)(struct console *c);

typedef struct console {
    struct ibb_app *app;
    const hal_uart_t *uart;
    console_hooks_t hooks;
    uint64_t now_us;

    /* line editor */
    char line[CONSOLE_LINE_MAX + 1u];
    uint16_t len;
    bool overflow;               /* characters were dropped from this line */
    bool last_cr;                /* swallow the LF of a CR LF pair */
    bool line_ready;             /* a complete line waits to run */
    bool echo;

    /* output queue (ring) */
    uint8_t outq[CONSOLE_OUTQ];
    uint16_t head, tail;         /* head: next write, tail: next byte to the UART */
    uint32_t text_dropped;       /* lines that could not be queued (text is never queued while the raw
                                    stream runs; otherwise every producer waits for room) */
    bool prompt_due;
    /* Lines due from outside a command (calibration session events, end of a save, of a session, of
     * the raw stream): CON_NOTE_* bits (console_int.h), written by console_poll when there is room,
     * so that a full queue delays them instead of dropping them. */
    uint16_t notes;
    int16_t save_rc;             /* result of the calibration flash save (CON_NOTE_SAVE) */
    uint16_t cal_told;           /* captured orientations reported so far */

    /* continuation of a long answer */
    console_more_fn more;
    uint16_t more_i;
    uint16_t more_sel;           /* command-specific selector (e.g. the help topic) */
    char more_arg[24];

    /* raw native-log stream */
    bool streaming;
    bool stream_prev_cfg;        /* app cfg.stream_raw_log before `stream raw` */
    uint32_t stream_frames, stream_dropped, stream_ignored_lines;

    /* authentication */
    bool authed;
    bool challenge_open;
    uint8_t nonce[CONSOLE_NONCE_LEN];
    uint64_t challenge_us;
    uint32_t failures;           /* consecutive failed responses */
    uint64_t locked_until_us;
    uint64_t last_cmd_us;
    sha256_t pool;               /* entropy pool */
    uint32_t jitter;
    uint32_t nonce_ctr;

    /* calibration session (console_cal.c; the session itself is in the console scratch, ~5.9 KB) */
    bool cal_active;
    bool cal_solved;
    char cal_kind;               /* 'a' accel, 'g' gyro, 'm' mag */
    uint32_t cal_samples;

    /* measured epoch rate (status) */
    uint64_t rate_t0_us;
    uint32_t rate_ep0;
    float rate_hz;

    /* counters */
    uint32_t lines, errors, uart_errors;
    uint32_t max_tx_per_poll;    /* largest number of bytes handed to the UART in one poll */
} console_t;

/* Reset the console. app may be NULL in tests of the line editor alone (commands that need the
 * application then answer "no application"). uart may have NULL functions (console inactive). */
void console_init(console_t *c, struct ibb_app *app, const hal_uart_t *uart);
void console_set_hooks(console_t *c, const console_hooks_t *hooks);
/* One epoch's share of console work (see the bounds above). */
void console_poll(console_t *c, uint64_t now_us);
/* A native-log frame from the epoch (app.c calls this for every frame it emits); queued whole,
 * or dropped and counted, while `stream raw` is on; ignored otherwise. */
void console_raw_frame(console_t *c, const uint8_t *frame, size_t len);
/* This epoch's raw (uncalibrated) sample in SI units, body frame; ok is false when a read failed.
 * Feeds the calibration session while `cal accel` / `cal gyro` runs (app.c calls it every epoch). */
void console_sample(console_t *c, const float accel_mps2[3], const float gyro_rads[3], bool ok);
/* This epoch's raw magnetometer sample (uT, body frame; ok false when the read failed or clipped),
 * for a `cal mag` session: app.c calls it before console_sample(). */
void console_sample_mag(console_t *c, const float mag_ut[3], bool ok);
/* True while nothing is queued, no answer is being continued, no line and no note waits. */
bool console_idle(const console_t *c);

/* The command table (for help and tests): every command of every part, in help order. */
size_t console_command_count(void);
const console_cmd_t *console_command_at(size_t i);

/* Parsing helpers (exposed for tests). Tokenize splits on spaces/tabs in place; returns argc or
 * IBB_ERANGE when there are more than max tokens. */
int console_tokenize(char *line, char **argv, int max);
/* Decimal number: [+-]digits[.digits][(e|E)[+-]digits]; IBB_EINVAL otherwise, IBB_ERANGE when not
 * finite as a float. */
int console_parse_float(const char *s, float *out);
/* Unsigned decimal integer without sign, IBB_EINVAL / IBB_ERANGE. */
int console_parse_u32(const char *s, uint32_t *out);
/* Exactly 2*n hex digits (either case) into n bytes. */
int console_parse_hex(const char *s, uint8_t *out, size_t n);
/* Fixed-point text of a float with `decimals` (0..6) digits; "nan"/"inf" for those. Returns length. */
size_t console_format_fix(char *buf, size_t cap, float v, unsigned decimals);

#ifdef __cplusplus
}
#endif
#endif
