/*
 * insn_count: a QEMU TCG plugin that counts the guest instructions executed per firmware epoch.
 *
 * The QEMU image (hal/qemu_m4/main.c) calls ibb_qemu_epoch_begin() before ibb_app_epoch() and one
 * of ibb_qemu_epoch_end_imu/_gnss/_flash/_erase() after it. This plugin is given those functions'
 * addresses; every translation block (TB) that starts at one of them is a marker. The count of an
 * epoch is the number of instructions in the TBs executed after the begin marker's TB and before
 * the end marker's TB (the markers' own few instructions are not counted). Run QEMU with
 * -icount shift=0 so that execution is deterministic.
 *
 * Besides the per-epoch counts it keeps, for every TB, how often it ran inside epochs of each kind,
 * and inside the most expensive epoch of each kind: with the symbol table this gives the cost per
 * function and per module (tools/ibb/bench_perf.py).
 *
 * Arguments (QEMU 7.2: -plugin insn_count.so,begin=..,end_imu=..,end_gnss=..,end_flash=..,end_erase=..,out=FILE):
 * addresses in hex (a Thumb bit 0 is ignored). Output file, text:
 *     E <kind> <count>           one line per epoch in order; kind 0 imu, 1 gnss, 2 flash program, 3 erase
 *     W <kind> <epoch index>     the most expensive epoch of each kind
 *     T <vaddr> <insns> <e0> <e1> <e2> <e3> <w0> <w1> <w2> <w3>
 *                                per translated block that ran in an epoch: executions in all epochs
 *                                of kind 0..3, and in the most expensive epoch of kind 0..3
 * Counting instructions is not counting cycles: no flash wait states, no FPU or divider latency.
 * The count includes the host register models (hal/host) the drivers talk to, which stand in for
 * the bus peripherals; the bench reports their share separately.
 */
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "qemu_plugin_v1.h"

QEMU_PLUGIN_EXPORT int qemu_plugin_version = IBB_QEMU_PLUGIN_VERSION;

enum { MARK_NONE = -1, KIND_IMU = 0, KIND_GNSS = 1, KIND_FLASH = 2, KIND_ERASE = 3, MARK_BEGIN = 4, N_MARKS = 5 };

#define N_KINDS 4

typedef struct tb_info {
    uint64_t vaddr;
    uint64_t execs[N_KINDS];     /* executions inside epochs of each kind */
    uint64_t worst[N_KINDS];     /* executions inside the epoch worst_id[k] */
    uint64_t worst_id[N_KINDS];  /* epoch index + 1 the worst[] value belongs to (0: none) */
    uint64_t cur;                /* executions in the running epoch */
    uint32_t n_insns;
    int mark;                    /* MARK_NONE, MARK_BEGIN or the KIND_* of an end marker */
    struct tb_info *next;        /* all TBs */
    struct tb_info *touched;     /* TBs run in the running epoch */
} tb_info_t;

typedef struct {
    uint8_t kind;
    uint64_t count;
} epoch_t;

static uint64_t s_addr[N_MARKS]; /* indexed by KIND_* and MARK_BEGIN; 0 = not given */
static char s_out[4096];
static tb_info_t *s_tbs;
static uint64_t s_total, s_start;
static int s_in_epoch;
static epoch_t *s_epochs;
static size_t s_n_epochs, s_cap_epochs;
static unsigned long s_unbalanced;
static int s_oom;
static tb_info_t *s_touched;
static uint64_t s_worst_count[N_KINDS], s_worst_epoch[N_KINDS]; /* epoch index + 1 */

/* End of an epoch of `kind` that cost `count`: fold the running epoch's executions into the kind. */
static void close_epoch(int kind, uint64_t count)
{
    const uint64_t id = (uint64_t)s_n_epochs; /* index + 1 of the epoch just pushed */
    const int worst = count > s_worst_count[kind] || s_worst_epoch[kind] == 0;
    if (worst) {
        s_worst_count[kind] = count;
        s_worst_epoch[kind] = id;
    }
    for (tb_info_t *t = s_touched; t != NULL;) {
        tb_info_t *nx = t->touched;
        t->execs[kind] += t->cur;
        if (worst) {
            t->worst[kind] = t->cur;
            t->worst_id[kind] = id;
        }
        t->cur = 0;
        t->touched = NULL;
        t = nx;
    }
    s_touched = NULL;
}

static void push_epoch(uint8_t kind, uint64_t count)
{
    if (s_n_epochs == s_cap_epochs) {
        size_t nc = s_cap_epochs ? s_cap_epochs * 2 : 65536;
        epoch_t *p = realloc(s_epochs, nc * sizeof(*p));
        if (p == NULL) {
            s_oom = 1;
            return;
        }
        s_epochs = p;
        s_cap_epochs = nc;
    }
    s_epochs[s_n_epochs].kind = kind;
    s_epochs[s_n_epochs].count = count;
    s_n_epochs++;
}

