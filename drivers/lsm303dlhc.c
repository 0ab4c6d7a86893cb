/*
 * LSM303DLHC accelerometer + magnetometer + temperature driver (I2C).
 *
 * Sources followed (see docs/drivers.md and the project's hardware reference):
 *  - identities: accelerometer WHO_AM_I 0x33 @ 0x0F, magnetometer 0x3C @ 0x0F as Linux IIO
 *    st_accel/st_magn treat them; the datasheet lists no magnetometer WHO_AM_I, so these are
 *    "expected, verify on the part" and a mismatch returns IBB_ENODEV with the ids read;
 *  - accelerometer sensitivity 1 / 2 / 4 / 12 mg per 12-bit LSB for +-2/4/8/16 g (Linux st_accel;
 *    ChibiOS's +-16 g figure disagrees and is not used);
 *  - magnetometer gains: +-1.3 gauss X/Y 1100, Z 980 LSB/gauss; the other rows are the
 *    datasheet's as Linux st_magn carries them (X/Y and Z kept apart: one public driver swaps
 *    the Y and Z gains, which is not repeated here);
 *  - magnetometer data: big-endian, chip order X, Z, Y, read from OUT_X_H_M 0x03 (one public driver
 *    starts at 0x04 and decodes little-endian: not repeated);
 *  - magnetometer address pointer (datasheet 5.1.3): 08 -> 03 and >= 12 -> 00, so the two
 *    temperature registers 0x31/0x32 are read with two single-byte reads, not one burst.
 */
#include "drivers/lsm303dlhc.h"

#include <stddef.h>

#include "drivers/st_mems.h"

/* Register map */
#define REG_WHO_AM_I 0x0Fu
#define REG_CTRL1_A 0x20u
#define REG_CTRL3_A 0x22u
#define REG_CTRL4_A 0x23u
#define REG_STATUS_A 0x27u
#define REG_OUT_X_L_A 0x28u
#define AUTO_INC 0x80u
#define REG_CRA_M 0x00u
#define REG_CRB_M 0x01u
#define REG_MR_M 0x02u
#define REG_OUT_X_H_M 0x03u
#define REG_SR_M 0x09u
#define REG_TEMP_H_M 0x31u
#define REG_TEMP_L_M 0x32u

#define WHO_AM_I_ACCEL 0x33u
#define WHO_AM_I_MAG 0x3Cu

#define CTRL1_XYZ_EN 0x07u
#define CTRL3_I1_DRDY1 0x10u
#define CTRL4_BDU 0x80u
#define CTRL4_HR 0x08u
#define STATUS_ZYXDA 0x08u
#define CRA_TEMP_EN 0x80u
#define MR_CONTINUOUS 0x00u
#define SR_DRDY 0x01u
#define MAG_OVERFLOW (-4096)

#define G_STANDARD 9.80665f

/* Accelerometer full scale: CTRL_REG4_A FS bits and sensitivity per 12-bit LSB (Linux st_accel). */
static const struct accel_fs_row {
    unsigned g;
    uint8_t ctrl4;
    float mg_per_lsb12;
} k_accel_fs[] = {
    [LSM303_ACCEL_FS_2G] = { 2u, 0x00u, 1.0f },
    [LSM303_ACCEL_FS_4G] = { 4u, 0x10u, 2.0f },
    [LSM303_ACCEL_FS_8G] = { 8u, 0x20u, 4.0f },
    [LSM303_ACCEL_FS_16G] = { 16u, 0x30u, 12.0f },
};

/* Accelerometer ODR (normal / high-resolution mode): CTRL_REG1_A ODR[7:4]. */
static const st_rate_bits_t k_accel_odr[] = {
    { 1u, 0x10u }, { 10u, 0x20u }, { 25u, 0x30u }, { 50u, 0x40u },
    { 100u, 0x50u }, { 200u, 0x60u }, { 400u, 0x70u }, { 1344u, 0x90u },
};

