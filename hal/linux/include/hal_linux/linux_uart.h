/*
 * termios UART for the GNSS receiver on a Linux board (/dev/ttyS0, /dev/ttyAMA0, a USB adapter, or a
 * pseudo-terminal in the tests). Raw 8N1, no flow control, O_NONBLOCK: read() returns what the kernel
 * has buffered (0 when nothing is) and never waits; a terminal that hung up (USB adapter unplugged)
 * reads as IBB_EIO, so a vanished receiver does not look like a silent one.
 *
 * Portable part of hal/linux: only libc and termios, so the host build compiles it too.
 */
#ifndef IBB_HAL_LINUX_UART_H
#define IBB_HAL_LINUX_UART_H

#include <stdbool.h>
#include <stdint.h>

#include "hal/hal.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct linux_uart {
    int fd;               /* -1 when closed */
    uint32_t baud;        /* current rate */
    int sys_errno;        /* errno of the last failing system call (0 if none), for messages */
    uint32_t read_errors; /* read() failures other than "no data" */
} linux_uart_t;

/* True for the rates set_baud accepts: 9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600. */
bool linux_uart_baud_supported(uint32_t baud);

/* Open path raw 8N1 at baud, drop stale input. Returns 0, IBB_EINVAL (bad rate), IBB_ENOTSUP (not a
 * terminal) or IBB_EIO (open/termios failed); u->sys_errno holds the errno for the message. */
int linux_uart_open(linux_uart_t *u, const char *path, uint32_t baud);
void linux_uart_close(linux_uart_t *u);

/* Fill a hal_uart_t whose ctx is u. */
void linux_uart_bind(linux_uart_t *u, hal_uart_t *hal);

/* The hal_uart_t operations (ctx is a linux_uart_t *). */
int linux_uart_read(void *ctx, uint8_t *buf, size_t max);
int linux_uart_write(void *ctx, const uint8_t *buf, size_t len);
int linux_uart_set_baud(void *ctx, uint32_t baud);

#ifdef __cplusplus
}
#endif
#endif
