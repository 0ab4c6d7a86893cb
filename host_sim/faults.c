#include "faults.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const struct {
    const char *name;
    bool needs_value;
} k_kinds[FAULT_KIND_COUNT] = {
    [FAULT_I2C_NACK] = {"i2c-nack", false},       [FAULT_I2C_STUCK] = {"i2c-stuck", false},
    [FAULT_SPI_GARBAGE] = {"spi-garbage", false}, [FAULT_ACCEL_ID] = {"accel-id", true},
    [FAULT_MAG_ID] = {"mag-id", true},            [FAULT_GYRO_ID] = {"gyro-id", true},
    [FAULT_ACCEL_FROZEN] = {"accel-frozen", false}, [FAULT_MAG_FROZEN] = {"mag-frozen", false},
    [FAULT_GYRO_FROZEN] = {"gyro-frozen", false}, [FAULT_UART_SILENT] = {"uart-silent", false},
    [FAULT_UART_NOISE] = {"uart-noise", true},    [FAULT_UART_LOSS] = {"uart-loss", true},
    [FAULT_DROP_EPOCHS] = {"drop-epochs", true},  [FAULT_LATE_EPOCHS] = {"late-epochs", true},
    [FAULT_CLOCK_JUMP] = {"clock-jump", true},
};

const char *faults_name(fault_kind_t k)
{
    return (unsigned)k < FAULT_KIND_COUNT ? k_kinds[k].name : "?";
}

static uint32_t next_rand(uint32_t *s)
{
    /* xorshift32: deterministic across runs and platforms */
    uint32_t x = *s ? *s : 0x9E3779B9u;
    x ^= x << 13;
    x ^= x >> 17;
    x ^= x << 5;
    *s = x;
    return x;
}

int faults_parse(sim_faults_t *fs, const char *spec)
{
    if (fs->n >= SIM_MAX_FAULTS) {
        fprintf(stderr, "ibb-sim: --fault: at most %d faults\n", SIM_MAX_FAULTS);
        return -1;
    }
    char buf[128];
    if (strlen(spec) >= sizeof(buf)) {
        fprintf(stderr, "ibb-sim: --fault '%s': too long\n", spec);
        return -1;
    }
    strcpy(buf, spec);
    sim_fault_t f = {.t0_s = 0.0, .t1_s = INFINITY};
    char *at = strchr(buf, '@');
    if (at) {
        *at++ = '\0';
        char *end;
        f.t0_s = strtod(at, &end);
        if (end == at || f.t0_s < 0) {
            fprintf(stderr, "ibb-sim: --fault '%s': bad start time after '@'\n", spec);
            return -1;
        }
        if (*end == ':') {
            char *e2;
            f.t1_s = strtod(end + 1, &e2);
            if (e2 == end + 1 || *e2 != '\0' || !(f.t1_s > f.t0_s)) {
                fprintf(stderr, "ibb-sim: --fault '%s': bad end time (want @T0:T1 with T1 > T0)\n", spec);
                return -1;
            }
        } else if (*end != '\0') {
            fprintf(stderr, "ibb-sim: --fault '%s': bad window (want @T0 or @T0:T1)\n", spec);
            return -1;
        }
    }
    char *eq = strchr(buf, '=');
    if (eq) {
        *eq++ = '\0';
    }
    int kind = -1;
    for (int k = 0; k < FAULT_KIND_COUNT; k++) {
        if (strcmp(buf, k_kinds[k].name) == 0) {
            kind = k;
        }
    }
    if (kind < 0) {
        fprintf(stderr, "ibb-sim: --fault '%s': unknown fault '%s' (see ibb-sim --help)\n", spec, buf);
        return -1;
    }
    f.kind = (fault_kind_t)kind;
    if (k_kinds[kind].needs_value) {
        if (!eq || !*eq) {
            fprintf(stderr, "ibb-sim: --fault '%s': needs a value (%s=N)\n", spec, buf);
            return -1;
        }
        char *end;
        unsigned long v = strtoul(eq, &end, 0);
        if (*end != '\0' || v > 0xFFFFFFFFul) {
            fprintf(stderr, "ibb-sim: --fault '%s': bad value '%s'\n", spec, eq);
            return -1;
        }
        if ((f.kind == FAULT_ACCEL_ID || f.kind == FAULT_MAG_ID || f.kind == FAULT_GYRO_ID) && (v == 0 || v > 255)) {
            fprintf(stderr, "ibb-sim: --fault '%s': identity must be 1..255\n", spec);
            return -1;
        }
        if (f.kind == FAULT_DROP_EPOCHS && v > 1000) {
            fprintf(stderr, "ibb-sim: --fault '%s': drop-epochs is per mille (0..1000)\n", spec);
            return -1;
        }
        f.value = (uint32_t)v;
    } else if (eq) {
        fprintf(stderr, "ibb-sim: --fault '%s': '%s' takes no value\n", spec, buf);
        return -1;
    }
    fs->f[fs->n++] = f;
    return 0;
}

