/*
 * Host (simulation) board: register models of the LSM303DLHC (accelerometer 0x19, magnetometer
 * 0x1E) on a virtual I2C bus and of the L3GD20 on a virtual SPI bus, a virtual UART for the GNSS
 * receiver, a settable clock, GPIO lines and a RAM flash with the STM32F3's programming rules.
 *
 * The models keep PHYSICAL values (set by host_*_set_*) and quantize them when the firmware reads
 * the output registers, with the range that the control registers hold at that moment. Their
 * scale tables are written here again, on purpose not shared with drivers/, so that a wrong table
 * in a driver reads wrong numbers in a test instead of agreeing with itself.
 *
 * Register behaviour followed (see docs/drivers.md):
 *  - accelerometer: sub-address bit 7 = auto-increment (LSM303DLHC datasheet 5.1.1), STATUS_REG_A
 *    ZYXDA/ZYXOR set by a new sample and cleared when the output registers are read, resolution
 *    12-bit (HR), 10-bit (normal) or 8-bit (LPen), FS from CTRL_REG4_A, BLE honoured;
 *  - magnetometer: address pointer auto-increments with the datasheet's two rules
 *    (08 -> 03, >= 12 -> 00), output big-endian X, Z, Y, range -2048..2047, overflow reads -4096,
 *    SR_REG_M DRDY set by a new sample (continuous or single mode) and cleared by a data read;
 *  - gyroscope: address byte bit 7 read, bit 6 auto-increment; in FIFO mode reading OUT_Z_H pops
 *    the FIFO and the address wraps from 0x2D back to 0x28 (burst-reading several samples).
 */
#include "hal_host/host_board.h"

#include <math.h>
#include <string.h>

/* ---- register addresses the models care about ---- */
enum {
    A_WHO_AM_I = 0x0F, A_CTRL1 = 0x20, A_CTRL3 = 0x22, A_CTRL4 = 0x23, A_STATUS = 0x27, A_OUT = 0x28,
    M_CRA = 0x00, M_CRB = 0x01, M_MR = 0x02, M_OUT = 0x03, M_SR = 0x09, M_IRA = 0x0A, M_WHO_AM_I = 0x0F,
    M_TEMP_H = 0x31, M_TEMP_L = 0x32,
    G_WHO_AM_I = 0x0F, G_CTRL1 = 0x20, G_CTRL3 = 0x22, G_CTRL4 = 0x23, G_CTRL5 = 0x24, G_TEMP = 0x26,
    G_STATUS = 0x27, G_OUT = 0x28, G_FIFO_CTRL = 0x2E, G_FIFO_SRC = 0x2F
};

#define ACCEL_ADDR 0x19u
#define MAG_ADDR 0x1Eu
#define G_STANDARD 9.80665f
#define RAD_TO_DEG 57.29577951308232f

/* ---- the models' own tables ---- */

float host_model_accel_mps2_per_12bit(unsigned fs_bits)
{
    /* mg per 12-bit LSB: 1, 2, 4, 12 for +-2/4/8/16 g (hardware.md, Linux st_accel). */
    static const float mg[4] = { 1.0f, 2.0f, 4.0f, 12.0f };
    return mg[fs_bits & 3u] * 1e-3f * G_STANDARD;
}

void host_model_mag_lsb_per_gauss(unsigned gn, float *xy, float *z)
{
    /* GN 1..7 = +-1.3, 1.9, 2.5, 4.0, 4.7, 5.6, 8.1 gauss; LSB/gauss (datasheet table as Linux
     * st_magn carries it). GN 0 is not in the datasheet table: served like GN 1. */
    static const float k_xy[8] = { 1100.0f, 1100.0f, 855.0f, 670.0f, 450.0f, 400.0f, 330.0f, 230.0f };
    static const float k_z[8] = { 980.0f, 980.0f, 760.0f, 600.0f, 400.0f, 355.0f, 295.0f, 205.0f };
    *xy = k_xy[gn & 7u];
    *z = k_z[gn & 7u];
}

float host_model_gyro_mdps_per_count(unsigned fs_bits)
{
    static const float mdps[4] = { 8.75f, 17.5f, 70.0f, 70.0f };
    return mdps[fs_bits & 3u];
}

