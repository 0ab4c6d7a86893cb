/*
 * ibb-linux: the Micro-iBB firmware application on a Linux board (Raspberry Pi or similar).
 *
 * The sensors sit on i2c-dev and spidev, the receiver on a termios UART, the LEDs and data-ready
 * lines on libgpiod, and the flash is a file. A CLOCK_MONOTONIC timerfd paces ibb_app_epoch() at
 * the configured epoch rate (200 Hz: every 5 ms); a timer read that reports more than one
 * expiration means epochs were missed (the process was not scheduled in time), and they are
 * counted, not caught up.
 *
 * stdout: one line per navigation output and per collision event (format in docs/bringup.md).
 * stderr: start-up, diagnostics (rate-limited), a status line every 10 s, and a summary at exit.
 * Device key (docs/security.md): --key-file names a write-once file (mode 0600, 64 hex digits,
 * hal_linux/linux_key.h); when it holds a key, event records carry the record chain's tag.
 * `--key-file FILE --key-provision` reads the key from stdin, stores it once and exits.
 * Exit status: 0 clean stop (--epochs reached, SIGINT, SIGTERM); 1 stopped with a runtime
 * problem (raw log could not be written, timer failed); 2 could not start (bad option, a device
 * or file that cannot be opened, sensors not found).
 */
#define _POSIX_C_SOURCE 200809L
#define _DEFAULT_SOURCE

#include <errno.h>
#include <getopt.h>
#include <inttypes.h>
#include <sched.h>
#include <signal.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/timerfd.h>
#include <time.h>
#include <unistd.h>

#include "app/app.h"
#include "hal/err.h"
#include "hal/hal.h"
#include "hal_linux/linux_clock.h"
#include "hal_linux/linux_flash.h"
#include "hal_linux/linux_key.h"
#include "hal_linux/linux_gpio.h"
#include "hal_linux/linux_i2c.h"
#include "hal_linux/linux_spi.h"
#include "hal_linux/linux_uart.h"
#include "log/ibb_log.h"
#include "record/record_mac.h"

#define PROG "ibb-linux"
#define EXIT_RUNTIME 1
#define EXIT_START 2
#define STATUS_PERIOD_US 10000000u
#define DIAG_REPEAT_US 1000000u

typedef struct options {
    const char *i2c;
    const char *spi;
    uint32_t spi_hz;
    const char *gnss;
    uint32_t gnss_baud;
    long gnss_switch_baud; /* -1: the firmware's default; 0: stay at gnss_baud */
    bool gnss_config;
    const char *gpiochip;
    long line[HAL_LINE_COUNT]; /* -1: not wired */
    const char *store;
    bool store_sync;
    const char *raw_log;
    const char *device_id;
    uint64_t epochs; /* 0: until a signal */
    bool rt;
    const char *key_file;
    bool key_provision;
} options_t;

/* Everything lives in static storage: no heap, and ibb_app_t is too big for a comfortable stack. */
static linux_i2c_t g_i2c;
static linux_spi_t g_spi;
static linux_uart_t g_uart;
static linux_gpio_t g_gpio;
static linux_flash_t g_flash;
static uint8_t g_flash_ram[LINUX_FLASH_DEFAULT_SIZE];
static linux_clock_t g_clock;
static linux_key_t g_key;
static hal_board_t g_board;
static ibb_app_t g_app;
static char g_raw_buf[64 * 1024];

static volatile sig_atomic_t g_stop;

typedef struct run_state {
    FILE *raw;
    const char *raw_path;
    bool raw_failed;
    uint64_t raw_bytes;
    bool out_failed;
    /* diag rate limit: the same (err, what) is printed at most once a second */
    int diag_err;
    const char *diag_what;
    uint64_t diag_last_us;
    uint32_t diag_suppressed;
} run_state_t;

static void on_signal(int sig)
{
    (void)sig;
    g_stop = 1;
}

