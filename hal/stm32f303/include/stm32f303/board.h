/*
 * STM32F303 (STM32F3DISCOVERY layout) board support: what main.c and the drivers' bus structs
 * are built from. Pins, clocks and memory map: docs/flashing.md.
 *
 * Zephyr-like split: each peripheral has a const configuration (pins, instance, sizes) apart
 * from its mutable state (ring indices, counters). Every function returns 0 or a negative
 * IBB_E* code (hal/err.h); none blocks for longer than the bound stated next to it.
 */
#ifndef IBB_STM32F303_BOARD_H
#define IBB_STM32F303_BOARD_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "hal/hal.h"
#include "stm32f303/regs.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Functions that must keep running while the flash controller is busy (a page erase stalls
 * every fetch from flash for 20-40 ms) live in SRAM: the tick and UART interrupt handlers and
 * their helpers, and the flash program/erase wait loops themselves. */
#define STM32_RAMFUNC __attribute__((section(".ramfunc"), noinline, long_call))
/* Zero-initialised data in CCM, above the stack (stm32f303.ld; every byte there is taken from the
 * stack). CCM is reachable by the CPU only (not by DMA, which this firmware does not use): only
 * CPU-only data goes there. */
#define STM32_CCM_BSS(name) __attribute__((section(".ccm_bss." #name)))

/* ------------------------------------------------------------------ clocks (system.c) ------ */
typedef struct stm32_clocks {
    uint32_t sysclk_hz, hclk_hz, pclk1_hz, pclk2_hz;
    uint32_t tim_apb1_hz;  /* TIM2 kernel clock: 2 x PCLK1 when the APB1 prescaler is not 1 */
    bool hse_ok;           /* 8 MHz HSE bypass (ST-LINK MCO) came up */
    bool pll_ok;
} stm32_clocks_t;

/* 72 MHz from the 8 MHz HSE in bypass mode (HSEBYP, PLL x9, 2 wait states, AHB/1, APB1/2,
 * APB2/1). Falls back to HSI/2 x16 = 64 MHz when the HSE does not start (no MCO from the
 * ST-LINK) and to the 8 MHz HSI when the PLL does not lock; *out says which. Bounded loops. */
void stm32_clock_init(stm32_clocks_t *out);
const stm32_clocks_t *stm32_clocks(void);

/* ------------------------------------------------------------------ time (timer.c) -------- */
/* TIM2 (32-bit) counts at 1 MHz; stm32_now_us() extends it to 64 bits in software. The epoch
 * tick is TIM2 channel 1 compare, advanced by 1e6/epoch_hz each interrupt, so the epochs and
 * the clock that stamps them come from the same counter and cannot drift apart. */
int stm32_timer_init(uint32_t epoch_hz);
uint64_t stm32_now_us(void);
uint32_t stm32_us32(void);              /* raw 32-bit counter, for short timeouts */
void stm32_delay_us(uint32_t us);       /* busy wait, for bus bit-banging only */
/* Sleep (WFI) until the next epoch tick. Returns the number of ticks since the previous call
 * (1 when the loop kept up; more means epochs were missed). */
uint32_t stm32_tick_wait(void);
uint32_t stm32_ticks_skipped(void);     /* compare slots lost to a late interrupt */

/* ------------------------------------------------------------------ UART (uart.c) --------- */
typedef enum { STM32_CLK_PCLK1 = 0, STM32_CLK_SYSCLK } stm32_clk_src_t;

typedef struct stm32_uart_config {
    stm32_usart_t *regs;
    enum stm32_irqn irq;
    uint8_t irq_prio;
    stm32_gpio_t *port;
    uint8_t tx_pin, rx_pin, af;
    stm32_clk_src_t clk;
    uint32_t baud;
    uint8_t *rx_buf;
    uint32_t rx_size;          /* power of two */
    uint8_t *tx_buf;
    uint32_t tx_size;          /* power of two */
} stm32_uart_config_t;

