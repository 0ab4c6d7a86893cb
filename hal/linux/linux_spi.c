/* SPI through spidev (see linux_spi.h). */
#define _POSIX_C_SOURCE 200809L
#define _DEFAULT_SOURCE

#include "hal_linux/linux_spi.h"

#include <errno.h>
#include <fcntl.h>
#include <linux/spi/spidev.h>
#include <string.h>
#include <sys/ioctl.h>
#include <unistd.h>

static int fail(linux_spi_t *s, int fd, int rc)
{
    s->sys_errno = errno;
    (void)close(fd);
    s->fd = -1;
    return rc;
}

int linux_spi_open(linux_spi_t *s, const char *path, uint32_t speed_hz)
{
    s->fd = -1;
    s->speed_hz = 0;
    s->sys_errno = 0;
    s->errors = 0;
    if (path == NULL || speed_hz == 0 || speed_hz > LINUX_SPI_MAX_HZ) {
        s->sys_errno = EINVAL;
        return IBB_EINVAL;
    }
    int fd = open(path, O_RDWR | O_CLOEXEC);
    if (fd < 0) {
        s->sys_errno = errno;
        return IBB_EIO;
    }
    uint8_t mode = SPI_MODE_3; /* CPOL=1 CPHA=1, as the L3GD20 wants */
    if (ioctl(fd, SPI_IOC_WR_MODE, &mode) != 0) {
        return fail(s, fd, errno == EINVAL ? IBB_ENOTSUP : IBB_EIO);
    }
    uint8_t got = 0;
    if (ioctl(fd, SPI_IOC_RD_MODE, &got) != 0) {
        return fail(s, fd, IBB_EIO);
    }
    if ((got & (SPI_CPOL | SPI_CPHA)) != SPI_MODE_3) {
        errno = EOPNOTSUPP;
        return fail(s, fd, IBB_ENOTSUP);
    }
    uint8_t bits = 8;
    if (ioctl(fd, SPI_IOC_WR_BITS_PER_WORD, &bits) != 0) {
        return fail(s, fd, IBB_EIO);
    }
    uint32_t hz = speed_hz;
    if (ioctl(fd, SPI_IOC_WR_MAX_SPEED_HZ, &hz) != 0) {
        return fail(s, fd, errno == EINVAL ? IBB_EINVAL : IBB_EIO);
    }
    s->fd = fd;
    s->speed_hz = speed_hz;
    return 0;
}

void linux_spi_close(linux_spi_t *s)
{
    if (s->fd >= 0) {
        (void)close(s->fd);
    }
    s->fd = -1;
}

int linux_spi_transfer(void *ctx, const uint8_t *tx, uint8_t *rx, size_t len)
{
    linux_spi_t *s = ctx;
    if (s == NULL || s->fd < 0 || len == 0 || len > LINUX_SPI_MAX_LEN) {
        return IBB_EINVAL;
    }
    struct spi_ioc_transfer tr;
    memset(&tr, 0, sizeof tr); /* fields of newer kernels (tx_nbits, word_delay...) stay 0 */
    tr.tx_buf = (uint64_t)(uintptr_t)tx; /* NULL: spidev clocks out zeros */
    tr.rx_buf = (uint64_t)(uintptr_t)rx; /* NULL: received bytes are dropped */
    tr.len = (uint32_t)len;
    tr.speed_hz = s->speed_hz;
    tr.bits_per_word = 8;
    tr.cs_change = 0; /* release chip select after this transfer */
    int rc;
    do {
        rc = ioctl(s->fd, SPI_IOC_MESSAGE(1), &tr);
    } while (rc < 0 && errno == EINTR);
    if (rc < 0 || (size_t)rc != len) {
        s->sys_errno = rc < 0 ? errno : EIO;
        s->errors++;
        return IBB_EIO;
    }
    return 0;
}

void linux_spi_bind(linux_spi_t *s, hal_spi_t *hal)
{
    hal->transfer = linux_spi_transfer;
    hal->ctx = s;
}