/* Magnetometer ODR in 0.1 Hz: CRA_REG_M DO[4:2]. */
static const st_rate_bits_t k_mag_odr[] = {
    { 7u, 0x00u }, { 15u, 0x04u }, { 30u, 0x08u }, { 75u, 0x0Cu },
    { 150u, 0x10u }, { 300u, 0x14u }, { 750u, 0x18u }, { 2200u, 0x1Cu },
};

/* Magnetometer gain: CRB_REG_M GN[7:5] and LSB/gauss for X/Y and for Z.
 * 1.3 gauss row: hardware reference; the others: datasheet table as Linux st_magn has it. */
static const struct mag_gain_row {
    lsm303_mag_gain_t gain;
    uint8_t crb;
    float lsb_xy, lsb_z;
} k_mag_gain[] = {
    { LSM303_MAG_GN_1_3, 0x20u, 1100.0f, 980.0f },
    { LSM303_MAG_GN_1_9, 0x40u, 855.0f, 760.0f },
    { LSM303_MAG_GN_2_5, 0x60u, 670.0f, 600.0f },
    { LSM303_MAG_GN_4_0, 0x80u, 450.0f, 400.0f },
    { LSM303_MAG_GN_4_7, 0xA0u, 400.0f, 355.0f },
    { LSM303_MAG_GN_5_6, 0xC0u, 330.0f, 295.0f },
    { LSM303_MAG_GN_8_1, 0xE0u, 230.0f, 205.0f },
};

#define N_ELEM(a) (sizeof(a) / sizeof((a)[0]))

__attribute__((noinline)) static const struct mag_gain_row *mag_gain_row(lsm303_mag_gain_t gain)
{
    for (size_t i = 0; i < N_ELEM(k_mag_gain); i++)
        if (k_mag_gain[i].gain == gain) return &k_mag_gain[i];
    return NULL;
}

float lsm303dlhc_accel_mps2_per_count(lsm303_accel_fs_t fs)
{
    if ((unsigned)fs >= N_ELEM(k_accel_fs)) return 0.0f;
    /* per count of the 16-bit left-justified register: 16 register counts per 12-bit LSB */
    return k_accel_fs[fs].mg_per_lsb12 / 16.0f * 9.80665e-3f;
}

float lsm303dlhc_accel_full_scale_mps2(lsm303_accel_fs_t fs)
{
    if ((unsigned)fs >= N_ELEM(k_accel_fs)) return 0.0f;
    return (float)k_accel_fs[fs].g * G_STANDARD;
}

void lsm303dlhc_mag_ut_per_count(lsm303_mag_gain_t gain, float out[3])
{
    const struct mag_gain_row *r = mag_gain_row(gain);
    if (!r) {
        out[0] = out[1] = out[2] = 0.0f;
        return;
    }
    out[0] = 100.0f / r->lsb_xy; /* 1 gauss = 100 uT */
    out[1] = 100.0f / r->lsb_xy;
    out[2] = 100.0f / r->lsb_z;
}

int lsm303dlhc_accel_fs_from_g(unsigned g, lsm303_accel_fs_t *out)
{
    for (size_t i = 0; i < N_ELEM(k_accel_fs); i++) {
        if (k_accel_fs[i].g == g) {
            if (out) *out = (lsm303_accel_fs_t)i;
            return IBB_OK;
        }
    }
    return IBB_EINVAL;
}

int lsm303dlhc_mag_gain_from_code(unsigned code, lsm303_mag_gain_t *out)
{
    if (code < LSM303_MAG_GN_1_3 || code > LSM303_MAG_GN_8_1) return IBB_EINVAL;
    if (out) *out = (lsm303_mag_gain_t)code;
    return IBB_OK;
}

/* ---- bus helpers: a stuck bus (IBB_ETIMEDOUT) is recovered once, and the error still returned, so
 * an epoch never spends more than one bus timeout on it; the next read finds the bus free. ---- */

static int bus_fail(lsm303dlhc_t *dev, int r)
{
    const hal_i2c_t *bus = dev->cfg->bus;
    dev->errors++;
    if (r == IBB_ETIMEDOUT && bus->recover) (void)bus->recover(bus->ctx);
    return r;
}

