/*
 * L3GD20 gyroscope driver (SPI, mode 3 set by the board: CPOL = 1, CPHA = 1, as ChibiOS's
 * SPI-L3GD20 test uses; one public example uses mode 0 and mislabels XEN/YEN: not copied).
 *
 * Sources followed: WHO_AM_I 0xD4 [Linux st_gyro_core.c]; 0xD7 is the L3GD20H, a different part
 * with different ODR/bandwidth tables, rejected with IBB_ENODEV. Register map and sensitivities
 * (8.75 / 17.5 / 70 mdps/LSB) from the project's hardware reference.
 *
 * Output data rate: the chip has no 200 Hz. The default is 380 Hz, read once per 5 ms epoch:
 *  - at 190 Hz (the nearest lower rate) the 200 Hz epoch outruns the sensor, and about one epoch in
 *    twenty finds no new sample: the same sample is used twice and the epoch looks stale;
 *  - at 380 Hz every epoch has at least one new sample (1.9 on average), so ZYXDA is always set and
 *    a missing NEW flag really means a frozen sensor;
 *  - without the FIFO the latest sample is taken (decimation; the internal low-pass at BW = 50 Hz
 *    keeps the content below the 100 Hz Nyquist frequency of the epoch rate);
 *  - with use_fifo the FIFO runs in stream mode and the samples since the last epoch (about 1.9)
 *    are averaged, which halves the white noise power and removes the 1-2 sample jitter.
 * BW field: 0x20 (BW = 10), cutoff 50 Hz at 190/380/760 Hz and 25 Hz at 95 Hz (datasheet DR/BW table).
 */
#include "drivers/l3gd20.h"

#include "drivers/st_mems.h"

#include <stddef.h>

#define ADDR_READ 0x80u
#define ADDR_INC 0x40u

#define REG_WHO_AM_I 0x0Fu
#define REG_CTRL1 0x20u
#define REG_CTRL3 0x22u
#define REG_CTRL4 0x23u
#define REG_CTRL5 0x24u
#define REG_OUT_TEMP 0x26u
#define REG_STATUS 0x27u
#define REG_OUT_X_L 0x28u
#define REG_FIFO_CTRL 0x2Eu
#define REG_FIFO_SRC 0x2Fu

#define WHO_AM_I_L3GD20 0xD4u
#define WHO_AM_I_L3GD20H 0xD7u /* different part: not accepted */

#define CTRL1_PD 0x08u
#define CTRL1_XYZ_EN 0x07u
#define CTRL1_BW_50HZ 0x20u
#define CTRL3_I2_DRDY 0x08u
#define CTRL4_BDU 0x80u
#define CTRL5_FIFO_EN 0x40u
#define FIFO_CTRL_STREAM 0x40u /* FM[7:5] = 010 */
#define FIFO_SRC_EMPTY 0x20u
#define FIFO_SRC_FSS 0x1Fu
#define STATUS_ZYXDA 0x08u

#define L3GD20_DEFAULT_ODR 380u
#define L3GD20_FIFO_DEPTH 32u

static const struct fs_row {
    unsigned dps;
    uint8_t ctrl4;
    float mdps_per_lsb;
} k_fs[] = {
    [L3GD20_FS_250DPS] = { 250u, 0x00u, 8.75f },
    [L3GD20_FS_500DPS] = { 500u, 0x10u, 17.5f },
    [L3GD20_FS_2000DPS] = { 2000u, 0x20u, 70.0f },
};

static const st_rate_bits_t k_odr[] = {
    { 95u, 0x00u }, { 190u, 0x40u }, { 380u, 0x80u }, { 760u, 0xC0u },
};

#define N_ELEM(a) (sizeof(a) / sizeof((a)[0]))
#define DEG_TO_RAD 0.017453292519943295f

float l3gd20_rads_per_count(l3gd20_fs_t fs)
{
    if ((unsigned)fs >= N_ELEM(k_fs)) return 0.0f;
    return k_fs[fs].mdps_per_lsb * 1e-3f * DEG_TO_RAD;
}

int l3gd20_fs_from_dps(unsigned dps, l3gd20_fs_t *out)
{
    for (size_t i = 0; i < N_ELEM(k_fs); i++) {
        if (k_fs[i].dps == dps) {
            if (out) *out = (l3gd20_fs_t)i;
            return IBB_OK;
        }
    }
    return IBB_EINVAL;
}

