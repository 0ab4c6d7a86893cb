/*
 * ibb-sim console: the firmware's serial console (firmware/console) against the host board, with
 * the epoch loop running: on stdin/stdout, or with --pty on a pseudo-terminal whose path is printed
 * on stderr (tools/ibb-console and picocom connect to it).
 *
 * The virtual clock advances in real time (times --speed). Without --log the register models hold
 * a unit at rest (1 g on -z, a constant magnetic field, no receiver); with --log the log's records
 * drive the models and the receiver UART as in `ibb-sim replay`, paced to the clock, and after the
 * log ends the last sample is held. With --pause the log starts only when the first command line
 * arrives (the console answers meanwhile, the clock stands still).
 *
 * The console's board hooks: reboot re-initialises the application (RAM state is lost; the key
 * store and the board's flash are kept); the key store is in memory, pre-loaded by --key-file (a
 * provisioned unit) or filled by `key provision`; challenges draw on /dev/urandom.
 */
#define _XOPEN_SOURCE 700

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <poll.h>
#include <signal.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "app/app.h"
#include "commands.h"
#include "console/console.h"
#include "hal_host/host_board.h"
#include "log/ibb_log.h"

#define RX_RING 4096u
#define TX_BUF 65536u

typedef struct con_sim {
    /* options */
    const char *log_path;
    bool pty;
    bool pause;                  /* --pause: the log waits for the first console command */
    double speed;
    uint32_t lockout_ms;
    /* I/O */
    int fd_in, fd_out;
    bool in_eof;
    bool in_tty;
    struct termios saved_tty;
    int pty_slave;
    uint8_t rx[RX_RING];
    uint32_t rx_head, rx_tail;
    uint8_t tx[TX_BUF];
    size_t tx_len;
    /* firmware */
    host_board_t hb;
    ibb_app_t app;
    ibb_app_config_t cfg;
    bool have_key;
    uint8_t key[CONSOLE_KEY_LEN];
    bool reboot_requested;
    uint32_t reboots;
    int urandom;
    uint32_t diag_lines;
    /* clock */
    double wall0;
    uint64_t virt0_us;
    uint64_t now_us;
    /* log replay */
    bool have_header;
    ibb_log_header_t hdr;
    float accel_scale, gyro_scale, mag_scale[3];
    uint32_t flags_new_seen, rec_imu;
    float hold_accel[3], hold_gyro[3], hold_mag[3];
    int fatal;
} con_sim_t;

static volatile sig_atomic_t g_stop;

static void on_signal(int sig)
{
    (void)sig;
    g_stop = 1;
}

static double mono_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

/* ---- the console UART ---- */

static int uart_read(void *ctx, uint8_t *buf, size_t max)
{
    con_sim_t *s = ctx;
    size_t n = 0;
    while (n < max && s->rx_tail != s->rx_head) {
        buf[n++] = s->rx[s->rx_tail];
        s->rx_tail = (s->rx_tail + 1u) % RX_RING;
    }
    return (int)n;
}

static int uart_write(void *ctx, const uint8_t *buf, size_t len)
{
    con_sim_t *s = ctx;
    size_t n = TX_BUF - s->tx_len;
    if (n > len) {
        n = len;
    }
    memcpy(s->tx + s->tx_len, buf, n);
    s->tx_len += n;
    return (int)n;
}

static void flush_tx(con_sim_t *s)
{
    while (s->tx_len > 0) {
        const ssize_t w = write(s->fd_out, s->tx, s->tx_len);
        if (w < 0) {
            if (errno == EINTR) {
                continue;
            }
            if (errno == EAGAIN || errno == EWOULDBLOCK) {
                return; /* the reader is slow: keep the bytes, the console's queue backs up */
            }
            if (errno == EIO && s->pty) {
                s->tx_len = 0; /* no client on the pty: output is lost, as on an unplugged cable */
                return;
            }
            fprintf(stderr, "ibb-sim: console: write failed: %s\n", strerror(errno));
            g_stop = 1;
            return;
        }
        memmove(s->tx, s->tx + w, s->tx_len - (size_t)w);
        s->tx_len -= (size_t)w;
    }
}

