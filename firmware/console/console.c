/*
 * Console core: line editor, output queue, command table and dispatch, help, stream, reboot.
 * Bounds per poll are in console.h.
 */
#include "console/console.h"

#include <string.h>

#include "app/app.h"
#include "console/console_int.h"
#include "hal/err.h"
#include "log/ibb_log.h"

#define CH_BS 0x08
#define CH_DEL 0x7F
#define CH_ETX 0x03 /* Ctrl-C: drop the line being typed */
#define CH_NAK 0x15 /* Ctrl-U: same */

static int cmd_help(console_t *c, int argc, char **argv);
static int cmd_stream_raw(console_t *c, int argc, char **argv);
static int cmd_stream_off(console_t *c, int argc, char **argv);
static int cmd_reboot(console_t *c, int argc, char **argv);

/* The command table. `cal ...` and `events`/`event N` join it when the calibration session and the
 * record journal expose their APIs (see docs/console.md). */
static const console_cmd_t k_cmds[] = {
    {"help", "[COMMAND]", "list commands, or one", false, 0, 2, cmd_help},
    {"status", "", "sensors, epochs, GNSS, calibration, version", false, 0, 0, cmd_status},
    {"params", "", "every parameter: value, range", false, 0, 0, cmd_params},
    {"params get", "NAME", "print one parameter", false, 1, 1, cmd_params_get},
    {"params set", "NAME VALUE", "change one (range-checked; some need auth)",
     false, 2, 2, cmd_params_set},
    {"stream raw", "", "send the native log until stream off", false, 0, 0,
     cmd_stream_raw},
    {"stream off", "", "stop the raw stream", false, 0, 0, cmd_stream_off},
    {"reboot", "", "restart the device", true, 0, 0, cmd_reboot},
    {"auth", "[RESPONSE]", "get a challenge; answer HMAC-SHA256 hex",
     false, 0, 1, cmd_auth},
    {"logout", "", "end the authenticated session", false, 0, 0, cmd_logout},
    {"key status", "", "is a device key provisioned", false, 0, 0,
     cmd_key_status},
    {"key provision", "HEX64", "store the device key, once", false, 1, 1,
     cmd_key_provision},
};

static const console_cmd_t *main_commands(size_t *n)
{
    *n = sizeof(k_cmds) / sizeof(k_cmds[0]);
    return k_cmds;
}

/* The tables, in help order: the core, the event records, the calibration session. */
typedef const console_cmd_t *(*table_fn)(size_t *n);
static const table_fn k_tables[] = {main_commands, console_event_commands, console_cal_commands};

size_t console_command_count(void)
{
    size_t total = 0;
    for (size_t t = 0; t < sizeof(k_tables) / sizeof(k_tables[0]); t++) {
        size_t n;
        (void)k_tables[t](&n);
        total += n;
    }
    return total;
}

const console_cmd_t *console_command_at(size_t i)
{
    for (size_t t = 0; t < sizeof(k_tables) / sizeof(k_tables[0]); t++) {
        size_t n;
        const console_cmd_t *tab = k_tables[t](&n);
        if (i < n) {
            return &tab[i];
        }
        i -= n;
    }
    return NULL;
}

/* ---- output queue ---- */

static size_t q_used(const console_t *c)
{
    return (size_t)((c->head + CONSOLE_OUTQ - c->tail) % CONSOLE_OUTQ);
}

size_t con_free(const console_t *c)
{
    return CONSOLE_OUTQ - 1u - q_used(c);
}

bool con_room(const console_t *c)
{
    return con_free(c) >= CONSOLE_OUT_LINE + 2u;
}

int con_push_bytes(console_t *c, const uint8_t *b, size_t n)
{
    if (n > con_free(c)) {
        return IBB_ENOSPC;
    }
    for (size_t i = 0; i < n; i++) {
        c->outq[c->head] = b[i];
        c->head = (uint16_t)((c->head + 1u) % CONSOLE_OUTQ);
    }
    return IBB_OK;
}

int con_emit(console_t *c, const con_line_t *l)
{
    if (c->streaming) {
        c->text_dropped++;
        return IBB_EBUSY;
    }
    if ((size_t)l->n + 2u > con_free(c)) {
        c->text_dropped++;
        return IBB_ENOSPC;
    }
    (void)con_push_bytes(c, (const uint8_t *)l->buf, l->n);
    (void)con_push_bytes(c, (const uint8_t *)"\r\n", 2);
    return IBB_OK;
}

