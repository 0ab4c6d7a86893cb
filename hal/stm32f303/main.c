/*
 * Firmware entry for the STM32F303: clocks, board, application, then one epoch per 200 Hz tick.
 *
 * Error handling keeps the box running on what works:
 *  - ibb_app_init() failing (a sensor missing or not answering) is reported on the console and
 *    by the error LED, and the epoch loop runs anyway: the application counts the failed reads
 *    and still navigates on what it has (GNSS alone if need be).
 *  - Once a second, a sensor whose driver is not ready, or whose reads failed for most of the
 *    last second, is re-initialised (after an I2C bus recovery for the LSM303DLHC), at most
 *    every RETRY_S seconds.
 *  - The error LED (LD10, red) blinks the magnitude of the last error code (IBB_EIO = 1 flash,
 *    IBB_ETIMEDOUT = 2, IBB_ENODEV = 3, ...), then pauses 1 s; it is dark when all is well.
 *  - Heartbeat LED (LD7, green) toggles every 0.5 s while epochs run; LD6 (green, the
 *    application's status line) is lit while navigation has a fresh GNSS fix.
 *  - The independent watchdog (3 s during start-up, then ~0.5 s) resets a hung loop; a fault handler records the fault
 *    and resets, and the record is printed at the next boot.
 * Console (USART1, 115200 8N1) is text only: the raw native log needs a binary channel and more
 * bandwidth than this console has, so stream_raw_log stays off on this board.
 * Device key (docs/security.md): a write-once slot in its own flash page (key_slot.c, stm32f303.ld).
 * The console's key_load / key_store hooks use it (`key provision`, `auth`); at boot a provisioned
 * key keys the event-record chain. The console's random hook is stm32_entropy (ADC noise).
 */
#include <stdint.h>
#include <string.h>

#include "app/app.h"
#include "console/console_line.h"
#include "hal/err.h"
#include "record/record_mac.h"
#include "stm32f303/board.h"
#include "stm32f303/key_slot.h"
#include "stm32f303/regs.h"

#define EPOCH_HZ 200u
#define RETRY_S 2u
#define STATUS_PERIOD_S 10u
#define NAV_PRINT_DECIM 10u        /* nav outputs come at 10 Hz; print 1 Hz */
#define DIAG_LINES_PER_S 8u
#define WATCHDOG_MS 500u
#define WATCHDOG_INIT_MS 3000u
#define BOOT_LINE_WAIT_US 50000u   /* a 192-byte line takes 17 ms at 115200 baud */

/* In .noinit: startup does not zero it, so an event the recorder had sealed when a watchdog or
 * fault reset came is still there for ibb_app_recover() (firmware/app/app.h). ibb_app_init()
 * initialises everything else; nothing touches s_app before it. A power cut loses the content. */
static ibb_app_t s_app __attribute__((section(".noinit")));
static bool s_had_fault; /* the fault handler left a record before this reset */

static uint32_t s_epoch;
static bool s_looping;             /* the epoch loop runs: never wait for the console UART */

/* The device-key slot: one flash page of its own (stm32f303.ld), write-once (key_slot.h). */
static hal_flash_t s_key_flash;
static key_slot_t s_key_slot;
static int s_key_slot_rc = IBB_ENOTSUP;

static struct {
    uint32_t diag_in_window, diag_suppressed, lines_dropped, nav_calls;
    int last_err;                  /* drives the error LED; 0 = none */
    uint32_t last_err_epoch;
    nav_state_t nav_state;
} s_con;

/* The text of a, then of b (NULL: none), as one console line with CR LF (the console's line
 * formatter, console/console_line.h: one formatter in the image). */
static void con_line2(const con_line_t *a, const con_line_t *b)
{
    const size_t n = (size_t)a->n + (b != NULL ? b->n : 0u) + 2u;
    stm32_uart_t *u = &g_stm32_board.console;
    if (!s_looping && u->ready) {
        /* Before the epoch loop (boot lines, init diagnostics) waiting is allowed: bounded. */
        const uint64_t t0 = stm32_now_us();
        for (uint32_t k = 0; stm32_uart_tx_free(u) < n && stm32_now_us() - t0 < BOOT_LINE_WAIT_US && k < 1000000u;
             k++) {
            /* the count bounds it too, should TIM2 not run */
        }
    }
    if (!u->ready || stm32_uart_tx_free(u) < n) {
        s_con.lines_dropped++; /* whole lines or nothing: no half lines on the console */
        return;
    }
    (void)stm32_uart_write(u, (const uint8_t *)a->buf, a->n);
    if (b != NULL) {
        (void)stm32_uart_write(u, (const uint8_t *)b->buf, b->n);
    }
    (void)stm32_uart_write(u, (const uint8_t *)"\r\n", 2u);
}