static void read_input(con_sim_t *s)
{
    if (s->in_eof) {
        return;
    }
    uint8_t buf[512];
    for (;;) {
        const uint32_t used = (s->rx_head + RX_RING - s->rx_tail) % RX_RING;
        size_t room = RX_RING - 1u - used;
        if (room == 0) {
            return;
        }
        if (room > sizeof(buf)) {
            room = sizeof(buf);
        }
        const ssize_t n = read(s->fd_in, buf, room);
        if (n < 0) {
            if (errno == EINTR) {
                continue;
            }
            if (errno == EAGAIN || errno == EWOULDBLOCK || (errno == EIO && s->pty)) {
                return;
            }
            fprintf(stderr, "ibb-sim: console: read failed: %s\n", strerror(errno));
            s->in_eof = true;
            return;
        }
        if (n == 0) {
            if (!s->pty) {
                s->in_eof = true;
            }
            return;
        }
        for (ssize_t i = 0; i < n; i++) {
            s->rx[s->rx_head] = buf[i];
            s->rx_head = (s->rx_head + 1u) % RX_RING;
        }
    }
}

/* Serve I/O until the wall clock reaches the virtual time t_us. */
static void pace_until(con_sim_t *s, uint64_t t_us)
{
    const double due = s->wall0 + (double)(t_us - s->virt0_us) * 1e-6 / s->speed;
    read_input(s); /* every epoch, also when the simulation runs behind the clock and never waits */
    for (;;) {
        flush_tx(s);
        const double left = due - mono_s();
        if (left <= 0.0 || g_stop) {
            return;
        }
        struct pollfd p[2];
        int np = 0;
        if (!s->in_eof) {
            p[np].fd = s->fd_in;
            p[np].events = POLLIN;
            np++;
        }
        if (s->tx_len > 0) {
            p[np].fd = s->fd_out;
            p[np].events = POLLOUT;
            np++;
        }
        int ms = (int)(left * 1000.0);
        if (ms < 0) {
            ms = 0;
        }
        if (np == 0) {
            struct timespec ts = {(time_t)left, (long)((left - floor(left)) * 1e9)};
            nanosleep(&ts, NULL);
            return;
        }
        const int r = poll(p, (nfds_t)np, ms);
        if (r > 0) {
            read_input(s);
        } else if (r == 0 && ms == 0) {
            return; /* under a millisecond left */
        }
    }
}

/* ---- board hooks ---- */

static void hook_reboot(void *ctx)
{
    con_sim_t *s = ctx;
    s->reboot_requested = true; /* done between epochs, not inside the console's own poll */
}

static int hook_key_load(void *ctx, uint8_t key[CONSOLE_KEY_LEN])
{
    con_sim_t *s = ctx;
    if (!s->have_key) {
        return IBB_ENOENT;
    }
    memcpy(key, s->key, CONSOLE_KEY_LEN);
    return IBB_OK;
}

static int hook_key_store(void *ctx, const uint8_t key[CONSOLE_KEY_LEN])
{
    con_sim_t *s = ctx;
    if (s->have_key) {
        return IBB_EBUSY;
    }
    memcpy(s->key, key, CONSOLE_KEY_LEN);
    s->have_key = true;
    return IBB_OK;
}

static int hook_random(void *ctx, uint8_t *buf, size_t n)
{
    con_sim_t *s = ctx;
    if (s->urandom < 0) {
        return IBB_ENOTSUP;
    }
    size_t got = 0;
    while (got < n) {
        const ssize_t r = read(s->urandom, buf + got, n - got);
        if (r <= 0) {
            return IBB_EIO;
        }
        got += (size_t)r;
    }
    return IBB_OK;
}

