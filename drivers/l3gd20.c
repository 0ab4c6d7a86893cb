/* L3GD20: first cut, deepened in the next commits. */
#include "drivers/l3gd20.h"

#include <stddef.h>

float l3gd20_rads_per_count(l3gd20_fs_t fs)
{
    static const float mdps[3] = { 8.75f, 17.5f, 70.0f };
    if ((unsigned)fs > L3GD20_FS_2000DPS) return 0.0f;
    return mdps[fs] * 1e-3f * 0.017453292519943295f;
}

int l3gd20_fs_from_dps(unsigned dps, l3gd20_fs_t *out)
{
    switch (dps) {
    case 250: *out = L3GD20_FS_250DPS; return IBB_OK;
    case 500: *out = L3GD20_FS_500DPS; return IBB_OK;
    case 2000: *out = L3GD20_FS_2000DPS; return IBB_OK;
    default: return IBB_EINVAL;
    }
}

int l3gd20_init(l3gd20_t *dev, const l3gd20_config_t *cfg, uint8_t *id_read)
{
    if (!dev || !cfg || !cfg->bus) return IBB_EINVAL;
    dev->cfg = cfg;
    dev->ready = false;
    dev->errors = 0;
    dev->rads_per_count = l3gd20_rads_per_count(cfg->fs);
    uint8_t tx[2] = { 0x8Fu, 0 }, rx[2] = { 0, 0 };
    int r = cfg->bus->transfer(cfg->bus->ctx, tx, rx, 2);
    if (id_read) *id_read = rx[1];
    if (r < 0) return r;
    if (rx[1] != 0xD4u) return IBB_ENODEV;
    dev->ready = true;
    return IBB_OK;
}

int l3gd20_read(l3gd20_t *dev, l3gd20_sample_t *out)
{
    if (!dev || !out || !dev->ready) return IBB_EINVAL;
    out->flags = 0;
    return IBB_OK;
}