static int32_t clamp_i32(int32_t v, int32_t lo, int32_t hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

/* Round to nearest, saturating into int32 range first (physical inputs may be huge or NaN). */
static int32_t round_sat(float v)
{
    if (!(v == v)) return 0; /* NaN */
    if (v > 1.0e9f) return 1000000000;
    if (v < -1.0e9f) return -1000000000;
    /* lroundf (half away from zero) without the libm call, which was 5 % of a replay: the
     * fraction v - trunc(v) is exact in float (zero from 2^24 up) */
    const int32_t t = (int32_t)v;
    const float frac = v - (float)t;
    return frac >= 0.5f ? t + 1 : (frac <= -0.5f ? t - 1 : t);
}

/* ---- LSM303DLHC accelerometer ---- */

static void accel_counts(const host_lsm303_model_t *m, int16_t out[3])
{
    const uint8_t *r = m->accel_regs;
    unsigned fs = (r[A_CTRL4] >> 4) & 3u;
    int32_t step = 4; /* normal mode: 10-bit */
    if (r[A_CTRL4] & 0x08u) step = 1;       /* HR: 12-bit */
    else if (r[A_CTRL1] & 0x08u) step = 16; /* LPen: 8-bit */
    float lsb = host_model_accel_mps2_per_12bit(fs) * (float)step;
    int32_t hi = 2048 / step - 1, lo = -2048 / step;
    for (int i = 0; i < 3; i++) {
        int32_t c = clamp_i32(round_sat(m->accel_mps2[i] / lsb), lo, hi);
        if (!(r[A_CTRL1] & (1u << i))) c = 0; /* Xen/Yen/Zen (bits 0..2) clear: axis off */
        out[i] = (int16_t)(c * step * 16);    /* left-justified in 16 bits */
    }
}

/* Three output counts as the six output registers: X, Y, Z little-endian, or big-endian with BLE
 * (CTRL_REG4 bit 6, the same bit on both parts). */
static void put_counts(const int16_t cnt[3], uint8_t ctrl4, uint8_t out[6])
{
    const bool ble = (ctrl4 & 0x40u) != 0;
    for (int i = 0; i < 3; i++) {
        const uint16_t v = (uint16_t)cnt[i];
        out[2 * i + (ble ? 1 : 0)] = (uint8_t)(v & 0xFFu);
        out[2 * i + (ble ? 0 : 1)] = (uint8_t)(v >> 8);
    }
}

/* OUT_X_L_A .. OUT_Z_H_A (0x28..0x2D) of the current sample. */
static void accel_out_regs(const host_lsm303_model_t *m, uint8_t out[6])
{
    int16_t cnt[3];
    accel_counts(m, cnt);
    put_counts(cnt, m->accel_regs[A_CTRL4], out);
}

/* Any other register (the output registers come from accel_out_regs). */
static uint8_t accel_reg_read(const host_board_t *hb, uint8_t a)
{
    const host_lsm303_model_t *m = &hb->lsm303;
    if (a == A_WHO_AM_I) return hb->faults.accel_whoami ? hb->faults.accel_whoami : m->accel_regs[a];
    if (a < sizeof m->accel_regs) return m->accel_regs[a];
    return 0;
}

static bool accel_writable(uint8_t a)
{
    return (a >= 0x20 && a <= 0x26) || (a >= 0x2E && a <= 0x30) || (a >= 0x32 && a <= 0x34) ||
           (a >= 0x36 && a <= 0x3D);
}

static int accel_xfer_read(host_board_t *hb, uint8_t sub, uint8_t *buf, size_t len)
{
    host_lsm303_model_t *m = &hb->lsm303;
    uint8_t out[6];
    uint8_t a = sub & 0x7Fu;
    bool inc = (sub & 0x80u) != 0;
    bool data_read = false;
    for (size_t i = 0; i < len; i++) {
        if (a >= A_OUT && a <= A_OUT + 5) {
            if (!data_read) accel_out_regs(m, out); /* quantized once per transfer, when the output is read */
            data_read = true;
            buf[i] = out[a - A_OUT];
        } else {
            buf[i] = accel_reg_read(hb, a);
        }
        if (inc) a = (uint8_t)((a + 1u) & 0x7Fu);
    }
    if (data_read) {
        m->accel_new = false;
        m->accel_regs[A_STATUS] = 0;
    }
    return IBB_OK;
}

static int accel_xfer_write(host_board_t *hb, uint8_t sub, const uint8_t *buf, size_t len)
{
    uint8_t a = sub & 0x7Fu;
    bool inc = (sub & 0x80u) != 0;
    for (size_t i = 0; i < len; i++) {
        if (accel_writable(a)) hb->lsm303.accel_regs[a] = buf[i];
        if (inc) a = (uint8_t)((a + 1u) & 0x7Fu);
    }
    return IBB_OK;
}

/* ---- LSM303DLHC magnetometer ---- */

static void mag_counts(const host_lsm303_model_t *m, int16_t xyz[3])
{
    float lxy, lz;
    host_model_mag_lsb_per_gauss((m->mag_regs[M_CRB] >> 5) & 7u, &lxy, &lz);
    const float lsb[3] = { lxy, lxy, lz };
    for (int i = 0; i < 3; i++) {
        int32_t c = round_sat(m->mag_ut[i] * 0.01f * lsb[i]); /* uT -> gauss */
        xyz[i] = (c > 2047 || c < -2048) ? (int16_t)-4096 : (int16_t)c;
    }
}

/* OUT_X_H_M .. OUT_Y_L_M (0x03..0x08) of the current sample: chip order X, Z, Y, big-endian. */
static void mag_out_regs(const host_lsm303_model_t *m, uint8_t out[6])
{
    static const int order[3] = { 0, 2, 1 };
    int16_t xyz[3];
    mag_counts(m, xyz);
    for (int i = 0; i < 3; i++) {
        const uint16_t v = (uint16_t)xyz[order[i]];
        out[2 * i] = (uint8_t)(v >> 8);
        out[2 * i + 1] = (uint8_t)(v & 0xFFu);
    }
}

/* Any other register (the output registers come from mag_out_regs). */
static uint8_t mag_reg_read(const host_board_t *hb, uint8_t a)
{
    const host_lsm303_model_t *m = &hb->lsm303;
    if (a == M_WHO_AM_I) return hb->faults.mag_whoami ? hb->faults.mag_whoami : m->mag_regs[a];
    if (a == M_TEMP_H) return m->mag_regs[0x3E];
    if (a == M_TEMP_L) return m->mag_regs[0x3F];
    if (a <= 0x0Cu || a == M_WHO_AM_I) return m->mag_regs[a];
    return 0; /* "any attempt to read an invalid address location returns 0" */
}

/* Datasheet 5.1.3: "If (address pointer = 08) then the address pointer = 03; or else, if (address
 * pointer >= 12) then the address pointer = 0; or else (address pointer) = (address pointer) + 1".
 * So a 2-byte burst from TEMP_OUT_H_M (0x31) continues at 0x00, not at 0x32. */
static uint8_t mag_next(uint8_t a)
{
    if (a == 0x08u) return 0x03u;
    if (a >= 12u) return 0x00u;
    return (uint8_t)(a + 1u);
}

static int mag_xfer_read(host_board_t *hb, uint8_t sub, uint8_t *buf, size_t len)
{
    host_lsm303_model_t *m = &hb->lsm303;
    uint8_t out[6];
    uint8_t a = sub;
    bool data_read = false;
    for (size_t i = 0; i < len; i++) {
        if (a >= M_OUT && a <= M_OUT + 5) {
            if (!data_read) mag_out_regs(m, out); /* quantized once per transfer, when the output is read */
            data_read = true;
            buf[i] = out[a - M_OUT];
        } else {
            buf[i] = mag_reg_read(hb, a);
        }
        a = mag_next(a);
    }
    if (data_read) {
        m->mag_new = false;
        m->mag_regs[M_SR] &= (uint8_t)~0x01u;
    }
    return IBB_OK;
}

static int mag_xfer_write(host_board_t *hb, uint8_t sub, const uint8_t *buf, size_t len)
{
    uint8_t a = sub;
    for (size_t i = 0; i < len; i++) {
        if (a <= M_MR) hb->lsm303.mag_regs[a] = buf[i]; /* others are read-only or invalid: ignored */
        a = mag_next(a);
    }
    return IBB_OK;
}

/* The temperature registers 0x31/0x32 lie outside the 0x40-byte register array's meaningful
 * range for the magnetometer (0x00..0x0F), so the model keeps them in the otherwise unused slots
 * 0x3E (TEMP_OUT_H_M) and 0x3F (TEMP_OUT_L_M). */
static void mag_store_temp(host_lsm303_model_t *m)
{
    int32_t c = clamp_i32(round_sat(m->temp_c * 8.0f), -2048, 2047);
    uint16_t v = (uint16_t)(int16_t)(c * 16); /* 12 bits, left-justified, big-endian */
    m->mag_regs[0x3E] = (uint8_t)(v >> 8);
    m->mag_regs[0x3F] = (uint8_t)(v & 0xFFu);
}

/* ---- I2C bus ---- */

static int i2c_check(host_board_t *hb, uint8_t addr7)
{
    hb->i2c_transfers++;
    if (hb->faults.i2c_stuck) return IBB_ETIMEDOUT;
    if (hb->faults.i2c_nack) return IBB_EIO;
    if (addr7 != ACCEL_ADDR && addr7 != MAG_ADDR) return IBB_EIO;
    return IBB_OK;
}

static int i2c_read(void *ctx, uint8_t addr7, uint8_t reg, uint8_t *buf, size_t len)
{
    host_board_t *hb = ctx;
    int r = i2c_check(hb, addr7);
    if (r < 0) return r;
    if (!buf && len) return IBB_EINVAL;
    return addr7 == ACCEL_ADDR ? accel_xfer_read(hb, reg, buf, len) : mag_xfer_read(hb, reg, buf, len);
}

static int i2c_write(void *ctx, uint8_t addr7, uint8_t reg, const uint8_t *buf, size_t len)
{
    host_board_t *hb = ctx;
    int r = i2c_check(hb, addr7);
    if (r < 0) return r;
    if (!buf && len) return IBB_EINVAL;
    return addr7 == ACCEL_ADDR ? accel_xfer_write(hb, reg, buf, len) : mag_xfer_write(hb, reg, buf, len);
}

static int i2c_recover(void *ctx)
{
    host_board_t *hb = ctx;
    hb->faults.i2c_stuck = false; /* nine clocks release the slave holding SDA */
    return IBB_OK;
}

/* ---- L3GD20 ---- */

static bool gyro_fifo_on(const host_l3gd20_model_t *g)
{
    return (g->regs[G_CTRL5] & 0x40u) && (g->regs[G_FIFO_CTRL] >> 5) != 0;
}

static void gyro_quantize(const host_l3gd20_model_t *g, int16_t out[3])
{
    float dps_per_count = host_model_gyro_mdps_per_count((g->regs[G_CTRL4] >> 4) & 3u) * 1e-3f;
    for (int i = 0; i < 3; i++)
        out[i] = (int16_t)clamp_i32(round_sat(g->rate_rads[i] * RAD_TO_DEG / dps_per_count), -32768, 32767);
}

static void gyro_fifo_pop(host_l3gd20_model_t *g)
{
    if (g->fifo_level == 0) return;
    memmove(&g->fifo[0], &g->fifo[1], sizeof g->fifo[0] * (size_t)(g->fifo_level - 1u));
    g->fifo_level--;
    g->fifo_ovrn = false;
}

/* OUT_X_L .. OUT_Z_H (0x28..0x2D) of the sample being read (the FIFO's oldest in FIFO mode, else
 * the current rate): X, Y, Z little-endian, or big-endian with BLE (CTRL_REG4 bit 6). */
static void gyro_out_regs(const host_l3gd20_model_t *g, bool fifo, uint8_t out[6])
{
    int16_t cnt[3];
    if (fifo) memcpy(cnt, g->fifo[0], sizeof cnt);
    else gyro_quantize(g, cnt);
    put_counts(cnt, g->regs[G_CTRL4], out);
}

/* Any other register (the output registers come from gyro_out_regs). */
static uint8_t gyro_reg_read(const host_board_t *hb, uint8_t a)
{
    const host_l3gd20_model_t *g = &hb->l3gd20;
    if (a == G_WHO_AM_I) return hb->faults.gyro_whoami ? hb->faults.gyro_whoami : g->regs[a];
    if (a == G_STATUS) {
        if (gyro_fifo_on(g)) return g->fifo_level ? 0x0Fu : 0x00u;
        return g->regs[G_STATUS];
    }
    if (a == G_FIFO_SRC) {
        uint8_t v = (uint8_t)(g->fifo_level > 31u ? 31u : g->fifo_level);
        if (g->fifo_level == 0) v |= 0x20u;
        if (g->fifo_ovrn) v |= 0x40u;
        if (g->fifo_level >= (g->regs[G_FIFO_CTRL] & 0x1Fu)) v |= 0x80u;
        return v;
    }
    if (a < sizeof g->regs) return g->regs[a];
    return 0;
}

static bool gyro_writable(uint8_t a)
{
    return (a >= G_CTRL1 && a <= 0x25) || a == G_FIFO_CTRL || (a >= 0x30 && a <= 0x38);
}

static int spi_transfer(void *ctx, const uint8_t *tx, uint8_t *rx, size_t len)
{
    host_board_t *hb = ctx;
    host_l3gd20_model_t *g = &hb->l3gd20;
    hb->spi_transfers++;
    if (!tx || len == 0) return IBB_EINVAL;
    bool rd = (tx[0] & 0x80u) != 0, inc = (tx[0] & 0x40u) != 0;
    uint8_t a = tx[0] & 0x3Fu;
    const bool garbage = hb->faults.spi_garbage; /* MISO reads 0xFF whatever the chip drives */
    if (!rd) {
        for (size_t i = 1; i < len; i++) {
            if (gyro_writable(a)) {
                g->regs[a] = tx[i];
                if (a == G_FIFO_CTRL && (tx[i] >> 5) == 0) { /* bypass mode resets the FIFO */
                    g->fifo_level = 0;
                    g->fifo_ovrn = false;
                }
            }
            if (inc) a = (uint8_t)((a + 1u) & 0x3Fu);
        }
        if (rx) memset(rx, garbage ? 0xFF : 0x00, len);
        return IBB_OK;
    }
    const bool fifo = gyro_fifo_on(g);
    uint8_t out[6];
    bool have_out = false; /* out holds the sample being read: made when an output register is read */
    bool data_read = false;
    if (rx) rx[0] = 0x00u;
    for (size_t i = 1; i < len; i++) {
        uint8_t v;
        if (a >= G_OUT && a <= G_OUT + 5) {
            if (!have_out) gyro_out_regs(g, fifo, out);
            have_out = true;
            data_read = true;
            v = out[a - G_OUT];
        } else {
            v = gyro_reg_read(hb, a);
        }
        if (rx) rx[i] = v;
        if (fifo && a == G_OUT + 5) { /* a full sample was read: next one, address wraps */
            gyro_fifo_pop(g);
            have_out = false;
            if (inc) { a = G_OUT; continue; }
        }
        if (inc) a = (uint8_t)((a + 1u) & 0x3Fu);
    }
    if (rx && garbage) memset(rx, 0xFF, len); /* after the reads: their side effects happened */
    if (data_read && !fifo) {
        g->new_data = false;
        g->regs[G_STATUS] = 0;
    }
    return IBB_OK;
}

/* ---- UART ---- */

static uint32_t prng_next(host_board_t *hb)
{
    if (hb->prng == 0) {
        hb->prng = hb->faults.seed ^ 0x9E3779B9u;
        if (hb->prng == 0) hb->prng = 1;
    }
    uint32_t x = hb->prng; /* xorshift32 (Marsaglia 2003) */
    x ^= x << 13;
    x ^= x >> 17;
    x ^= x << 5;
    hb->prng = x;
    return x;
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
        if (hb->uart_tx_len == sizeof hb->uart_tx) { /* keep the LAST bytes written */
            memmove(hb->uart_tx, hb->uart_tx + 1, sizeof hb->uart_tx - 1u);
            hb->uart_tx_len--;
        }
        hb->uart_tx[hb->uart_tx_len++] = buf[i];
    }
    return (int)len;
}

