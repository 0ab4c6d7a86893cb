/*
 * ibb-qemu: the replay bench of ibb-sim, cross-compiled for the Cortex-M4F and run under QEMU
 * (mps2-an386). It links the same firmware (ibb_firmware, ibb_drivers), the same host register
 * models (hal/host/host_board.c), the same replay semantics (host_sim/replay_feed.c) and the same
 * output writers (host_sim/writers.c) as ibb-sim; only the platform differs: semihosting file I/O
 * instead of the OS, newlib's libm instead of glibc's.
 *
 *   qemu-system-arm -M mps2-an386 -nographic -monitor none -serial none -icount shift=0 \
 *     -semihosting-config enable=on,target=native,arg=ibb-qemu,arg=LOG,arg=OUTDIR[,arg=--track-hz,arg=HZ] \
 *     -kernel ibb-qemu.elf
 *
 * --dirty-flash fills every flash page but the first with 0x00 before the firmware starts, as a
 * device whose flash holds old data: the record store must then erase pages (in quiet epochs),
 * which a fresh RAM flash never needs; the bench measures those erase epochs with it.
 *
 * OUTDIR must exist (semihosting cannot create directories); paths must not contain spaces
 * (SYS_GET_CMDLINE joins the arguments with spaces). Writes OUTDIR/track.csv, events.json
 * (docs/outputs.md, same writers as ibb-sim) and summary.json (this bench's own counters).
 * Exit status: 0 ok, 2 unusable input or usage, 3 fault.
 *
 * Measurement hooks:
 *  - every firmware epoch runs between ibb_qemu_epoch_begin() and one of ibb_qemu_epoch_end_imu(),
 *    _gnss() (a GNSS fix was applied in this epoch), _flash() (the firmware programmed flash in this
 *    epoch) or _erase() (it erased a page); tools/qemu/insn_count.c counts the instructions in between;
 *  - before each epoch (and before ibb_app_init) a window below the stack pointer is painted and
 *    afterwards scanned: the deepest word the firmware touched is its stack use.
 */
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "app/app.h"
#include "hal_host/host_board.h"
#include "log/ibb_log.h"
#include "replay_feed.h"
#include "semihost.h"
#include "writers.h"

#define STACK_PAINT 0xC5A3E1F7u
#define STACK_WINDOW (8u * 1024u) /* painted below the caller's SP: twice the 4 KB budget; the stack is 64 KB */
#define NAV_Q 8u
#define DIAG_Q 16u
#define DIAG_PRINT_MAX 10u

typedef struct {
    deltav_event_t ev;
    nav_output_t nav;
} event_slot_t;

static host_board_t s_hb;
static ibb_app_t s_app;
static replay_feed_t s_feed;
static ibb_log_reader_t s_reader;
static uint8_t s_chunk[16384];

static nav_output_t s_navq[NAV_Q];
static uint32_t s_navq_n, s_nav_dropped;
static event_slot_t s_evq[2];
static uint32_t s_evq_n, s_ev_dropped, s_n_events;
static struct {
    int err;
    const char *what;
} s_diagq[DIAG_Q];
static uint32_t s_diagq_n, s_diag_total;

static FILE *s_track, *s_events;
static char s_track_buf[16384], s_events_buf[4096];
static bool s_fatal;
static uint64_t s_fatal_off;
static const char *s_fatal_msg;
static const char *s_log_path;
static bool s_dirty_flash;

static struct {
    uint32_t epoch_peak, init_peak;
    bool window_hit;
} s_stack;

#define ERASE_LOG 64u
static struct {
    uint32_t program_calls, program_bytes, erase_calls, epochs;
    uint64_t erase_t_us[ERASE_LOG]; /* device time of the first erases */
} s_flash;
static uint32_t s_flash_ops, s_erase_ops;
static hal_flash_t s_flash_inner;
static uint32_t s_kind_n[4];

/* ---- markers (distinct bodies so the linker's identical-code folding keeps them apart) ---- */
volatile uint32_t g_ibb_qemu_mark;