void faults_boot(const sim_faults_t *fs, host_board_t *hb)
{
    for (unsigned i = 0; i < fs->n; i++) {
        const sim_fault_t *f = &fs->f[i];
        if (f->kind == FAULT_ACCEL_ID) hb->faults.accel_whoami = (uint8_t)f->value;
        if (f->kind == FAULT_MAG_ID) hb->faults.mag_whoami = (uint8_t)f->value;
        if (f->kind == FAULT_GYRO_ID) hb->faults.gyro_whoami = (uint8_t)f->value;
    }
    hb->faults.seed = 0x1BBu;
}

bool faults_epoch(sim_faults_t *fs, host_board_t *hb, double t_s, uint64_t t_us, uint64_t *clock_us)
{
    host_faults_t *h = &hb->faults;
    h->i2c_nack = h->spi_garbage = false;
    h->accel_frozen = h->mag_frozen = h->gyro_frozen = false;
    h->uart_silent = false;
    h->uart_noise_ppm = h->uart_loss_ppm = 0;
    bool run = true;
    uint64_t late_us = 0;
    for (unsigned i = 0; i < fs->n; i++) {
        sim_fault_t *f = &fs->f[i];
        if (!(t_s >= f->t0_s && t_s < f->t1_s)) {
            continue;
        }
        switch (f->kind) {
        case FAULT_I2C_NACK: h->i2c_nack = true; break;
        case FAULT_I2C_STUCK: h->i2c_stuck = true; break; /* re-sticks each epoch; recover() clears it */
        case FAULT_SPI_GARBAGE: h->spi_garbage = true; break;
        case FAULT_ACCEL_FROZEN: h->accel_frozen = true; break;
        case FAULT_MAG_FROZEN: h->mag_frozen = true; break;
        case FAULT_GYRO_FROZEN: h->gyro_frozen = true; break;
        case FAULT_UART_SILENT: h->uart_silent = true; break;
        case FAULT_UART_NOISE: h->uart_noise_ppm = f->value; break;
        case FAULT_UART_LOSS: h->uart_loss_ppm = f->value; break;
        case FAULT_DROP_EPOCHS:
            if (next_rand(&fs->prng) % 1000u < f->value) run = false;
            break;
        case FAULT_LATE_EPOCHS:
            late_us = f->value ? next_rand(&fs->prng) % (f->value + 1u) : 0;
            break;
        case FAULT_CLOCK_JUMP:
            if (!f->fired) {
                fs->clock_offset_us += f->value;
                f->fired = true;
            }
            break;
        default: break;
        }
    }
    if (!run) {
        fs->dropped++;
    }
    if (late_us) {
        fs->late++;
    }
    *clock_us = t_us + fs->clock_offset_us + late_us;
    return run;
}

void faults_hook_boot(void *ctx, host_board_t *hb)
{
    faults_boot(ctx, hb);
}

bool faults_hook_epoch(void *ctx, host_board_t *hb, uint64_t t_us, uint64_t *clock_us)
{
    return faults_epoch(ctx, hb, (double)t_us * 1e-6, t_us, clock_us);
}