static int xfer(l3gd20_t *dev, const uint8_t *tx, uint8_t *rx, size_t len)
{
    const hal_spi_t *bus = dev->cfg->bus;
    int r = bus->transfer(bus->ctx, tx, rx, len);
    if (r < 0) {
        dev->errors++;
        return r;
    }
    return IBB_OK;
}

static int reg_read(l3gd20_t *dev, uint8_t reg, uint8_t *buf, size_t len)
{
    uint8_t tx[1 + 6 * L3GD20_FIFO_DEPTH] = { 0 };
    uint8_t rx[1 + 6 * L3GD20_FIFO_DEPTH];
    if (len == 0 || len > sizeof tx - 1u) return IBB_EINVAL;
    tx[0] = (uint8_t)(ADDR_READ | (len > 1 ? ADDR_INC : 0u) | reg);
    int r = xfer(dev, tx, rx, len + 1u);
    if (r != IBB_OK) return r;
    for (size_t i = 0; i < len; i++) buf[i] = rx[i + 1];
    return IBB_OK;
}

static int reg_write_verify(void *ctx, uint8_t reg, uint8_t val)
{
    l3gd20_t *dev = ctx;
    const uint8_t tx[2] = { reg, val };
    uint8_t back = 0;
    int r = xfer(dev, tx, NULL, sizeof tx);
    if (r == IBB_OK) r = reg_read(dev, reg, &back, 1);
    if (r == IBB_OK && back != val) {
        dev->errors++;
        r = IBB_EIO;
    }
    return r;
}

int l3gd20_init(l3gd20_t *dev, const l3gd20_config_t *cfg, uint8_t *id_read)
{
    if (id_read) *id_read = 0;
    if (!dev || !cfg || !cfg->bus || !cfg->bus->transfer) return IBB_EINVAL;
    dev->cfg = cfg;
    dev->ready = false;
    dev->errors = 0;
    dev->ctrl1 = 0;
    dev->ctrl4 = 0;

    const uint16_t odr = cfg->odr_hz ? cfg->odr_hz : L3GD20_DEFAULT_ODR;
    uint8_t dr = 0;
    if (st_rate_lookup(k_odr, N_ELEM(k_odr), odr, &dr) != IBB_OK || (unsigned)cfg->fs >= N_ELEM(k_fs))
        return IBB_EINVAL;
    dev->rads_per_count = l3gd20_rads_per_count(cfg->fs);

    uint8_t id = 0;
    int r = reg_read(dev, REG_WHO_AM_I, &id, 1);
    if (id_read) *id_read = id;
    if (r != IBB_OK) return r;
    if (id != WHO_AM_I_L3GD20) return IBB_ENODEV; /* includes 0xD7 (L3GD20H) and 0xFF (no chip) */

    dev->ctrl1 = (uint8_t)(dr | CTRL1_BW_50HZ | CTRL1_PD | CTRL1_XYZ_EN);
    dev->ctrl4 = (uint8_t)(CTRL4_BDU | k_fs[cfg->fs].ctrl4);
    st_reg_val_t seq[6];
    size_t n = 0;
    seq[n++] = (st_reg_val_t){ REG_CTRL4, dev->ctrl4 };
    seq[n++] = (st_reg_val_t){ REG_CTRL3, CTRL3_I2_DRDY };
    seq[n++] = (st_reg_val_t){ REG_FIFO_CTRL, 0x00u }; /* bypass first: it empties a FIFO left filled
                                                        * from before a restart of the MCU */
    if (cfg->use_fifo) seq[n++] = (st_reg_val_t){ REG_FIFO_CTRL, FIFO_CTRL_STREAM };
    seq[n++] = (st_reg_val_t){ REG_CTRL5, cfg->use_fifo ? CTRL5_FIFO_EN : 0x00u };
    seq[n++] = (st_reg_val_t){ REG_CTRL1, dev->ctrl1 };
    if ((r = st_configure(reg_write_verify, dev, seq, n)) != IBB_OK) return r;
    dev->ready = true;
    return IBB_OK;
}

__attribute__((noinline)) static bool at_full_scale(int16_t v)
{
    return v == INT16_MAX || v == INT16_MIN;
}

/* Latest sample: one 14-byte burst CTRL_REG1 .. OUT_Z_H. The control registers come back with the
 * data: if CTRL_REG1/CTRL_REG4 differ from what init wrote, the chip was reset (brown-out) or the
 * bus returns garbage (0xFF), and the sample is refused with IBB_EIO instead of being trusted. */
