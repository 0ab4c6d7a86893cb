/*
 * L3GD20 gyroscope on SPI (mode 3). Register facts: ../shared/reference/hardware.md.
 */
#ifndef IBB_DRIVERS_L3GD20_H
#define IBB_DRIVERS_L3GD20_H

#include <stdbool.h>
#include <stdint.h>

#include "hal/hal.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum { L3GD20_FS_250DPS = 0, L3GD20_FS_500DPS, L3GD20_FS_2000DPS } l3gd20_fs_t;

typedef struct l3gd20_config {
    const hal_spi_t *bus;
    l3gd20_fs_t fs;      /* default 500 dps */
    uint16_t odr_hz;     /* 95, 190, 380 or 760: the chip has no 200 Hz */
    bool use_fifo;
} l3gd20_config_t;

typedef struct l3gd20_sample {
    int16_t gyro_raw[3];
    int8_t temp_raw;     /* OUT_TEMP, -1 count per deg C, offset unreliable */
    uint8_t flags;       /* L3GD20_F_* */
    uint8_t fifo_samples; /* use_fifo: samples averaged into gyro_raw (0 without the FIFO) */
} l3gd20_sample_t;

#define L3GD20_F_NEW 0x01u  /* STATUS ZYXDA was set */
#define L3GD20_F_CLIP 0x02u /* an axis sat at full scale */
#define L3GD20_F_ERR 0x04u  /* the read failed (gyro_raw is 0) */

typedef struct l3gd20 {
    const l3gd20_config_t *cfg;
    float rads_per_count;
    uint32_t errors;
    bool ready;
    uint8_t ctrl1, ctrl4;  /* as written by init; checked on every read (chip reset / garbage) */
    int16_t last_raw[3];   /* use_fifo: last average, repeated when the FIFO is empty */
} l3gd20_t;

/* Probe WHO_AM_I (0xD4; the L3GD20H's 0xD7 is IBB_ENODEV too) and configure. odr_hz 0 selects
 * the default 380 Hz (see l3gd20.c for why). *id_read gets the identity read. */
int l3gd20_init(l3gd20_t *dev, const l3gd20_config_t *cfg, uint8_t *id_read);
/* Latest sample (or, with use_fifo, the average of the samples since the last read). Returns 0,
 * a bus error, or IBB_EIO when the control registers read back differ from the configuration
 * (chip reset, or garbage on the bus). No L3GD20_F_NEW: the data did not update (frozen). */
int l3gd20_read(l3gd20_t *dev, l3gd20_sample_t *out);
/* The same for a device configured without the FIFO (use_fifo false; l3gd20_read takes this path
 * then): a caller that never sets use_fifo links no FIFO code. */
int l3gd20_read_latest(l3gd20_t *dev, l3gd20_sample_t *out);

float l3gd20_rads_per_count(l3gd20_fs_t fs);
int l3gd20_fs_from_dps(unsigned dps, l3gd20_fs_t *out);

#ifdef __cplusplus
}
#endif
#endif
