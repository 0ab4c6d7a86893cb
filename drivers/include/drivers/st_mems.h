/*
 * What the two ST MEMS drivers share (drivers/lsm303dlhc.c, drivers/l3gd20.c): a rate table that
 * maps an output data rate to its register bits, the little-endian pair of an output register, and
 * the configuration written register by register, each one read back (a value that did not take
 * is IBB_EIO). The buses differ (I2C with two addresses, SPI), so each driver passes its own
 * write-and-read-back function.
 */
#ifndef IBB_DRIVERS_ST_MEMS_H
#define IBB_DRIVERS_ST_MEMS_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef struct st_rate_bits {
    uint16_t rate;  /* in the driver's unit (Hz, 0.1 Hz) */
    uint8_t bits;   /* the register field, in place */
} st_rate_bits_t;

/* The bits of `rate` in the table: IBB_OK, or IBB_EINVAL for a rate the table does not have. */
int st_rate_lookup(const st_rate_bits_t *table, size_t n, uint16_t rate, uint8_t *bits);

/* Little-endian signed pair (low byte first, as BLE = 0 gives). */
int16_t st_le16(const uint8_t *p);

typedef struct st_reg_val {
    uint8_t reg, val;
} st_reg_val_t;

/* Write one register and read it back; IBB_EIO if it did not take the value. */
typedef int (*st_write_verify_fn)(void *ctx, uint8_t reg, uint8_t val);

/* Write the sequence in order; stops at, and returns, the first error. */
int st_configure(st_write_verify_fn write_verify, void *ctx, const st_reg_val_t *seq, size_t n);

#ifdef __cplusplus
}
#endif
#endif
