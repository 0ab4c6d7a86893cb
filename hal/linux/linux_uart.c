/* termios UART: raw 8N1, non-blocking reads, baud switch (see linux_uart.h). */
#define _POSIX_C_SOURCE 200809L
#define _DEFAULT_SOURCE /* CRTSCTS and the B230400.. B921600 rate constants */

#include "hal_linux/linux_uart.h"

#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <stddef.h>
#include <termios.h>
#include <unistd.h>

/* Rates the u-blox 7 offers on its UART (and that a Raspberry Pi's PL011 reaches). */
static const struct {
    uint32_t baud;
    speed_t code;
} uart_rates[] = {
    {9600u, B9600},     {19200u, B19200},   {38400u, B38400},   {57600u, B57600},
    {115200u, B115200}, {230400u, B230400}, {460800u, B460800}, {921600u, B921600},
};

static int rate_code(uint32_t baud, speed_t *code)
{
    for (size_t i = 0; i < sizeof uart_rates / sizeof uart_rates[0]; i++) {
        if (uart_rates[i].baud == baud) {
            *code = uart_rates[i].code;
            return 0;
        }
    }
    return IBB_EINVAL;
}

bool linux_uart_baud_supported(uint32_t baud)
{
    speed_t code;
    return rate_code(baud, &code) == 0;
}

/* Raw mode by hand (cfmakeraw is not POSIX): no line discipline, no translation, no echo,
 * 8 data bits, no parity, one stop bit, no flow control, receiver on, modem lines ignored. */
static void make_raw(struct termios *t)
{
    t->c_iflag &= ~(tcflag_t)(IGNBRK | BRKINT | PARMRK | ISTRIP | INLCR | IGNCR | ICRNL | IXON |
                              IXOFF | IXANY | INPCK);
    t->c_oflag &= ~(tcflag_t)OPOST;
    t->c_lflag &= ~(tcflag_t)(ECHO | ECHONL | ICANON | ISIG | IEXTEN);
    t->c_cflag &= ~(tcflag_t)(CSIZE | PARENB | CSTOPB | CRTSCTS);
    t->c_cflag |= (tcflag_t)(CS8 | CREAD | CLOCAL);
    /* VMIN=1 with O_NONBLOCK: an empty port answers EAGAIN, and read() == 0 then means end of
     * file, i.e. a hang-up (USB adapter unplugged, pty master closed). With VMIN=0 both would
     * read as 0 and a vanished receiver would look like a silent one. */
    t->c_cc[VMIN] = 1;
    t->c_cc[VTIME] = 0;
}

/* Apply speed and check that the driver took it: tcsetattr() succeeds when any one of the
 * requested changes was made, so the result is read back. */
static int apply_speed(linux_uart_t *u, struct termios *t, speed_t code, int when)
{
    if (cfsetispeed(t, code) != 0 || cfsetospeed(t, code) != 0) {
        u->sys_errno = errno;
        return IBB_EINVAL;
    }
    if (tcsetattr(u->fd, when, t) != 0) {
        u->sys_errno = errno;
        return IBB_EIO;
    }
    struct termios check;
    if (tcgetattr(u->fd, &check) != 0) {
        u->sys_errno = errno;
        return IBB_EIO;
    }
    if (cfgetospeed(&check) != code || cfgetispeed(&check) != code) {
        u->sys_errno = EINVAL;
        return IBB_EINVAL;
    }
    return 0;
}

int linux_uart_open(linux_uart_t *u, const char *path, uint32_t baud)
{
    u->fd = -1;
    u->baud = 0;
    u->sys_errno = 0;
    u->read_errors = 0;
    speed_t code;
    if (path == NULL || rate_code(baud, &code) != 0) {
        u->sys_errno = EINVAL;
        return IBB_EINVAL;
    }
    int fd = open(path, O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) {
        u->sys_errno = errno;
        return IBB_EIO;
    }
    u->fd = fd;
    struct termios t;
    if (tcgetattr(fd, &t) != 0) {
        int e = errno;
        linux_uart_close(u);
        u->sys_errno = e;
        return e == ENOTTY ? IBB_ENOTSUP : IBB_EIO;
    }
    make_raw(&t);
    int rc = apply_speed(u, &t, code, TCSANOW);
    if (rc != 0) {
        int e = u->sys_errno;
        linux_uart_close(u);
        u->sys_errno = e;
        return rc;
    }
    (void)tcflush(fd, TCIOFLUSH); /* bytes from before we configured the port are noise */
    u->baud = baud;
    return 0;
}