static int uart_set_baud(void *ctx, uint32_t baud)
{
    host_board_t *hb = ctx;
    if (baud == 0) return IBB_EINVAL;
    hb->uart_baud = baud;
    return IBB_OK;
}

size_t host_uart_pending(const host_board_t *hb)
{
    return (hb->uart_head + HOST_UART_FIFO - hb->uart_tail) % HOST_UART_FIFO;
}

size_t host_uart_push(host_board_t *hb, const uint8_t *bytes, size_t n)
{
    size_t q = 0;
    if (hb->faults.uart_silent) return 0;
    for (size_t i = 0; i < n; i++) {
        uint8_t b = bytes[i];
        if (hb->faults.uart_loss_ppm && prng_next(hb) % 1000000u < hb->faults.uart_loss_ppm) continue;
        if (hb->faults.uart_noise_ppm && prng_next(hb) % 1000000u < hb->faults.uart_noise_ppm)
            b ^= (uint8_t)(1u << (prng_next(hb) % 8u));
        uint32_t next = (hb->uart_head + 1u) % HOST_UART_FIFO;
        if (next == hb->uart_tail) {
            hb->uart_overflow++;
            continue;
        }
        hb->uart_fifo[hb->uart_head] = b;
        hb->uart_head = next;
        q++;
    }
    return q;
}