static void usage(FILE *f)
{
    fprintf(f,
            "usage: " PROG " [options]\n"
            "  --i2c DEV            I2C adapter of the LSM303DLHC (default /dev/i2c-1)\n"
            "  --spi DEV            spidev of the L3GD20 (default /dev/spidev0.0)\n"
            "  --spi-hz HZ          SPI clock, 1..%u (default %u)\n"
            "  --gnss DEV           UART of the u-blox receiver (default /dev/ttyS0)\n"
            "  --gnss-baud BAUD     rate the receiver talks at now: 9600 19200 38400 57600 115200 230400\n"
            "                       460800 921600 (default 9600, the u-blox default)\n"
            "  --gnss-switch-baud B rate to switch the receiver to at start-up (UBX CFG-PRT); 0 = stay\n"
            "                       (default: the firmware's, 115200)\n"
            "  --gnss-no-config     send the receiver no UBX configuration (rate, baud, messages)\n"
            "  --gpiochip CHIP      gpiochip for the --line-* options (default gpiochip0)\n"
            "  --line-accel-int1 N  line offset of the accelerometer INT1 (input)\n"
            "  --line-mag-drdy N    line offset of the magnetometer DRDY (input)\n"
            "  --line-gyro-drdy N   line offset of the gyro INT2/DRDY (input)\n"
            "  --line-led N         status LED (output; blinks at 1 Hz while running)\n"
            "  --line-led-event N   event LED (output; lit by the firmware on a collision)\n"
            "  --store FILE         flash emulation file (%u bytes, created if empty; default: RAM)\n"
            "  --store-sync         fsync the store after every write (durable, but delays epochs)\n"
            "  --raw-log FILE       write the raw native log (docs/log-format.md)\n"
            "  --device-id TEXT     device id in the log header, up to 15 chars (default: host name)\n"
            "  --epochs N           stop after N epochs (default: run until SIGINT/SIGTERM)\n"
            "  --rt                 lock memory and run SCHED_FIFO 50 (needs CAP_SYS_NICE)\n"
            "  --key-file FILE      device key (64 hex digits, mode 0600); records are chained when it exists\n"
            "  --key-provision      read the key (64 hex digits) from stdin, store it in --key-file once, exit\n"
            "  --help               this text\n",
            LINUX_SPI_MAX_HZ, LINUX_SPI_DEFAULT_HZ, LINUX_FLASH_DEFAULT_SIZE);
}

/* Strict decimal: the whole text, no sign, within [lo, hi]. */
static int parse_u64(const char *opt, const char *text, uint64_t lo, uint64_t hi, uint64_t *out)
{
    if (text == NULL || text[0] < '0' || text[0] > '9') {
        fprintf(stderr, PROG ": --%s: '%s' is not a number\n", opt, text != NULL ? text : "");
        return -1;
    }
    errno = 0;
    char *end = NULL;
    unsigned long long v = strtoull(text, &end, 10);
    if (errno != 0 || end == text || *end != '\0') {
        fprintf(stderr, PROG ": --%s: '%s' is not a number\n", opt, text);
        return -1;
    }
    if (v < lo || v > hi) {
        fprintf(stderr, PROG ": --%s: %s is out of range %" PRIu64 "..%" PRIu64 "\n", opt, text, lo, hi);
        return -1;
    }
    *out = (uint64_t)v;
    return 0;
}

enum {
    OPT_I2C = 1000, OPT_SPI, OPT_SPI_HZ, OPT_GNSS, OPT_GNSS_BAUD, OPT_GNSS_SWITCH, OPT_GNSS_NOCFG, OPT_GPIOCHIP,
    OPT_L_ACCEL, OPT_L_MAG, OPT_L_GYRO, OPT_L_LED, OPT_L_LED_EVENT,
    OPT_STORE, OPT_STORE_SYNC, OPT_RAW, OPT_DEVID, OPT_EPOCHS, OPT_RT, OPT_HELP, OPT_KEY_FILE,
    OPT_KEY_PROVISION
};