static void con_line(const con_line_t *l)
{
    con_line2(l, NULL);
}

static void note_error(int err)
{
    if (err < 0) {
        s_con.last_err = err;
        s_con.last_err_epoch = s_epoch;
    }
}

static void sink_diag(void *ctx, int err, const char *what)
{
    (void)ctx;
    note_error(err);
    if (s_con.diag_in_window >= DIAG_LINES_PER_S) {
        s_con.diag_suppressed++;
        return;
    }
    s_con.diag_in_window++;
    con_line_t l;
    cl_init(&l);
    cl_fmt(&l, "E %s %s", ibb_strerror(err), what);
    con_line(&l);
}

static void info(const char *what)
{
    con_line_t l;
    cl_init(&l);
    cl_fmt(&l, "I %s", what);
    con_line(&l);
}

static void sink_nav(void *ctx, const nav_output_t *o)
{
    (void)ctx;
    s_con.nav_state = o->state;
    if (s_con.nav_calls++ % NAV_PRINT_DECIM != 0u) {
        return;
    }
    con_line_t l;
    cl_init(&l);
    cl_fmt(&l, "N t=%T %s", &o->t_us, nav_state_str(o->state));
    if (o->state != NAV_STATE_NONE) {
        cl_fmt(&l, " lat=%L lon=%L h=%1 v=%2 yaw=%1 sh=%1", &o->lat_deg, &o->lon_deg, &o->h_m, &o->speed_mps,
              &o->yaw_deg, &o->sigma_h_m);
    }
    con_line(&l);
}

static void sink_event(void *ctx, const deltav_event_t *ev, const nav_output_t *at_t0)
{
    (void)ctx;
    con_line_t l;
    cl_init(&l);
    cl_fmt(&l, "EV %u crash=%u t0=%T dv_lon=%2 dv_lat=%2 max=%2 at_ms=%0 clipped=%u", ev->event_no, ev->crash_no,
          &ev->t0_us, &ev->dv_lon_kmh, &ev->dv_lat_kmh, &ev->max_dv_kmh, &ev->max_dv_ms, ev->clipped_samples);
    if (at_t0 != NULL && at_t0->state != NAV_STATE_NONE) {
        cl_fmt(&l, " lat=%L lon=%L v=%2", &at_t0->lat_deg, &at_t0->lon_deg, &at_t0->speed_mps);
    }
    con_line(&l);
    /* The app itself persists the record in the reserved flash pages (firmware/record/store.c,
     * one flash operation per epoch); this line is the live console notice. */
}

/* The reset cause for the console's `status`: RCC_CSR flags at boot (RM0316 7.4.10), plus "fault"
 * when the fault handler left a record in .noinit SRAM before it reset the chip. */
static char s_reset_cause[72];

/* s appended to s_reset_cause at n (truncated to its size); the new length */
static size_t cause_append(size_t n, const char *s)
{
    for (; *s != '\0' && n < sizeof(s_reset_cause) - 1u; s++) {
        s_reset_cause[n++] = *s;
    }
    return n;
}

static void reset_cause_text(uint32_t csr, bool fault)
{
    static const struct { uint32_t bit; const char *name; } k_flags[] = {
        {RCC_CSR_LPWRRSTF, "low-power"}, {RCC_CSR_WWDGRSTF, "window-watchdog"},
        {RCC_CSR_IWDGRSTF, "watchdog"}, {RCC_CSR_SFTRSTF, "software"}, {RCC_CSR_PORRSTF, "power-on"},
        {RCC_CSR_PINRSTF, "pin"}, {RCC_CSR_OBLRSTF, "option-bytes"},
    };
    size_t n = 0;
    for (size_t i = 0; i < sizeof(k_flags) / sizeof(k_flags[0]); i++) {
        if ((csr & k_flags[i].bit) != 0u) {
            n = cause_append(cause_append(n, n ? "+" : ""), k_flags[i].name);
        }
    }
    /* A power-on reset also sets PINRSTF on this family: report it as power-on. */
    if ((csr & RCC_CSR_PORRSTF) != 0u && (csr & ~(RCC_CSR_PORRSTF | RCC_CSR_PINRSTF) & 0xFE000000u) == 0u) {
        n = cause_append(0, "power-on");
    }
    n = cause_append(n, fault ? (n ? " after a fault" : "fault") : (n ? "" : "unknown"));
    s_reset_cause[n] = '\0';
}

