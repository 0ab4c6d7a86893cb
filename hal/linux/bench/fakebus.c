/*
 * Bench stand-in for the sensor buses, to run ibb-linux on a machine without the chips:
 *
 *     LD_PRELOAD=build/linux/hal/linux/libibb_fakebus.so ibb-linux --i2c FILE --spi FILE --gnss PTY
 *
 * It answers the i2c-dev (I2C_FUNCS, I2C_TIMEOUT, I2C_RETRIES, I2C_RDWR) and spidev (SPI_IOC_*)
 * ioctls from register files of an LSM303DLHC (0x19 accelerometer, 0x1E magnetometer) and an
 * L3GD20, so FILE can be any regular file; every other ioctl goes to the C library. Registers
 * written by the driver read back; the status registers always report new data; the accelerometer
 * reads about +1 g on Z (a board lying flat, +-8 g high resolution: 4000 counts) with a few counts
 * of pseudo-random noise, the gyro and magnetometer small constant values plus noise.
 * Environment: IBB_FAKEBUS_NACK=1 NACKs every I2C transfer; IBB_FAKEBUS_GYRO_ID=0xNN serves that
 * gyro WHO_AM_I instead of 0xD4.
 *
 * It also stands in for the libgpiod v1 calls hal/linux makes: one chip, "gpiochip0" (also "0" and
 * "/dev/gpiochip0"), of 54 lines like a Raspberry Pi's, where lines 14 and 15 are held by another
 * consumer (the UART) and answer EBUSY; inputs read 1. At exit it prints, for each output line that
 * was written, the number of writes and the last level ("fakebus: line 23: 41 writes, last 0").
 *
 * This checks the program's plumbing (options, timer loop, raw log, signals, error paths), not the
 * drivers against silicon: the register files are as simple as the drivers allow.
 */
#define _GNU_SOURCE /* RTLD_NEXT */

#include <dlfcn.h>
#include <errno.h>
#include <gpiod.h>
#include <linux/i2c-dev.h>
#include <linux/i2c.h>
#include <linux/spi/spidev.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>

#define NREG 128u

static uint8_t acc[NREG], mag[NREG], gyr[NREG];
static int ready, nack;
static uint32_t lcg = 12345u;

int ioctl(int fd, unsigned long req, ...);

static int noise(int span)
{
    lcg = lcg * 1664525u + 1013904223u;
    return (int)((lcg >> 16) % (uint32_t)(2 * span + 1)) - span;
}

static void put_le(uint8_t *r, unsigned at, int v)
{
    r[at] = (uint8_t)(v & 0xFF);
    r[at + 1u] = (uint8_t)(((unsigned)v >> 8) & 0xFFu);
}

static void put_be(uint8_t *r, unsigned at, int v)
{
    r[at] = (uint8_t)(((unsigned)v >> 8) & 0xFFu);
    r[at + 1u] = (uint8_t)(v & 0xFF);
}

static void setup(void)
{
    if (ready) {
        return;
    }
    ready = 1;
    acc[0x0F] = 0x33;
    mag[0x0F] = 0x3C;
    gyr[0x0F] = 0xD4;
    const char *n = getenv("IBB_FAKEBUS_NACK");
    nack = n != NULL && n[0] == '1';
    const char *g = getenv("IBB_FAKEBUS_GYRO_ID");
    if (g != NULL) {
        gyr[0x0F] = (uint8_t)strtoul(g, NULL, 0);
    }
}

/* New samples before every transfer: status registers say "new", data registers move a little. */
static void refresh(void)
{
    acc[0x27] = 0x0F; /* STATUS_REG_A: ZYXDA and the per-axis bits */
    put_le(acc, 0x28, noise(8) * 16);
    put_le(acc, 0x2A, noise(8) * 16);
    put_le(acc, 0x2C, (250 + noise(2)) * 16); /* 1 g = 250 counts of 4 mg, left-justified */
    mag[0x09] = 0x01;                        /* SR_REG_M: DRDY */
    put_be(mag, 0x03, 200 + noise(2));       /* X */
    put_be(mag, 0x05, -300 + noise(2));      /* Z */
    put_be(mag, 0x07, 50 + noise(2));        /* Y */
    put_be(mag, 0x31, 25 * 16);              /* TEMP_OUT_H/L_M */
    gyr[0x26] = 25;                          /* OUT_TEMP */
    gyr[0x27] = 0x0F;                        /* STATUS: ZYXDA */
    gyr[0x2F] = 0x01;                        /* FIFO_SRC: one sample, not empty */
    for (unsigned i = 0; i < 3u; i++) {
        put_le(gyr, 0x28 + 2u * i, noise(3));
    }
}

static int i2c_rdwr(struct i2c_rdwr_ioctl_data *d)
{
    if (d == NULL || d->nmsgs == 0 || d->nmsgs > 2) {
        errno = EINVAL;
        return -1;
    }
    uint8_t *regs = d->msgs[0].addr == 0x19 ? acc : d->msgs[0].addr == 0x1E ? mag : NULL;
    if (regs == NULL || nack) {
        errno = ENXIO; /* no acknowledge */
        return -1;
    }
    refresh();
    const struct i2c_msg *w = &d->msgs[0];
    if (w->len == 0 || (w->flags & I2C_M_RD) != 0) {
        errno = EINVAL;
        return -1;
    }
    unsigned reg = w->buf[0] & 0x7Fu; /* accelerometer: bit 7 is auto-increment */
    if (d->nmsgs == 2) {
        const struct i2c_msg *r = &d->msgs[1];
        for (unsigned i = 0; i < r->len; i++) {
            r->buf[i] = regs[(reg + i) % NREG];
        }
    } else {
        for (unsigned i = 1; i < w->len; i++) {
            regs[(reg + i - 1u) % NREG] = w->buf[i];
        }
    }
    return (int)d->nmsgs;
}

