/* Host board: first cut (buses answer, models are filled in by the next commit). */
#include "hal_host/host_board.h"

#include <string.h>

static int i2c_read(void *ctx, uint8_t addr7, uint8_t reg, uint8_t *buf, size_t len)
{
    host_board_t *hb = ctx;
    uint8_t *regs;
    if (addr7 == 0x19u) regs = hb->lsm303.accel_regs;
    else if (addr7 == 0x1Eu) regs = hb->lsm303.mag_regs;
    else return IBB_EIO;
    reg &= 0x7Fu;
    for (size_t i = 0; i < len; i++) buf[i] = regs[(reg + i) & 0x3Fu];
    hb->i2c_transfers++;
    return IBB_OK;
}

static int i2c_write(void *ctx, uint8_t addr7, uint8_t reg, const uint8_t *buf, size_t len)
{
    host_board_t *hb = ctx;
    uint8_t *regs;
    if (addr7 == 0x19u) regs = hb->lsm303.accel_regs;
    else if (addr7 == 0x1Eu) regs = hb->lsm303.mag_regs;
    else return IBB_EIO;
    reg &= 0x7Fu;
    for (size_t i = 0; i < len; i++) regs[(reg + i) & 0x3Fu] = buf[i];
    hb->i2c_transfers++;
    return IBB_OK;
}

static int spi_transfer(void *ctx, const uint8_t *tx, uint8_t *rx, size_t len)
{
    host_board_t *hb = ctx;
    if (len == 0) return IBB_OK;
    uint8_t a = tx[0] & 0x3Fu;
    if (rx) rx[0] = 0xFFu;
    for (size_t i = 1; i < len; i++) {
        if (tx[0] & 0x80u) { if (rx) rx[i] = hb->l3gd20.regs[a]; }
        else hb->l3gd20.regs[a] = tx[i];
        if (tx[0] & 0x40u) a = (uint8_t)((a + 1u) & 0x3Fu);
    }
    hb->spi_transfers++;
    return IBB_OK;
}

static int uart_read(void *ctx, uint8_t *buf, size_t max)
{
    host_board_t *hb = ctx;
    size_t n = 0;
    while (n < max && hb->uart_tail != hb->uart_head) {
        buf[n++] = hb->uart_fifo[hb->uart_tail];
        hb->uart_tail = (hb->uart_tail + 1u) % HOST_UART_FIFO;
    }
    return (int)n;
}

static int uart_write(void *ctx, const uint8_t *buf, size_t len)
{
    host_board_t *hb = ctx;
    for (size_t i = 0; i < len; i++) {
        if (hb->uart_tx_len < sizeof hb->uart_tx) hb->uart_tx[hb->uart_tx_len++] = buf[i];
    }
    return (int)len;
}

static int uart_set_baud(void *ctx, uint32_t baud)
{
    host_board_t *hb = ctx;
    hb->uart_baud = baud;
    return IBB_OK;
}

static uint64_t clock_now(void *ctx)
{
    const host_board_t *hb = ctx;
    return hb->now_us;
}

static int gpio_read(void *ctx, enum hal_line line)
{
    const host_board_t *hb = ctx;
    if ((unsigned)line >= HAL_LINE_COUNT) return IBB_EINVAL;
    return hb->gpio_level[line];
}

static int gpio_write(void *ctx, enum hal_line line, int level)
{
    host_board_t *hb = ctx;
    if ((unsigned)line >= HAL_LINE_COUNT) return IBB_EINVAL;
    hb->gpio_level[line] = level ? 1 : 0;
    return IBB_OK;
}

static int flash_read(void *ctx, uint32_t off, uint8_t *buf, size_t len)
{
    host_board_t *hb = ctx;
    if (off > HOST_FLASH_SIZE || len > HOST_FLASH_SIZE - off) return IBB_EINVAL;
    memcpy(buf, &hb->flash[off], len);
    return IBB_OK;
}

static int flash_program(void *ctx, uint32_t off, const uint8_t *buf, size_t len)
{
    host_board_t *hb = ctx;
    if (off > HOST_FLASH_SIZE || len > HOST_FLASH_SIZE - off || (off & 1u) || (len & 1u)) return IBB_EINVAL;
    for (size_t i = 0; i < len; i++) hb->flash[off + i] &= buf[i];
    return IBB_OK;
}

static int flash_erase(void *ctx, uint32_t off)
{
    host_board_t *hb = ctx;
    if (off >= HOST_FLASH_SIZE) return IBB_EINVAL;
    memset(&hb->flash[off - off % HOST_FLASH_PAGE], 0xFF, HOST_FLASH_PAGE);
    return IBB_OK;
}

void host_board_init(host_board_t *hb)
{
    memset(hb, 0, sizeof *hb);
    memset(hb->flash, 0xFF, sizeof hb->flash);
    hb->lsm303.accel_regs[0x0F] = 0x33u;
    hb->lsm303.mag_regs[0x0F] = 0x3Cu;
    hb->l3gd20.regs[0x0F] = 0xD4u;
    hb->uart_baud = 9600u;
    hb->hal.name = "host";
    hb->hal.i2c = (hal_i2c_t){ i2c_read, i2c_write, NULL, hb };
    hb->hal.spi_gyro = (hal_spi_t){ spi_transfer, hb };
    hb->hal.gnss = (hal_uart_t){ uart_read, uart_write, uart_set_baud, hb };
    hb->hal.console = (hal_uart_t){ NULL, NULL, NULL, NULL };
    hb->hal.clock = (hal_clock_t){ clock_now, hb };
    hb->hal.gpio = (hal_gpio_t){ gpio_read, gpio_write, hb };
    hb->hal.flash = (hal_flash_t){ flash_read, flash_program, flash_erase, HOST_FLASH_PAGE, HOST_FLASH_SIZE, hb };
}

void host_clock_set_us(host_board_t *hb, uint64_t t_us) { hb->now_us = t_us; }
void host_lsm303_set_accel(host_board_t *hb, const float a[3]) { memcpy(hb->lsm303.accel_mps2, a, sizeof hb->lsm303.accel_mps2); hb->lsm303.accel_new = true; }
void host_lsm303_set_mag(host_board_t *hb, const float m[3]) { memcpy(hb->lsm303.mag_ut, m, sizeof hb->lsm303.mag_ut); hb->lsm303.mag_new = true; }
void host_lsm303_set_temp(host_board_t *hb, float t) { hb->lsm303.temp_c = t; }
void host_l3gd20_set_rate(host_board_t *hb, const float r[3]) { memcpy(hb->l3gd20.rate_rads, r, sizeof hb->l3gd20.rate_rads); hb->l3gd20.new_data = true; }

size_t host_uart_push(host_board_t *hb, const uint8_t *bytes, size_t n)
{
    size_t q = 0;
    for (size_t i = 0; i < n; i++) {
        uint32_t next = (hb->uart_head + 1u) % HOST_UART_FIFO;
        if (next == hb->uart_tail) { hb->uart_overflow++; continue; }
        hb->uart_fifo[hb->uart_head] = bytes[i];
        hb->uart_head = next;
        q++;
    }
    return q;
}