static void board_reboot(void *ctx)
{
    (void)ctx;
    stm32_system_reset();
}

static int board_key_load(void *ctx, uint8_t key[CONSOLE_KEY_LEN])
{
    (void)ctx;
    return s_key_slot_rc != IBB_OK ? s_key_slot_rc : key_slot_load(&s_key_slot, key);
}

/* Once, at manufacturing (`key provision`). One page erase (20-40 ms: the epoch loop stalls that
 * long, the UART and tick handlers keep running) only if the page is not blank. */
static int board_key_store(void *ctx, const uint8_t key[CONSOLE_KEY_LEN])
{
    (void)ctx;
    return s_key_slot_rc != IBB_OK ? s_key_slot_rc : key_slot_store(&s_key_slot, key);
}

static void wipe(void *p, size_t n)
{
    volatile uint8_t *b = p;
    for (size_t i = 0; i < n; i++) {
        b[i] = 0u;
    }
}

/* The key page as a hal_flash_t of its own, and the key (if provisioned) into the record chain. */
static void key_setup(void)
{
    s_key_flash = (hal_flash_t){
        .read = stm32_flash_read,
        .program = stm32_flash_program,
        .erase_page = stm32_flash_erase_page,
        .page_size = FLASH_PAGE_SIZE,
        .size = stm32_key_size(),
        .ctx = (void *)stm32_flash_key_region(),
    };
    s_key_slot_rc = key_slot_init(&s_key_slot, &s_key_flash, 0);
    key_slot_state_t st = KEY_SLOT_INVALID;
    const int rc = s_key_slot_rc == IBB_OK ? key_slot_state(&s_key_slot, &st) : s_key_slot_rc;
    if (rc != IBB_OK) {
        sink_diag(NULL, rc, "key: the key page cannot be read; no device key");
        return;
    }
    if (st == KEY_SLOT_VALID) {
        uint8_t key[CONSOLE_KEY_LEN];
        if (key_slot_load(&s_key_slot, key) == IBB_OK) {
            record_mac_set_key(&s_app.store.mac, key); /* records from now on carry the chain tag */
        }
        wipe(key, sizeof(key));
        info("key: provisioned; event records are chained");
    } else {
        info(st == KEY_SLOT_EMPTY ? "key: not provisioned; records not chained"
                                  : "key: no valid key (interrupted provisioning?)");
    }
}

/* labels[i] (consecutive NUL-terminated strings) then v[i] in decimal, for i < n; the labels
 * after them */
static const char *fmt_fields(con_line_t *l, const char *labels, const uint32_t *v, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        cl_str(l, labels);
        while (*labels++ != '\0') {
        }
        cl_u32(l, v[i]);
    }
    return labels;
}

static void print_boot(const stm32_clocks_t *clk, const ibb_app_config_t *cfg)
{
    con_line_t l;
    cl_init(&l);
    cl_fmt(&l, "Micro-iBB " IBB_FW_VERSION " stm32f303 id=%s sysclk=%u%s%s reset=", cfg->device_id, clk->sysclk_hz,
          clk->hse_ok ? " hse=bypass" : " hse=FAILED(hsi)", clk->pll_ok ? "" : " pll=FAILED");
    const uint8_t rf = (uint8_t)(stm32_reset_flags() >> 24);
    cl_str(&l, "0x");
    cl_hex(&l, &rf, 1u);
    cl_fmt(&l, " flash_kb=%u", (unsigned)STM32_FLASH_SIZE_KB);
    con_line(&l);

    cl_init(&l);
    cl_fmt(&l, "M nv=%x size=%u events=+%u/%u calib=+%u/%u", stm32_nv_base(), stm32_nv_size(), stm32_nv_events_offset(),
          stm32_nv_events_size(), stm32_nv_calib_offset(), stm32_nv_calib_size());
    con_line(&l);

    stm32_fault_record_t f;
    const bool had_fault = stm32_fault_take(&f);
    s_had_fault = had_fault;
    reset_cause_text(stm32_reset_flags(), had_fault);
    if (had_fault) {
        cl_init(&l);
        cl_fmt(&l, "F fault exc=%u pc=%x lr=%x cfsr=%x hfsr=%x bfar=%x n=%u", f.psr & 0x1FFu, f.pc, f.lr, f.cfsr, f.hfsr,
              f.bfar, f.count);
        con_line(&l);
    }
    const stm32_board_t *b = &g_stm32_board;
    const int rcs[5] = {b->timer_rc, b->i2c_rc, b->spi_rc, b->gnss_rc, b->console_rc};
    static const char *const names[5] = {"timer", "i2c1", "spi1", "usart2", "usart1"};
    for (int i = 0; i < 5; i++) {
        if (rcs[i] != IBB_OK) {
            cl_init(&l);
            cl_fmt(&l, "E %s board: %s init failed", ibb_strerror(rcs[i]), names[i]);
            con_line(&l);
            note_error(rcs[i]);
        }
    }
}

