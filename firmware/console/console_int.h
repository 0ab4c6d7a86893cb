/* Internal to firmware/console: output lines, the queue, and what the command files share. */
#ifndef IBB_CONSOLE_INT_H
#define IBB_CONSOLE_INT_H

#include <stdarg.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "calib/calib_session.h"
#include "calib/calib_store.h"
#include "console/console.h"
#include "console/console_line.h"
#include "record/record.h"


size_t con_free(const console_t *c);
/* Queue a line plus CR LF, whole or not at all (IBB_ENOSPC, counted). Text is not queued while the
 * raw stream runs (it would land inside the binary log). Callers make sure there is room: a command
 * runs only with CONSOLE_ANSWER_ROOM free, a continuation and a note only when con_room(). */
int con_emit(console_t *c, const con_line_t *l);
int con_puts(console_t *c, const char *s);
/* cl_fmt into a fresh line, queued (con_emit's result) */
int con_fmt(console_t *c, const char *fmt, ...);
/* "error: " + cl_fmt text as one line, counted; returns IBB_EINVAL so handlers can
 * `return con_err(...)`. Text typed by the user goes in as a %s argument, never as the format. */
int con_err(console_t *c, const char *fmt, ...);
int con_push_bytes(console_t *c, const uint8_t *b, size_t n); /* whole or IBB_ENOSPC */
/* Start a long answer: fn is called from later polls until it returns true. */
void con_continue(console_t *c, console_more_fn fn, uint16_t sel);
/* True when a line of CONSOLE_OUT_LINE bytes fits now. */
bool con_room(const console_t *c);

/* console_t.notes: lines due from outside a command, in the order console_poll writes them */
#define CON_NOTE_AUTH_END 0x0001u   /* the authenticated session timed out */
#define CON_NOTE_STREAM_OFF 0x0002u /* `stream off`: frames sent and dropped */
#define CON_NOTE_CAL_MOVED 0x0004u  /* calibration session events (console_cal.c) */
#define CON_NOTE_CAL_NOISE 0x0008u
#define CON_NOTE_CAL_WANTED 0x0010u
#define CON_NOTE_CAL_CAPT 0x0020u   /* orientations cal_told .. n_poses - 1 captured */
#define CON_NOTE_CAL_SHORT 0x0040u
#define CON_NOTE_CAL_FULL 0x0080u
#define CON_NOTE_CAL_PROGRESS 0x0100u
#define CON_NOTE_CAL_MISSING 0x0200u
#define CON_NOTE_SAVE 0x0400u       /* the calibration flash save ended (save_rc) */
#define CON_NOTES_CAL 0x03FCu
/* Write the calibration notes that fit (console_cal.c). */
void console_cal_notes(console_t *c);

/* console_auth.c */
int cmd_auth(console_t *c, int argc, char **argv);
int cmd_logout(console_t *c, int argc, char **argv);
int cmd_key_status(console_t *c, int argc, char **argv);
int cmd_key_provision(console_t *c, int argc, char **argv);
void auth_mix(console_t *c, uint64_t now_us, uint32_t byte);
void auth_tick(console_t *c);
void auth_init(console_t *c);

/* console_params.c */
int cmd_params(console_t *c, int argc, char **argv);
int cmd_params_get(console_t *c, int argc, char **argv);
int cmd_params_set(console_t *c, int argc, char **argv);

typedef struct console_param {
    const char *name;
    const char *unit;
    const char *help;
    float min, max;
    const uint16_t *choices;     /* non-NULL: the value must be one of these (n_choices) */
    float (*get)(const struct ibb_app *app);
    /* Apply a validated value; returns NULL, or a one-line reason the value cannot be applied now. */
    const char *(*set)(struct ibb_app *app, console_t *c, float v);
    /* the bytes last (one table row 40 B, not 44) */
    uint8_t decimals;            /* for display */
    bool integer;                /* value must be a whole number */
    bool needs_auth;
    uint8_t n_choices;
    uint8_t dv_off;              /* get/set NULL: the float at this offset in the delta-V config */
} console_param_t;

const console_param_t *console_params(size_t *n);
const console_param_t *console_param_find(const char *name);

/* console_events.c, console_cal.c: their parts of the command table */
const console_cmd_t *console_event_commands(size_t *n);
const console_cmd_t *console_cal_commands(size_t *n);
/* One step of a pending calibration flash save (console_poll, once per epoch). */
void console_cal_tick(console_t *c);

/* Large scratch shared by the calibration session and the record commands, which never run at the
 * same time (the record commands refuse while a session is open): a session and its result are
 * 5.9 KB on the Cortex-M4, the record commands' buffers (a decoded record plus its encoded bytes)
 * about as much, and the STM32F303 has 40 KB of SRAM for everything. */
typedef union console_scratch {
    struct {
        calib_session_t session;
        calib_session_result_t result;
    } cal;
    struct {
        ibb_record_t rec;
        /* store_read()'s checked bytes: `event export` sends them while no other command line can
         * run (console_poll runs no line while a continuation is pending) */
        uint8_t buf[RECORD_MAX_BYTES];
        uint32_t len;
    } ev;
    /* the flash save of `cal save`: it starts when the session is released and ends a few epochs
     * later; no session starts and the record commands refuse meanwhile */
    calib_store_save_t save;
} console_scratch_t;
extern console_scratch_t g_console_scratch;
/* The console whose calibration session holds the scratch, or NULL. */
extern console_t *g_console_cal_owner;
/* The console whose calibration flash save holds the scratch, or NULL. */
extern console_t *g_console_save_owner;

/* console_status.c */
int cmd_status(console_t *c, int argc, char **argv);
/* SF 1, M 0, B 0 on every axis */
bool con_cal_is_identity(const ibb_triad_cal_t *t);

#endif