/* Returns 0 to run, 1 for --help, -1 on a bad command line (message printed). */
static int parse_options(int argc, char **argv, options_t *o)
{
    static const struct option longopts[] = {
        {"i2c", required_argument, NULL, OPT_I2C},
        {"spi", required_argument, NULL, OPT_SPI},
        {"spi-hz", required_argument, NULL, OPT_SPI_HZ},
        {"gnss", required_argument, NULL, OPT_GNSS},
        {"gnss-baud", required_argument, NULL, OPT_GNSS_BAUD},
        {"gnss-switch-baud", required_argument, NULL, OPT_GNSS_SWITCH},
        {"gnss-no-config", no_argument, NULL, OPT_GNSS_NOCFG},
        {"gpiochip", required_argument, NULL, OPT_GPIOCHIP},
        {"line-accel-int1", required_argument, NULL, OPT_L_ACCEL},
        {"line-mag-drdy", required_argument, NULL, OPT_L_MAG},
        {"line-gyro-drdy", required_argument, NULL, OPT_L_GYRO},
        {"line-led", required_argument, NULL, OPT_L_LED},
        {"line-led-event", required_argument, NULL, OPT_L_LED_EVENT},
        {"store", required_argument, NULL, OPT_STORE},
        {"store-sync", no_argument, NULL, OPT_STORE_SYNC},
        {"raw-log", required_argument, NULL, OPT_RAW},
        {"device-id", required_argument, NULL, OPT_DEVID},
        {"epochs", required_argument, NULL, OPT_EPOCHS},
        {"rt", no_argument, NULL, OPT_RT},
        {"key-file", required_argument, NULL, OPT_KEY_FILE},
        {"key-provision", no_argument, NULL, OPT_KEY_PROVISION},
        {"help", no_argument, NULL, OPT_HELP},
        {NULL, 0, NULL, 0},
    };
    o->i2c = "/dev/i2c-1";
    o->spi = "/dev/spidev0.0";
    o->spi_hz = LINUX_SPI_DEFAULT_HZ;
    o->gnss = "/dev/ttyS0";
    o->gnss_baud = 9600;
    o->gnss_switch_baud = -1;
    o->gnss_config = true;
    o->gpiochip = "gpiochip0";
    for (int i = 0; i < HAL_LINE_COUNT; i++) {
        o->line[i] = -1;
    }
    o->store = NULL;
    o->store_sync = false;
    o->raw_log = NULL;
    o->device_id = NULL;
    o->epochs = 0;
    o->rt = false;
    o->key_file = NULL;
    o->key_provision = false;

    opterr = 0; /* our own messages */
    for (;;) {
        int idx = 0;
        int c = getopt_long(argc, argv, ":", longopts, &idx); /* ":" reports a missing value as ':' */
        if (c == -1) {
            break;
        }
        uint64_t v = 0;
        int line = -1;
        const char *name = NULL;
        switch (c) {
        case OPT_I2C: o->i2c = optarg; break;
        case OPT_SPI: o->spi = optarg; break;
        case OPT_SPI_HZ:
            if (parse_u64("spi-hz", optarg, 1, LINUX_SPI_MAX_HZ, &v) != 0) {
                return -1;
            }
            o->spi_hz = (uint32_t)v;
            break;
        case OPT_GNSS: o->gnss = optarg; break;
        case OPT_GNSS_BAUD:
            if (parse_u64("gnss-baud", optarg, 1, UINT32_MAX, &v) != 0) {
                return -1;
            }
            if (!linux_uart_baud_supported((uint32_t)v)) {
                fprintf(stderr, PROG ": --gnss-baud: %s is not a supported rate (9600 19200 38400 57600 "
                                "115200 230400 460800 921600)\n", optarg);
                return -1;
            }
            o->gnss_baud = (uint32_t)v;
            break;
        case OPT_GNSS_SWITCH:
            if (parse_u64("gnss-switch-baud", optarg, 0, UINT32_MAX, &v) != 0) {
                return -1;
            }
            if (v != 0 && !linux_uart_baud_supported((uint32_t)v)) {
                fprintf(stderr, PROG ": --gnss-switch-baud: %s is not a supported rate (0 or 9600 19200 38400 "
                                "57600 115200 230400 460800 921600)\n", optarg);
                return -1;
            }
            o->gnss_switch_baud = (long)v;
            break;
        case OPT_GNSS_NOCFG: o->gnss_config = false; break;
        case OPT_GPIOCHIP: o->gpiochip = optarg; break;
        case OPT_L_ACCEL: line = HAL_LINE_ACCEL_INT1; name = "line-accel-int1"; break;
        case OPT_L_MAG: line = HAL_LINE_MAG_DRDY; name = "line-mag-drdy"; break;
        case OPT_L_GYRO: line = HAL_LINE_GYRO_DRDY; name = "line-gyro-drdy"; break;
        case OPT_L_LED: line = HAL_LINE_LED_STATUS; name = "line-led"; break;
        case OPT_L_LED_EVENT: line = HAL_LINE_LED_EVENT; name = "line-led-event"; break;
        case OPT_STORE: o->store = optarg; break;
        case OPT_STORE_SYNC: o->store_sync = true; break;
        case OPT_RAW: o->raw_log = optarg; break;
        case OPT_DEVID:
            if (strlen(optarg) == 0 || strlen(optarg) > 15) {
                fprintf(stderr, PROG ": --device-id: must be 1..15 characters\n");
                return -1;
            }
            o->device_id = optarg;
            break;
        case OPT_EPOCHS:
            if (parse_u64("epochs", optarg, 1, UINT64_MAX, &v) != 0) {
                return -1;
            }
            o->epochs = v;
            break;
        case OPT_RT: o->rt = true; break;
        case OPT_KEY_FILE:
            if (linux_key_init(&g_key, optarg) != IBB_OK) {
                fprintf(stderr, PROG ": --key-file: path must be 1..%u characters\n", LINUX_KEY_PATH_MAX - 5u);
                return -1;
            }
            o->key_file = optarg;
            break;
        case OPT_KEY_PROVISION: o->key_provision = true; break;
        case OPT_HELP: return 1;
        case ':':
            fprintf(stderr, PROG ": %s needs a value (see --help)\n", argv[optind - 1]);
            return -1;
        default:
            fprintf(stderr, PROG ": unknown option '%s' (see --help)\n", argv[optind - 1]);
            return -1;
        }
        if (line >= 0) {
            if (parse_u64(name, optarg, 0, 1023, &v) != 0) {
                return -1;
            }
            o->line[line] = (long)v;
        }
    }
    if (optind < argc) {
        fprintf(stderr, PROG ": unexpected argument '%s' (see --help)\n", argv[optind]);
        return -1;
    }
    if (o->key_provision && o->key_file == NULL) {
        fprintf(stderr, PROG ": --key-provision needs --key-file FILE\n");
        return -1;
    }
    return 0;
}