static void print_status(void)
{
    const ibb_app_stats_t *st = &s_app.stats;
    const stm32_board_t *b = &g_stm32_board;
    const uint32_t v[] = {st->epochs,          st->missed_epochs,  stm32_ticks_skipped(), st->accel_errors,
                          st->gyro_errors,     st->mag_errors,     st->gnss_errors,       st->gnss_fixes,
                          st->events,          b->gnss.rx_overrun, b->gnss.rx_dropped,    b->gnss.rx_framing,
                          b->i2c.nacks,        b->i2c.timeouts,    b->i2c.recoveries,     s_con.diag_suppressed,
                          s_con.lines_dropped, stm32_stack_unused()};
    static const char labels[] = "S ep=\0 miss=\0 skip=\0 err a/g/m/n=\0/\0/\0/\0 fix=\0 ev=\0 uart ovr/drop/fe=\0/\0/\0"
                                 " i2c nak/to/rec=\0/\0/\0 diag_supp=\0 con_drop=\0 stack_free=";
    /* up to 18 numbers of 10 digits: longer than one con_line_t, so two halves of one line */
    con_line_t l, l2;
    cl_init(&l);
    cl_init(&l2);
    (void)fmt_fields(&l2, fmt_fields(&l, labels, v, 9u), v + 9, sizeof(v) / sizeof(v[0]) - 9u);
    con_line2(&l, &l2);
}

/* Once a second: re-initialise a sensor that is down. */
static void health_check(uint32_t *last_retry_s, uint32_t now_s, uint32_t *accel_err_prev,
                         uint32_t *gyro_err_prev)
{
    const ibb_app_stats_t *st = &s_app.stats;
    const bool lsm_down = !s_app.lsm.accel_ready || st->accel_errors - *accel_err_prev > EPOCH_HZ / 2u;
    const bool gyro_down = !s_app.gyro.ready || st->gyro_errors - *gyro_err_prev > EPOCH_HZ / 2u;
    *accel_err_prev = st->accel_errors;
    *gyro_err_prev = st->gyro_errors;
    if ((!lsm_down && !gyro_down) || now_s - *last_retry_s < RETRY_S) {
        return;
    }
    *last_retry_s = now_s;
    const hal_board_t *h = &g_stm32_board.hal;
    if (lsm_down) {
        int rc = h->i2c.recover != NULL ? h->i2c.recover(h->i2c.ctx) : IBB_OK;
        if (rc != IBB_OK) {
            sink_diag(NULL, rc, "i2c1: bus still held low after recovery");
        }
        uint8_t ids[2] = {0, 0};
        rc = lsm303dlhc_init(&s_app.lsm, &s_app.lsm_cfg, ids);
        if (rc == IBB_OK) {
            info("lsm303dlhc: re-initialised");
        } else {
            sink_diag(NULL, rc, "lsm303dlhc: re-init failed");
        }
    }
    if (gyro_down) {
        uint8_t id = 0;
        const int rc = l3gd20_init(&s_app.gyro, &s_app.gyro_cfg, &id);
        if (rc == IBB_OK) {
            info("l3gd20: re-initialised");
        } else {
            sink_diag(NULL, rc, "l3gd20: re-init failed");
        }
    }
}