static void on_diag(void *ctx, int err, const char *what)
{
    con_sim_t *s = ctx;
    if (s->diag_lines < 10) {
        fprintf(stderr, "ibb-sim: firmware: %s (%s)\n", what, ibb_strerror(err));
    }
    s->diag_lines++;
}

static void start_app(con_sim_t *s)
{
    /* A reboot keeps the flash (event records, calibration), as the chip would. */
    static uint8_t flash_keep[HOST_FLASH_SIZE];
    const bool keep = s->reboots > 0;
    if (keep) {
        memcpy(flash_keep, s->hb.flash, sizeof(flash_keep));
    }
    host_board_init(&s->hb);
    if (keep) {
        memcpy(s->hb.flash, flash_keep, sizeof(flash_keep));
    }
    s->hb.hal.console = (hal_uart_t){uart_read, uart_write, NULL, s};
    s->cfg.gnss_configure = false; /* the simulated receiver cannot acknowledge UBX frames */
    const ibb_app_sinks_t sinks = {.diag = on_diag, .ctx = s};
    const int rc = ibb_app_init(&s->app, &s->hb.hal, &s->cfg, &sinks);
    if (rc != IBB_OK) {
        fprintf(stderr, "ibb-sim: console: firmware init reported %s; running with what works\n", ibb_strerror(rc));
    }
    const console_hooks_t hooks = {
        .reboot = hook_reboot,
        .key_load = hook_key_load,
        .key_store = hook_key_store,
        .random = hook_random,
        .reset_cause = s->reboots == 0 ? "power-on" : "console reboot",
        .lockout_base_ms = s->lockout_ms,
        .ctx = s,
    };
    console_set_hooks(&s->app.console, &hooks);
}

/* One epoch at virtual time t_us, with the current model inputs. */
static void epoch(con_sim_t *s, uint64_t t_us)
{
    s->now_us = t_us;
    host_clock_set_us(&s->hb, t_us);
    (void)ibb_app_epoch(&s->app);
    flush_tx(s);
    if (s->reboot_requested) {
        s->reboot_requested = false;
        s->reboots++;
        start_app(s);
    }
}

static void hold_inputs(con_sim_t *s)
{
    host_lsm303_set_accel(&s->hb, s->hold_accel);
    host_lsm303_set_mag(&s->hb, s->hold_mag);
    host_lsm303_set_temp(&s->hb, 25.0f);
    host_l3gd20_set_rate(&s->hb, s->hold_gyro);
}

static bool finished(const con_sim_t *s)
{
    return g_stop || (s->in_eof && s->rx_head == s->rx_tail && console_idle(&s->app.console) && s->tx_len == 0);
}

/* Free-running epochs from t_us until stopped. */
static void run_free(con_sim_t *s, uint64_t t_us)
{
    const uint64_t period = 1000000u / s->cfg.epoch_hz;
    while (!finished(s)) {
        hold_inputs(s);
        epoch(s, t_us);
        t_us += period;
        pace_until(s, t_us);
    }
}

/* ---- log replay ---- */

