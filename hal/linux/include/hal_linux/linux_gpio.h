/*
 * Digital lines through libgpiod (v1 API, as Debian bookworm ships 1.6): data-ready inputs and the
 * indicator LEDs, each hal_line mapped to a line offset of one gpiochip. Lines that were not
 * mapped answer IBB_ENOTSUP.
 *
 * libgpiod allocates its chip and line objects when the chip is opened (start-up only); reads and
 * writes are one ioctl each and allocate nothing.
 */
#ifndef IBB_HAL_LINUX_GPIO_H
#define IBB_HAL_LINUX_GPIO_H

#include <stdbool.h>

#include "hal/hal.h"

#ifdef __cplusplus
extern "C" {
#endif

struct gpiod_chip;
struct gpiod_line;

typedef struct linux_gpio {
    struct gpiod_chip *chip;
    struct gpiod_line *lines[HAL_LINE_COUNT];
    bool output[HAL_LINE_COUNT];
    int sys_errno;
} linux_gpio_t;

/* Zero the mapping (no chip): every line answers IBB_ENOTSUP. */
void linux_gpio_init(linux_gpio_t *g);
/* Open a chip by name ("gpiochip0"), path ("/dev/gpiochip0") or number ("0").
 * Returns 0 or IBB_EIO (sys_errno). */
int linux_gpio_open(linux_gpio_t *g, const char *chip);
/* Request one line as input or as output (initial level 0), consumer "ibb-linux".
 * Returns 0, IBB_EINVAL (no such offset on this chip), IBB_EBUSY (another consumer holds it,
 * e.g. a device-tree function) or IBB_EIO (sys_errno). */
int linux_gpio_request(linux_gpio_t *g, enum hal_line line, unsigned int offset, bool output);
void linux_gpio_close(linux_gpio_t *g);
void linux_gpio_bind(linux_gpio_t *g, hal_gpio_t *hal);

int linux_gpio_read(void *ctx, enum hal_line line);
int linux_gpio_write(void *ctx, enum hal_line line, int level);

#ifdef __cplusplus
}
#endif
#endif