/* ---- clock, GPIO, flash ---- */

static uint64_t clock_now(void *ctx)
{
    const host_board_t *hb = ctx;
    return hb->now_us;
}

static int gpio_read(void *ctx, enum hal_line line)
{
    const host_board_t *hb = ctx;
    const host_l3gd20_model_t *g = &hb->l3gd20;
    switch (line) {
    case HAL_LINE_ACCEL_INT1: return (hb->lsm303.accel_regs[A_CTRL3] & 0x10u) && hb->lsm303.accel_new;
    case HAL_LINE_MAG_DRDY: return hb->lsm303.mag_new ? 1 : 0;
    case HAL_LINE_GYRO_DRDY:
        return (g->regs[G_CTRL3] & 0x08u) && (gyro_fifo_on(g) ? g->fifo_level > 0 : g->new_data);
    case HAL_LINE_LED_STATUS:
    case HAL_LINE_LED_EVENT: return hb->gpio_level[line];
    default: return IBB_EINVAL;
    }
}

static int gpio_write(void *ctx, enum hal_line line, int level)
{
    host_board_t *hb = ctx;
    if (line != HAL_LINE_LED_STATUS && line != HAL_LINE_LED_EVENT) return IBB_EINVAL; /* inputs */
    hb->gpio_level[line] = level ? 1 : 0;
    return IBB_OK;
}