static void on_record(void *user, uint8_t type, const uint8_t *p, size_t len, uint64_t off)
{
    con_sim_t *s = user;
    if (s->fatal || g_stop || finished(s)) {
        return;
    }
    if (type == IBB_REC_HEADER) {
        if (s->have_header) {
            return;
        }
        ibb_app_config_default(&s->cfg);
        if (ibb_log_decode_header(p, len, &s->hdr) != IBB_OK ||
            ibb_app_config_from_header(&s->cfg, &s->hdr) != IBB_OK) {
            fprintf(stderr, "ibb-sim: %s: offset %llu: header unusable (ranges or calibration)\n", s->log_path,
                    (unsigned long long)off);
            s->fatal = 1;
            return;
        }
        s->accel_scale = lsm303dlhc_accel_mps2_per_count(s->cfg.accel_fs);
        s->gyro_scale = l3gd20_rads_per_count(s->cfg.gyro_fs);
        lsm303dlhc_mag_ut_per_count(s->cfg.mag_gain, s->mag_scale);
        s->have_header = true;
        start_app(s);
        return;
    }
    if (!s->have_header) {
        fprintf(stderr, "ibb-sim: %s: offset %llu: first record is not a HEADER\n", s->log_path,
                (unsigned long long)off);
        s->fatal = 1;
        return;
    }
    if (type == IBB_REC_UART && len >= 8) {
        host_uart_push(&s->hb, p + 8, len - 8);
        return;
    }
    if (type != IBB_REC_IMU) {
        return;
    }
    ibb_log_imu_t r;
    if (ibb_log_decode_imu(p, len, &r) != IBB_OK) {
        return;
    }
    if (s->rec_imu == 0) {
        if (s->pause) {
            /* The console runs (without epochs: the clock stands still) until a command arrives,
             * so a test or an operator can start e.g. `cal accel` before the first sample. */
            fprintf(stderr, "ibb-sim: console: log paused until the first command\n");
            while (!g_stop && !s->in_eof && s->app.console.lines == 0) {
                console_poll(&s->app.console, r.t_us);
                flush_tx(s);
                struct pollfd pf = {s->fd_in, POLLIN, 0};
                if (poll(&pf, 1, 5) > 0) {
                    read_input(s);
                }
            }
        }
        s->virt0_us = r.t_us;
        s->wall0 = mono_s();
    } else if (r.t_us < s->now_us) {
        r.t_us = s->now_us; /* the clock never goes back */
    }
    s->rec_imu++;
    const uint16_t any_new = IBB_IMU_ACCEL_NEW | IBB_IMU_GYRO_NEW | IBB_IMU_MAG_NEW;
    if (r.flags & any_new) {
        s->flags_new_seen++;
    }
    const bool legacy = s->flags_new_seen == 0 && s->rec_imu > 200;
    if (((r.flags & IBB_IMU_ACCEL_NEW) || legacy) && !(r.flags & IBB_IMU_ACCEL_ERR)) {
        for (int i = 0; i < 3; i++) {
            s->hold_accel[i] = (float)r.accel[i] * s->accel_scale;
        }
        host_lsm303_set_accel(&s->hb, s->hold_accel);
    }
    if (((r.flags & IBB_IMU_GYRO_NEW) || legacy) && !(r.flags & IBB_IMU_GYRO_ERR)) {
        for (int i = 0; i < 3; i++) {
            s->hold_gyro[i] = (float)r.gyro[i] * s->gyro_scale;
        }
        host_l3gd20_set_rate(&s->hb, s->hold_gyro);
    }
    if (((r.flags & IBB_IMU_MAG_NEW) || legacy) && !(r.flags & IBB_IMU_MAG_ERR)) {
        for (int i = 0; i < 3; i++) {
            s->hold_mag[i] = (float)r.mag[i] * s->mag_scale[i];
        }
        host_lsm303_set_mag(&s->hb, s->hold_mag);
    }
    if (r.flags & IBB_IMU_TEMP_VALID) {
        host_lsm303_set_temp(&s->hb, (float)r.temp / 8.0f);
    }
    pace_until(s, r.t_us);
    epoch(s, r.t_us);
}