/* ---- sinks ---- */

static void out_check(run_state_t *rs, int printed)
{
    if (printed < 0 && !rs->out_failed) {
        rs->out_failed = true; /* stdout closed (EPIPE): nobody is listening, stop */
        g_stop = 1;
    }
}

static void sink_raw_log(void *ctx, const uint8_t *frame, size_t len)
{
    run_state_t *rs = ctx;
    if (rs->raw == NULL || rs->raw_failed) {
        return;
    }
    if (fwrite(frame, 1, len, rs->raw) != len) {
        rs->raw_failed = true;
        fprintf(stderr, PROG ": %s: raw log write failed: %s (logging stopped)\n", rs->raw_path,
                strerror(errno));
        return;
    }
    rs->raw_bytes += len;
}

static void sink_nav(void *ctx, const nav_output_t *n)
{
    run_state_t *rs = ctx;
    int r;
    if (n->state == NAV_STATE_NONE) {
        r = printf("nav t_s=%.6f state=%s\n", (double)n->t_us / 1e6, nav_state_str(n->state));
    } else {
        r = printf("nav t_s=%.6f state=%s lat_deg=%.9f lon_deg=%.9f h_m=%.2f vn_mps=%.2f ve_mps=%.2f "
                   "vd_mps=%.2f speed_mps=%.2f roll_deg=%.1f pitch_deg=%.1f yaw_deg=%.1f "
                   "sigma_h_m=%.1f sigma_v_m=%.2f\n",
                   (double)n->t_us / 1e6, nav_state_str(n->state), n->lat_deg, n->lon_deg,
                   (double)n->h_m, (double)n->vel_ned_mps[0], (double)n->vel_ned_mps[1],
                   (double)n->vel_ned_mps[2], (double)n->speed_mps, (double)n->roll_deg,
                   (double)n->pitch_deg, (double)n->yaw_deg, (double)n->sigma_h_m,
                   (double)n->sigma_v_m);
    }
    out_check(rs, r);
}

static void sink_event(void *ctx, const deltav_event_t *ev, const nav_output_t *n)
{
    run_state_t *rs = ctx;
    int r = printf("event no=%" PRIu32 " crash=%" PRIu32 " t0_s=%.6f trigger_s=%.6f end_s=%.6f "
                   "delta_v_kmh=%.2f delta_v_lon_kmh=%.2f delta_v_lat_kmh=%.2f max_delta_v_ms=%.0f "
                   "clipped=%" PRIu32 " nav_state=%s",
                   ev->event_no, ev->crash_no, (double)ev->t0_us / 1e6, (double)ev->trigger_us / 1e6,
                   (double)ev->end_us / 1e6, (double)ev->max_dv_kmh, (double)ev->dv_lon_kmh,
                   (double)ev->dv_lat_kmh, (double)ev->max_dv_ms, ev->clipped_samples,
                   nav_state_str(n->state));
    out_check(rs, r);
    if (n->state != NAV_STATE_NONE) {
        r = printf(" lat_deg=%.9f lon_deg=%.9f sigma_h_m=%.1f speed_kmh=%.1f", n->lat_deg, n->lon_deg,
                   (double)n->sigma_h_m, (double)n->speed_mps * 3.6);
        out_check(rs, r);
    }
    out_check(rs, printf("\n"));
}

static void sink_diag(void *ctx, int err, const char *what)
{
    run_state_t *rs = ctx;
    uint64_t now = linux_clock_now_us(&g_clock);
    if (err == rs->diag_err && what == rs->diag_what && now - rs->diag_last_us < DIAG_REPEAT_US) {
        rs->diag_suppressed++;
        return;
    }
    if (rs->diag_suppressed > 0) {
        fprintf(stderr, PROG ": (last message repeated %" PRIu32 " times)\n", rs->diag_suppressed);
    }
    fprintf(stderr, PROG ": t=%.3f %s: %s\n", (double)now / 1e6, what != NULL ? what : "?",
            ibb_strerror(err));
    rs->diag_err = err;
    rs->diag_what = what;
    rs->diag_last_us = now;
    rs->diag_suppressed = 0;
}

/* ---- start-up ---- */

