/*
 * I2C master through Linux i2c-dev (/dev/i2c-N). A register read is one I2C_RDWR ioctl with two
 * messages (write the sub-address, repeated START, read), so no I2C_SLAVE address binding is needed
 * and two devices (accelerometer 0x19, magnetometer 0x1E) share one descriptor.
 */
#ifndef IBB_HAL_LINUX_I2C_H
#define IBB_HAL_LINUX_I2C_H

#include <stdint.h>

#include "hal/hal.h"

#ifdef __cplusplus
extern "C" {
#endif

#define LINUX_I2C_MAX_WRITE 32u  /* data bytes per register write (stack buffer); the drivers write 1..6 */
#define LINUX_I2C_MAX_READ 4096u

typedef struct linux_i2c {
    int fd;
    int sys_errno;      /* errno of the last failing system call */
    uint32_t errors;    /* failed transfers */
} linux_i2c_t;

/* Open the adapter, check it does plain I2C transfers (I2C_FUNC_I2C) and set the adapter timeout
 * to its minimum (10 ms) with no retries, so a stuck bus costs one epoch or two, not a second.
 * Returns 0, IBB_EIO (open failed; sys_errno) or IBB_ENOTSUP (adapter is SMBus-only). */
int linux_i2c_open(linux_i2c_t *b, const char *path);
void linux_i2c_close(linux_i2c_t *b);
/* Fill a hal_i2c_t (recover is NULL: the kernel adapter driver does bus recovery itself). */
void linux_i2c_bind(linux_i2c_t *b, hal_i2c_t *hal);

int linux_i2c_read(void *ctx, uint8_t addr7, uint8_t reg, uint8_t *buf, size_t len);
int linux_i2c_write(void *ctx, uint8_t addr7, uint8_t reg, const uint8_t *buf, size_t len);

#ifdef __cplusplus
}
#endif
#endif
