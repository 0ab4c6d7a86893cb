/*
 * The STM32F3DISCOVERY board as a hal_board_t. Pin choices (docs/flashing.md):
 *   I2C1   PB6 SCL / PB7 SDA, AF4, 400 kHz        LSM303DLHC (0x19 accel, 0x1E mag)
 *   SPI1   PA5 SCK / PA6 MISO / PA7 MOSI, AF5,     L3GD20, CS on PE3, mode 3, 72/16 = 4.5 MHz
 *          (the L3GD20 allows 10 MHz; 4.5 MHz leaves margin for the board's traces)
 *   USART2 PA2 TX / PA3 RX, AF7, 9600 8N1          u-blox 7 receiver (free on the Discovery)
 *   USART1 PC4 TX / PC5 RX, AF7, 115200 8N1        console: the ST-LINK/V2-B virtual COM port
 *          on board revisions that have one, else a 3.3 V USB-serial adapter on PC4/PC5
 * Interrupt priorities: UARTs 1 (highest used), epoch tick 2. Nothing else is enabled.
 */
#include <stddef.h>
#include <stdint.h>

#include "hal/err.h"
#include "stm32f303/board.h"
#include "stm32f303/regs.h"

stm32_board_t g_stm32_board;

/* Ring sizes (powers of two; full rings drop bytes and count them: rx_dropped, and the console
 * lines main.c could not queue, con_drop):
 *  - GNSS RX 1024 B. The application empties it every epoch (up to 2 KB per epoch), so it must hold
 *    what arrives during the longest gap between two epochs. The receiver is switched to 115200
 *    baud at start-up (ublox.h defaults; 9600 until then): 11.5 B/ms, 58 B per 5 ms epoch. The
 *    longest designed gap is a flash page erase, 40 ms at most (datasheet; the CPU stalls, the
 *    SRAM-resident UART handler keeps filling the ring) plus the rest of that epoch: ~45 ms,
 *    ~520 B, more than 512 B: 1024 B holds 89 ms at 115200 (1.07 s at 9600).
 *  - GNSS TX 128 B: the largest UBX message the driver sends is CFG-PRT (28 B), one at a time.
 *  - Console RX 64 B: the console takes up to 64 B per epoch; at 115200 a 5 ms epoch brings 58 B.
 *  - Console TX 512 B: the console keeps its own 512 B output queue (console_t.outq) and hands the
 *    UART only what fits, so this ring need not hold a long answer; at 115200 it drains 58 B per
 *    epoch and holds 44 ms. main.c queues whole lines (one console_line.h line, two for the
 *    status line: at most 318 B with CR LF) or counts them as dropped; before the epoch loop starts it waits for room (bounded), so the boot lines are not
 *    lost.
 * All four are touched only by the CPU (the UART handlers and the HAL functions); the two large
 * ones live in CCM, above the stack (STM32_CCM_BSS). Each byte moved there is a byte less of stack
 * (stm32f303.ld), so only these 1.5 KB are: the stack keeps 6.5 KB, above the static bound of the
 * deepest path (docs/performance.md, "Stack"). */
static uint8_t s_gnss_rx[1024] STM32_CCM_BSS(s_gnss_rx);
static uint8_t s_gnss_tx[128];
static uint8_t s_con_rx[64];
static uint8_t s_con_tx[512] STM32_CCM_BSS(s_con_tx);

static const stm32_i2c_config_t k_i2c = {
    .regs = I2C1,
    .port = GPIOB,
    .scl_pin = 6,
    .sda_pin = 7,
    .af = 4,
    /* 400 kHz fast mode from the 8 MHz HSI: PRESC 0, SCLDEL 3, SDADEL 1, SCLH 3, SCLL 9
     * (RM0316 "examples of timings settings for fI2CCLK = 8 MHz"). Nominal: rise times stretch
     * it, a public logic-analyser note reports ~364 kHz for this value. */
    .timingr = 0x00310309u,
    /* The longest transaction (7-byte read) takes ~250 us at 400 kHz; 2 ms is generous and
     * still well inside the 5 ms epoch. */
    .timeout_us = 2000u,
};

static const stm32_spi_config_t k_spi = {
    .regs = SPI1,
    .port = GPIOA,
    .sck_pin = 5,
    .miso_pin = 6,
    .mosi_pin = 7,
    .af = 5,
    .cs_port = GPIOE,
    .cs_pin = 3,
    .br = 3, /* PCLK2 / 16 */
    .cpol = true,
    .cpha = true,
    .timeout_us = 1000u,
};

static const stm32_uart_config_t k_gnss = {
    .regs = USART2,
    .irq = STM32_IRQ_USART2,
    .irq_prio = 1,
    .port = GPIOA,
    .tx_pin = 2,
    .rx_pin = 3,
    .af = 7,
    .clk = STM32_CLK_PCLK1,
    .baud = 9600u, /* u-blox 7 default; the driver may raise it with CFG-PRT + set_baud */
    .rx_buf = s_gnss_rx,
    .rx_size = sizeof(s_gnss_rx),
    .tx_buf = s_gnss_tx,
    .tx_size = sizeof(s_gnss_tx),
};

static const stm32_uart_config_t k_console = {
    .regs = USART1,
    .irq = STM32_IRQ_USART1,
    .irq_prio = 1,
    .port = GPIOC,
    .tx_pin = 4,
    .rx_pin = 5,
    .af = 7,
    .clk = STM32_CLK_SYSCLK,
    .baud = 115200u,
    .rx_buf = s_con_rx,
    .rx_size = sizeof(s_con_rx),
    .tx_buf = s_con_tx,
    .tx_size = sizeof(s_con_tx),
};

static uint64_t clock_now(void *ctx)
{
    (void)ctx;
    return stm32_now_us();
}

void stm32_board_init(stm32_board_t *b, uint32_t epoch_hz)
{
    stm32_gpio_init();
    b->timer_rc = stm32_timer_init(epoch_hz);
    b->i2c_rc = stm32_i2c_init(&b->i2c, &k_i2c);
    b->spi_rc = stm32_spi_init(&b->spi, &k_spi);
    b->gnss_rc = stm32_uart_init(&b->gnss, &k_gnss);
    b->console_rc = stm32_uart_init(&b->console, &k_console);

    hal_board_t *h = &b->hal;
    h->name = "stm32f303-discovery";
    h->i2c.read = stm32_i2c_read;
    h->i2c.write = stm32_i2c_write;
    h->i2c.recover = stm32_i2c_recover;
    h->i2c.ctx = &b->i2c;
    h->spi_gyro.transfer = stm32_spi_transfer;
    h->spi_gyro.ctx = &b->spi;
    h->gnss.read = stm32_uart_read;
    h->gnss.write = stm32_uart_write;
    h->gnss.set_baud = stm32_uart_set_baud;
    h->gnss.ctx = &b->gnss;
    h->console.read = stm32_uart_read;
    h->console.write = stm32_uart_write;
    h->console.set_baud = stm32_uart_set_baud;
    h->console.ctx = &b->console;
    h->clock.now_us = clock_now;
    h->clock.ctx = NULL;
    h->gpio.read = stm32_gpio_read;
    h->gpio.write = stm32_gpio_write;
    h->gpio.ctx = NULL;
    h->flash.read = stm32_flash_read;
    h->flash.program = stm32_flash_program;
    h->flash.erase_page = stm32_flash_erase_page;
    h->flash.page_size = FLASH_PAGE_SIZE;
    h->flash.size = stm32_nv_size();
    h->flash.ctx = NULL;
}
