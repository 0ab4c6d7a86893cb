/*
 * Interrupt-driven USART with a receive ring and a transmit ring (single producer, single
 * consumer each, so no locks: the ISR owns rx_head and tx_tail, the main loop rx_tail and
 * tx_head). read() copies what is there and never waits; write() queues what fits.
 *
 * Receive errors are counted, not returned: an overrun or framing error loses bytes, and the
 * NMEA/UBX checksums downstream reject the damaged sentence; the counters go to the console
 * status line. The handler and its helpers run from SRAM (see STM32_RAMFUNC).
 */
#include <stddef.h>
#include <stdint.h>

#include "hal/err.h"
#include "irq.h"
#include "stm32f303/board.h"
#include "stm32f303/regs.h"

#define UART_MIN_BAUD 1200u
#define UART_MAX_BAUD 4500000u
#define UART_DRAIN_CAP_US 300000u

static bool is_pow2(uint32_t v)
{
    return v != 0u && (v & (v - 1u)) == 0u;
}

static void gpio_af(stm32_gpio_t *port, uint8_t pin, uint8_t af, bool pull_up)
{
    port->MODER = (port->MODER & ~(3u << (2u * pin))) | (GPIO_MODE_AF << (2u * pin));
    port->OTYPER &= ~(1u << pin);
    port->OSPEEDR |= GPIO_SPEED_HIGH << (2u * pin);
    port->PUPDR = (port->PUPDR & ~(3u << (2u * pin))) | ((pull_up ? GPIO_PULL_UP : GPIO_PULL_NONE) << (2u * pin));
    volatile uint32_t *afr = &port->AFR[pin >> 3];
    const uint32_t shift = 4u * (pin & 7u);
    *afr = (*afr & ~(0xFu << shift)) | ((uint32_t)af << shift);
}

static int brr_for(uint32_t clk_hz, uint32_t baud, uint32_t *brr)
{
    if (baud < UART_MIN_BAUD || baud > UART_MAX_BAUD) {
        return IBB_EINVAL;
    }
    const uint32_t div = (clk_hz + baud / 2u) / baud; /* oversampling by 16 */
    if (div < 16u || div > 0xFFFFu) {
        return IBB_EINVAL;
    }
    *brr = div;
    return IBB_OK;
}

int stm32_uart_init(stm32_uart_t *u, const stm32_uart_config_t *cfg)
{
    u->ready = false;
    if (cfg == NULL || !is_pow2(cfg->rx_size) || !is_pow2(cfg->tx_size) || cfg->rx_buf == NULL ||
        cfg->tx_buf == NULL) {
        return IBB_EINVAL;
    }
    const stm32_clocks_t *clk = stm32_clocks();
    u->regs = cfg->regs;
    u->rx_buf = cfg->rx_buf;
    u->tx_buf = cfg->tx_buf;
    u->rx_mask = cfg->rx_size - 1u;
    u->tx_mask = cfg->tx_size - 1u;
    u->clk_hz = cfg->clk == STM32_CLK_SYSCLK ? clk->sysclk_hz : clk->pclk1_hz;
    u->rx_head = u->rx_tail = 0u;
    u->tx_head = u->tx_tail = 0u;
    u->rx_dropped = u->rx_overrun = u->rx_framing = u->rx_noise = 0u;
    u->tx_dropped = 0u;
    uint32_t brr;
    int rc = brr_for(u->clk_hz, cfg->baud, &brr);
    if (rc != IBB_OK) {
        return rc;
    }
    u->baud = cfg->baud;

    RCC->AHBENR |= stm32_gpio_enable_bit(cfg->port);
    if (cfg->regs == USART1) {
        RCC->APB2ENR |= RCC_APB2_USART1;
    } else if (cfg->regs == USART2) {
        RCC->APB1ENR |= RCC_APB1_USART2;
    } else if (cfg->regs == USART3) {
        RCC->APB1ENR |= RCC_APB1_USART3;
    } else {
        return IBB_EINVAL;
    }
    (void)RCC->APB1ENR;
    gpio_af(cfg->port, cfg->tx_pin, cfg->af, false);
    gpio_af(cfg->port, cfg->rx_pin, cfg->af, true); /* idle high if the line is unplugged */

    stm32_usart_t *r = cfg->regs;
    r->CR1 = 0u;
    r->CR2 = 0u;                  /* 1 stop bit */
    r->CR3 = USART_CR3_EIE;       /* framing/noise/overrun also interrupt (and are cleared) */
    r->BRR = brr;
    r->ICR = USART_ICR_PECF | USART_ICR_FECF | USART_ICR_NCF | USART_ICR_ORECF;
    r->CR1 = USART_CR1_UE | USART_CR1_TE | USART_CR1_RE | USART_CR1_RXNEIE; /* 8N1 */
    stm32_nvic_enable(cfg->irq, cfg->irq_prio);
    u->ready = true;
    return IBB_OK;
}