static bool flash_range_ok(uint32_t off, size_t len)
{
    return off <= HOST_FLASH_SIZE && len <= HOST_FLASH_SIZE - off;
}

static int flash_read(void *ctx, uint32_t off, uint8_t *buf, size_t len)
{
    host_board_t *hb = ctx;
    if (!flash_range_ok(off, len) || (!buf && len)) return IBB_EINVAL;
    if (len) memcpy(buf, &hb->flash[off], len);
    return IBB_OK;
}

/* STM32F3 rule: half-word programming only, and programming can only clear bits (AND). */
static int flash_program(void *ctx, uint32_t off, const uint8_t *buf, size_t len)
{
    host_board_t *hb = ctx;
    if (!flash_range_ok(off, len) || (off & 1u) || (len & 1u) || (!buf && len)) return IBB_EINVAL;
    for (size_t i = 0; i < len; i++) hb->flash[off + i] &= buf[i];
    return IBB_OK;
}

/* Erases the page that contains offset (the F3's FLASH_AR takes any address in the page). */
static int flash_erase(void *ctx, uint32_t off)
{
    host_board_t *hb = ctx;
    if (off >= HOST_FLASH_SIZE) return IBB_EINVAL;
    memset(&hb->flash[off - off % HOST_FLASH_PAGE], 0xFF, HOST_FLASH_PAGE);
    return IBB_OK;
}