int con_puts(console_t *c, const char *s)
{
    con_line_t l;
    cl_init(&l);
    cl_str(&l, s);
    return con_emit(c, &l);
}

int con_fmt(console_t *c, const char *f, ...)
{
    con_line_t l;
    cl_init(&l);
    va_list ap;
    va_start(ap, f);
    cl_vfmt(&l, f, ap);
    va_end(ap);
    return con_emit(c, &l);
}

int con_err(console_t *c, const char *f, ...)
{
    con_line_t l;
    cl_init(&l);
    cl_str(&l, "error: ");
    va_list ap;
    va_start(ap, f);
    cl_vfmt(&l, f, ap);
    va_end(ap);
    (void)con_emit(c, &l);
    c->errors++;
    return IBB_EINVAL;
}

__attribute__((noinline)) void con_continue(console_t *c, console_more_fn fn, uint16_t sel)
{
    c->more = fn;
    c->more_i = 0;
    c->more_sel = sel;
}

static void drain(console_t *c, size_t *budget)
{
    const hal_uart_t *u = c->uart;
    while (*budget > 0u && c->tail != c->head) {
        /* contiguous run from tail */
        size_t run = c->head > c->tail ? (size_t)(c->head - c->tail) : (size_t)(CONSOLE_OUTQ - c->tail);
        if (run > *budget) {
            run = *budget;
        }
        const int n = u->write(u->ctx, &c->outq[c->tail], run);
        if (n < 0) {
            c->uart_errors++;
            return;
        }
        if (n == 0) {
            return; /* UART full: the rest goes next epoch */
        }
        const size_t w = (size_t)n > run ? run : (size_t)n;
        c->tail = (uint16_t)((c->tail + w) % CONSOLE_OUTQ);
        *budget -= w;
    }
}

/* ---- init ---- */

void console_init(console_t *c, struct ibb_app *app, const hal_uart_t *uart)
{
    if (g_console_cal_owner == c) {
        g_console_cal_owner = NULL; /* a re-initialised console has no session */
    }
    memset(c, 0, sizeof(*c));
    c->app = app;
    c->uart = uart;
    c->echo = true;
    c->prompt_due = true; /* a prompt at start, so a terminal shows the console is there */
    auth_init(c);
}

void console_set_hooks(console_t *c, const console_hooks_t *hooks)
{
    if (hooks != NULL) {
        c->hooks = *hooks;
    } else {
        memset(&c->hooks, 0, sizeof(c->hooks));
    }
}

bool console_idle(const console_t *c)
{
    return c->head == c->tail && c->more == NULL && !c->line_ready && !c->prompt_due && c->notes == 0u;
}

/* ---- dispatch ---- */

/* (loops rather than strncmp/strchr: the console was their only user in the image, 336 B) */
static bool first_word_is(const char *name, const char *w)
{
    while (*w != '\0' && *name == *w) {
        name++;
        w++;
    }
    return *w == '\0' && (*name == '\0' || *name == ' ');
}

/* The second word of a two-word command whose first word is w, else NULL. */
static const char *sub_of(size_t i, const char *w)
{
    const char *name = console_command_at(i)->name;
    if (!first_word_is(name, w)) {
        return NULL;
    }
    while (*name != '\0' && *name != ' ') {
        name++;
    }
    return *name == ' ' ? name + 1 : NULL;
}

static const console_cmd_t *find_cmd(int argc, char **argv, unsigned *used)
{
    const console_cmd_t *one = NULL;
    const size_t n = console_command_count();
    for (size_t i = 0; i < n; i++) {
        const console_cmd_t *e = console_command_at(i);
        if (!first_word_is(e->name, argv[0])) {
            continue;
        }
        const char *second = sub_of(i, argv[0]);
        if (second == NULL) {
            one = e;
        } else if (argc >= 2 && strcmp(second, argv[1]) == 0) {
            *used = 2;
            return e;
        }
    }
    *used = 1;
    return one;
}

static void usage_error(console_t *c, const console_cmd_t *cmd)
{
    (void)con_fmt(c, "error: usage: %s%s%s", cmd->name, cmd->args[0] != '\0' ? " " : "", cmd->args);
    c->errors++;
}

