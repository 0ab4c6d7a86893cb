/*
 * Calibration in flash: two slots (one flash page each, the last two pages of the board's flash
 * by default: app.c keeps the event store out of them), each holding one versioned, CRC-protected
 * record. A save goes to the slot that does not hold the newest valid record and writes, in
 * order: erase the page, program the body, program the CRC-32 last. A power cut at any point
 * therefore leaves the previous record intact and the new one either complete or detectably
 * incomplete (its CRC missing or wrong), so loading returns the previous parameters.
 *
 * Slot layout (little endian):
 *   0  magic "IBBC"      4  version u16 (1)      6  payload length u16      8  sequence u32
 *   12 payload (CALIB_STORE_PAYLOAD bytes, calib_record_t serialised field by field)
 *   12 + len  CRC-32 (ibb_crc32, zlib) of bytes 0 .. 12 + len - 1
 * The newest valid record is the one with the larger sequence (serial-number arithmetic).
 *
 * Saving never blocks the epoch for more than one flash operation when driven step by step
 * (calib_store_save_begin + one calib_store_save_step per epoch, as the event store does);
 * calib_store_save() runs the steps back to back for tools and tests. Loading only reads.
 */
#ifndef IBB_CALIB_STORE_H
#define IBB_CALIB_STORE_H

#include <stdbool.h>
#include <stdint.h>

#include "hal/hal.h"
#include "log/ibb_log.h"

#ifdef __cplusplus
extern "C" {
#endif

#define CALIB_STORE_MAGIC 0x43424249u /* "IBBC" */
#define CALIB_STORE_VERSION 1u
#define CALIB_STORE_HDR 12u
#define CALIB_STORE_PAYLOAD 176u
#define CALIB_STORE_CHUNK 32u         /* bytes per program step */

typedef struct calib_record {
    uint32_t cal_id;                  /* written into the native log header */
    ibb_triad_cal_t accel, gyro, mag;
    float accel_sigma[9];             /* standard deviations of zeta (SF, M, B) */
    float gyro_bias_sigma[3];
    float rms_before, rms_after;      /* accelerometer norm error, m/s^2 */
    float gravity;                    /* reference used, m/s^2 */
    uint16_t poses;                   /* orientations used */
    uint16_t flags;                   /* CALIB_REC_* */
} calib_record_t;

#define CALIB_REC_ACCEL 0x0001u       /* accel parameters estimated (not identity) */
#define CALIB_REC_GYRO_BIAS 0x0002u
#define CALIB_REC_MAG 0x0004u

typedef struct calib_store_writer {
    const hal_flash_t *flash;
    uint32_t offset;                  /* of the slot being written */
    uint8_t image[CALIB_STORE_HDR + CALIB_STORE_PAYLOAD + 4u];
    uint16_t done;                    /* bytes programmed so far; body first, CRC last */
    bool erased, active;
    int slot;
} calib_store_save_t;

/* Offset of slot 0 for a board's flash (slot 1 follows one page later): the last two pages. */
uint32_t calib_store_default_offset(const hal_flash_t *f);

/* Newest valid record of the two slots at offset. 0 (slot_out, seq_out may be NULL), IBB_ENOENT
 * when neither slot holds a valid record, IBB_EINVAL for a flash without the functions or pages
 * too small, or a read error. */
int calib_store_load(const hal_flash_t *f, uint32_t offset, calib_record_t *out, int *slot_out, uint32_t *seq_out);

/* Start a save of rec (validated with calib_check: IBB_EINVAL if implausible). */
int calib_store_save_begin(calib_store_save_t *s, const hal_flash_t *f, uint32_t offset, const calib_record_t *rec);
/* One flash operation: returns 1 while more steps remain, 0 when the record is complete, or a
 * negative error (the save is abandoned; the previous record stays valid). */
int calib_store_save_step(calib_store_save_t *s);
/* All steps at once (blocking: tools and tests, or a console with the epoch loop paused). */
int calib_store_save(const hal_flash_t *f, uint32_t offset, const calib_record_t *rec);

/* Serialisation, exposed for tests (out: CALIB_STORE_PAYLOAD bytes). */
void calib_record_encode(const calib_record_t *r, uint8_t *out);
void calib_record_decode(const uint8_t *in, calib_record_t *r);

#ifdef __cplusplus
}
#endif
#endif
