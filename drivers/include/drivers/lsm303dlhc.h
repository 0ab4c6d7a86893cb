/*
 * LSM303DLHC accelerometer + magnetometer + temperature on I2C.
 * Register facts: ../shared/reference/hardware.md (sources named there).
 * Style: a const config struct (what to set up) apart from the mutable device struct.
 */
#ifndef IBB_DRIVERS_LSM303DLHC_H
#define IBB_DRIVERS_LSM303DLHC_H

#include <stdbool.h>
#include <stdint.h>

#include "hal/hal.h"

#ifdef __cplusplus
extern "C" {
#endif

#define LSM303_ACCEL_ADDR 0x19u
#define LSM303_MAG_ADDR 0x1Eu

typedef enum { LSM303_ACCEL_FS_2G = 0, LSM303_ACCEL_FS_4G, LSM303_ACCEL_FS_8G, LSM303_ACCEL_FS_16G } lsm303_accel_fs_t;

/* Magnetometer gain settings (CRB_REG_M GN field), table-driven in the driver. */
typedef enum {
    LSM303_MAG_GN_1_3 = 1, LSM303_MAG_GN_1_9, LSM303_MAG_GN_2_5, LSM303_MAG_GN_4_0,
    LSM303_MAG_GN_4_7, LSM303_MAG_GN_5_6, LSM303_MAG_GN_8_1
} lsm303_mag_gain_t;

typedef struct lsm303dlhc_config {
    const hal_i2c_t *bus;
    lsm303_accel_fs_t accel_fs; /* default LSM303_ACCEL_FS_8G: +-2 g clips a low-speed crash pulse */
    uint16_t accel_odr_hz;      /* one of 1, 10, 25, 50, 100, 200, 400, 1344 */
    bool accel_hr;              /* high-resolution (12-bit) mode */
    lsm303_mag_gain_t mag_gain;
    uint16_t mag_odr_dhz;       /* magnetometer ODR in 0.1 Hz: 7, 15, 30, 75, 150, 300, 750, 2200 */
    bool temp_enable;
} lsm303dlhc_config_t;

/* One read of the chip, in sensor counts (what the native log stores). */
typedef struct lsm303dlhc_sample {
    int16_t accel_raw[3]; /* OUT_X/Y/Z_A as the 16-bit left-justified register value */
    int16_t mag_raw[3];   /* X, Y, Z (decoded from the chip's big-endian X, Z, Y order) */
    int16_t temp_raw;     /* 12-bit signed, 8 counts per deg C, offset unreliable */
    uint8_t flags;        /* LSM303_F_* */
} lsm303dlhc_sample_t;

#define LSM303_F_ACCEL_NEW 0x01u   /* STATUS_REG_A ZYXDA was set */
#define LSM303_F_MAG_NEW 0x02u     /* SR_REG_M DRDY was set */
#define LSM303_F_ACCEL_CLIP 0x04u  /* an accel axis sat at full scale */
#define LSM303_F_MAG_CLIP 0x08u    /* magnetometer overflow (-4096) */
#define LSM303_F_TEMP_VALID 0x10u  /* temp_raw was read (temp_enable set) */
#define LSM303_F_ACCEL_ERR 0x20u   /* the accelerometer read failed (accel_raw is 0) */
#define LSM303_F_MAG_ERR 0x40u     /* the magnetometer read failed (mag_raw is 0) */

typedef struct lsm303dlhc {
    const lsm303dlhc_config_t *cfg;
    float accel_mps2_per_count; /* per count of the 16-bit register value */
    float mag_ut_per_count[3];
    uint32_t errors;
    bool ready;                 /* at least one part (accelerometer or magnetometer) is configured */
    bool accel_ready, mag_ready; /* each part on its own: one failed identity does not cost the other */
    /* as written by init: checked whenever a read finds no new data (chip reset or bus garbage) */
    uint8_t ctrl1_a, ctrl4_a, cra_m, crb_m;
} lsm303dlhc_t;

/* Probe both identities and configure each part that answers with its own identity. The two
 * parts are independent: a wrong magnetometer identity leaves the accelerometer configured and
 * ready (and vice versa); accel_ready / mag_ready say which. Returns 0 when both are up, else the
 * first part's error (IBB_ENODEV for a wrong identity): the read identities are left in *id_read
 * (accel then mag), so callers can print expected vs read. A part that is not ready reads as
 * failed (LSM303_F_*_ERR) without touching the bus; the other is read normally. */
int lsm303dlhc_init(lsm303dlhc_t *dev, const lsm303dlhc_config_t *cfg, uint8_t id_read[2]);
/* Burst-read accelerometer, magnetometer and temperature. Returns 0 or the first bus error
 * (IBB_EIO NACK, IBB_ETIMEDOUT stuck bus: recover() is called once and the next read retries);
 * the parts that failed are flagged LSM303_F_*_ERR and read as 0. Data that did not update since
 * the last read comes back without LSM303_F_ACCEL_NEW / LSM303_F_MAG_NEW (a frozen sensor); on
 * such a read the control registers are read back too, and a chip that lost its configuration
 * (brown-out reset) is IBB_EIO for that part. */
int lsm303dlhc_read(lsm303dlhc_t *dev, lsm303dlhc_sample_t *out);

/* Scale tables (usable without a device, e.g. to decode a log header). */
float lsm303dlhc_accel_mps2_per_count(lsm303_accel_fs_t fs);
float lsm303dlhc_accel_full_scale_mps2(lsm303_accel_fs_t fs);
void lsm303dlhc_mag_ut_per_count(lsm303_mag_gain_t gain, float out[3]);
int lsm303dlhc_accel_fs_from_g(unsigned g, lsm303_accel_fs_t *out);
/* Gain code as in the native-log header (1 = +-1.3 gauss ... 7 = +-8.1 gauss). */
int lsm303dlhc_mag_gain_from_code(unsigned code, lsm303_mag_gain_t *out);

#ifdef __cplusplus
}
#endif
#endif