__attribute__((noinline, used)) void ibb_qemu_epoch_begin(void);
__attribute__((noinline, used)) void ibb_qemu_epoch_end_imu(void);
__attribute__((noinline, used)) void ibb_qemu_epoch_end_gnss(void);
__attribute__((noinline, used)) void ibb_qemu_epoch_end_flash(void);
__attribute__((noinline, used)) void ibb_qemu_epoch_end_erase(void);
void ibb_qemu_epoch_begin(void) { g_ibb_qemu_mark = 1u; }
void ibb_qemu_epoch_end_imu(void) { g_ibb_qemu_mark = 2u; }
void ibb_qemu_epoch_end_gnss(void) { g_ibb_qemu_mark = 3u; }
void ibb_qemu_epoch_end_flash(void) { g_ibb_qemu_mark = 4u; }
void ibb_qemu_epoch_end_erase(void) { g_ibb_qemu_mark = 5u; }

/* ---- stack painting: inlined so that SP is the caller's own, fixed for its whole body ---- */
static inline __attribute__((always_inline)) uint32_t current_sp(void)
{
    uint32_t sp;
    __asm__ volatile("mov %0, sp" : "=r"(sp));
    return sp;
}

static inline __attribute__((always_inline)) void paint_below(uint32_t sp)
{
    for (volatile uint32_t *p = (volatile uint32_t *)((sp - STACK_WINDOW) & ~3u); p < (volatile uint32_t *)(sp & ~3u);
         p++) {
        *p = STACK_PAINT;
    }
}

static inline __attribute__((always_inline)) uint32_t used_below(uint32_t sp)
{
    const volatile uint32_t *p = (const volatile uint32_t *)((sp - STACK_WINDOW) & ~3u);
    while (p < (const volatile uint32_t *)(sp & ~3u) && *p == STACK_PAINT) {
        p++;
    }
    const uint32_t used = sp - (uint32_t)p;
    if (used + 4u >= STACK_WINDOW) {
        s_stack.window_hit = true;
    }
    return used;
}

/* ---- RAM flash: the host board's model, with counters ---- */
static int flash_program(void *ctx, uint32_t off, const uint8_t *buf, size_t len)
{
    s_flash.program_calls++;
    s_flash.program_bytes += (uint32_t)len;
    s_flash_ops++;
    return s_flash_inner.program(ctx, off, buf, len);
}

static int flash_erase(void *ctx, uint32_t off)
{
    if (s_flash.erase_calls < ERASE_LOG) {
        s_flash.erase_t_us[s_flash.erase_calls] = s_hb.now_us;
    }
    s_flash.erase_calls++;
    s_flash_ops++;
    s_erase_ops++;
    return s_flash_inner.erase_page(ctx, off);
}

/* replay_feed's on_boot hook: after the board reset, before ibb_app_init probes the chips. */
static void on_boot(void *ctx, host_board_t *hb)
{
    (void)ctx;
    if (s_dirty_flash) {
        memset(&hb->flash[HOST_FLASH_PAGE], 0x00, HOST_FLASH_SIZE - HOST_FLASH_PAGE);
    }
    s_flash_inner = hb->hal.flash;
    hb->hal.flash.program = flash_program;
    hb->hal.flash.erase_page = flash_erase;
}

/* ---- sinks: called inside the epoch, so they only copy (the writing is outside the count) ---- */
static void on_nav(void *ctx, const nav_output_t *n)
{
    (void)ctx;
    if (s_navq_n < NAV_Q) {
        s_navq[s_navq_n++] = *n;
    } else {
        s_nav_dropped++;
    }
}

static void on_event(void *ctx, const deltav_event_t *ev, const nav_output_t *at_t0)
{
    (void)ctx;
    if (s_evq_n < sizeof(s_evq) / sizeof(s_evq[0])) {
        s_evq[s_evq_n].ev = *ev;
        s_evq[s_evq_n].nav = *at_t0;
        s_evq_n++;
    } else {
        s_ev_dropped++;
    }
}

static void on_diag(void *ctx, int err, const char *what)
{
    (void)ctx;
    s_diag_total++;
    if (s_diagq_n < DIAG_Q) {
        s_diagq[s_diagq_n].err = err;
        s_diagq[s_diagq_n].what = what;
        s_diagq_n++;
    }
}