static int read_latest(l3gd20_t *dev, l3gd20_sample_t *out)
{
    uint8_t b[14];
    int r = reg_read(dev, REG_CTRL1, b, sizeof b);
    if (r != IBB_OK) return r;
    if (b[0] != dev->ctrl1 || b[REG_CTRL4 - REG_CTRL1] != dev->ctrl4) {
        dev->errors++;
        return IBB_EIO;
    }
    out->temp_raw = (int8_t)b[REG_OUT_TEMP - REG_CTRL1];
    for (int i = 0; i < 3; i++) {
        out->gyro_raw[i] = st_le16(&b[REG_OUT_X_L - REG_CTRL1 + 2 * i]);
        if (at_full_scale(out->gyro_raw[i])) out->flags |= L3GD20_F_CLIP;
    }
    if (b[REG_STATUS - REG_CTRL1] & STATUS_ZYXDA) out->flags |= L3GD20_F_NEW;
    return IBB_OK;
}

/* FIFO (stream mode): read the level, then every stored sample in one burst (in FIFO mode the
 * address wraps from OUT_Z_H back to OUT_X_L), and average them, rounding to nearest. */
__attribute__((noinline)) static int read_fifo(l3gd20_t *dev, l3gd20_sample_t *out)
{
    uint8_t hdr[8];
    int r = reg_read(dev, REG_CTRL1, hdr, 8); /* CTRL1..STATUS: config check and OUT_TEMP */
    if (r != IBB_OK) return r;
    if (hdr[0] != dev->ctrl1 || hdr[REG_CTRL4 - REG_CTRL1] != dev->ctrl4) {
        dev->errors++;
        return IBB_EIO;
    }
    out->temp_raw = (int8_t)hdr[REG_OUT_TEMP - REG_CTRL1];
    uint8_t src = 0;
    r = reg_read(dev, REG_FIFO_SRC, &src, 1);
    if (r != IBB_OK) return r;
    unsigned n = src & FIFO_SRC_FSS;
    if ((src & FIFO_SRC_EMPTY) || n == 0) {
        /* nothing new: report the last average again, without the NEW flag */
        for (int i = 0; i < 3; i++) out->gyro_raw[i] = dev->last_raw[i];
        return IBB_OK;
    }
    uint8_t b[6 * L3GD20_FIFO_DEPTH];
    r = reg_read(dev, REG_OUT_X_L, b, 6u * n);
    if (r != IBB_OK) return r;
    int32_t sum[3] = { 0, 0, 0 };
    for (unsigned k = 0; k < n; k++) {
        for (int i = 0; i < 3; i++) {
            int16_t v = st_le16(&b[6u * k + 2u * (unsigned)i]);
            if (at_full_scale(v)) out->flags |= L3GD20_F_CLIP;
            sum[i] += v;
        }
    }
    for (int i = 0; i < 3; i++) {
        int32_t s = sum[i], d = (int32_t)n;
        int32_t q = s >= 0 ? (s + d / 2) / d : -((-s + d / 2) / d); /* round half away from zero */
        out->gyro_raw[i] = (int16_t)q;
        dev->last_raw[i] = out->gyro_raw[i];
    }
    out->fifo_samples = (uint8_t)n;
    out->flags |= L3GD20_F_NEW;
    return IBB_OK;
}

typedef int (*read_fn)(l3gd20_t *dev, l3gd20_sample_t *out);

static int read_with(l3gd20_t *dev, l3gd20_sample_t *out, read_fn fn)
{
    if (!dev || !out) return IBB_EINVAL;
    *out = (l3gd20_sample_t){ { 0, 0, 0 }, 0, 0, 0 };
    if (!dev->ready || !dev->cfg) return IBB_EINVAL;
    int r = fn(dev, out);
    if (r != IBB_OK) {
        out->flags |= L3GD20_F_ERR;
        for (int i = 0; i < 3; i++) out->gyro_raw[i] = 0;
        out->flags &= (uint8_t)~(L3GD20_F_NEW | L3GD20_F_CLIP);
    }
    return r;
}

int l3gd20_read(l3gd20_t *dev, l3gd20_sample_t *out)
{
    return read_with(dev, out, dev && dev->cfg && dev->cfg->use_fifo ? read_fifo : read_latest);
}

int l3gd20_read_latest(l3gd20_t *dev, l3gd20_sample_t *out)
{
    return read_with(dev, out, read_latest);
}
