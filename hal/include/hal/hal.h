/*
 * Micro-iBB hardware abstraction: the one seam between drivers and boards.
 *
 * In the manner of ST's sensor drivers, each bus is a small context struct of
 * function pointers plus an opaque context. Drivers (drivers/) are written only
 * against these structs; boards (hal/stm32f303, hal/host, hal/linux) fill them.
 *
 * Conventions (project-wide):
 *  - every function returns an ibb_err_t: 0 on success, a negative IBB_E* code on failure
 *    (see hal/err.h); counts (bytes read) are returned as non-negative values where stated;
 *  - no function blocks for longer than its documented bound: the 200 Hz epoch is 5000 us,
 *    and a bus transaction must give up (IBB_ETIMEDOUT) within a bound the board documents
 *    (hal/stm32f303: 2 ms per I2C transaction).
 */
#ifndef IBB_HAL_H
#define IBB_HAL_H

#include <stddef.h>
#include <stdint.h>

#include "hal/err.h"

#ifdef __cplusplus
extern "C" {
#endif

/* I2C master. addr7 is the 7-bit address. reg is the first sub-address byte, sent as is:
 * devices that need an auto-increment flag (LSM303DLHC accelerometer: reg | 0x80) get it
 * from their driver, not from the bus. */
typedef struct hal_i2c {
    int (*read)(void *ctx, uint8_t addr7, uint8_t reg, uint8_t *buf, size_t len);
    int (*write)(void *ctx, uint8_t addr7, uint8_t reg, const uint8_t *buf, size_t len);
    /* Recover a stuck bus (nine clocks and a STOP on real hardware). May be NULL. */
    int (*recover)(void *ctx);
    void *ctx;
} hal_i2c_t;

/* SPI device (one chip select). transfer() asserts CS, clocks len bytes full duplex,
 * deasserts CS. rx may be NULL when the caller does not need the bytes clocked in. */
typedef struct hal_spi {
    int (*transfer)(void *ctx, const uint8_t *tx, uint8_t *rx, size_t len);
    void *ctx;
} hal_spi_t;

/* UART. read() never blocks: returns the number of bytes copied (0 when none are waiting)
 * or a negative error. write() queues bytes and returns the number accepted. */
typedef struct hal_uart {
    int (*read)(void *ctx, uint8_t *buf, size_t max);
    int (*write)(void *ctx, const uint8_t *buf, size_t len);
    int (*set_baud)(void *ctx, uint32_t baud);
    void *ctx;
} hal_uart_t;

/* Monotonic microsecond clock (never goes backwards, wraps after 584 000 years). */
typedef struct hal_clock {
    uint64_t (*now_us)(void *ctx);
    void *ctx;
} hal_clock_t;

/* Digital lines by board-defined index (see hal_board_t's line names). */
enum hal_line {
    HAL_LINE_ACCEL_INT1 = 0,
    HAL_LINE_MAG_DRDY,
    HAL_LINE_GYRO_DRDY,
    HAL_LINE_LED_STATUS,
    HAL_LINE_LED_EVENT,
    HAL_LINE_COUNT
};

typedef struct hal_gpio {
    int (*read)(void *ctx, enum hal_line line);           /* 0 or 1, or negative error */
    int (*write)(void *ctx, enum hal_line line, int level);
    void *ctx;
} hal_gpio_t;

/* Non-volatile storage: pages that erase to 0xFF and program in 16-bit half-words
 * (the STM32F3 rule). erase_page() may take tens of ms on real flash: callers schedule it
 * outside the epoch's critical path (see docs/architecture.md). */
typedef struct hal_flash {
    int (*read)(void *ctx, uint32_t offset, uint8_t *buf, size_t len);
    int (*program)(void *ctx, uint32_t offset, const uint8_t *buf, size_t len);
    int (*erase_page)(void *ctx, uint32_t offset);
    uint32_t page_size;
    uint32_t size;
    void *ctx;
} hal_flash_t;

/* Everything the firmware application needs from a board. */
typedef struct hal_board {
    const char *name;
    hal_i2c_t i2c;      /* LSM303DLHC accelerometer (0x19) and magnetometer (0x1E) */
    hal_spi_t spi_gyro; /* L3GD20 */
    hal_uart_t gnss;    /* u-blox 7 receiver */
    hal_uart_t console; /* serial console (may have NULL functions) */
    hal_clock_t clock;
    hal_gpio_t gpio;
    hal_flash_t flash;  /* event records and calibration */
} hal_board_t;

#ifdef __cplusplus
}
#endif
#endif /* IBB_HAL_H */
