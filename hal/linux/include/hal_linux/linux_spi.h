/*
 * SPI through Linux spidev (/dev/spidevB.C: bus B, chip select C). Mode 3, 8-bit words, MSB first;
 * one SPI_IOC_MESSAGE per transfer, full duplex, chip select held for the whole transfer.
 */
#ifndef IBB_HAL_LINUX_SPI_H
#define IBB_HAL_LINUX_SPI_H

#include <stdint.h>

#include "hal/hal.h"

#ifdef __cplusplus
extern "C" {
#endif

#define LINUX_SPI_DEFAULT_HZ 1000000u  /* the L3GD20 allows 10 MHz; 1 MHz tolerates jumper wires */
#define LINUX_SPI_MAX_HZ 10000000u
#define LINUX_SPI_MAX_LEN 4096u        /* spidev's default bufsiz */

typedef struct linux_spi {
    int fd;
    uint32_t speed_hz;
    int sys_errno;
    uint32_t errors;
} linux_spi_t;

/* Open, set mode 3 / 8 bits / speed_hz and read the mode back. Returns 0, IBB_EINVAL (speed 0 or
 * above LINUX_SPI_MAX_HZ), IBB_EIO (open or ioctl failed; sys_errno) or IBB_ENOTSUP (the
 * controller refused mode 3). */
int linux_spi_open(linux_spi_t *s, const char *path, uint32_t speed_hz);
void linux_spi_close(linux_spi_t *s);
void linux_spi_bind(linux_spi_t *s, hal_spi_t *hal);

int linux_spi_transfer(void *ctx, const uint8_t *tx, uint8_t *rx, size_t len);

#ifdef __cplusplus
}
#endif
#endif