static void tb_exec(unsigned int vcpu, void *ud)
{
    (void)vcpu;
    tb_info_t *t = ud;
    if (t->mark != MARK_NONE) {
        if (t->mark == MARK_BEGIN) {
            if (s_in_epoch) {
                s_unbalanced++;
            }
            s_in_epoch = 1;
            s_total += t->n_insns;
            s_start = s_total;
            return;
        }
        if (s_in_epoch) {
            push_epoch((uint8_t)t->mark, s_total - s_start);
            close_epoch(t->mark, s_total - s_start);
            s_in_epoch = 0;
        } else {
            s_unbalanced++;
        }
        s_total += t->n_insns;
        return;
    }
    s_total += t->n_insns;
    if (s_in_epoch && t->cur++ == 0) {
        t->touched = s_touched;
        s_touched = t;
    }
}

static void tb_trans(qemu_plugin_id_t id, struct qemu_plugin_tb *tb)
{
    (void)id;
    tb_info_t *t = calloc(1, sizeof(*t));
    if (t == NULL) {
        s_oom = 1;
        return;
    }
    t->vaddr = qemu_plugin_tb_vaddr(tb);
    t->n_insns = (uint32_t)qemu_plugin_tb_n_insns(tb);
    t->mark = MARK_NONE;
    for (int k = 0; k < N_MARKS; k++) {
        if (s_addr[k] != 0 && t->vaddr == s_addr[k]) {
            t->mark = k;
        }
    }
    t->next = s_tbs;
    s_tbs = t;
    qemu_plugin_register_vcpu_tb_exec_cb(tb, tb_exec, QEMU_PLUGIN_CB_NO_REGS, t);
}

static void at_exit(qemu_plugin_id_t id, void *ud)
{
    (void)id;
    (void)ud;
    char msg[4200];
    FILE *f = fopen(s_out, "w");
    if (f == NULL) {
        snprintf(msg, sizeof(msg), "insn_count: cannot write %s\n", s_out);
        qemu_plugin_outs(msg);
        return;
    }
    fprintf(f, "# insn_count v1 epochs %zu unbalanced %lu oom %d total %" PRIu64 "\n", s_n_epochs, s_unbalanced,
            s_oom, s_total);
    for (size_t i = 0; i < s_n_epochs; i++) {
        fprintf(f, "E %u %" PRIu64 "\n", (unsigned)s_epochs[i].kind, s_epochs[i].count);
    }
    for (int k = 0; k < N_KINDS; k++) {
        if (s_worst_epoch[k] != 0) {
            fprintf(f, "W %d %" PRIu64 "\n", k, s_worst_epoch[k] - 1u);
        }
    }
    for (const tb_info_t *t = s_tbs; t != NULL; t = t->next) {
        uint64_t any = 0, w[N_KINDS];
        for (int k = 0; k < N_KINDS; k++) {
            any |= t->execs[k];
            w[k] = (s_worst_epoch[k] != 0 && t->worst_id[k] == s_worst_epoch[k]) ? t->worst[k] : 0;
        }
        if (any) {
            fprintf(f, "T %" PRIx64 " %u %" PRIu64 " %" PRIu64 " %" PRIu64 " %" PRIu64 " %" PRIu64 " %" PRIu64
                       " %" PRIu64 " %" PRIu64 "\n",
                    t->vaddr, t->n_insns, t->execs[0], t->execs[1], t->execs[2], t->execs[3], w[0], w[1], w[2],
                    w[3]);
        }
    }
    if (fclose(f) != 0) {
        snprintf(msg, sizeof(msg), "insn_count: writing %s failed\n", s_out);
        qemu_plugin_outs(msg);
    }
}

static int parse_addr(const char *v, uint64_t *out)
{
    char *end;
    unsigned long long a = strtoull(v, &end, 16);
    if (*v == '\0' || *end != '\0' || a == 0) {
        return -1;
    }
    *out = (uint64_t)a & ~(uint64_t)1; /* Thumb bit */
    return 0;
}

QEMU_PLUGIN_EXPORT int qemu_plugin_install(qemu_plugin_id_t id, const qemu_info_t *info, int argc, char **argv)
{
    (void)info;
    static const char *const k_keys[N_MARKS] = {"end_imu=", "end_gnss=", "end_flash=", "end_erase=", "begin="};
    for (int i = 0; i < argc; i++) {
        int done = 0;
        for (int k = 0; k < N_MARKS && !done; k++) {
            size_t n = strlen(k_keys[k]);
            if (strncmp(argv[i], k_keys[k], n) == 0) {
                if (parse_addr(argv[i] + n, &s_addr[k]) != 0) {
                    fprintf(stderr, "insn_count: %s: expected a hex address\n", argv[i]);
                    return -1;
                }
                done = 1;
            }
        }
        if (!done && strncmp(argv[i], "out=", 4) == 0 && strlen(argv[i] + 4) < sizeof(s_out)) {
            strcpy(s_out, argv[i] + 4);
            done = 1;
        }
        if (!done) {
            fprintf(stderr, "insn_count: unknown argument '%s' (begin=, end_imu=, end_gnss=, end_flash=, end_erase=, out=)\n",
                    argv[i]);
            return -1;
        }
    }
    if (s_addr[MARK_BEGIN] == 0 || s_out[0] == '\0') {
        fprintf(stderr, "insn_count: needs begin=ADDR and out=FILE\n");
        return -1;
    }
    qemu_plugin_register_vcpu_tb_trans_cb(id, tb_trans);
    qemu_plugin_register_atexit_cb(id, at_exit, NULL);
    return 0;
}