static void leds(uint32_t epoch)
{
    (void)stm32_line_write(STM32_LINE_LED_HEARTBEAT, (int)((epoch / (EPOCH_HZ / 2u)) & 1u));

    const hal_gpio_t *g = &g_stm32_board.hal.gpio;
    (void)g->write(g->ctx, HAL_LINE_LED_STATUS, s_con.nav_state == NAV_STATE_GNSS ? 1 : 0);

    /* Error pattern: n flashes of 150 ms on / 150 ms off, 1 s pause; forgotten 10 s after
     * the last error. */
    if (s_con.last_err != 0 && epoch - s_con.last_err_epoch > 10u * EPOCH_HZ) {
        s_con.last_err = 0;
    }
    int on = 0;
    if (s_con.last_err != 0) {
        uint32_t n = (uint32_t)(-s_con.last_err);
        n = n > 15u ? 15u : n;
        const uint32_t flash = 60u * EPOCH_HZ / 200u; /* 0.3 s */
        const uint32_t cycle = n * flash + EPOCH_HZ;
        const uint32_t p = epoch % cycle;
        on = p < n * flash && (p % flash) < flash / 2u;
    }
    (void)stm32_line_write(STM32_LINE_LED_ERROR, on);
}

/* Configuration, boot lines and the application's start. Its own frame, never inlined: the
 * configuration (ibb_app_config_t, ~400 B) lives on the stack only until ibb_app_init() has copied
 * it into s_app.cfg, instead of in static RAM for good; this frame is gone before the epoch loop
 * (the start-up path's stack need stays well below the epoch's). */
__attribute__((noinline)) static void app_start(const stm32_clocks_t *clk)
{
    ibb_app_config_t cfg;
    ibb_app_config_default(&cfg);
    cfg.stream_raw_log = false;
    cfg.recover_event = true; /* s_app is in .noinit */
    stm32_device_id(cfg.device_id);
    print_boot(clk, &cfg);

    const ibb_app_sinks_t sinks = {
        .raw_log = NULL,
        .nav = sink_nav,
        .event = sink_event,
        .diag = sink_diag,
        .ctx = NULL,
    };
    /* A generous watchdog while the chips are probed (a stuck bus costs bounded timeouts, but
     * several of them), the epoch-sized one from the first epoch on. */
    stm32_iwdg_start(WATCHDOG_INIT_MS);
    const int rc = ibb_app_init(&s_app, &g_stm32_board.hal, &cfg, &sinks);
    if (rc != IBB_OK) {
        sink_diag(NULL, rc, "app: init incomplete, running with what works");
        note_error(rc);
    }
}

int main(void)
{
    stm32_clocks_t clk;
    stm32_clock_init(&clk);
    stm32_board_init(&g_stm32_board, EPOCH_HZ);
    app_start(&clk);
    s_con.last_err_epoch = 0;
    key_setup();
    /* What only the board gives the console: reboot, the key slot, ADC noise for challenges. */
    const console_hooks_t hooks = {
        .reboot = board_reboot,
        .key_load = board_key_load,
        .key_store = board_key_store,
        .random = stm32_entropy,
        .reset_cause = s_reset_cause,
    };
    console_set_hooks(&s_app.console, &hooks);

    /* An event cut by the reset is finished and written now (still under the init watchdog, and
     * after the key is set so its record joins the chain). PIN is tested last: the F3 sets PINRSTF
     * on most resets. */
    const uint32_t csr = stm32_reset_flags();
    const uint8_t cause = s_had_fault ? RECORD_RESET_FAULT
                          : (csr & (RCC_CSR_IWDGRSTF | RCC_CSR_WWDGRSTF)) ? RECORD_RESET_WATCHDOG
                          : (csr & RCC_CSR_SFTRSTF)                       ? RECORD_RESET_SOFTWARE
                          : (csr & RCC_CSR_PORRSTF)                       ? RECORD_RESET_POWER_ON
                          : (csr & RCC_CSR_PINRSTF)                       ? RECORD_RESET_PIN
                                                                          : RECORD_RESET_UNKNOWN;
    const int rrc = ibb_app_recover(&s_app, cause);
    if (rrc < 0) {
        note_error(rrc);
    }

    stm32_iwdg_start(WATCHDOG_MS);
    s_looping = true;
    uint32_t second = 0, last_retry_s = 0, accel_err_prev = 0, gyro_err_prev = 0;
    for (;;) {
        (void)stm32_tick_wait();
        stm32_iwdg_kick();
        const int rc = ibb_app_epoch(&s_app);
        if (rc != IBB_OK) {
            note_error(rc);
        }
        s_epoch++;
        leds(s_epoch);
        if (s_epoch % EPOCH_HZ == 0u) {
            second++;
            s_con.diag_in_window = 0;
            health_check(&last_retry_s, second, &accel_err_prev, &gyro_err_prev);
            if (second % STATUS_PERIOD_S == 0u) {
                print_status();
            }
        }
    }
}
