/*
 * ibb-qemu-wdt: the watchdog test image (test-only: the hang below exists in no other image).
 * It runs the real application (firmware/app, drivers, collision detector, record store) on the
 * host board's register models under QEMU mps2-an386, with the CMSDK APB watchdog that QEMU models
 * at 0x40008000 (hw/watchdog/cmsdk-apb-watchdog.c: the first time-out raises its interrupt, wired
 * to the NMI on the MPS2 boards; the second, with RESEN set, resets the machine).
 *
 *   qemu-system-arm -M mps2-an386 -nographic -monitor none -serial none -icount shift=0 \
 *     -semihosting-config enable=on,target=native -kernel ibb-qemu-wdt.elf
 *
 * Boot 1 (power-on: the .noinit record is not valid): the watchdog is started (about 100 ms per
 * time-out at the 25 MHz system clock) and refreshed once per epoch by the loop. The drive: 2 s at
 * rest, a 100 ms crash pulse of -5 g (17.6 km/h), 10 s for its record to be committed to flash,
 * then a second pulse; on the epoch the second one is triggered the loop hangs on purpose (it stops
 * refreshing, as a stuck bus wait or an endless loop would). The watchdog interrupt (NMI) records
 * the cause and the epoch in the .noinit record; the second time-out resets the machine.
 * Boot 2 (the record says "watchdog"): the flash contents (kept in .noinit, as real flash keeps
 * them) are restored, the application boots with the reset cause in its console hooks, the
 * console's `status` is run through a console UART and its answer checked for "reset cause:
 * watchdog", and the record store is mounted: the event committed before the hang must be there.
 * The application itself (ibb_app_t) is in .noinit too, as a board keeps it: the recorder's sealed
 * block (firmware/record/recorder.h) holds the event that was being measured when the loop hung;
 * ibb_app_init (cfg.recover_event) checks it and ibb_app_recover() finishes it and commits it to
 * flash, flagged recovered with the reset cause. Whether it is there is printed ("KEPT ..." with
 * its flags, or "LOST").
 *
 * Output lines start with "wdt:"; exit status 0 when the reset happened, the cause was recorded
 * and reported by status, every committed record survived and the interrupted event is in flash
 * marked recovered (reset cause watchdog, not complete); 1 when one of those failed; 3 on a fault
 * or a third boot (the watchdog must not keep resetting).
 */
#include <stdbool.h>
#include <stdio.h>
#include <string.h>

#include "app/app.h"
#include "hal_host/host_board.h"
#include "semihost.h"

/* CMSDK APB watchdog (ARM DDI0479C; QEMU's model): */
#define WDOG_BASE 0x40008000u
#define WDOG_LOAD (*(volatile uint32_t *)(WDOG_BASE + 0x000u))
#define WDOG_CONTROL (*(volatile uint32_t *)(WDOG_BASE + 0x008u))
#define WDOG_INTCLR (*(volatile uint32_t *)(WDOG_BASE + 0x00Cu))
#define WDOG_RIS (*(volatile uint32_t *)(WDOG_BASE + 0x010u))
#define WDOG_LOCK (*(volatile uint32_t *)(WDOG_BASE + 0xC00u))
#define WDOG_CONTROL_INTEN 0x1u
#define WDOG_CONTROL_RESEN 0x2u
#define WDOG_UNLOCK 0x1ACCE551u
#define WDOG_CLK_HZ 25000000u       /* mps2 SYSCLK */
#define WDOG_TIMEOUT_TICKS (WDOG_CLK_HZ / 10u) /* 100 ms to the interrupt, 100 ms more to the reset */

#define EPOCH_HZ 200u
#define EPOCH_US (1000000u / EPOCH_HZ)
#define G_MPS2 9.80665f

#define NOINIT_MAGIC 0x1BB0D06Fu
enum { CAUSE_POWER_ON = 0, CAUSE_WATCHDOG = 1 };