STM32_RAMFUNC void stm32_uart_irq(stm32_uart_t *u)
{
    stm32_usart_t *r = u->regs;
    const uint32_t isr = r->ISR;
    if ((isr & (USART_ISR_ORE | USART_ISR_FE | USART_ISR_NF | USART_ISR_PE)) != 0u) {
        if (isr & USART_ISR_ORE) {
            u->rx_overrun = u->rx_overrun + 1u;
        }
        if (isr & USART_ISR_FE) {
            u->rx_framing = u->rx_framing + 1u;
        }
        if (isr & USART_ISR_NF) {
            u->rx_noise = u->rx_noise + 1u;
        }
        r->ICR = USART_ICR_PECF | USART_ICR_FECF | USART_ICR_NCF | USART_ICR_ORECF;
    }
    if (isr & USART_ISR_RXNE) {
        const uint8_t b = (uint8_t)r->RDR;
        const uint32_t head = u->rx_head;
        if (head - u->rx_tail <= u->rx_mask) {
            u->rx_buf[head & u->rx_mask] = b;
            u->rx_head = head + 1u;
        } else {
            u->rx_dropped = u->rx_dropped + 1u;
        }
    }
    if ((r->CR1 & USART_CR1_TXEIE) != 0u && (isr & USART_ISR_TXE) != 0u) {
        const uint32_t tail = u->tx_tail;
        if (tail == u->tx_head) {
            r->CR1 &= ~USART_CR1_TXEIE;
        } else {
            r->TDR = u->tx_buf[tail & u->tx_mask];
            u->tx_tail = tail + 1u;
        }
    }
}

STM32_RAMFUNC void USART1_IRQHandler(void)
{
    stm32_uart_irq(&g_stm32_board.console);
}

STM32_RAMFUNC void USART2_IRQHandler(void)
{
    stm32_uart_irq(&g_stm32_board.gnss);
}

int stm32_uart_read(void *ctx, uint8_t *buf, size_t max)
{
    stm32_uart_t *u = ctx;
    if (u == NULL || (buf == NULL && max > 0u)) {
        return IBB_EINVAL;
    }
    if (!u->ready) {
        return IBB_EIO;
    }
    const uint32_t head = u->rx_head; /* bytes up to head are complete */
    uint32_t tail = u->rx_tail;
    size_t n = 0;
    if (max > (size_t)INT32_MAX) {
        max = (size_t)INT32_MAX;
    }
    while (tail != head && n < max) {
        buf[n++] = u->rx_buf[tail & u->rx_mask];
        tail++;
    }
    __asm__ volatile("" ::: "memory"); /* copy out before giving the slots back */
    u->rx_tail = tail;
    return (int)n;
}

size_t stm32_uart_tx_free(const stm32_uart_t *u)
{
    return (size_t)(u->tx_mask + 1u - (u->tx_head - u->tx_tail));
}

int stm32_uart_write(void *ctx, const uint8_t *buf, size_t len)
{
    stm32_uart_t *u = ctx;
    if (u == NULL || (buf == NULL && len > 0u)) {
        return IBB_EINVAL;
    }
    if (!u->ready) {
        return IBB_EIO;
    }
    size_t room = stm32_uart_tx_free(u);
    size_t n = len < room ? len : room;
    if (n > (size_t)INT32_MAX) {
        n = (size_t)INT32_MAX;
    }
    uint32_t head = u->tx_head;
    for (size_t i = 0; i < n; i++) {
        u->tx_buf[head & u->tx_mask] = buf[i];
        head++;
    }
    __asm__ volatile("" ::: "memory");
    u->tx_head = head;
    u->tx_dropped += (uint32_t)(len - n);
    if (n > 0u) {
        const uint32_t primask = stm32_irq_save();
        u->regs->CR1 |= USART_CR1_TXEIE;
        stm32_irq_restore(primask);
    }
    return (int)n;
}

int stm32_uart_set_baud(void *ctx, uint32_t baud)
{
    stm32_uart_t *u = ctx;
    if (u == NULL) {
        return IBB_EINVAL;
    }
    if (!u->ready) {
        return IBB_EIO;
    }
    uint32_t brr;
    int rc = brr_for(u->clk_hz, baud, &brr);
    if (rc != IBB_OK) {
        return rc;
    }
    /* Let the queued bytes (typically the CFG-PRT that asked for this rate) leave first. */
    const uint32_t pending = u->tx_head - u->tx_tail + 2u; /* + shift register and TDR */
    uint64_t bound = (uint64_t)pending * 10u * 1000000u / u->baud + 2000u;
    if (bound > UART_DRAIN_CAP_US) {
        bound = UART_DRAIN_CAP_US;
    }
    const uint32_t start = stm32_us32();
    while (u->tx_head != u->tx_tail || (u->regs->ISR & USART_ISR_TC) == 0u) {
        if ((uint32_t)(stm32_us32() - start) > (uint32_t)bound) {
            return IBB_ETIMEDOUT;
        }
    }
    stm32_usart_t *r = u->regs;
    const uint32_t cr1 = r->CR1;
    r->CR1 = cr1 & ~USART_CR1_UE;
    r->BRR = brr;
    r->CR1 = cr1 | USART_CR1_UE;
    u->baud = baud;
    return IBB_OK;
}
