/* GPIO lines through libgpiod v1 (see linux_gpio.h). */
#define _POSIX_C_SOURCE 200809L
#define _DEFAULT_SOURCE

#include "hal_linux/linux_gpio.h"

#include <errno.h>
#include <gpiod.h>
#include <stddef.h>

#define CONSUMER "ibb-linux"

void linux_gpio_init(linux_gpio_t *g)
{
    g->chip = NULL;
    for (int i = 0; i < HAL_LINE_COUNT; i++) {
        g->lines[i] = NULL;
        g->output[i] = false;
    }
    g->sys_errno = 0;
}

int linux_gpio_open(linux_gpio_t *g, const char *chip)
{
    linux_gpio_init(g);
    if (chip == NULL) {
        return IBB_EINVAL;
    }
    /* gpiod_chip_open_lookup: gpiod_chip_open_by_name, _by_path or _by_number as the text says. */
    g->chip = gpiod_chip_open_lookup(chip);
    if (g->chip == NULL) {
        g->sys_errno = errno;
        return IBB_EIO;
    }
    return 0;
}

int linux_gpio_request(linux_gpio_t *g, enum hal_line line, unsigned int offset, bool output)
{
    if (g->chip == NULL || (int)line < 0 || line >= HAL_LINE_COUNT || g->lines[line] != NULL) {
        g->sys_errno = EINVAL;
        return IBB_EINVAL;
    }
    if (offset >= gpiod_chip_num_lines(g->chip)) {
        g->sys_errno = EINVAL;
        return IBB_EINVAL;
    }
    struct gpiod_line *l = gpiod_chip_get_line(g->chip, offset);
    if (l == NULL) {
        g->sys_errno = errno;
        return IBB_EIO;
    }
    int rc = output ? gpiod_line_request_output(l, CONSUMER, 0) : gpiod_line_request_input(l, CONSUMER);
    if (rc != 0) {
        g->sys_errno = errno;
        return errno == EBUSY ? IBB_EBUSY : IBB_EIO;
    }
    g->lines[line] = l;
    g->output[line] = output;
    return 0;
}

void linux_gpio_close(linux_gpio_t *g)
{
    for (int i = 0; i < HAL_LINE_COUNT; i++) {
        if (g->lines[i] != NULL) {
            if (g->output[i]) {
                (void)gpiod_line_set_value(g->lines[i], 0); /* LEDs off on exit */
            }
            gpiod_line_release(g->lines[i]);
        }
    }
    if (g->chip != NULL) {
        gpiod_chip_close(g->chip);
    }
    linux_gpio_init(g);
}

int linux_gpio_read(void *ctx, enum hal_line line)
{
    linux_gpio_t *g = ctx;
    if (g == NULL || (int)line < 0 || line >= HAL_LINE_COUNT) {
        return IBB_EINVAL;
    }
    if (g->lines[line] == NULL) {
        return IBB_ENOTSUP; /* not wired on this board */
    }
    int v = gpiod_line_get_value(g->lines[line]);
    if (v < 0) {
        g->sys_errno = errno;
        return IBB_EIO;
    }
    return v ? 1 : 0;
}

int linux_gpio_write(void *ctx, enum hal_line line, int level)
{
    linux_gpio_t *g = ctx;
    if (g == NULL || (int)line < 0 || line >= HAL_LINE_COUNT) {
        return IBB_EINVAL;
    }
    if (g->lines[line] == NULL) {
        return IBB_ENOTSUP;
    }
    if (!g->output[line]) {
        return IBB_EINVAL; /* an input line */
    }
    if (gpiod_line_set_value(g->lines[line], level ? 1 : 0) != 0) {
        g->sys_errno = errno;
        return IBB_EIO;
    }
    return 0;
}

void linux_gpio_bind(linux_gpio_t *g, hal_gpio_t *hal)
{
    hal->read = linux_gpio_read;
    hal->write = linux_gpio_write;
    hal->ctx = g;
}