static void flush_queues(void)
{
    for (uint32_t i = 0; i < s_navq_n; i++) {
        write_track_row(s_track, &s_navq[i]);
    }
    s_navq_n = 0;
    for (uint32_t i = 0; i < s_evq_n; i++) {
        fputs(s_n_events ? ",\n" : "\n", s_events);
        write_event_json(s_events, &s_evq[i].ev, &s_evq[i].nav, "delta_v", "  ");
        s_n_events++;
    }
    s_evq_n = 0;
    static uint32_t printed;
    for (uint32_t i = 0; i < s_diagq_n; i++) {
        if (printed < DIAG_PRINT_MAX) {
            fprintf(stderr, "ibb-qemu: firmware: %s (%s)\n", s_diagq[i].what, ibb_strerror(s_diagq[i].err));
        } else if (printed == DIAG_PRINT_MAX) {
            fputs("ibb-qemu: firmware: further diagnostics suppressed (counted in summary.json)\n", stderr);
        }
        printed++;
    }
    s_diagq_n = 0;
}

static __attribute__((noinline)) void run_epoch(void)
{
    const uint32_t sp = current_sp();
    const uint32_t fixes0 = s_app.stats.gnss_fixes;
    const uint32_t flash0 = s_flash_ops;
    const uint32_t erase0 = s_erase_ops;
    paint_below(sp);
    ibb_qemu_epoch_begin();
    (void)ibb_app_epoch(&s_app);
    if (s_erase_ops != erase0) {
        ibb_qemu_epoch_end_erase();
        s_kind_n[3]++;
        s_flash.epochs++;
    } else if (s_flash_ops != flash0) {
        ibb_qemu_epoch_end_flash();
        s_kind_n[2]++;
        s_flash.epochs++;
    } else if (s_app.stats.gnss_fixes != fixes0) {
        ibb_qemu_epoch_end_gnss();
        s_kind_n[1]++;
    } else {
        ibb_qemu_epoch_end_imu();
        s_kind_n[0]++;
    }
    const uint32_t used = used_below(sp);
    if (used > s_stack.epoch_peak) {
        s_stack.epoch_peak = used;
    }
}

static __attribute__((noinline)) int feed_header(uint8_t type, const uint8_t *p, size_t len, const char **msg)
{
    const uint32_t sp = current_sp();
    paint_below(sp);
    const int rc = replay_feed_record(&s_feed, type, p, len, msg);
    s_stack.init_peak = used_below(sp);
    return rc;
}

static void on_record(void *user, uint8_t type, const uint8_t *p, size_t len, uint64_t off)
{
    (void)user;
    if (s_fatal) {
        return;
    }
    const char *msg = NULL;
    int rc;
    if (type == IBB_REC_HEADER && !s_feed.have_header) {
        rc = feed_header(type, p, len, &msg);
    } else {
        rc = replay_feed_record(&s_feed, type, p, len, &msg);
    }
    if (rc < 0) {
        s_fatal = true;
        s_fatal_off = off;
        s_fatal_msg = msg;
    } else if (rc == REPLAY_FEED_HEADER) {
        if (s_feed.init_rc != IBB_OK) {
            fprintf(stderr, "ibb-qemu: %s: firmware init reported %s; replaying with what works\n", s_log_path,
                    ibb_strerror(s_feed.init_rc));
        }
    } else if (rc == REPLAY_FEED_EPOCH) {
        run_epoch();
        flush_queues();
    }
}

static FILE *open_out(const char *dir, const char *name, char *buf, size_t cap)
{
    char path[512];
    int n = snprintf(path, sizeof(path), "%s/%s", dir, name);
    if (n < 0 || (size_t)n >= sizeof(path)) {
        fprintf(stderr, "ibb-qemu: %s/%s: path too long\n", dir, name);
        return NULL;
    }
    FILE *f = fopen(path, "w");
    if (f == NULL) {
        fprintf(stderr, "ibb-qemu: %s: cannot create (does the directory exist?)\n", path);
        return NULL;
    }
    setvbuf(f, buf, _IOFBF, cap);
    return f;
}