static int open_devices(const options_t *o)
{
    int rc = linux_i2c_open(&g_i2c, o->i2c);
    if (rc == IBB_ENOTSUP) {
        fprintf(stderr, PROG ": %s: I2C adapter cannot do plain I2C transfers (SMBus only)\n", o->i2c);
        return -1;
    }
    if (rc != 0 && g_i2c.sys_errno == ENOTTY) {
        fprintf(stderr, PROG ": %s: not an I2C adapter (i2c-dev) node\n", o->i2c);
        return -1;
    }
    if (rc != 0) {
        fprintf(stderr, PROG ": %s: cannot open I2C adapter: %s\n", o->i2c, strerror(g_i2c.sys_errno));
        return -1;
    }
    rc = linux_spi_open(&g_spi, o->spi, o->spi_hz);
    if (rc == IBB_ENOTSUP) {
        fprintf(stderr, PROG ": %s: SPI controller refused mode 3\n", o->spi);
        return -1;
    }
    if (rc != 0 && g_spi.sys_errno == ENOTTY) {
        fprintf(stderr, PROG ": %s: not a spidev node\n", o->spi);
        return -1;
    }
    if (rc != 0) {
        fprintf(stderr, PROG ": %s: cannot open SPI device at %" PRIu32 " Hz: %s\n", o->spi, o->spi_hz,
                strerror(g_spi.sys_errno));
        return -1;
    }
    rc = linux_uart_open(&g_uart, o->gnss, o->gnss_baud);
    if (rc == IBB_ENOTSUP) {
        fprintf(stderr, PROG ": %s: not a serial port: %s\n", o->gnss, strerror(g_uart.sys_errno));
        return -1;
    }
    if (rc != 0) {
        fprintf(stderr, PROG ": %s: cannot open GNSS UART at %" PRIu32 " baud: %s\n", o->gnss, o->gnss_baud,
                strerror(g_uart.sys_errno));
        return -1;
    }
    linux_gpio_init(&g_gpio);
    bool any_line = false;
    for (int i = 0; i < HAL_LINE_COUNT; i++) {
        any_line = any_line || o->line[i] >= 0;
    }
    if (any_line) {
        if (linux_gpio_open(&g_gpio, o->gpiochip) != 0) {
            fprintf(stderr, PROG ": %s: cannot open GPIO chip: %s\n", o->gpiochip, strerror(g_gpio.sys_errno));
            return -1;
        }
        static const char *const names[HAL_LINE_COUNT] = {"accel INT1", "mag DRDY", "gyro DRDY",
                                                          "status LED", "event LED"};
        for (int i = 0; i < HAL_LINE_COUNT; i++) {
            if (o->line[i] < 0) {
                continue;
            }
            bool output = (i == HAL_LINE_LED_STATUS || i == HAL_LINE_LED_EVENT);
            rc = linux_gpio_request(&g_gpio, (enum hal_line)i, (unsigned int)o->line[i], output);
            if (rc == IBB_EINVAL) {
                fprintf(stderr, PROG ": %s: line %ld (%s): no such line on this chip\n", o->gpiochip,
                        o->line[i], names[i]);
                return -1;
            }
            if (rc != 0) {
                fprintf(stderr, PROG ": %s: line %ld (%s): cannot request: %s\n", o->gpiochip, o->line[i],
                        names[i], strerror(g_gpio.sys_errno));
                return -1;
            }
        }
    }
    if (o->store != NULL) {
        rc = linux_flash_open(&g_flash, o->store, LINUX_FLASH_DEFAULT_SIZE, LINUX_FLASH_DEFAULT_PAGE);
        if (rc == IBB_EBUSY) {
            fprintf(stderr, PROG ": %s: store file is in use by another process\n", o->store);
            return -1;
        }
        if (rc == IBB_EINVAL && g_flash.sys_errno == 0) {
            fprintf(stderr, PROG ": %s: store file is not %u bytes: not a store of this board (left unchanged)\n",
                    o->store, LINUX_FLASH_DEFAULT_SIZE);
            return -1;
        }
        if (rc != 0) {
            fprintf(stderr, PROG ": %s: cannot open store file: %s\n", o->store, strerror(g_flash.sys_errno));
            return -1;
        }
        /* Default: start write-back at once without waiting for the disk (hal_linux/linux_flash.h:
         * an fsync per 32-byte program costs 2 ms mean, 17 ms max, on a virtual disk). */
        linux_flash_set_sync(&g_flash, o->store_sync ? 1 : 0);
    } else {
        (void)linux_flash_open_ram(&g_flash, g_flash_ram, LINUX_FLASH_DEFAULT_SIZE, LINUX_FLASH_DEFAULT_PAGE);
    }
    return 0;
}

static void close_devices(void)
{
    linux_gpio_close(&g_gpio);
    linux_flash_close(&g_flash);
    linux_uart_close(&g_uart);
    linux_spi_close(&g_spi);
    linux_i2c_close(&g_i2c);
}

static void build_board(void)
{
    memset(&g_board, 0, sizeof g_board);
    g_board.name = "linux";
    linux_i2c_bind(&g_i2c, &g_board.i2c);
    linux_spi_bind(&g_spi, &g_board.spi_gyro);
    linux_uart_bind(&g_uart, &g_board.gnss);
    /* console: none (NULL functions); stdout/stderr play that part */
    linux_clock_init(&g_clock);
    linux_clock_bind(&g_clock, &g_board.clock);
    linux_gpio_bind(&g_gpio, &g_board.gpio);
    linux_flash_bind(&g_flash, &g_board.flash);
}