static int spi_message(const struct spi_ioc_transfer *t)
{
    const uint8_t *tx = (const uint8_t *)(uintptr_t)t->tx_buf;
    uint8_t *rx = (uint8_t *)(uintptr_t)t->rx_buf;
    if (tx == NULL || t->len == 0) {
        errno = EINVAL;
        return -1;
    }
    refresh();
    unsigned reg = tx[0] & 0x3Fu; /* bit 7 read, bit 6 auto-increment */
    int read = (tx[0] & 0x80u) != 0;
    if (rx != NULL) {
        rx[0] = 0xFF;
    }
    for (unsigned i = 1; i < t->len; i++) {
        if (read) {
            if (rx != NULL) {
                rx[i] = gyr[(reg + i - 1u) % NREG];
            }
        } else {
            gyr[(reg + i - 1u) % NREG] = tx[i];
        }
    }
    return (int)t->len;
}

int ioctl(int fd, unsigned long req, ...)
{
    va_list ap;
    va_start(ap, req);
    void *arg = va_arg(ap, void *);
    va_end(ap);
    setup();
    switch (req) {
    case I2C_FUNCS: *(unsigned long *)arg = I2C_FUNC_I2C; return 0;
    case I2C_TIMEOUT:
    case I2C_RETRIES: return 0;
    case I2C_RDWR: return i2c_rdwr(arg);
    case SPI_IOC_WR_MODE:
    case SPI_IOC_WR_BITS_PER_WORD:
    case SPI_IOC_WR_MAX_SPEED_HZ: return 0;
    case SPI_IOC_RD_MODE: *(uint8_t *)arg = SPI_MODE_3; return 0;
    case SPI_IOC_MESSAGE(1): return spi_message(arg);
    default: break;
    }
    int (*real)(int, unsigned long, ...) = (int (*)(int, unsigned long, ...))dlsym(RTLD_NEXT, "ioctl");
    if (real == NULL) {
        errno = ENOSYS;
        return -1;
    }
    return real(fd, req, arg);
}

/* ---- libgpiod v1 stand-in ---- */

#define FAKE_LINES 54u

struct gpiod_line {
    unsigned int offset;
    int requested, output, value;
    unsigned long writes;
};

struct gpiod_chip {
    struct gpiod_line lines[FAKE_LINES];
};

static struct gpiod_chip fake_chip;
static int chip_open;

static void report_lines(void)
{
    for (unsigned int i = 0; i < FAKE_LINES; i++) {
        const struct gpiod_line *l = &fake_chip.lines[i];
        if (l->writes > 0) {
            fprintf(stderr, "fakebus: line %u: %lu writes, last %d\n", i, l->writes, l->value);
        }
    }
}

struct gpiod_chip *gpiod_chip_open_lookup(const char *descr)
{
    if (descr == NULL || (strcmp(descr, "gpiochip0") != 0 && strcmp(descr, "0") != 0 &&
                          strcmp(descr, "/dev/gpiochip0") != 0)) {
        errno = ENOENT;
        return NULL;
    }
    if (chip_open) {
        errno = EBUSY;
        return NULL;
    }
    memset(&fake_chip, 0, sizeof fake_chip);
    for (unsigned int i = 0; i < FAKE_LINES; i++) {
        fake_chip.lines[i].offset = i;
    }
    chip_open = 1;
    return &fake_chip;
}

void gpiod_chip_close(struct gpiod_chip *chip)
{
    if (chip == &fake_chip && chip_open) {
        report_lines();
        chip_open = 0;
    }
}

unsigned int gpiod_chip_num_lines(struct gpiod_chip *chip)
{
    return chip == &fake_chip ? FAKE_LINES : 0u;
}

struct gpiod_line *gpiod_chip_get_line(struct gpiod_chip *chip, unsigned int offset)
{
    if (chip != &fake_chip || offset >= FAKE_LINES) {
        errno = EINVAL;
        return NULL;
    }
    return &fake_chip.lines[offset];
}

static int request(struct gpiod_line *line, int output, int value)
{
    if (line == NULL || line->requested) {
        errno = EBUSY;
        return -1;
    }
    if (line->offset == 14u || line->offset == 15u) {
        errno = EBUSY; /* the UART's pins */
        return -1;
    }
    line->requested = 1;
    line->output = output;
    line->value = value ? 1 : 0;
    return 0;
}

int gpiod_line_request_input(struct gpiod_line *line, const char *consumer)
{
    (void)consumer;
    return request(line, 0, 1);
}

int gpiod_line_request_output(struct gpiod_line *line, const char *consumer, int default_val)
{
    (void)consumer;
    return request(line, 1, default_val);
}

int gpiod_line_get_value(struct gpiod_line *line)
{
    if (line == NULL || !line->requested) {
        errno = EPERM;
        return -1;
    }
    return line->value;
}

int gpiod_line_set_value(struct gpiod_line *line, int value)
{
    if (line == NULL || !line->requested || !line->output) {
        errno = EPERM;
        return -1;
    }
    line->value = value ? 1 : 0;
    line->writes++;
    return 0;
}

void gpiod_line_release(struct gpiod_line *line)
{
    if (line != NULL) {
        line->requested = 0;
    }
}