static int write_summary(const char *dir)
{
    char buf[1024];
    FILE *f = open_out(dir, "summary.json", buf, sizeof(buf));
    if (f == NULL) {
        return -1;
    }
    const ibb_app_stats_t *a = &s_app.stats;
    const ibb_log_stats_t *ls = &s_reader.stats;
    fprintf(f, "{\n  \"runner\": \"ibb-qemu (mps2-an386, Cortex-M4F)\",\n  \"replay_fw_version\": ");
    json_string(f, "ibb " IBB_FW_VERSION);
    fprintf(f, ",\n  \"epochs\": %lu,\n", (unsigned long)a->epochs);
    fprintf(f, "  \"records\": {\"header\": %lu, \"imu\": %lu, \"uart\": %lu, \"note\": %lu},\n",
            (unsigned long)s_feed.rec_header, (unsigned long)s_feed.rec_imu, (unsigned long)s_feed.rec_uart,
            (unsigned long)s_feed.rec_note);
    fprintf(f, "  \"bad_records\": %lu,\n  \"truncated\": %s,\n  \"init_rc\": %d,\n", (unsigned long)ls->bad_records,
            ls->truncated ? "true" : "false", s_feed.init_rc);
    fprintf(f, "  \"gnss\": {\"fixes\": %lu, \"sentences\": %lu, \"rejected\": %lu},\n", (unsigned long)a->gnss_fixes,
            (unsigned long)s_app.gnss.sentences, (unsigned long)s_app.gnss.rejected);
    fprintf(f, "  \"events\": %lu,\n  \"dropped_events\": %lu,\n  \"dropped_nav\": %lu,\n  \"diagnostics\": %lu,\n",
            (unsigned long)s_n_events, (unsigned long)s_ev_dropped, (unsigned long)s_nav_dropped,
            (unsigned long)s_diag_total);
    fprintf(f, "  \"epoch_kinds\": {\"imu\": %lu, \"gnss\": %lu, \"flash\": %lu, \"erase\": %lu},\n",
            (unsigned long)s_kind_n[0], (unsigned long)s_kind_n[1], (unsigned long)s_kind_n[2],
            (unsigned long)s_kind_n[3]);
    fprintf(f, "  \"stack\": {\"epoch_peak_bytes\": %lu, \"init_peak_bytes\": %lu, \"window_bytes\": %lu, "
               "\"window_exceeded\": %s},\n",
            (unsigned long)s_stack.epoch_peak, (unsigned long)s_stack.init_peak, (unsigned long)STACK_WINDOW,
            s_stack.window_hit ? "true" : "false");
    fprintf(f, "  \"flash\": {\"program_calls\": %lu, \"program_bytes\": %lu, \"erase_calls\": %lu, "
               "\"epochs_with_flash_ops\": %lu, \"erase_t_s\": [",
            (unsigned long)s_flash.program_calls, (unsigned long)s_flash.program_bytes,
            (unsigned long)s_flash.erase_calls, (unsigned long)s_flash.epochs);
    for (uint32_t i = 0; i < s_flash.erase_calls && i < ERASE_LOG; i++) {
        fprintf(f, "%s%.3f", i ? ", " : "", (double)s_flash.erase_t_us[i] * 1e-6);
    }
    fputs("]}\n}\n", f);
    const int bad = ferror(f);
    return (fclose(f) != 0 || bad) ? -1 : 0;
}

static int usage(void)
{
    fputs("usage: ibb-qemu LOG OUTDIR [--track-hz HZ] [--dirty-flash]   (QEMU -semihosting-config "
          "arg=ibb-qemu,arg=LOG,...)\n",
          stderr);
    return 2;
}

