/*
 * I2C1 master, polled, every wait bounded by the transaction deadline (cfg->timeout_us).
 *
 * Register read: START + addr/W, the register byte, then a repeated START + addr/R with
 * NBYTES = len and AUTOEND (the STOP follows the last byte). Register write: one START +
 * addr/W with NBYTES = 1 + len and AUTOEND. Lengths are limited to what one NBYTES field holds
 * (255); the drivers read at most 8 bytes.
 *
 * Outcomes: NACK (no device, wrong address) -> IBB_EIO after the STOP; bus error or lost
 * arbitration -> IBB_EIO and a peripheral reset; no progress before the deadline (a slave
 * holding SDA low, missing pull-ups) -> IBB_ETIMEDOUT and a peripheral reset. A bus left
 * stuck by a slave needs stm32_i2c_recover() (hal_i2c_t.recover), which the application
 * calls after timeouts.
 */
#include <stddef.h>
#include <stdint.h>

#include "hal/err.h"
#include "stm32f303/board.h"
#include "stm32f303/regs.h"

#define I2C_MAX_LEN 255u

static void pin_mode(stm32_gpio_t *port, uint8_t pin, uint32_t mode)
{
    port->MODER = (port->MODER & ~(3u << (2u * pin))) | (mode << (2u * pin));
}

static void pins_to_af(const stm32_i2c_config_t *c)
{
    stm32_gpio_t *p = c->port;
    const uint8_t pins[2] = {c->scl_pin, c->sda_pin};
    for (int i = 0; i < 2; i++) {
        const uint8_t pin = pins[i];
        p->OTYPER |= 1u << pin;                                                  /* open drain */
        p->OSPEEDR |= GPIO_SPEED_HIGH << (2u * pin);
        p->PUPDR = (p->PUPDR & ~(3u << (2u * pin))) | (GPIO_PULL_UP << (2u * pin)); /* + board pull-ups */
        volatile uint32_t *afr = &p->AFR[pin >> 3];
        const uint32_t shift = 4u * (pin & 7u);
        *afr = (*afr & ~(0xFu << shift)) | ((uint32_t)c->af << shift);
        pin_mode(p, pin, GPIO_MODE_AF);
    }
}

static void periph_start(const stm32_i2c_config_t *c)
{
    stm32_i2c_t *r = c->regs;
    RCC->APB1RSTR |= RCC_APB1_I2C1;
    RCC->APB1RSTR &= ~RCC_APB1_I2C1;
    r->CR1 = 0u;               /* analog filter on, no digital filter, no interrupts */
    r->TIMINGR = c->timingr;
    r->CR1 = I2C_CR1_PE;
}

/* Software reset (RM0316: PE low for at least 3 APB cycles clears the state machine). */
static void periph_reset(const stm32_i2c_config_t *c)
{
    stm32_i2c_t *r = c->regs;
    r->CR1 &= ~I2C_CR1_PE;
    for (volatile int i = 0; i < 8; i++) {
    }
    r->CR1 |= I2C_CR1_PE;
}

int stm32_i2c_init(stm32_i2c_dev_t *s, const stm32_i2c_config_t *cfg)
{
    s->cfg = cfg;
    s->ready = false;
    if (cfg == NULL || cfg->regs != I2C1 || cfg->timeout_us == 0u) {
        return IBB_EINVAL;
    }
    RCC->AHBENR |= RCC_AHBENR_GPIOB;
    RCC->APB1ENR |= RCC_APB1_I2C1;
    (void)RCC->APB1ENR;
    pins_to_af(cfg);
    periph_start(cfg);
    s->ready = true;
    return IBB_OK;
}

/* Wait until one of `mask` is set in ISR. NACK, bus error and arbitration loss end the wait. */
static int wait_isr(stm32_i2c_dev_t *s, uint32_t mask, uint32_t start)
{
    stm32_i2c_t *r = s->cfg->regs;
    for (;;) {
        const uint32_t isr = r->ISR;
        if (isr & I2C_ISR_NACKF) {
            return IBB_EIO;
        }
        if (isr & (I2C_ISR_BERR | I2C_ISR_ARLO)) {
            return IBB_EBADMSG; /* mapped to IBB_EIO by finish() */
        }
        if (isr & mask) {
            return IBB_OK;
        }
        if ((uint32_t)(stm32_us32() - start) > s->cfg->timeout_us) {
            return IBB_ETIMEDOUT;
        }
    }
}

/* Close a transaction after rc; returns the error the caller reports. */
static int finish(stm32_i2c_dev_t *s, int rc, uint32_t start)
{
    stm32_i2c_t *r = s->cfg->regs;
    if (rc == IBB_OK) {
        rc = wait_isr(s, I2C_ISR_STOPF, start);
        if (rc == IBB_OK) {
            r->ICR = I2C_ICR_ALL;
            r->CR2 = 0u;
            return IBB_OK;
        }
    }
    if (rc == IBB_EIO) {
        /* NACK: with AUTOEND the STOP is automatic; without it (the register phase of a read)
         * software must ask for it. */
        s->nacks++;
        if ((r->ISR & I2C_ISR_STOPF) == 0u) {
            r->CR2 |= I2C_CR2_STOP;
        }
        const uint32_t t = stm32_us32();
        while ((r->ISR & I2C_ISR_STOPF) == 0u && (uint32_t)(stm32_us32() - t) < 200u) {
        }
        if ((r->ISR & I2C_ISR_STOPF) == 0u) {
            periph_reset(s->cfg);
        }
        r->ICR = I2C_ICR_ALL;
        r->CR2 = 0u;
        return IBB_EIO;
    }
    if (rc == IBB_EBADMSG) {
        s->bus_errors++;
        rc = IBB_EIO;
    } else {
        s->timeouts++;
    }
    periph_reset(s->cfg);
    r->ICR = I2C_ICR_ALL;
    r->CR2 = 0u;
    return rc;
}