/* Survives a reset (QEMU reloads the image's loadable sections and leaves the rest of RAM). */
typedef struct {
    uint32_t magic;
    uint32_t boots;
    uint32_t cause;
    uint32_t hang_epoch;        /* the epoch the loop hung in */
    uint32_t nmi_epoch;         /* the epoch counter the watchdog interrupt saw */
    uint32_t records_before;    /* records committed before the hang */
    uint64_t hang_t0_us;        /* time zero of the event being measured at the hang */
    uint8_t flash[HOST_FLASH_SIZE];
} wdt_noinit_t;

__attribute__((section(".noinit"))) static wdt_noinit_t s_keep;

static host_board_t s_hb;
/* Not zeroed by startup.c: the recorder's retained event survives the reset (recorder.h). */
__attribute__((section(".noinit"))) static ibb_app_t s_app;
static hal_flash_t s_flash_inner;
static volatile uint32_t s_epoch;
static char s_con_out[2048];
static size_t s_con_out_n;
static const char *s_con_in;
static size_t s_con_in_left;

/* ---- the flash writes through to the kept copy (real flash survives a reset) ---- */
static int keep_program(void *ctx, uint32_t off, const uint8_t *buf, size_t len)
{
    const int rc = s_flash_inner.program(ctx, off, buf, len);
    if (off < HOST_FLASH_SIZE && len <= HOST_FLASH_SIZE - off) {
        memcpy(&s_keep.flash[off], &s_hb.flash[off], len);
    }
    return rc;
}

static int keep_erase(void *ctx, uint32_t off)
{
    const int rc = s_flash_inner.erase_page(ctx, off);
    const uint32_t page = off - off % HOST_FLASH_PAGE;
    if (page < HOST_FLASH_SIZE) {
        memcpy(&s_keep.flash[page], &s_hb.flash[page], HOST_FLASH_PAGE);
    }
    return rc;
}

/* ---- a console UART: input from a string, output into a buffer ---- */
static int con_read(void *ctx, uint8_t *buf, size_t max)
{
    (void)ctx;
    size_t n = s_con_in_left < max ? s_con_in_left : max;
    memcpy(buf, s_con_in, n);
    s_con_in += n;
    s_con_in_left -= n;
    return (int)n;
}

static int con_write(void *ctx, const uint8_t *buf, size_t len)
{
    (void)ctx;
    size_t n = len < sizeof(s_con_out) - 1u - s_con_out_n ? len : sizeof(s_con_out) - 1u - s_con_out_n;
    memcpy(&s_con_out[s_con_out_n], buf, n);
    s_con_out_n += n;
    s_con_out[s_con_out_n] = '\0';
    return (int)len;
}

static void on_diag(void *ctx, int err, const char *what)
{
    (void)ctx;
    (void)err;
    (void)what;
}

void NMI_Handler(void); /* replaces startup.c's weak one */

/* The watchdog's first time-out: record the cause before the second one resets the machine. */
void NMI_Handler(void)
{
    if (WDOG_RIS & 1u) {
        s_keep.cause = CAUSE_WATCHDOG;
        s_keep.nmi_epoch = s_epoch;
        sh_write0("wdt: watchdog interrupt (NMI): cause recorded, waiting for the reset\n");
    }
}

static void wdog_start(void)
{
    WDOG_LOCK = WDOG_UNLOCK;
    WDOG_LOAD = WDOG_TIMEOUT_TICKS;
    WDOG_CONTROL = WDOG_CONTROL_INTEN | WDOG_CONTROL_RESEN;
    WDOG_LOCK = 0u;
}

static void wdog_refresh(void)
{
    WDOG_LOCK = WDOG_UNLOCK;
    WDOG_INTCLR = 1u; /* reloads the counter */
    WDOG_LOCK = 0u;
}

/* Board and application up; with `restore` the kept flash is put back first (boot 2), so the
 * application mounts the record store on what the flash held at the reset. */
