/* Helpers shared by the ST MEMS drivers: see drivers/include/drivers/st_mems.h. */
#include "drivers/st_mems.h"

#include "hal/err.h"

int st_rate_lookup(const st_rate_bits_t *table, size_t n, uint16_t rate, uint8_t *bits)
{
    for (size_t i = 0; i < n; i++) {
        if (table[i].rate == rate) {
            *bits = table[i].bits;
            return IBB_OK;
        }
    }
    return IBB_EINVAL;
}

int16_t st_le16(const uint8_t *p)
{
    return (int16_t)(uint16_t)((unsigned)p[0] | ((unsigned)p[1] << 8));
}

int st_configure(st_write_verify_fn write_verify, void *ctx, const st_reg_val_t *seq, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        const int r = write_verify(ctx, seq[i].reg, seq[i].val);
        if (r != IBB_OK) return r;
    }
    return IBB_OK;
}