static int wait_idle(stm32_i2c_dev_t *s, uint32_t start)
{
    stm32_i2c_t *r = s->cfg->regs;
    while (r->ISR & I2C_ISR_BUSY) {
        if ((uint32_t)(stm32_us32() - start) > s->cfg->timeout_us) {
            s->timeouts++;
            periph_reset(s->cfg);
            return IBB_ETIMEDOUT; /* SDA or SCL held low: the caller should recover() */
        }
    }
    r->ICR = I2C_ICR_ALL;
    return IBB_OK;
}

static uint32_t cr2(uint8_t addr7, size_t nbytes, uint32_t flags)
{
    return ((uint32_t)addr7 << 1) | ((uint32_t)nbytes << I2C_CR2_NBYTES_SHIFT) | flags;
}

int stm32_i2c_read(void *ctx, uint8_t addr7, uint8_t reg, uint8_t *buf, size_t len)
{
    stm32_i2c_dev_t *s = ctx;
    if (s == NULL || buf == NULL || len == 0u || len > I2C_MAX_LEN || addr7 > 0x7Fu) {
        return IBB_EINVAL;
    }
    if (!s->ready) {
        return IBB_EIO;
    }
    stm32_i2c_t *r = s->cfg->regs;
    const uint32_t start = stm32_us32();
    int rc = wait_idle(s, start);
    if (rc != IBB_OK) {
        return rc;
    }
    r->CR2 = cr2(addr7, 1u, I2C_CR2_START);
    rc = wait_isr(s, I2C_ISR_TXIS, start);
    if (rc == IBB_OK) {
        r->TXDR = reg;
        rc = wait_isr(s, I2C_ISR_TC, start);
    }
    if (rc == IBB_OK) {
        r->CR2 = cr2(addr7, len, I2C_CR2_RD_WRN | I2C_CR2_AUTOEND | I2C_CR2_START);
        for (size_t i = 0; i < len && rc == IBB_OK; i++) {
            rc = wait_isr(s, I2C_ISR_RXNE, start);
            if (rc == IBB_OK) {
                buf[i] = (uint8_t)r->RXDR;
            }
        }
    }
    return finish(s, rc, start);
}

int stm32_i2c_write(void *ctx, uint8_t addr7, uint8_t reg, const uint8_t *buf, size_t len)
{
    stm32_i2c_dev_t *s = ctx;
    if (s == NULL || (buf == NULL && len > 0u) || len > I2C_MAX_LEN - 1u || addr7 > 0x7Fu) {
        return IBB_EINVAL;
    }
    if (!s->ready) {
        return IBB_EIO;
    }
    stm32_i2c_t *r = s->cfg->regs;
    const uint32_t start = stm32_us32();
    int rc = wait_idle(s, start);
    if (rc != IBB_OK) {
        return rc;
    }
    r->CR2 = cr2(addr7, 1u + len, I2C_CR2_AUTOEND | I2C_CR2_START);
    for (size_t i = 0; i <= len && rc == IBB_OK; i++) {
        rc = wait_isr(s, I2C_ISR_TXIS, start);
        if (rc == IBB_OK) {
            r->TXDR = i == 0u ? reg : buf[i - 1u];
        }
    }
    return finish(s, rc, start);
}

static int line_level(const stm32_gpio_t *p, uint8_t pin)
{
    return (p->IDR >> pin) & 1u ? 1 : 0;
}

static void line_set(stm32_gpio_t *p, uint8_t pin, int high)
{
    p->BSRR = high ? (1u << pin) : (1u << (pin + 16u));
}

int stm32_i2c_recover(void *ctx)
{
    stm32_i2c_dev_t *s = ctx;
    if (s == NULL || s->cfg == NULL) {
        return IBB_EINVAL;
    }
    const stm32_i2c_config_t *c = s->cfg;
    stm32_gpio_t *p = c->port;
    s->recoveries++;
    c->regs->CR1 &= ~I2C_CR1_PE;

    /* Both lines as open-drain outputs, released (high). */
    line_set(p, c->scl_pin, 1);
    line_set(p, c->sda_pin, 1);
    pin_mode(p, c->scl_pin, GPIO_MODE_OUTPUT);
    pin_mode(p, c->sda_pin, GPIO_MODE_OUTPUT);
    stm32_delay_us(5u);

    /* Up to nine clocks: a slave in the middle of a read shifts its byte out and sees the
     * missing ACK; stop early once it lets SDA go. */
    for (int i = 0; i < 9 && line_level(p, c->sda_pin) == 0; i++) {
        line_set(p, c->scl_pin, 0);
        stm32_delay_us(5u);
        line_set(p, c->scl_pin, 1);
        stm32_delay_us(5u);
    }
    /* STOP: SDA low -> high while SCL is high. */
    line_set(p, c->scl_pin, 0);
    stm32_delay_us(5u);
    line_set(p, c->sda_pin, 0);
    stm32_delay_us(5u);
    line_set(p, c->scl_pin, 1);
    stm32_delay_us(5u);
    line_set(p, c->sda_pin, 1);
    stm32_delay_us(5u);
    const bool released = line_level(p, c->sda_pin) == 1 && line_level(p, c->scl_pin) == 1;

    pins_to_af(c);
    periph_start(c);
    s->ready = true;
    return released ? IBB_OK : IBB_EIO;
}