static void unknown(console_t *c, int argc, char **argv)
{
    /* A known first word with an unknown or missing second one: list the subcommands. */
    con_line_t l;
    cl_init(&l);
    bool any = false;
    const size_t n = console_command_count();
    for (size_t i = 0; i < n; i++) {
        const char *second = sub_of(i, argv[0]);
        if (second == NULL) {
            continue;
        }
        if (!any) {
            if (argc >= 2) {
                cl_fmt(&l, "error: unknown subcommand '%s' of '%s'; expected one of:", argv[1], argv[0]);
            } else {
                cl_fmt(&l, "error: '%s' needs one of:", argv[0]);
            }
            any = true;
        }
        cl_fmt(&l, " %s", second);
    }
    if (!any) {
        cl_str(&l, "error: unknown command '");
        cl_strn(&l, argv[0], 32);
        cl_str(&l, "' (try help)");
    }
    (void)con_emit(c, &l);
    c->errors++;
}

__attribute__((noinline)) static void run_line(console_t *c)
{
    char *argv[CONSOLE_MAX_ARGS];
    c->line_ready = false;
    c->prompt_due = true;
    if (c->overflow) {
        c->overflow = false;
        c->len = 0;
        (void)con_fmt(c, "error: line too long (at most %u characters); ignored", CONSOLE_LINE_MAX);
        c->errors++;
        return;
    }
    c->line[c->len] = '\0';
    c->len = 0;
    const int argc = console_tokenize(c->line, argv, (int)CONSOLE_MAX_ARGS);
    if (argc == 0) {
        return;
    }
    c->lines++;
    if (c->streaming) {
        /* Only `stream off` while binary frames flow: any text would land inside the log. */
        if (argc == 2 && strcmp(argv[0], "stream") == 0 && strcmp(argv[1], "off") == 0) {
            (void)cmd_stream_off(c, 0, NULL);
        } else {
            c->stream_ignored_lines++;
        }
        c->prompt_due = !c->streaming;
        return;
    }
    if (argc < 0) {
        (void)con_err(c, "too many arguments");
        return;
    }
    unsigned used = 0;
    const console_cmd_t *cmd = find_cmd(argc, argv, &used);
    if (cmd == NULL) {
        unknown(c, argc, argv);
        return;
    }
    const int nargs = argc - (int)used;
    if (nargs < (int)cmd->min_args || nargs > (int)cmd->max_args) {
        /* `params foo` reaches the one-word `params` with an extra argument: say what exists. */
        bool has_sub = false;
        for (size_t i = 0; i < console_command_count() && !has_sub; i++) {
            has_sub = sub_of(i, argv[0]) != NULL;
        }
        if (has_sub && used == 1u && cmd->max_args == 0u) {
            unknown(c, argc, argv);
        } else {
            usage_error(c, cmd);
        }
        return;
    }
    c->last_cmd_us = c->now_us;
    if (cmd->needs_auth && !c->authed) {
        (void)con_err(c, "'%s%s' needs authentication: run auth first (help auth)", "", cmd->name);
        return;
    }
    (void)cmd->run(c, nargs, argv + used);
}

/* ---- line editor ---- */

static void echo(console_t *c, const char *s, size_t n)
{
    if (c->echo && !c->streaming) {
        (void)con_push_bytes(c, (const uint8_t *)s, n);
    }
}

static void feed(console_t *c, uint8_t b)
{
    auth_mix(c, c->now_us, b);
    if (b == '\n' && c->last_cr) {
        c->last_cr = false;
        return;
    }
    c->last_cr = b == '\r';
    if (b == '\r' || b == '\n') {
        echo(c, "\r\n", 2);
        c->line_ready = true;
        return;
    }
    if (b == CH_BS || b == CH_DEL) {
        if (c->len > 0u) {
            c->len--;
            echo(c, "\b \b", 3);
        }
        return;
    }
    if (b == CH_ETX || b == CH_NAK) {
        c->len = 0;
        c->overflow = false;
        echo(c, "^C\r\n", 4);
        c->prompt_due = true;
        return;
    }
    if (b < 0x20u || b > 0x7Eu) {
        return; /* other control bytes and 8-bit bytes are not part of any command */
    }
    if (c->len >= CONSOLE_LINE_MAX) {
        c->overflow = true;
        return;
    }
    c->line[c->len++] = (char)b;
    const char ch = (char)b;
    echo(c, &ch, 1);
}