typedef struct stm32_uart {
    /* copies of the configuration the interrupt handler needs: it runs from SRAM during a
     * flash erase and must not read anything in flash */
    stm32_usart_t *regs;
    uint8_t *rx_buf, *tx_buf;
    uint32_t rx_mask, tx_mask;
    uint32_t clk_hz, baud;
    volatile uint32_t rx_head, rx_tail;  /* head: ISR writes; tail: read() */
    volatile uint32_t tx_head, tx_tail;  /* head: write(); tail: ISR */
    volatile uint32_t rx_dropped;        /* ring full: byte discarded */
    volatile uint32_t rx_overrun;        /* hardware overrun (ORE): byte lost in the USART */
    volatile uint32_t rx_framing, rx_noise;
    uint32_t tx_dropped;                 /* bytes write() could not queue */
    bool ready;
} stm32_uart_t;

int stm32_uart_init(stm32_uart_t *u, const stm32_uart_config_t *cfg);
/* hal_uart_t functions (ctx = stm32_uart_t *). read() never blocks; write() queues what fits.
 * set_baud() first waits for the queued bytes to leave at the old rate, bounded by their
 * transmission time plus 2 ms and at most 300 ms (IBB_ETIMEDOUT past that). */
int stm32_uart_read(void *ctx, uint8_t *buf, size_t max);
int stm32_uart_write(void *ctx, const uint8_t *buf, size_t len);
int stm32_uart_set_baud(void *ctx, uint32_t baud);
size_t stm32_uart_tx_free(const stm32_uart_t *u);
void stm32_uart_irq(stm32_uart_t *u);

/* ------------------------------------------------------------------ I2C (i2c.c) ----------- */
typedef struct stm32_i2c_config {
    stm32_i2c_t *regs;
    stm32_gpio_t *port;
    uint8_t scl_pin, sda_pin, af;
    uint32_t timingr;          /* for the 8 MHz HSI kernel clock */
    uint32_t timeout_us;       /* whole transaction */
} stm32_i2c_config_t;

typedef struct stm32_i2c_dev {
    const stm32_i2c_config_t *cfg;
    uint32_t nacks, timeouts, bus_errors, recoveries;
    bool ready;
} stm32_i2c_dev_t;

int stm32_i2c_init(stm32_i2c_dev_t *s, const stm32_i2c_config_t *cfg);
int stm32_i2c_read(void *ctx, uint8_t addr7, uint8_t reg, uint8_t *buf, size_t len);
int stm32_i2c_write(void *ctx, uint8_t addr7, uint8_t reg, const uint8_t *buf, size_t len);
/* Nine SCL clocks (about 100 kHz) with the pins as open-drain GPIO, a STOP, then a peripheral
 * reset. About 120 us. IBB_EIO if SDA or SCL are still low afterwards. */
int stm32_i2c_recover(void *ctx);

/* ------------------------------------------------------------------ SPI (spi.c) ----------- */
typedef struct stm32_spi_config {
    stm32_spi_t *regs;
    stm32_gpio_t *port;        /* SCK, MISO, MOSI */
    uint8_t sck_pin, miso_pin, mosi_pin, af;
    stm32_gpio_t *cs_port;
    uint8_t cs_pin;
    uint8_t br;                /* SPI_CR1_BR code: PCLK2 / 2^(br+1) */
    bool cpol, cpha;
    uint32_t timeout_us;       /* whole transfer */
} stm32_spi_config_t;

typedef struct stm32_spi_dev {
    const stm32_spi_config_t *cfg;
    uint32_t timeouts, overruns;
    bool ready;
} stm32_spi_dev_t;

int stm32_spi_init(stm32_spi_dev_t *s, const stm32_spi_config_t *cfg);
/* tx may be NULL (zeros are clocked out); rx may be NULL. */
int stm32_spi_transfer(void *ctx, const uint8_t *tx, uint8_t *rx, size_t len);

/* ------------------------------------------------------------------ GPIO (gpio.c) --------- */
/* Board-private lines beyond enum hal_line. */
enum stm32_line {
    STM32_LINE_GYRO_INT1 = HAL_LINE_COUNT, /* PE0, configured as input, unused by the app */
    STM32_LINE_LED_ERROR,                  /* PE13 (LD10, red) */
    STM32_LINE_LED_HEARTBEAT,              /* PE11 (LD7, green) */
    STM32_LINE_COUNT
};
void stm32_gpio_init(void);
int stm32_gpio_read(void *ctx, enum hal_line line);
int stm32_gpio_write(void *ctx, enum hal_line line, int level);
/* Same, for board-private lines (LEDs). */
int stm32_line_write(enum stm32_line line, int level);

