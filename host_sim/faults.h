/*
 * Fault injection for ibb-sim replay (--fault SPEC, repeatable), applied to the host board
 * (hal/host) at each epoch so the real drivers and firmware meet the fault.
 *
 * SPEC = NAME[=VALUE][@T0[:T1]], times in seconds of the log's time base; without @ the fault lasts
 * the whole replay, with @T0 only from T0 on. Names:
 *   i2c-nack, i2c-stuck, spi-garbage                 bus faults
 *   accel-id=0xNN, mag-id=0xNN, gyro-id=0xNN          wrong identity served (from boot: no window)
 *   accel-frozen, mag-frozen, gyro-frozen             data registers stop updating
 *   uart-silent, uart-noise=PPM, uart-loss=PPM        receiver byte faults
 *   drop-epochs=PERMILLE                              that share of epochs never runs (missed epochs)
 *   late-epochs=US                                    each epoch runs up to US microseconds late (uniform)
 *   clock-jump=US                                     the device clock jumps forward by US at T0 (once)
 */
#ifndef IBB_SIM_FAULTS_H
#define IBB_SIM_FAULTS_H

#include <stdbool.h>
#include <stdint.h>

#include "hal_host/host_board.h"

#define SIM_MAX_FAULTS 16

typedef enum {
    FAULT_I2C_NACK, FAULT_I2C_STUCK, FAULT_SPI_GARBAGE, FAULT_ACCEL_ID, FAULT_MAG_ID, FAULT_GYRO_ID,
    FAULT_ACCEL_FROZEN, FAULT_MAG_FROZEN, FAULT_GYRO_FROZEN, FAULT_UART_SILENT, FAULT_UART_NOISE,
    FAULT_UART_LOSS, FAULT_DROP_EPOCHS, FAULT_LATE_EPOCHS, FAULT_CLOCK_JUMP, FAULT_KIND_COUNT
} fault_kind_t;

typedef struct sim_fault {
    fault_kind_t kind;
    uint32_t value;
    double t0_s, t1_s;   /* active for t0 <= t < t1 */
    bool fired;          /* clock-jump: applied once */
} sim_fault_t;

typedef struct sim_faults {
    sim_fault_t f[SIM_MAX_FAULTS];
    unsigned n;
    uint32_t prng;
    uint64_t clock_offset_us;  /* accumulated clock jumps */
    uint32_t dropped, late;
} sim_faults_t;

/* Parse one SPEC into fs; returns 0, or -1 with a one-line message on stderr. */
int faults_parse(sim_faults_t *fs, const char *spec);
/* Identity faults, before the firmware probes the chips. */
void faults_boot(const sim_faults_t *fs, host_board_t *hb);
/* Before each epoch at log time t_s: sets the board's fault flags for this epoch.
 * Returns false when the epoch must be dropped; *clock_us gets the device clock for this epoch. */
bool faults_epoch(sim_faults_t *fs, host_board_t *hb, double t_s, uint64_t t_us, uint64_t *clock_us);
/* The same two as replay_feed_t hooks (ctx is the sim_faults_t). */
void faults_hook_boot(void *ctx, host_board_t *hb);
bool faults_hook_epoch(void *ctx, host_board_t *hb, uint64_t t_us, uint64_t *clock_us);
const char *faults_name(fault_kind_t k);

#endif