static int board_up(const char *reset_cause, uint8_t record_cause, bool restore)
{
    host_board_init(&s_hb);
    if (restore) {
        memcpy(s_hb.flash, s_keep.flash, sizeof(s_hb.flash));
    }
    s_flash_inner = s_hb.hal.flash;
    s_hb.hal.flash.program = keep_program;
    s_hb.hal.flash.erase_page = keep_erase;
    s_hb.hal.console = (hal_uart_t){.read = con_read, .write = con_write, .set_baud = NULL, .ctx = NULL};
    ibb_app_config_t cfg;
    ibb_app_config_default(&cfg);
    cfg.gnss_configure = false;
    cfg.recover_event = true; /* s_app is in .noinit */
    const ibb_app_sinks_t sinks = {.diag = on_diag};
    (void)ibb_app_init(&s_app, &s_hb.hal, &cfg, &sinks);
    const console_hooks_t hooks = {.reset_cause = reset_cause};
    console_set_hooks(&s_app.console, &hooks);
    const int retained = s_app.stats.retained;
    const int rc = ibb_app_recover(&s_app, record_cause);
    printf("wdt: retained RAM at boot: %s; recovered: %d\n",
           retained == IBB_OK         ? "a sealed event"
           : retained == IBB_ENOENT   ? "no event"
           : retained == IBB_EBADMSG  ? "refused (CRC)"
           : retained == IBB_ENOTSUP  ? "refused (layout)"
                                      : "not checked",
           rc);
    return rc;
}

/* One epoch at device time t_us with specific force f (body frame, m/s^2), the vehicle at rest. */
static void epoch(uint64_t t_us, float fx_mps2)
{
    const float f[3] = {fx_mps2, 0.0f, -G_MPS2};
    const float zero[3] = {0.0f, 0.0f, 0.0f};
    const float mag_ut[3] = {20.0f, 0.0f, 40.0f};
    host_clock_set_us(&s_hb, t_us);
    host_lsm303_set_accel(&s_hb, f);
    host_lsm303_set_mag(&s_hb, mag_ut);
    host_l3gd20_set_rate(&s_hb, zero);
    (void)ibb_app_epoch(&s_app);
    s_epoch++;
}

static bool in_pulse(float ts)
{
    return (ts >= 2.0f && ts < 2.1f) || (ts >= 12.0f && ts < 12.1f);
}

static int boot_power_on(void)
{
    memset(&s_keep, 0, sizeof(s_keep));
    s_keep.magic = NOINIT_MAGIC;
    s_keep.boots = 1u;
    s_keep.cause = CAUSE_POWER_ON;
    if (board_up("power-on", RECORD_RESET_POWER_ON, false) != 0) {
        sh_write0("wdt: power-on RAM was taken as an event\n");
        return 1;
    }
    memcpy(s_keep.flash, s_hb.flash, sizeof(s_keep.flash));
    wdog_start();
    sh_write0("wdt: boot 1 (power-on): watchdog started, 100 ms per time-out\n");
    for (uint64_t t = EPOCH_US;; t += EPOCH_US) {
        const float ts = (float)t * 1e-6f;
        if (ts < 12.0f) {
            s_keep.records_before = store_count(&s_app.store);
        }
        epoch(t, in_pulse(ts) ? -5.0f * G_MPS2 : 0.0f);
        wdog_refresh();
        if (ts >= 12.0f && s_app.deltav.phase == DELTAV_TRIGGERED) {
            s_keep.hang_epoch = s_epoch;
            s_keep.hang_t0_us = s_app.deltav.cur.t0_us;
            printf("wdt: second event triggered (time zero %llu us), %lu record(s) committed; the loop hangs now\n",
                   (unsigned long long)s_keep.hang_t0_us, (unsigned long)s_keep.records_before);
            fflush(stdout);
            for (;;) {
                __asm__ volatile("nop"); /* hung: no refresh, no epoch */
            }
        }
        if (ts > 20.0f) {
            sh_write0("wdt: the second pulse never triggered\n");
            return 1;
        }
    }
}