/* ------------------------------------------------------------------ flash (flash.c) ------- */
/* The reserved pages at the end of flash (linker symbols __ibb_nv_*; docs/flashing.md). Offsets
 * given to the hal_flash_t functions are relative to __ibb_nv_start. Programming needs an even
 * offset and length; a half-word that is neither erased nor already equal to the new value is
 * refused with IBB_EINVAL (NOR flash cannot set bits without an erase). Bounds: 1 ms per
 * half-word, 100 ms per page erase (datasheet: 40-70 us and 20-40 ms). While the controller is
 * busy the CPU stalls on any fetch from flash: the epoch loop stops for the whole erase; the
 * tick and UART interrupts keep running from SRAM. Scheduling erases is the caller's job. */
int stm32_flash_read(void *ctx, uint32_t offset, uint8_t *buf, size_t len);
int stm32_flash_program(void *ctx, uint32_t offset, const uint8_t *buf, size_t len);
int stm32_flash_erase_page(void *ctx, uint32_t offset);
uint32_t stm32_nv_base(void);         /* absolute address of offset 0 */
uint32_t stm32_nv_size(void);
uint32_t stm32_nv_events_offset(void);
uint32_t stm32_nv_events_size(void);
uint32_t stm32_nv_calib_offset(void);
uint32_t stm32_nv_calib_size(void);
/* The device-key page (__ibb_key_*, one 2 KB page below the data region; stm32f303.ld). Its own
 * region: pass stm32_flash_key_region() as ctx to the three functions above (NULL = data region). */
typedef struct stm32_flash_region {
    uint32_t base, size;
} stm32_flash_region_t;
const stm32_flash_region_t *stm32_flash_key_region(void);
uint32_t stm32_key_base(void);
uint32_t stm32_key_size(void);

/* ------------------------------------------------------------------ entropy (entropy.c) ---- */
/* Noise for the console's challenges (console_hooks_t.random): the low bits of fast conversions
 * of the internal temperature sensor on ADC1 (channel 16), each mixed with the TIM2 microsecond
 * counter. Not a TRNG (the F303 has none): docs/security.md says what it is worth. Bounded waits;
 * IBB_ETIMEDOUT / IBB_EIO when the ADC does not start or convert (the console then relies on its
 * own timing sources). About 1.5 us per conversion, 4 conversions per output byte. */
int stm32_entropy(void *ctx, uint8_t *buf, size_t n);

/* ------------------------------------------------------------------ board (board.c) ------- */
typedef struct stm32_board {
    hal_board_t hal;
    stm32_i2c_dev_t i2c;
    stm32_spi_dev_t spi;
    stm32_uart_t gnss;
    stm32_uart_t console;
    int i2c_rc, spi_rc, gnss_rc, console_rc, timer_rc;
} stm32_board_t;

/* Clocks must be running (stm32_clock_init). Fills b->hal; a peripheral that failed to start
 * has its rc set and its hal functions still present (they return IBB_EIO/IBB_ENODEV). */
void stm32_board_init(stm32_board_t *b, uint32_t epoch_hz);
extern stm32_board_t g_stm32_board; /* the one instance (interrupt handlers reach it) */

/* Device id "F3-" + 12 hex digits folded from the 96-bit unique ID (NUL-terminated, 16 bytes). */
void stm32_device_id(char out[16]);

/* ------------------------------------------------------------------ startup.c ------------- */
/* Fault record kept across the reset the fault handler performs (.noinit SRAM). */
typedef struct stm32_fault_record {
    uint32_t magic, count;
    uint32_t pc, lr, psr, cfsr, hfsr, bfar, mmfar;
    uint32_t check;
} stm32_fault_record_t;
/* Copies and clears the record; false when there was none. */
bool stm32_fault_take(stm32_fault_record_t *out);
uint32_t stm32_reset_flags(void);     /* RCC_CSR at boot (flags then cleared) */
uint32_t stm32_stack_unused(void);    /* bytes of the CCM stack never written since boot */
void stm32_system_reset(void);

/* Independent watchdog: ~timeout_ms from the ~40 kHz LSI (its tolerance is wide: the datasheet
 * allows 30-50 kHz, so the real timeout is 0.8-1.33 x). Frozen while a debugger halts the core. */
void stm32_iwdg_start(uint32_t timeout_ms);
void stm32_iwdg_kick(void);

#ifdef __cplusplus
}
#endif
#endif
