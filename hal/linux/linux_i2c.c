/* I2C through i2c-dev I2C_RDWR (see linux_i2c.h). */
#define _POSIX_C_SOURCE 200809L
#define _DEFAULT_SOURCE

#include "hal_linux/linux_i2c.h"

#include <errno.h>
#include <fcntl.h>
#include <linux/i2c-dev.h>
#include <linux/i2c.h>
#include <string.h>
#include <sys/ioctl.h>
#include <unistd.h>

int linux_i2c_open(linux_i2c_t *b, const char *path)
{
    b->fd = -1;
    b->sys_errno = 0;
    b->errors = 0;
    if (path == NULL) {
        return IBB_EINVAL;
    }
    int fd = open(path, O_RDWR | O_CLOEXEC);
    if (fd < 0) {
        b->sys_errno = errno;
        return IBB_EIO;
    }
    unsigned long funcs = 0;
    if (ioctl(fd, I2C_FUNCS, &funcs) != 0) {
        b->sys_errno = errno; /* ENOTTY: the path is not an i2c-dev node */
        (void)close(fd);
        return IBB_EIO;
    }
    if ((funcs & I2C_FUNC_I2C) == 0) {
        b->sys_errno = EOPNOTSUPP;
        (void)close(fd);
        return IBB_ENOTSUP;
    }
    /* Best effort: some adapters ignore these. Units of 10 ms; 1 is the shortest. */
    (void)ioctl(fd, I2C_TIMEOUT, 1UL);
    (void)ioctl(fd, I2C_RETRIES, 0UL);
    b->fd = fd;
    return 0;
}

void linux_i2c_close(linux_i2c_t *b)
{
    if (b->fd >= 0) {
        (void)close(b->fd);
    }
    b->fd = -1;
}

/* errno of a failed I2C_RDWR to IBB_E*: i2c adapters report a NACK as ENXIO or EREMOTEIO, a
 * hung or clock-stretched-forever bus as ETIMEDOUT, a lost arbitration as EAGAIN. */
static int map_errno(int e)
{
    switch (e) {
    case ETIMEDOUT: return IBB_ETIMEDOUT;
    case EINVAL: return IBB_EINVAL;
    case EOPNOTSUPP: return IBB_ENOTSUP;
    default: return IBB_EIO;
    }
}

static int rdwr(linux_i2c_t *b, struct i2c_msg *msgs, unsigned int n)
{
    struct i2c_rdwr_ioctl_data data = {.msgs = msgs, .nmsgs = n};
    int rc;
    do {
        rc = ioctl(b->fd, I2C_RDWR, &data);
    } while (rc < 0 && errno == EINTR);
    if (rc < 0) {
        b->sys_errno = errno;
        b->errors++;
        return map_errno(errno);
    }
    if ((unsigned int)rc != n) {
        b->sys_errno = EIO;
        b->errors++;
        return IBB_EIO;
    }
    return 0;
}

int linux_i2c_read(void *ctx, uint8_t addr7, uint8_t reg, uint8_t *buf, size_t len)
{
    linux_i2c_t *b = ctx;
    if (b == NULL || b->fd < 0 || buf == NULL || len == 0 || len > LINUX_I2C_MAX_READ ||
        addr7 > 0x7Fu) {
        return IBB_EINVAL;
    }
    uint8_t sub = reg;
    struct i2c_msg msgs[2];
    memset(msgs, 0, sizeof msgs);
    msgs[0].addr = addr7;
    msgs[0].flags = 0;
    msgs[0].len = 1;
    msgs[0].buf = &sub;
    msgs[1].addr = addr7;
    msgs[1].flags = I2C_M_RD;
    msgs[1].len = (uint16_t)len;
    msgs[1].buf = buf;
    return rdwr(b, msgs, 2);
}

int linux_i2c_write(void *ctx, uint8_t addr7, uint8_t reg, const uint8_t *buf, size_t len)
{
    linux_i2c_t *b = ctx;
    if (b == NULL || b->fd < 0 || (buf == NULL && len > 0) || len > LINUX_I2C_MAX_WRITE ||
        addr7 > 0x7Fu) {
        return IBB_EINVAL;
    }
    uint8_t frame[1u + LINUX_I2C_MAX_WRITE];
    frame[0] = reg;
    if (len > 0) {
        memcpy(frame + 1, buf, len);
    }
    struct i2c_msg msg;
    memset(&msg, 0, sizeof msg);
    msg.addr = addr7;
    msg.flags = 0;
    msg.len = (uint16_t)(1u + len);
    msg.buf = frame;
    return rdwr(b, &msg, 1);
}

void linux_i2c_bind(linux_i2c_t *b, hal_i2c_t *hal)
{
    hal->read = linux_i2c_read;
    hal->write = linux_i2c_write;
    hal->recover = NULL;
    hal->ctx = b;
}
