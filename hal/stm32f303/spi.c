/*
 * SPI1 master for the L3GD20: 8-bit frames, mode 3 (CPOL = 1, CPHA = 1) per hardware.md,
 * software chip select on a GPIO (PE3 on the Discovery), polled, bounded by cfg->timeout_us.
 *
 * F3 detail: the SPI has a 32-bit FIFO and packs two 8-bit frames into a 16-bit access to DR,
 * so DR is accessed through an 8-bit pointer (SPI_DR8) and FRXTH is set so RXNE rises after
 * one byte.
 */
#include <stddef.h>
#include <stdint.h>

#include "hal/err.h"
#include "stm32f303/board.h"
#include "stm32f303/regs.h"

static void cs(const stm32_spi_config_t *c, int high)
{
    c->cs_port->BSRR = high ? (1u << c->cs_pin) : (1u << (c->cs_pin + 16u));
}

static void set_af(stm32_gpio_t *p, uint8_t pin, uint8_t af)
{
    volatile uint32_t *afr = &p->AFR[pin >> 3];
    const uint32_t shift = 4u * (pin & 7u);
    *afr = (*afr & ~(0xFu << shift)) | ((uint32_t)af << shift);
    p->OTYPER &= ~(1u << pin);
    p->OSPEEDR |= GPIO_SPEED_HIGH << (2u * pin);
    p->PUPDR &= ~(3u << (2u * pin));
    p->MODER = (p->MODER & ~(3u << (2u * pin))) | (GPIO_MODE_AF << (2u * pin));
}

int stm32_spi_init(stm32_spi_dev_t *s, const stm32_spi_config_t *cfg)
{
    s->cfg = cfg;
    s->ready = false;
    if (cfg == NULL || cfg->regs != SPI1 || cfg->br > 7u || cfg->timeout_us == 0u) {
        return IBB_EINVAL;
    }
    RCC->AHBENR |= stm32_gpio_enable_bit(cfg->port) | stm32_gpio_enable_bit(cfg->cs_port);
    RCC->APB2ENR |= RCC_APB2_SPI1;
    (void)RCC->APB2ENR;

    /* Chip select: push-pull output, high (deselected) before it becomes an output. */
    cs(cfg, 1);
    stm32_gpio_t *cp = cfg->cs_port;
    cp->OTYPER &= ~(1u << cfg->cs_pin);
    cp->OSPEEDR |= GPIO_SPEED_HIGH << (2u * cfg->cs_pin);
    cp->MODER = (cp->MODER & ~(3u << (2u * cfg->cs_pin))) | (GPIO_MODE_OUTPUT << (2u * cfg->cs_pin));

    set_af(cfg->port, cfg->sck_pin, cfg->af);
    set_af(cfg->port, cfg->miso_pin, cfg->af);
    set_af(cfg->port, cfg->mosi_pin, cfg->af);

    stm32_spi_t *r = cfg->regs;
    r->CR1 = 0u;
    r->CR2 = SPI_CR2_DS_8BIT | SPI_CR2_FRXTH;
    r->CR1 = SPI_CR1_MSTR | SPI_CR1_SSM | SPI_CR1_SSI | SPI_CR1_BR(cfg->br) |
             (cfg->cpol ? SPI_CR1_CPOL : 0u) | (cfg->cpha ? SPI_CR1_CPHA : 0u);
    r->CR1 |= SPI_CR1_SPE;
    s->ready = true;
    return IBB_OK;
}

static bool expired(uint32_t start, uint32_t timeout_us)
{
    return (uint32_t)(stm32_us32() - start) > timeout_us;
}

int stm32_spi_transfer(void *ctx, const uint8_t *tx, uint8_t *rx, size_t len)
{
    stm32_spi_dev_t *s = ctx;
    if (s == NULL) {
        return IBB_EINVAL;
    }
    if (!s->ready) {
        return IBB_EIO;
    }
    if (len == 0u) {
        return IBB_OK;
    }
    const stm32_spi_config_t *c = s->cfg;
    stm32_spi_t *r = c->regs;
    const uint32_t start = stm32_us32();

    while (r->SR & SPI_SR_RXNE) { /* stale bytes from an aborted transfer */
        (void)SPI_DR8(r);
    }
    if (r->SR & SPI_SR_OVR) { /* cleared by reading DR then SR */
        (void)SPI_DR8(r);
        (void)r->SR;
        s->overruns++;
    }
    int rc = IBB_OK;
    cs(c, 0);
    for (size_t i = 0; i < len && rc == IBB_OK; i++) {
        while ((r->SR & SPI_SR_TXE) == 0u) {
            if (expired(start, c->timeout_us)) {
                rc = IBB_ETIMEDOUT;
                break;
            }
        }
        if (rc != IBB_OK) {
            break;
        }
        SPI_DR8(r) = tx != NULL ? tx[i] : 0u;
        while ((r->SR & SPI_SR_RXNE) == 0u) {
            if (expired(start, c->timeout_us)) {
                rc = IBB_ETIMEDOUT;
                break;
            }
        }
        if (rc == IBB_OK) {
            const uint8_t b = SPI_DR8(r);
            if (rx != NULL) {
                rx[i] = b;
            }
        }
    }
    while ((r->SR & SPI_SR_BSY) != 0u && rc == IBB_OK) {
        if (expired(start, c->timeout_us)) {
            rc = IBB_ETIMEDOUT;
        }
    }
    cs(c, 1);
    if (rc == IBB_ETIMEDOUT) {
        s->timeouts++;
        /* restart the peripheral so the next transfer starts clean */
        r->CR1 &= ~SPI_CR1_SPE;
        r->CR1 |= SPI_CR1_SPE;
    }
    return rc;
}
