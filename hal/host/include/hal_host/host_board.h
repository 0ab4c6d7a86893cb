/*
 * Host (simulation) board: virtual I2C/SPI buses carrying register models of the LSM303DLHC and
 * L3GD20, a virtual UART fed with logged receiver bytes, a virtual clock and a RAM flash.
 * As in Zephyr's bus emulators, the real drivers run unchanged on top of it.
 *
 * The models are fed physical values (m/s^2, rad/s, uT, deg C); they quantize them with the
 * range the driver wrote into the control registers, clip at full scale and set the status
 * (data-ready) bits, so a driver that configures the wrong range reads wrong numbers.
 */
#ifndef IBB_HAL_HOST_BOARD_H
#define IBB_HAL_HOST_BOARD_H

#include <stdbool.h>
#include <stdint.h>

#include "hal/hal.h"

#ifdef __cplusplus
extern "C" {
#endif

#define HOST_UART_FIFO 8192u
#define HOST_FLASH_SIZE (64u * 1024u)
#define HOST_FLASH_PAGE 2048u

/* Fault injection, set by tests or ibb-sim options. */
typedef struct host_faults {
    bool i2c_nack;          /* every I2C transfer NACKs (IBB_EIO) */
    bool i2c_stuck;         /* bus stuck low until recover() is called (IBB_ETIMEDOUT) */
    bool spi_garbage;       /* SPI returns 0xFF bytes */
    uint8_t accel_whoami;   /* identity served; 0 = the real one */
    uint8_t mag_whoami;
    uint8_t gyro_whoami;
    bool accel_frozen, mag_frozen, gyro_frozen; /* data registers stop updating, DRDY stays low */
    bool uart_silent;       /* receiver bytes are dropped */
    uint32_t uart_noise_ppm;   /* per-byte probability (ppm) of a flipped bit */
    uint32_t uart_loss_ppm;    /* per-byte probability (ppm) of a lost byte */
    uint32_t seed;             /* PRNG seed for the two above */
} host_faults_t;

typedef struct host_lsm303_model {
    uint8_t accel_regs[0x40];
    uint8_t mag_regs[0x40];
    float accel_mps2[3];
    float mag_ut[3];
    float temp_c;
    bool accel_new, mag_new;
} host_lsm303_model_t;

typedef struct host_l3gd20_model {
    uint8_t regs[0x40];
    float rate_rads[3];
    float temp_c;
    bool new_data;
    /* FIFO (CTRL_REG5 FIFO_EN with FIFO_CTRL mode FIFO or stream): samples quantized when set. */
    int16_t fifo[32][3];
    uint8_t fifo_level;
    bool fifo_ovrn;
} host_l3gd20_model_t;

typedef struct host_board {
    hal_board_t hal;              /* filled by host_board_init, points into this struct */
    host_lsm303_model_t lsm303;
    host_l3gd20_model_t l3gd20;
    host_faults_t faults;
    uint64_t now_us;
    uint8_t uart_fifo[HOST_UART_FIFO];
    uint32_t uart_head, uart_tail;
    uint32_t uart_overflow;       /* bytes dropped because the FIFO was full */
    uint32_t uart_baud;
    uint8_t uart_tx[256];         /* last bytes the firmware wrote to the receiver (oldest dropped) */
    uint32_t uart_tx_len;
    uint8_t flash[HOST_FLASH_SIZE];
    uint32_t prng;                /* UART fault PRNG; 0 = seed from faults.seed at the next push */
    uint32_t i2c_transfers, spi_transfers;
    int gpio_level[HAL_LINE_COUNT];
} host_board_t;

/* Reset everything (registers to their reset values, faults off, flash erased, UART at 9600). */
void host_board_init(host_board_t *hb);
/* Set the virtual clock. The clock is monotonic: an earlier time is ignored. */
void host_clock_set_us(host_board_t *hb, uint64_t t_us);
/* New physical samples: the models set their data-ready bits (not when the chip is powered down or
 * asleep, or the fault *_frozen is set). Quantization happens when the firmware reads. */
void host_lsm303_set_accel(host_board_t *hb, const float accel_mps2[3]);
void host_lsm303_set_mag(host_board_t *hb, const float mag_ut[3]);
void host_lsm303_set_temp(host_board_t *hb, float temp_c);
void host_l3gd20_set_rate(host_board_t *hb, const float rate_rads[3]);
/* Receiver bytes become readable on the virtual UART (subject to the UART faults).
 * Returns the number queued; bytes that do not fit are counted in uart_overflow. */
size_t host_uart_push(host_board_t *hb, const uint8_t *bytes, size_t n);
/* Bytes waiting in the virtual UART receive FIFO. */
size_t host_uart_pending(const host_board_t *hb);
/* The models' own scale tables (independent of the drivers' tables, so a driver table bug shows):
 * accelerometer m/s^2 per 12-bit count for CTRL_REG4_A FS bits 0..3, magnetometer LSB/gauss for
 * CRB_REG_M GN 1..7 (xy, z), gyroscope mdps per count for CTRL_REG4 FS bits 0..3. */
float host_model_accel_mps2_per_12bit(unsigned fs_bits);
void host_model_mag_lsb_per_gauss(unsigned gn, float *xy, float *z);
float host_model_gyro_mdps_per_count(unsigned fs_bits);

#ifdef __cplusplus
}
#endif
#endif