static int boot_after_reset(void)
{
    s_keep.boots++;
    const bool by_watchdog = s_keep.cause == CAUSE_WATCHDOG;
    printf("wdt: boot %lu: reset cause recorded: %s (interrupt at epoch %lu, hang at epoch %lu)\n",
           (unsigned long)s_keep.boots, by_watchdog ? "watchdog" : "none", (unsigned long)s_keep.nmi_epoch,
           (unsigned long)s_keep.hang_epoch);
    (void)board_up(by_watchdog ? "watchdog" : "unknown", by_watchdog ? RECORD_RESET_WATCHDOG : RECORD_RESET_UNKNOWN,
                   true);

    s_con_in = "status\r";
    s_con_in_left = strlen(s_con_in);
    for (uint32_t k = 1; k <= 200u; k++) {
        epoch((uint64_t)k * EPOCH_US, 0.0f);
    }
    const char *line = strstr(s_con_out, "reset cause: ");
    bool reported = false;
    if (line != NULL) {
        char shown[32] = {0};
        size_t n = strcspn(line + 13, "\r\n");
        memcpy(shown, line + 13, n < sizeof(shown) - 1u ? n : sizeof(shown) - 1u);
        printf("wdt: status says \"reset cause: %s\"\n", shown);
        reported = strcmp(shown, "watchdog") == 0;
    } else {
        printf("wdt: status printed no reset cause (%u bytes of output)\n", (unsigned)s_con_out_n);
    }
    const uint32_t n_rec = store_count(&s_app.store);
    bool kept_before = n_rec >= s_keep.records_before && s_keep.records_before >= 1u;
    bool in_progress_kept = false, marked = false;
    static ibb_record_t found;
    for (uint32_t i = 0; i < n_rec; i++) {
        static ibb_record_t rec;
        static uint8_t buf[RECORD_MAX_BYTES];
        if (store_read(&s_app.store, i, &rec, buf, sizeof(buf)) == IBB_OK && rec.t0_us == s_keep.hang_t0_us) {
            in_progress_kept = true;
            found = rec;
            marked = (rec.flags & RECORD_F_RECOVERED) != 0u && (rec.flags & RECORD_F_COMPLETE) == 0u &&
                     rec.reset_cause == RECORD_RESET_WATCHDOG;
        }
    }
    const uint32_t committed = n_rec - (in_progress_kept ? 1u : 0u);
    printf("wdt: records in flash after the reset: %lu (committed before the hang: %lu): %s\n",
           (unsigned long)committed, (unsigned long)s_keep.records_before, kept_before ? "all kept" : "LOST");
    if (in_progress_kept) {
        printf("wdt: the event being measured when the loop hung: KEPT (seq %lu, %s, complete %s, reset cause %s, "
               "delta-V %.2f km/h so far, %u raw samples, %s)\n",
               (unsigned long)found.seq, (found.flags & RECORD_F_RECOVERED) ? "recovered" : "NOT marked recovered",
               (found.flags & RECORD_F_COMPLETE) ? "yes" : "no", record_reset_cause_name(found.reset_cause),
               (double)found.max_dv_kmh, (unsigned)found.raw_n, marked ? "marked" : "NOT marked as expected");
    } else {
        printf("wdt: the event being measured when the loop hung: LOST\n");
    }
    printf("wdt: result: reset %s, cause %s, status %s, committed records %s, interrupted event %s\n", "yes",
           by_watchdog ? "recorded" : "NOT recorded", reported ? "reports it" : "does NOT report it",
           kept_before ? "kept" : "LOST", in_progress_kept && marked ? "recovered" : "NOT recovered");
    fflush(stdout);
    s_keep.magic = 0u; /* the next power-on starts over */
    return by_watchdog && reported && kept_before && in_progress_kept && marked ? 0 : 1;
}

int main(void)
{
    if (s_keep.magic != NOINIT_MAGIC) {
        return boot_power_on();
    }
    if (s_keep.boots >= 2u) {
        sh_write0("wdt: a third boot: the watchdog keeps resetting\n");
        s_keep.magic = 0u;
        return 3;
    }
    return boot_after_reset();
}