static int rd(lsm303dlhc_t *dev, uint8_t addr, uint8_t reg, uint8_t *buf, size_t len)
{
    const hal_i2c_t *bus = dev->cfg->bus;
    int r = bus->read(bus->ctx, addr, reg, buf, len);
    return r < 0 ? bus_fail(dev, r) : IBB_OK;
}

static int wr(lsm303dlhc_t *dev, uint8_t addr, uint8_t reg, uint8_t val)
{
    const hal_i2c_t *bus = dev->cfg->bus;
    int r = bus->write(bus->ctx, addr, reg, &val, 1);
    return r < 0 ? bus_fail(dev, r) : IBB_OK;
}

/* One of the two parts (accelerometer or magnetometer): its I2C address on the device's bus. */
typedef struct lsm_part {
    lsm303dlhc_t *dev;
    uint8_t addr;
} lsm_part_t;

/* Write one register and read it back: a configuration that did not stick is IBB_EIO. */
static int wr_verify(void *ctx, uint8_t reg, uint8_t val)
{
    const lsm_part_t *p = ctx;
    uint8_t back = 0;
    int r = wr(p->dev, p->addr, reg, val);
    if (r == IBB_OK) r = rd(p->dev, p->addr, reg, &back, 1);
    if (r == IBB_OK && back != val) {
        p->dev->errors++;
        r = IBB_EIO;
    }
    return r;
}

int lsm303dlhc_init(lsm303dlhc_t *dev, const lsm303dlhc_config_t *cfg, uint8_t id_read[2])
{
    if (id_read) id_read[0] = id_read[1] = 0;
    if (!dev || !cfg || !cfg->bus || !cfg->bus->read || !cfg->bus->write) return IBB_EINVAL;
    dev->cfg = cfg;
    dev->ready = false;
    dev->errors = 0;

    /* Validate the whole configuration before touching the chip. */
    uint8_t accel_odr, mag_odr;
    const struct mag_gain_row *gain = mag_gain_row(cfg->mag_gain);
    if ((unsigned)cfg->accel_fs >= N_ELEM(k_accel_fs) || !gain ||
        st_rate_lookup(k_accel_odr, N_ELEM(k_accel_odr), cfg->accel_odr_hz, &accel_odr) != IBB_OK ||
        st_rate_lookup(k_mag_odr, N_ELEM(k_mag_odr), cfg->mag_odr_dhz, &mag_odr) != IBB_OK)
        return IBB_EINVAL;
    dev->accel_mps2_per_count = lsm303dlhc_accel_mps2_per_count(cfg->accel_fs);
    lsm303dlhc_mag_ut_per_count(cfg->mag_gain, dev->mag_ut_per_count);

    const uint8_t ctrl1 = (uint8_t)(accel_odr | CTRL1_XYZ_EN); /* LPen = 0: normal or HR mode */
    const uint8_t ctrl4 = (uint8_t)(CTRL4_BDU | k_accel_fs[cfg->accel_fs].ctrl4 | (cfg->accel_hr ? CTRL4_HR : 0u));
    const uint8_t cra = (uint8_t)(mag_odr | (cfg->temp_enable ? CRA_TEMP_EN : 0u));
    dev->ctrl1_a = ctrl1;
    dev->ctrl4_a = ctrl4;
    dev->cra_m = cra;
    dev->crb_m = gain->crb;
    dev->accel_ready = dev->mag_ready = false;

    /* The two parts answer at two I2C addresses: each is probed and configured on its own. */
    uint8_t ida = 0, idm = 0;
    lsm_part_t accel = { dev, LSM303_ACCEL_ADDR }, mag = { dev, LSM303_MAG_ADDR };
    const st_reg_val_t accel_seq[] = { { REG_CTRL4_A, ctrl4 }, { REG_CTRL3_A, CTRL3_I1_DRDY1 }, { REG_CTRL1_A, ctrl1 } };
    const st_reg_val_t mag_seq[] = { { REG_CRA_M, cra }, { REG_CRB_M, gain->crb }, { REG_MR_M, MR_CONTINUOUS } };
    int ra = rd(dev, LSM303_ACCEL_ADDR, REG_WHO_AM_I, &ida, 1);
    if (ra == IBB_OK && ida != WHO_AM_I_ACCEL) ra = IBB_ENODEV;
    if (ra == IBB_OK) ra = st_configure(wr_verify, &accel, accel_seq, N_ELEM(accel_seq));
    dev->accel_ready = ra == IBB_OK;

    int rm = rd(dev, LSM303_MAG_ADDR, REG_WHO_AM_I, &idm, 1);
    if (rm == IBB_OK && idm != WHO_AM_I_MAG) rm = IBB_ENODEV;
    if (rm == IBB_OK) rm = st_configure(wr_verify, &mag, mag_seq, N_ELEM(mag_seq));
    dev->mag_ready = rm == IBB_OK;

    if (id_read) {
        id_read[0] = ida;
        id_read[1] = idm;
    }
    dev->ready = dev->accel_ready || dev->mag_ready;
    return ra != IBB_OK ? ra : rm;
}