/* The notes due, each when its line fits; text waits while the raw stream runs. */
static void write_notes(console_t *c)
{
    if (c->streaming || c->notes == 0u) {
        return;
    }
    if ((c->notes & CON_NOTE_AUTH_END) && con_room(c)) {
        c->notes &= (uint16_t)~CON_NOTE_AUTH_END;
        (void)con_puts(c, "auth: session ended (10 min idle)");
        c->prompt_due = true;
    }
    if ((c->notes & CON_NOTE_STREAM_OFF) && con_room(c)) {
        c->notes &= (uint16_t)~CON_NOTE_STREAM_OFF;
        (void)con_fmt(c, "\r\nstream off: %u frames, %u dropped (console queue full)", c->stream_frames,
                      c->stream_dropped);
        c->prompt_due = true;
    }
    console_cal_notes(c);
}

void console_poll(console_t *c, uint64_t now_us)
{
    const hal_uart_t *u = c->uart;
    if (u == NULL || u->read == NULL || u->write == NULL) {
        return;
    }
    c->now_us = now_us;
    c->jitter = (c->jitter << 5 | c->jitter >> 27) ^ (uint32_t)now_us;
    auth_tick(c);
    console_cal_tick(c);
    if (c->app != NULL) {
        const ibb_app_t *app = c->app;
        if (c->rate_t0_us == 0u || now_us < c->rate_t0_us) {
            c->rate_t0_us = now_us;
            c->rate_ep0 = app->stats.epochs;
        } else if (now_us - c->rate_t0_us >= 1000000u) {
            c->rate_hz = (float)(app->stats.epochs - c->rate_ep0) * 1e6f / (float)(now_us - c->rate_t0_us);
            c->rate_t0_us = now_us;
            c->rate_ep0 = app->stats.epochs;
        }
    }
    size_t budget = CONSOLE_TX_PER_POLL;
    drain(c, &budget);

    write_notes(c);
    if (c->more != NULL) {
        for (unsigned k = 0; k < CONSOLE_LINES_PER_POLL && c->more != NULL && con_room(c); k++) {
            if (c->more(c)) {
                c->more = NULL;
            }
        }
    } else if (c->line_ready && (c->streaming || (c->notes == 0u && con_free(c) >= CONSOLE_ANSWER_ROOM))) {
        /* a command runs when its answer fits (and after the notes due): nothing it writes at once
         * is dropped; while the stream runs only `stream off` is taken, and its line is a note */
        run_line(c);
    }

    if (c->more == NULL && !c->line_ready && c->prompt_due && !c->streaming && c->notes == 0u &&
        con_free(c) >= 8u) {
        c->prompt_due = false;
        (void)con_push_bytes(c, (const uint8_t *)CONSOLE_PROMPT, sizeof(CONSOLE_PROMPT) - 1u);
    }

    /* Input, a byte at a time so that reading stops at the end of a line: the next line stays in
     * the UART's buffer until this one has run and its answer is complete (one command line per
     * poll, and no echo inside an answer). */
    for (unsigned i = 0; i < CONSOLE_RX_PER_POLL && !c->line_ready && c->more == NULL && con_free(c) >= 4u; i++) {
        /* (4 bytes: room for the longest echo of one byte, so that no echo is lost) */
        uint8_t b;
        const int n = u->read(u->ctx, &b, 1);
        if (n < 0) {
            c->uart_errors++;
            break;
        }
        if (n == 0) {
            break;
        }
        feed(c, b);
    }
    drain(c, &budget);
    const size_t sent = CONSOLE_TX_PER_POLL - budget;
    if (sent > c->max_tx_per_poll) {
        c->max_tx_per_poll = (uint32_t)sent;
    }
}

/* ---- help ---- */

static bool help_more(console_t *c)
{
    const size_t n = console_command_count();
    /* skip entries that do not match the topic */
    while (c->more_i < n && c->more_arg[0] != '\0' && !first_word_is(console_command_at(c->more_i)->name, c->more_arg) &&
           strcmp(console_command_at(c->more_i)->name, c->more_arg) != 0) {
        c->more_i++;
    }
    if (c->more_i >= n) {
        return true;
    }
    const console_cmd_t *e = console_command_at(c->more_i++);
    con_line_t l;
    cl_init(&l);
    cl_fmt(&l, "  %s%s%s", e->name, e->args[0] != '\0' ? " " : "", e->args);
    cl_pad(&l, 30);
    cl_fmt(&l, " %s%s", e->needs_auth ? "[auth] " : "", e->help);
    (void)con_emit(c, &l);
    return c->more_i >= n;
}