void linux_uart_close(linux_uart_t *u)
{
    if (u->fd >= 0) {
        (void)close(u->fd);
    }
    u->fd = -1;
}

int linux_uart_read(void *ctx, uint8_t *buf, size_t max)
{
    linux_uart_t *u = ctx;
    if (u == NULL || u->fd < 0 || (buf == NULL && max > 0)) {
        return IBB_EINVAL;
    }
    if (max == 0) {
        return 0;
    }
    if (max > (size_t)INT32_MAX) {
        max = (size_t)INT32_MAX; /* the count must fit the int return */
    }
    for (;;) {
        ssize_t n = read(u->fd, buf, max);
        if (n > 0) {
            return (int)n;
        }
        if (n == 0) {
            /* End of file: the terminal hung up. Confirmed with poll() so that a port whose VMIN
             * someone else set to 0 (stty) reads as empty, not as gone. */
            struct pollfd p = {.fd = u->fd, .events = POLLIN, .revents = 0};
            if (poll(&p, 1, 0) == 1 && (p.revents & (POLLHUP | POLLERR)) != 0) {
                u->sys_errno = EIO;
                u->read_errors++;
                return IBB_EIO;
            }
            return 0;
        }
        if (errno == EINTR) {
            continue;
        }
        if (errno == EAGAIN || errno == EWOULDBLOCK) {
            return 0; /* nothing waiting */
        }
        u->sys_errno = errno;
        u->read_errors++;
        return IBB_EIO;
    }
}

int linux_uart_write(void *ctx, const uint8_t *buf, size_t len)
{
    linux_uart_t *u = ctx;
    if (u == NULL || u->fd < 0 || (buf == NULL && len > 0)) {
        return IBB_EINVAL;
    }
    if (len == 0) {
        return 0;
    }
    if (len > (size_t)INT32_MAX) {
        len = (size_t)INT32_MAX;
    }
    for (;;) {
        ssize_t n = write(u->fd, buf, len);
        if (n >= 0) {
            return (int)n; /* may be short: the kernel buffer was nearly full */
        }
        if (errno == EINTR) {
            continue;
        }
        if (errno == EAGAIN || errno == EWOULDBLOCK) {
            return 0; /* queue full: nothing accepted this time */
        }
        u->sys_errno = errno;
        return IBB_EIO;
    }
}

/* TCSADRAIN: bytes already written (the CFG-PRT that asks the receiver to change rate) leave at
 * the old rate before the switch. The wait is bounded by what is queued: a 28-byte CFG-PRT at
 * 9600 baud is about 29 ms, once, during start-up. */
int linux_uart_set_baud(void *ctx, uint32_t baud)
{
    linux_uart_t *u = ctx;
    if (u == NULL || u->fd < 0) {
        return IBB_EINVAL;
    }
    speed_t code;
    if (rate_code(baud, &code) != 0) {
        return IBB_EINVAL;
    }
    struct termios t;
    if (tcgetattr(u->fd, &t) != 0) {
        u->sys_errno = errno;
        return IBB_EIO;
    }
    int rc = apply_speed(u, &t, code, TCSADRAIN);
    if (rc == 0) {
        u->baud = baud;
    }
    return rc;
}

void linux_uart_bind(linux_uart_t *u, hal_uart_t *hal)
{
    hal->read = linux_uart_read;
    hal->write = linux_uart_write;
    hal->set_baud = linux_uart_set_baud;
    hal->ctx = u;
}