/* ---- public ---- */

void host_board_init(host_board_t *hb)
{
    memset(hb, 0, sizeof *hb);
    memset(hb->flash, 0xFF, sizeof hb->flash);
    host_lsm303_model_t *m = &hb->lsm303;
    m->accel_regs[A_WHO_AM_I] = 0x33u; /* Linux st_accel; "expected, verify on the part" */
    m->accel_regs[A_CTRL1] = 0x07u;    /* power-down, all axes enabled (reset value) */
    m->mag_regs[M_CRA] = 0x10u;        /* reset values: 15 Hz, +-1.3 gauss, sleep */
    m->mag_regs[M_CRB] = 0x20u;
    m->mag_regs[M_MR] = 0x03u;
    m->mag_regs[M_IRA] = 0x48u; /* 'H', '4', '3' */
    m->mag_regs[M_IRA + 1] = 0x34u;
    m->mag_regs[M_IRA + 2] = 0x33u;
    m->mag_regs[M_WHO_AM_I] = 0x3Cu; /* Linux st_magn; "expected, verify on the part" */
    hb->l3gd20.regs[G_WHO_AM_I] = 0xD4u;
    hb->l3gd20.regs[G_CTRL1] = 0x07u;
    hb->uart_baud = 9600u;
    hb->hal.name = "host";
    hb->hal.i2c = (hal_i2c_t){ i2c_read, i2c_write, i2c_recover, hb };
    hb->hal.spi_gyro = (hal_spi_t){ spi_transfer, hb };
    hb->hal.gnss = (hal_uart_t){ uart_read, uart_write, uart_set_baud, hb };
    hb->hal.console = (hal_uart_t){ NULL, NULL, NULL, NULL };
    hb->hal.clock = (hal_clock_t){ clock_now, hb };
    hb->hal.gpio = (hal_gpio_t){ gpio_read, gpio_write, hb };
    hb->hal.flash = (hal_flash_t){ flash_read, flash_program, flash_erase, HOST_FLASH_PAGE, HOST_FLASH_SIZE, hb };
}