static int16_t be16(const uint8_t *p)
{
    return (int16_t)(uint16_t)(((unsigned)p[0] << 8) | (unsigned)p[1]);
}

/* Signed value / 16 rounded toward minus infinity (an arithmetic shift right by 4, written so
 * that it does not rely on implementation-defined >> of negative numbers). */
static int16_t asr4(int16_t v)
{
    int32_t x = v;
    return (int16_t)((x - (x & 15)) / 16);
}

/* Accelerometer: one 7-byte burst from STATUS_REG_A (0x27 | auto-increment): status first, then
 * OUT_X_L_A .. OUT_Z_H_A little-endian (BLE = 0). With BDU set the pair of a sample is coherent. */
static int read_accel(lsm303dlhc_t *dev, lsm303dlhc_sample_t *out)
{
    uint8_t b[7];
    int r = rd(dev, LSM303_ACCEL_ADDR, (uint8_t)(REG_STATUS_A | AUTO_INC), b, sizeof b);
    if (r != IBB_OK) return r;
    /* Clip: a 12-bit value at the end of its range. In normal (10-bit) mode the largest positive
     * 12-bit value is 2044, so "at full scale" is >= 2048 - step. */
    const int32_t step = dev->cfg->accel_hr ? 1 : 4;
    for (int i = 0; i < 3; i++) {
        out->accel_raw[i] = st_le16(&b[1 + 2 * i]);
        int32_t c12 = asr4(out->accel_raw[i]);
        if (c12 >= 2048 - step || c12 <= -2048) out->flags |= LSM303_F_ACCEL_CLIP;
    }
    if (b[0] & STATUS_ZYXDA) {
        out->flags |= LSM303_F_ACCEL_NEW;
        return IBB_OK;
    }
    /* No new sample: frozen, or reset to power-down (CTRL_REG1_A 0x07) by a brown-out? */
    uint8_t c[4];
    r = rd(dev, LSM303_ACCEL_ADDR, (uint8_t)(REG_CTRL1_A | AUTO_INC), c, sizeof c);
    if (r != IBB_OK) return r;
    if (c[0] != dev->ctrl1_a || c[REG_CTRL4_A - REG_CTRL1_A] != dev->ctrl4_a) {
        dev->errors++;
        return IBB_EIO;
    }
    return IBB_OK;
}