static int run_log(con_sim_t *s)
{
    FILE *in = fopen(s->log_path, "rb");
    if (in == NULL) {
        fprintf(stderr, "ibb-sim: %s: cannot open: %s\n", s->log_path, strerror(errno));
        return 2;
    }
    uint8_t pro[IBB_LOG_FILE_HDR_LEN];
    const size_t got = fread(pro, 1, sizeof(pro), in);
    uint16_t version = 0;
    if (got < sizeof(pro) || ibb_log_check_prologue(pro, got, &version) != IBB_OK) {
        fprintf(stderr, "ibb-sim: %s: offset 0: %s\n", s->log_path,
                got == 0 ? "empty file" : "not a native .ibb log of a version this build reads");
        fclose(in);
        return 2;
    }
    static ibb_log_reader_t reader;
    ibb_log_reader_init(&reader, IBB_LOG_FILE_HDR_LEN, on_record, s);
    uint8_t buf[4096];
    size_t n;
    while (!s->fatal && !finished(s) && (n = fread(buf, 1, sizeof(buf), in)) > 0) {
        ibb_log_reader_feed(&reader, buf, n);
    }
    if (!s->fatal && !finished(s)) {
        ibb_log_reader_finish(&reader);
    }
    fclose(in);
    if (s->fatal) {
        return 2;
    }
    if (!s->have_header) {
        fprintf(stderr, "ibb-sim: %s: no HEADER record\n", s->log_path);
        return 2;
    }
    if (!finished(s)) {
        fprintf(stderr, "ibb-sim: console: log ended at t=%.3f s; holding the last sample\n",
                (double)s->now_us * 1e-6);
        run_free(s, s->now_us + 1000000u / s->cfg.epoch_hz);
    }
    return 0;
}

/* ---- setup ---- */

static int read_key_file(con_sim_t *s, const char *path)
{
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        fprintf(stderr, "ibb-sim: %s: cannot open: %s\n", path, strerror(errno));
        return -1;
    }
    char text[256];
    size_t n = 0;
    int ch;
    while ((ch = fgetc(f)) != EOF) {
        if (ch == ' ' || ch == '\n' || ch == '\r' || ch == '\t') {
            continue;
        }
        if (n + 1 >= sizeof(text)) {
            break;
        }
        text[n++] = (char)ch;
    }
    fclose(f);
    text[n] = '\0';
    if (console_parse_hex(text, s->key, CONSOLE_KEY_LEN) != IBB_OK) {
        fprintf(stderr, "ibb-sim: %s: expected the device key as 64 hex digits\n", path);
        return -1;
    }
    s->have_key = true;
    return 0;
}

static int open_pty(con_sim_t *s)
{
    const int m = posix_openpt(O_RDWR | O_NOCTTY);
    if (m < 0 || grantpt(m) != 0 || unlockpt(m) != 0) {
        fprintf(stderr, "ibb-sim: console: cannot create a pseudo-terminal: %s\n", strerror(errno));
        return -1;
    }
    const char *name = ptsname(m);
    if (name == NULL) {
        fprintf(stderr, "ibb-sim: console: ptsname failed: %s\n", strerror(errno));
        return -1;
    }
    /* Keep the slave open ourselves: clients can come and go without the master seeing a hang-up,
     * and the line starts raw (no echo, no line editing by the tty layer: the console does both). */
    s->pty_slave = open(name, O_RDWR | O_NOCTTY);
    if (s->pty_slave >= 0) {
        struct termios t;
        if (tcgetattr(s->pty_slave, &t) == 0) {
            t.c_iflag &= ~(tcflag_t)(IGNBRK | BRKINT | PARMRK | ISTRIP | INLCR | IGNCR | ICRNL | IXON);
            t.c_oflag &= ~(tcflag_t)OPOST;
            t.c_lflag &= ~(tcflag_t)(ECHO | ECHONL | ICANON | ISIG | IEXTEN);
            t.c_cflag &= ~(tcflag_t)(CSIZE | PARENB);
            t.c_cflag |= CS8;
            (void)tcsetattr(s->pty_slave, TCSANOW, &t);
        }
    }
    (void)fcntl(m, F_SETFL, fcntl(m, F_GETFL) | O_NONBLOCK);
    s->fd_in = m;
    s->fd_out = m;
    fprintf(stderr, "ibb-sim: console: serving on %s\n", name);
    fflush(stderr);
    return 0;
}