void host_clock_set_us(host_board_t *hb, uint64_t t_us)
{
    if (t_us > hb->now_us) hb->now_us = t_us; /* monotonic: never goes backwards */
}

void host_lsm303_set_accel(host_board_t *hb, const float accel_mps2[3])
{
    host_lsm303_model_t *m = &hb->lsm303;
    if (hb->faults.accel_frozen) return;
    if ((m->accel_regs[A_CTRL1] >> 4) == 0) return; /* power-down: no conversions */
    memcpy(m->accel_mps2, accel_mps2, sizeof m->accel_mps2);
    uint8_t st = 0x0Fu; /* ZYXDA | ZDA | YDA | XDA */
    if (m->accel_new) st |= 0xF0u; /* the previous sample was never read: overrun */
    m->accel_regs[A_STATUS] = st;
    m->accel_new = true;
}

void host_lsm303_set_mag(host_board_t *hb, const float mag_ut[3])
{
    host_lsm303_model_t *m = &hb->lsm303;
    if (hb->faults.mag_frozen) return;
    uint8_t mode = m->mag_regs[M_MR] & 3u;
    if (mode >= 2u) return; /* sleep */
    if (mode == 1u) m->mag_regs[M_MR] = (uint8_t)((m->mag_regs[M_MR] & ~3u) | 3u); /* single: then sleep */
    memcpy(m->mag_ut, mag_ut, sizeof m->mag_ut);
    m->mag_regs[M_SR] |= 0x01u;
    m->mag_new = true;
}

void host_lsm303_set_temp(host_board_t *hb, float temp_c)
{
    host_lsm303_model_t *m = &hb->lsm303;
    if (hb->faults.mag_frozen) return;
    if (!(m->mag_regs[M_CRA] & 0x80u)) return; /* TEMP_EN clear: the sensor is off */
    m->temp_c = temp_c;
    mag_store_temp(m);
}

void host_l3gd20_set_rate(host_board_t *hb, const float rate_rads[3])
{
    host_l3gd20_model_t *g = &hb->l3gd20;
    if (hb->faults.gyro_frozen) return;
    if (!(g->regs[G_CTRL1] & 0x08u)) return; /* PD clear: power-down */
    memcpy(g->rate_rads, rate_rads, sizeof g->rate_rads);
    {
        /* OUT_TEMP: -1 count per deg C; the model puts 0 at 25 deg C (the offset is unreliable). */
        int32_t t = clamp_i32(round_sat(25.0f - g->temp_c), -128, 127);
        g->regs[G_TEMP] = (uint8_t)(int8_t)t;
    }
    if (gyro_fifo_on(g)) {
        if (g->fifo_level == 32u && (g->regs[G_FIFO_CTRL] >> 5) == 1u) { /* FIFO mode: stops when full */
            g->fifo_ovrn = true;
            return;
        }
        if (g->fifo_level == 32u) { /* stream modes: the oldest sample is discarded */
            memmove(&g->fifo[0], &g->fifo[1], sizeof g->fifo[0] * 31u);
            g->fifo_level = 31u;
            g->fifo_ovrn = true;
        }
        gyro_quantize(g, g->fifo[g->fifo_level]);
        g->fifo_level++;
        g->new_data = true;
        return;
    }
    uint8_t st = 0x0Fu;
    if (g->new_data) st |= 0xF0u;
    g->regs[G_STATUS] = st;
    g->new_data = true;
}