static int open_raw_log(run_state_t *rs, const options_t *o, const ibb_app_config_t *cfg)
{
    rs->raw = fopen(o->raw_log, "wb");
    if (rs->raw == NULL) {
        fprintf(stderr, PROG ": %s: cannot create raw log: %s\n", o->raw_log, strerror(errno));
        return -1;
    }
    rs->raw_path = o->raw_log;
    (void)setvbuf(rs->raw, g_raw_buf, _IOFBF, sizeof g_raw_buf);
    uint8_t buf[IBB_LOG_FRAME_OVERHEAD + IBB_LOG_HEADER_LEN];
    size_t n = ibb_log_write_prologue(buf, sizeof buf);
    sink_raw_log(rs, buf, n);
    ibb_log_header_t h;
    ibb_app_log_header(cfg, &h);
    int len = ibb_log_encode_header(&h, buf, sizeof buf);
    if (len < 0) {
        fprintf(stderr, PROG ": %s: cannot encode the log header: %s\n", o->raw_log, ibb_strerror(len));
        return -1;
    }
    sink_raw_log(rs, buf, (size_t)len);
    return rs->raw_failed ? -1 : 0;
}

static int close_raw_log(run_state_t *rs)
{
    if (rs->raw == NULL) {
        return 0;
    }
    int bad = rs->raw_failed;
    if (fflush(rs->raw) != 0 || fsync(fileno(rs->raw)) != 0) {
        if (!bad) {
            fprintf(stderr, PROG ": %s: raw log flush failed: %s\n", rs->raw_path, strerror(errno));
        }
        bad = 1;
    }
    if (fclose(rs->raw) != 0 && !bad) {
        fprintf(stderr, PROG ": %s: raw log close failed: %s\n", rs->raw_path, strerror(errno));
        bad = 1;
    }
    rs->raw = NULL;
    return bad ? -1 : 0;
}

static void go_realtime(void)
{
    if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0) {
        fprintf(stderr, PROG ": warning: mlockall: %s (page faults may delay epochs)\n", strerror(errno));
    }
    struct sched_param sp;
    memset(&sp, 0, sizeof sp);
    sp.sched_priority = 50;
    if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0) {
        fprintf(stderr, PROG ": warning: SCHED_FIFO: %s (running at normal priority)\n", strerror(errno));
    }
}

static int install_signals(void)
{
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = 0; /* no SA_RESTART: the blocking timer read returns EINTR */
    if (sigaction(SIGINT, &sa, NULL) != 0 || sigaction(SIGTERM, &sa, NULL) != 0) {
        return -1;
    }
    sa.sa_handler = SIG_IGN; /* a closed stdout pipe shows as a failed printf, handled */
    return sigaction(SIGPIPE, &sa, NULL);
}

static void print_status(const char *what, uint64_t epochs, uint64_t timer_missed)
{
    const ibb_app_stats_t *s = &g_app.stats;
    fprintf(stderr,
            PROG ": %s t=%.1f epochs=%" PRIu64 " timer_missed=%" PRIu64 " app_missed=%" PRIu32
                 " errors accel=%" PRIu32 " gyro=%" PRIu32 " mag=%" PRIu32 " gnss=%" PRIu32
                 " stale accel=%" PRIu32 " gyro=%" PRIu32 " fixes=%" PRIu32 " events=%" PRIu32
                 " clipped=%" PRIu32 "\n",
            what, (double)linux_clock_now_us(&g_clock) / 1e6, epochs, timer_missed, s->missed_epochs,
            s->accel_errors, s->gyro_errors, s->mag_errors, s->gnss_errors, s->accel_stale, s->gyro_stale,
            s->gnss_fixes, s->events, s->clipped_accel_samples);
}

/* --key-provision: one line of 64 hex digits on stdin (not on the command line, where other users
 * could see it), stored once. 0 or EXIT_START with one line of error. */