int main(void)
{
    static char cmd[1024];
    char *argv[8];
    int argc = 0;
    if (sh_get_cmdline(cmd, sizeof(cmd)) < 0) {
        fputs("ibb-qemu: no command line (QEMU needs -semihosting-config ...,arg=...)\n", stderr);
        return 2;
    }
    for (char *tok = strtok(cmd, " "); tok != NULL && argc < 8; tok = strtok(NULL, " ")) {
        argv[argc++] = tok;
    }
    double track_hz = 10.0;
    const char *out_dir = NULL;
    s_log_path = NULL;
    for (int i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--track-hz") == 0 && i + 1 < argc) {
            char *end;
            track_hz = strtod(argv[++i], &end);
            if (*end != '\0' || !(track_hz > 0.0) || track_hz > 200.0) {
                fprintf(stderr, "ibb-qemu: --track-hz: expected a rate in (0, 200], got '%s'\n", argv[i]);
                return 2;
            }
        } else if (strcmp(argv[i], "--dirty-flash") == 0) {
            s_dirty_flash = true;
        } else if (argv[i][0] == '-') {
            fprintf(stderr, "ibb-qemu: unknown option '%s'\n", argv[i]);
            return usage();
        } else if (s_log_path == NULL) {
            s_log_path = argv[i];
        } else if (out_dir == NULL) {
            out_dir = argv[i];
        } else {
            return usage();
        }
    }
    if (s_log_path == NULL || out_dir == NULL) {
        return usage();
    }

    const int in = sh_open(s_log_path, SH_MODE_RB);
    if (in < 0) {
        fprintf(stderr, "ibb-qemu: %s: cannot open\n", s_log_path);
        return 2;
    }
    uint8_t pro[IBB_LOG_FILE_HDR_LEN];
    const int got = sh_read(in, pro, sizeof(pro));
    uint16_t version = 0;
    if (got < (int)IBB_LOG_FILE_HDR_LEN || ibb_log_check_prologue(pro, (size_t)got, &version) != IBB_OK) {
        fprintf(stderr, "ibb-qemu: %s: offset 0: not a native .ibb log of version %u\n", s_log_path,
                (unsigned)IBB_LOG_VERSION);
        (void)sh_close(in);
        return 2;
    }
    s_track = open_out(out_dir, "track.csv", s_track_buf, sizeof(s_track_buf));
    s_events = s_track ? open_out(out_dir, "events.json", s_events_buf, sizeof(s_events_buf)) : NULL;
    if (s_events == NULL) {
        (void)sh_close(in);
        return 2;
    }
    write_track_header(s_track);
    fputs("[", s_events);

    const ibb_app_sinks_t sinks = {.nav = on_nav, .event = on_event, .diag = on_diag, .ctx = NULL};
    replay_feed_init(&s_feed, &s_hb, &s_app, &sinks, track_hz);
    s_feed.on_boot = on_boot;
    ibb_log_reader_init(&s_reader, IBB_LOG_FILE_HDR_LEN, on_record, NULL);
    int n = 0;
    while (!s_fatal && (n = sh_read(in, s_chunk, sizeof(s_chunk))) > 0) {
        ibb_log_reader_feed(&s_reader, s_chunk, (size_t)n);
    }
    const bool read_err = !s_fatal && n < 0;
    (void)sh_close(in);
    if (!s_fatal) {
        ibb_log_reader_finish(&s_reader);
    }
    fputs(s_n_events ? "\n]\n" : "]\n", s_events);
    int status = 0;
    if (read_err) {
        fprintf(stderr, "ibb-qemu: %s: read error\n", s_log_path);
        status = 2;
    } else if (s_fatal) {
        fprintf(stderr, "ibb-qemu: %s: offset %lu: %s\n", s_log_path, (unsigned long)s_fatal_off, s_fatal_msg);
        status = 2;
    } else if (!s_feed.have_header) {
        fprintf(stderr, "ibb-qemu: %s: no HEADER record\n", s_log_path);
        status = 2;
    }
    const int bad = ferror(s_track) || ferror(s_events);
    if (fclose(s_track) != 0 || fclose(s_events) != 0 || bad || write_summary(out_dir) != 0) {
        fprintf(stderr, "ibb-qemu: %s: writing the outputs failed\n", out_dir);
        status = 2;
    }
    if (status == 0) {
        printf("ibb-qemu: replayed %s: %lu epochs, %lu gnss fixes, %lu events, stack %lu B per epoch\n",
               s_log_path, (unsigned long)s_app.stats.epochs, (unsigned long)s_app.stats.gnss_fixes,
               (unsigned long)s_n_events, (unsigned long)s_stack.epoch_peak);
    }
    fflush(stdout);
    fflush(stderr);
    return status;
}