static int cmd_help(console_t *c, int argc, char **argv)
{
    c->more_arg[0] = '\0';
    if (argc >= 1) {
        /* "help params set" -> topic "params set"; "help params" -> every params command */
        size_t n = 0;
        for (int i = 0; i < argc; i++) {
            const size_t w = strlen(argv[i]);
            if (n + w + 2u > sizeof(c->more_arg)) {
                return con_err(c, "help: no such command");
            }
            if (i > 0) {
                c->more_arg[n++] = ' ';
            }
            memcpy(&c->more_arg[n], argv[i], w);
            n += w;
        }
        c->more_arg[n] = '\0';
        const size_t nc = console_command_count();
        bool found = false;
        for (size_t i = 0; i < nc; i++) {
            if (first_word_is(console_command_at(i)->name, c->more_arg) || strcmp(console_command_at(i)->name, c->more_arg) == 0) {
                found = true;
            }
        }
        if (!found) {
            return con_err(c, "help: no command '%s' (try help)", c->more_arg);
        }
    } else {
        (void)con_puts(c, "commands ([auth]: needs `auth` first):");
    }
    con_continue(c, help_more, 0);
    return IBB_OK;
}

/* ---- stream ---- */

static int cmd_stream_raw(console_t *c, int argc, char **argv)
{
    (void)argc;
    (void)argv;
    ibb_app_t *app = c->app;
    if (app == NULL) {
        return con_err(c, "stream: no application");
    }
    ibb_log_header_t h;
    ibb_app_log_header(&app->cfg, &h);
    uint8_t hdr[IBB_LOG_FILE_HDR_LEN + IBB_LOG_HEADER_LEN + IBB_LOG_FRAME_OVERHEAD];
    const size_t pro = ibb_log_write_prologue(hdr, sizeof(hdr));
    const int fl = ibb_log_encode_header(&h, hdr + pro, sizeof(hdr) - pro);
    if (pro == 0u || fl <= 0) {
        return con_err(c, "stream: cannot encode the log header");
    }
    if (con_free(c) < 64u + pro + (size_t)fl) {
        return con_err(c, "stream: console busy, try again");
    }
    (void)con_puts(c, "ok: raw stream on (native log; `stream off` stops)");
    (void)con_push_bytes(c, hdr, pro + (size_t)fl);
    c->stream_prev_cfg = app->cfg.stream_raw_log;
    app->cfg.stream_raw_log = true;
    c->streaming = true;
    c->stream_frames = 0;
    c->stream_dropped = 0;
    c->stream_ignored_lines = 0;
    c->prompt_due = false;
    return IBB_OK;
}

static int cmd_stream_off(console_t *c, int argc, char **argv)
{
    (void)argc;
    (void)argv;
    if (!c->streaming) {
        return con_puts(c, "ok: raw stream was not on");
    }
    c->streaming = false;
    if (c->app != NULL) {
        c->app->cfg.stream_raw_log = c->stream_prev_cfg;
    }
    /* the queue may be full of frames: the summary follows them when it fits */
    c->notes |= CON_NOTE_STREAM_OFF;
    c->prompt_due = true;
    return IBB_OK;
}

void console_raw_frame(console_t *c, const uint8_t *frame, size_t len)
{
    if (!c->streaming) {
        return;
    }
    if (con_push_bytes(c, frame, len) == IBB_OK) {
        c->stream_frames++;
    } else {
        c->stream_dropped++;
    }
}

/* ---- reboot ---- */

static int cmd_reboot(console_t *c, int argc, char **argv)
{
    (void)argc;
    (void)argv;
    if (c->hooks.reboot == NULL) {
        return con_err(c, "reboot: not supported on this board");
    }
    (void)con_puts(c, "ok: rebooting");
    /* Let the line reach the UART first: the board's reboot may not return. */
    size_t budget = CONSOLE_OUTQ;
    drain(c, &budget);
    c->authed = false;
    c->hooks.reboot(c->hooks.ctx);
    return IBB_OK;
}