static int provision_key(const char *path)
{
    char line[160];
    if (fgets(line, sizeof line, stdin) == NULL) {
        fprintf(stderr, PROG ": --key-provision: no key on stdin (64 hex digits expected)\n");
        return EXIT_START;
    }
    size_t n = strlen(line);
    while (n > 0u && (line[n - 1u] == '\n' || line[n - 1u] == '\r')) {
        line[--n] = '\0';
    }
    uint8_t key[LINUX_KEY_LEN];
    int rc = n == 2u * LINUX_KEY_LEN ? console_parse_hex(line, key, sizeof key) : IBB_EINVAL;
    secure_zero(line, sizeof line);
    if (rc != IBB_OK) {
        fprintf(stderr, PROG ": --key-provision: expected 64 hex digits on stdin\n");
        return EXIT_START;
    }
    rc = linux_key_store(&g_key, key);
    uint8_t back[LINUX_KEY_LEN];
    const int rb = rc == IBB_OK ? linux_key_load(&g_key, back) : rc;
    const bool same = rb == IBB_OK && memcmp(back, key, sizeof key) == 0;
    secure_zero(key, sizeof key);
    secure_zero(back, sizeof back);
    if (rc == IBB_EBUSY) {
        fprintf(stderr, PROG ": %s: a key is already provisioned; it is never replaced\n", path);
        return EXIT_START;
    }
    if (rc == IBB_EINVAL) {
        fprintf(stderr, PROG ": --key-provision: refusing an all-zero or all-ones key\n");
        return EXIT_START;
    }
    if (rc != IBB_OK || !same) {
        fprintf(stderr, PROG ": %s: storing the key failed: %s\n", path,
                g_key.sys_errno != 0 ? strerror(g_key.sys_errno) : "it does not read back");
        return EXIT_START;
    }
    fprintf(stderr, PROG ": %s: key provisioned (mode 0600, write-once)\n", path);
    return 0;
}

/* --key-file at start-up: IBB_OK with the key, IBB_ENOENT (none yet: records not chained), or a
 * message and EXIT_START. */
static int load_key(const char *path, uint8_t key[LINUX_KEY_LEN], bool *have)
{
    *have = false;
    const int rc = linux_key_load(&g_key, key);
    if (rc == IBB_OK) {
        *have = true;
        return 0;
    }
    if (rc == IBB_ENOENT) {
        fprintf(stderr, PROG ": %s: no device key yet (--key-provision); records are not chained\n", path);
        return 0;
    }
    fprintf(stderr, PROG ": %s: %s\n", path,
            g_key.why != NULL ? g_key.why : (g_key.sys_errno != 0 ? strerror(g_key.sys_errno) : ibb_strerror(rc)));
    return EXIT_START;
}

