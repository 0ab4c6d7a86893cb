/*
 * Digital lines of the STM32F3DISCOVERY layout (sensor lines: hardware.md; LED pins and colours
 * as in Zephyr's boards/arm/stm32f3_disco description; not checked on a board here):
 *   inputs  PE0 gyro INT1, PE1 gyro INT2/DRDY, PE2 mag DRDY, PE4 accel INT1 (no pulls: the
 *           chips drive them push-pull)
 *   outputs PE8..PE15, the eight user LEDs (active high). The application's two LED lines and
 *           the board's error/heartbeat LEDs map onto four of them; the other four are driven
 *           low.
 * Table-driven: one row per line.
 */
#include <stdint.h>

#include "hal/err.h"
#include "stm32f303/board.h"
#include "stm32f303/regs.h"

typedef struct line_def {
    uint8_t pin;   /* on GPIOE */
    bool output;
} line_def_t;

static const line_def_t k_lines[STM32_LINE_COUNT] = {
    [HAL_LINE_ACCEL_INT1] = {4, false},
    [HAL_LINE_MAG_DRDY] = {2, false},
    [HAL_LINE_GYRO_DRDY] = {1, false},
    [HAL_LINE_LED_STATUS] = {15, true},        /* LD6 green */
    [HAL_LINE_LED_EVENT] = {9, true},          /* LD3 red */
    [STM32_LINE_GYRO_INT1] = {0, false},
    [STM32_LINE_LED_ERROR] = {13, true},       /* LD10 red */
    [STM32_LINE_LED_HEARTBEAT] = {11, true},   /* LD7 green */
};

void stm32_gpio_init(void)
{
    RCC->AHBENR |= RCC_AHBENR_GPIOE;
    (void)RCC->AHBENR;
    stm32_gpio_t *p = GPIOE;
    /* All eight LEDs off and push-pull outputs. */
    p->BSRR = 0xFFu << (8u + 16u);
    for (uint32_t pin = 8; pin <= 15; pin++) {
        p->OTYPER &= ~(1u << pin);
        p->PUPDR &= ~(3u << (2u * pin));
        p->MODER = (p->MODER & ~(3u << (2u * pin))) | (GPIO_MODE_OUTPUT << (2u * pin));
    }
    for (uint32_t i = 0; i < STM32_LINE_COUNT; i++) {
        if (!k_lines[i].output) {
            const uint32_t pin = k_lines[i].pin;
            p->PUPDR &= ~(3u << (2u * pin));
            p->MODER &= ~(3u << (2u * pin)); /* input */
        }
    }
}

static int line_read(uint32_t line)
{
    if (line >= STM32_LINE_COUNT) {
        return IBB_EINVAL;
    }
    const line_def_t *d = &k_lines[line];
    const uint32_t reg = d->output ? GPIOE->ODR : GPIOE->IDR;
    return (int)((reg >> d->pin) & 1u);
}

static int line_write(uint32_t line, int level)
{
    if (line >= STM32_LINE_COUNT || !k_lines[line].output) {
        return IBB_EINVAL; /* inputs cannot be written */
    }
    const uint32_t pin = k_lines[line].pin;
    GPIOE->BSRR = level ? (1u << pin) : (1u << (pin + 16u));
    return IBB_OK;
}

int stm32_gpio_read(void *ctx, enum hal_line line)
{
    (void)ctx;
    return (uint32_t)line < HAL_LINE_COUNT ? line_read((uint32_t)line) : IBB_EINVAL;
}

int stm32_gpio_write(void *ctx, enum hal_line line, int level)
{
    (void)ctx;
    return (uint32_t)line < HAL_LINE_COUNT ? line_write((uint32_t)line, level) : IBB_EINVAL;
}

int stm32_line_write(enum stm32_line line, int level)
{
    return line_write((uint32_t)line, level);
}
