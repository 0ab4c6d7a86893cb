/* LSM303DLHC: first cut, deepened in the next commits. */
#include "drivers/lsm303dlhc.h"

#include <stddef.h>

static const float k_mg[4] = { 1.0f, 2.0f, 4.0f, 12.0f };

float lsm303dlhc_accel_mps2_per_count(lsm303_accel_fs_t fs)
{
    if ((unsigned)fs > LSM303_ACCEL_FS_16G) return 0.0f;
    return k_mg[fs] / 16.0f * 9.80665e-3f;
}

float lsm303dlhc_accel_full_scale_mps2(lsm303_accel_fs_t fs)
{
    static const float g[4] = { 2.0f, 4.0f, 8.0f, 16.0f };
    if ((unsigned)fs > LSM303_ACCEL_FS_16G) return 0.0f;
    return g[fs] * 9.80665f;
}

void lsm303dlhc_mag_ut_per_count(lsm303_mag_gain_t gain, float out[3])
{
    (void)gain;
    out[0] = out[1] = 100.0f / 1100.0f;
    out[2] = 100.0f / 980.0f;
}

int lsm303dlhc_accel_fs_from_g(unsigned g, lsm303_accel_fs_t *out)
{
    switch (g) {
    case 2: *out = LSM303_ACCEL_FS_2G; return IBB_OK;
    case 4: *out = LSM303_ACCEL_FS_4G; return IBB_OK;
    case 8: *out = LSM303_ACCEL_FS_8G; return IBB_OK;
    case 16: *out = LSM303_ACCEL_FS_16G; return IBB_OK;
    default: return IBB_EINVAL;
    }
}

int lsm303dlhc_init(lsm303dlhc_t *dev, const lsm303dlhc_config_t *cfg, uint8_t id_read[2])
{
    if (!dev || !cfg || !cfg->bus) return IBB_EINVAL;
    dev->cfg = cfg;
    dev->ready = false;
    dev->errors = 0;
    dev->accel_mps2_per_count = lsm303dlhc_accel_mps2_per_count(cfg->accel_fs);
    lsm303dlhc_mag_ut_per_count(cfg->mag_gain, dev->mag_ut_per_count);
    uint8_t ida = 0, idm = 0;
    int r = cfg->bus->read(cfg->bus->ctx, LSM303_ACCEL_ADDR, 0x0F, &ida, 1);
    if (r >= 0) r = cfg->bus->read(cfg->bus->ctx, LSM303_MAG_ADDR, 0x0F, &idm, 1);
    if (id_read) { id_read[0] = ida; id_read[1] = idm; }
    if (r < 0) return r;
    if (ida != 0x33u || idm != 0x3Cu) return IBB_ENODEV;
    dev->ready = true;
    return IBB_OK;
}

int lsm303dlhc_read(lsm303dlhc_t *dev, lsm303dlhc_sample_t *out)
{
    if (!dev || !out || !dev->ready) return IBB_EINVAL;
    out->flags = 0;
    return IBB_OK;
}