static void stdio_setup(con_sim_t *s)
{
    s->fd_in = STDIN_FILENO;
    s->fd_out = STDOUT_FILENO;
    (void)fcntl(s->fd_in, F_SETFL, fcntl(s->fd_in, F_GETFL) | O_NONBLOCK);
    if (isatty(s->fd_in) && tcgetattr(s->fd_in, &s->saved_tty) == 0) {
        struct termios t = s->saved_tty;
        t.c_lflag &= ~(tcflag_t)(ECHO | ICANON); /* the console echoes and edits; Ctrl-C still quits */
        t.c_iflag &= ~(tcflag_t)ICRNL;
        t.c_cc[VMIN] = 0;
        t.c_cc[VTIME] = 0;
        if (tcsetattr(s->fd_in, TCSANOW, &t) == 0) {
            s->in_tty = true;
        }
    }
}

static void usage_err(const char *msg, const char *arg)
{
    fprintf(stderr, "ibb-sim: console: %s%s%s (ibb-sim --help)\n", msg, arg ? " " : "", arg ? arg : "");
}

int cmd_console(int argc, char **argv)
{
    static con_sim_t s; /* large (the board model and the application); one per process */
    memset(&s, 0, sizeof(s));
    s.speed = 1.0;
    s.pty_slave = -1;
    const char *key_file = NULL;
    for (int i = 0; i < argc; i++) {
        const char *a = argv[i];
        if (strcmp(a, "--pty") == 0) {
            s.pty = true;
        } else if (strcmp(a, "--pause") == 0) {
            s.pause = true;
        } else if (strcmp(a, "--log") == 0 && i + 1 < argc) {
            s.log_path = argv[++i];
        } else if (strcmp(a, "--key-file") == 0 && i + 1 < argc) {
            key_file = argv[++i];
        } else if (strcmp(a, "--speed") == 0 && i + 1 < argc) {
            char *end;
            s.speed = strtod(argv[++i], &end);
            if (*end != '\0' || !(s.speed >= 0.01 && s.speed <= 1000.0)) {
                usage_err("--speed: expected a factor in [0.01, 1000], got", argv[i]);
                return 2;
            }
        } else if (strcmp(a, "--lockout-ms") == 0 && i + 1 < argc) {
            char *end;
            const unsigned long v = strtoul(argv[++i], &end, 10);
            if (*end != '\0' || v < 1 || v > 3600000ul) {
                usage_err("--lockout-ms: expected 1..3600000, got", argv[i]);
                return 2;
            }
            s.lockout_ms = (uint32_t)v;
        } else if (strcmp(a, "--log") == 0 || strcmp(a, "--key-file") == 0 || strcmp(a, "--speed") == 0 ||
                   strcmp(a, "--lockout-ms") == 0) {
            usage_err(a, "needs a value");
            return 2;
        } else {
            usage_err("unknown argument", a);
            return 2;
        }
    }
    if (key_file != NULL && read_key_file(&s, key_file) != 0) {
        return 2;
    }
    s.urandom = open("/dev/urandom", O_RDONLY);
    if (s.pty) {
        if (open_pty(&s) != 0) {
            return 2;
        }
    } else {
        stdio_setup(&s);
    }
    (void)fcntl(s.fd_out, F_SETFL, fcntl(s.fd_out, F_GETFL) | O_NONBLOCK);
    struct sigaction sa;
    memset(&sa, 0, sizeof(sa));
    sa.sa_handler = on_signal;
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);

    int rc = 0;
    if (s.log_path != NULL) {
        rc = run_log(&s);
    } else {
        ibb_app_config_default(&s.cfg);
        snprintf(s.cfg.device_id, sizeof(s.cfg.device_id), "ibb-sim");
        const float g[3] = {0.0f, 0.0f, -9.80665f}, m[3] = {20.0f, -5.0f, 45.0f};
        memcpy(s.hold_accel, g, sizeof(g));
        memcpy(s.hold_mag, m, sizeof(m));
        start_app(&s);
        s.wall0 = mono_s();
        s.virt0_us = 0;
        run_free(&s, 0);
    }
    flush_tx(&s);
    if (s.in_tty) {
        (void)tcsetattr(s.fd_in, TCSANOW, &s.saved_tty);
    }
    if (s.urandom >= 0) {
        close(s.urandom);
    }
    return rc;
}