/* Magnetometer: SR_REG_M first (DRDY), then 6 bytes from OUT_X_H_M: X, Z, Y big-endian. */
static int read_mag(lsm303dlhc_t *dev, lsm303dlhc_sample_t *out)
{
    uint8_t sr = 0, b[6];
    int r = rd(dev, LSM303_MAG_ADDR, REG_SR_M, &sr, 1);
    if (r == IBB_OK) r = rd(dev, LSM303_MAG_ADDR, REG_OUT_X_H_M, b, sizeof b);
    if (r != IBB_OK) return r;
    out->mag_raw[0] = be16(&b[0]); /* X */
    out->mag_raw[2] = be16(&b[2]); /* Z */
    out->mag_raw[1] = be16(&b[4]); /* Y */
    for (int i = 0; i < 3; i++)
        if (out->mag_raw[i] == MAG_OVERFLOW) out->flags |= LSM303_F_MAG_CLIP;
    if (sr & SR_DRDY) {
        out->flags |= LSM303_F_MAG_NEW;
        return IBB_OK;
    }
    /* No new sample: check CRA/CRB/MR still hold the configuration (reset value MR = 0x03, sleep). */
    uint8_t c[3];
    r = rd(dev, LSM303_MAG_ADDR, REG_CRA_M, c, sizeof c);
    if (r != IBB_OK) return r;
    if (c[0] != dev->cra_m || c[1] != dev->crb_m || c[2] != MR_CONTINUOUS) {
        dev->errors++;
        return IBB_EIO;
    }
    return IBB_OK;
}

/* Temperature: TEMP_OUT_H_M / TEMP_OUT_L_M as two single-byte reads (see the pointer rule above),
 * 12-bit signed, left-justified in the big-endian pair. */
static int read_temp(lsm303dlhc_t *dev, lsm303dlhc_sample_t *out)
{
    uint8_t b[2];
    int r = rd(dev, LSM303_MAG_ADDR, REG_TEMP_H_M, &b[0], 1);
    if (r == IBB_OK) r = rd(dev, LSM303_MAG_ADDR, REG_TEMP_L_M, &b[1], 1);
    if (r != IBB_OK) return r;
    out->temp_raw = asr4(be16(b));
    out->flags |= LSM303_F_TEMP_VALID;
    return IBB_OK;
}

int lsm303dlhc_read(lsm303dlhc_t *dev, lsm303dlhc_sample_t *out)
{
    if (!dev || !out) return IBB_EINVAL;
    if (!dev->ready || !dev->cfg) return IBB_EINVAL;
    *out = (lsm303dlhc_sample_t){ { 0, 0, 0 }, { 0, 0, 0 }, 0, 0 };
    /* Each part is attempted even if an earlier one failed, so one failing chip function does not
     * hide the others; the first error is returned and the failing parts are flagged. A stuck bus
     * is the exception: after it the remaining parts are not attempted in this epoch. */
    int first = IBB_OK;
    int r = dev->accel_ready ? read_accel(dev, out) : IBB_ENODEV;
    if (!dev->accel_ready) {
        out->flags |= LSM303_F_ACCEL_ERR; /* not configured at init: no bus traffic, not an error here */
    } else if (r != IBB_OK) {
        out->flags = (uint8_t)((out->flags & ~(LSM303_F_ACCEL_NEW | LSM303_F_ACCEL_CLIP)) | LSM303_F_ACCEL_ERR);
        out->accel_raw[0] = out->accel_raw[1] = out->accel_raw[2] = 0;
        first = r;
        if (r == IBB_ETIMEDOUT) {
            out->flags |= LSM303_F_MAG_ERR;
            return r;
        }
    }
    r = dev->mag_ready ? read_mag(dev, out) : IBB_ENODEV;
    if (!dev->mag_ready) {
        out->flags |= LSM303_F_MAG_ERR;
    } else if (r != IBB_OK) {
        out->flags = (uint8_t)((out->flags & ~(LSM303_F_MAG_NEW | LSM303_F_MAG_CLIP)) | LSM303_F_MAG_ERR);
        out->mag_raw[0] = out->mag_raw[1] = out->mag_raw[2] = 0;
        if (first == IBB_OK) first = r;
        if (r == IBB_ETIMEDOUT) return first;
    }
    if (dev->cfg->temp_enable && dev->mag_ready) { /* the temperature sensor is the magnetometer's */
        r = read_temp(dev, out);
        if (r != IBB_OK && first == IBB_OK) first = r;
    }
    return first;
}