int main(int argc, char **argv)
{
    options_t o;
    int pr = parse_options(argc, argv, &o);
    if (pr == 1) {
        usage(stdout);
        return 0;
    }
    if (pr != 0) {
        return EXIT_START;
    }
    if (o.key_provision) {
        return provision_key(o.key_file);
    }
    uint8_t key[LINUX_KEY_LEN];
    bool have_key = false;
    if (o.key_file != NULL && load_key(o.key_file, key, &have_key) != 0) {
        return EXIT_START;
    }
    (void)setvbuf(stdout, NULL, _IOLBF, 0); /* one line at a time into a pipe */
    if (install_signals() != 0) {
        fprintf(stderr, PROG ": cannot install signal handlers: %s\n", strerror(errno));
        return EXIT_START;
    }
    if (open_devices(&o) != 0) {
        close_devices();
        return EXIT_START;
    }
    build_board();

    ibb_app_config_t cfg;
    ibb_app_config_default(&cfg);
    memset(cfg.device_id, 0, sizeof cfg.device_id);
    if (o.device_id != NULL) {
        memcpy(cfg.device_id, o.device_id, strlen(o.device_id));
    } else {
        char host[256];
        if (gethostname(host, sizeof host) != 0 || host[0] == '\0') {
            strcpy(host, "linux");
        }
        host[sizeof host - 1u] = '\0';
        size_t n = strlen(host);
        if (n > sizeof cfg.device_id - 1u) {
            n = sizeof cfg.device_id - 1u; /* first 15 characters */
        }
        memcpy(cfg.device_id, host, n);
    }
    cfg.device_id[sizeof cfg.device_id - 1u] = '\0';
    cfg.stream_raw_log = (o.raw_log != NULL);
    /* The receiver talks at --gnss-baud now; the start-up sequence switches it (and this UART) to
     * --gnss-switch-baud once it acknowledged, and falls back to --gnss-baud if it never answers. */
    cfg.gnss_configure = o.gnss_config;
    cfg.gnss_cfg.baud_from = o.gnss_baud;
    if (o.gnss_switch_baud >= 0) {
        cfg.gnss_cfg.baud = (uint32_t)o.gnss_switch_baud;
    }
    if (cfg.gnss_cfg.baud == o.gnss_baud) {
        cfg.gnss_cfg.baud = 0; /* already there: no CFG-PRT step */
    }

    run_state_t rs;
    memset(&rs, 0, sizeof rs);
    rs.diag_err = 1; /* no real error code is positive: the first diag always prints */
    if (o.raw_log != NULL && open_raw_log(&rs, &o, &cfg) != 0) {
        (void)close_raw_log(&rs);
        close_devices();
        return EXIT_START;
    }
    ibb_app_sinks_t sinks = {
        .raw_log = sink_raw_log, .nav = sink_nav, .event = sink_event, .diag = sink_diag, .ctx = &rs};

    fprintf(stderr,
            PROG ": i2c %s, spi %s @ %" PRIu32 " Hz, gnss %s @ %" PRIu32 " baud, store %s%s%s, raw log %s, "
                 "device %s, %u Hz\n",
            o.i2c, o.spi, o.spi_hz, o.gnss, o.gnss_baud, o.store != NULL ? o.store : "RAM",
            g_flash.created ? " (created)" : "", (o.store != NULL && o.store_sync) ? " (sync)" : "",
            o.raw_log != NULL ? o.raw_log : "off", cfg.device_id, (unsigned)cfg.epoch_hz);

    int rc = ibb_app_init(&g_app, &g_board, &cfg, &sinks);
    if (rc != 0) {
        fprintf(stderr, PROG ": sensor start-up failed: %s (see the message above; docs/bringup.md)\n",
                ibb_strerror(rc));
        (void)close_raw_log(&rs);
        close_devices();
        return EXIT_START;
    }
    if (o.key_file != NULL) {
        /* The key store for the application (it keys the chain from key_load when a record is
         * stored) and, with a key, the chain keyed now. No console on this board: no random hook. */
        const console_hooks_t hooks = {.key_load = linux_key_load, .key_store = linux_key_store, .ctx = &g_key};
        console_set_hooks(&g_app.console, &hooks);
        if (have_key) {
            record_mac_set_key(&g_app.store.mac, key);
            fprintf(stderr, PROG ": %s: device key loaded; event records are chained\n", o.key_file);
        }
        secure_zero(key, sizeof key);
    }
    fprintf(stderr, PROG ": sensors ready, running\n");
    if (o.rt) {
        go_realtime();
    }

    int tfd = timerfd_create(CLOCK_MONOTONIC, TFD_CLOEXEC);
    if (tfd < 0) {
        fprintf(stderr, PROG ": timerfd_create: %s\n", strerror(errno));
        (void)close_raw_log(&rs);
        close_devices();
        return EXIT_START;
    }
    const uint64_t period_ns = 1000000000u / (cfg.epoch_hz != 0 ? cfg.epoch_hz : 200u); /* 5 ms */
    struct itimerspec its;
    memset(&its, 0, sizeof its);
    its.it_interval.tv_sec = (time_t)(period_ns / 1000000000u);
    its.it_interval.tv_nsec = (long)(period_ns % 1000000000u);
    its.it_value = its.it_interval;
    if (timerfd_settime(tfd, 0, &its, NULL) != 0) {
        fprintf(stderr, PROG ": timerfd_settime: %s\n", strerror(errno));
        (void)close(tfd);
        (void)close_raw_log(&rs);
        close_devices();
        return EXIT_START;
    }

    int status = 0;
    uint64_t epochs = 0, timer_missed = 0;
    uint64_t next_status_us = STATUS_PERIOD_US;
    const uint64_t blink_epochs = (uint64_t)cfg.epoch_hz / 2u; /* toggle every 0.5 s: 1 Hz blink */
    int led = 0;
    while (!g_stop && (o.epochs == 0 || epochs < o.epochs)) {
        uint64_t expirations = 0;
        ssize_t n = read(tfd, &expirations, sizeof expirations);
        if (n < 0 && errno == EINTR) {
            continue; /* a signal: the loop condition decides */
        }
        if (n != (ssize_t)sizeof expirations) {
            fprintf(stderr, PROG ": epoch timer read failed: %s\n", n < 0 ? strerror(errno) : "short read");
            status = EXIT_RUNTIME;
            break;
        }
        if (expirations > 1) {
            timer_missed += expirations - 1u; /* late: skip them, do not run a burst of epochs */
        }
        (void)ibb_app_epoch(&g_app); /* failures reach the diag sink and the stats */
        epochs++;
        if (blink_epochs > 0 && epochs % blink_epochs == 0) {
            led = !led;
            (void)g_board.gpio.write(g_board.gpio.ctx, HAL_LINE_LED_STATUS, led); /* ENOTSUP if unwired */
        }
        if (linux_clock_now_us(&g_clock) >= next_status_us) {
            print_status("status", epochs, timer_missed);
            next_status_us += STATUS_PERIOD_US;
        }
    }
    (void)close(tfd);
    if (rs.diag_suppressed > 0) {
        fprintf(stderr, PROG ": (last message repeated %" PRIu32 " times)\n", rs.diag_suppressed);
    }
    print_status(g_stop ? "stopped" : "done", epochs, timer_missed);
    if (o.raw_log != NULL) {
        uint64_t bytes = rs.raw_bytes;
        if (close_raw_log(&rs) != 0 || rs.raw_failed) {
            status = EXIT_RUNTIME;
        } else {
            fprintf(stderr, PROG ": %s: %" PRIu64 " bytes\n", o.raw_log, bytes);
        }
    }
    if (rs.out_failed && status == 0) {
        status = EXIT_RUNTIME;
    }
    close_devices();
    fflush(stdout);
    return status;
}
