/*
 * Calibration in flash: two slots (one flash page each, the last two pages of the board's flash
 * by default: app.c keeps the event store out of them), each holding one versioned, CRC-protected
 * record. A save goes to the slot that does not hold the newest valid record and writes, in
 * order: erase the page, program the body, program the CRC-32 last. A power cut at any point
 * therefore leaves the previous record intact and the new one either complete or detectably
 * incomplete (its CRC missing or wrong), so loading returns the previous parameters.
 *
 * Slot layout (little endian):
 *   0  magic "IBBC"      4  version u16 (2; 1 still read)      6  payload length u16      8  sequence u32
 *   12 payload (CALIB_STORE_PAYLOAD bytes, calib_record_t's fields in order, no padding: the struct's own bytes on the little-endian targets, checked at compile time; version 1:
 *      CALIB_STORE_PAYLOAD_V1 bytes, the first 176 of version 2's, same offsets)
 *   12 + len  CRC-32 (ibb_crc32, zlib) of bytes 0 .. 12 + len - 1
 * Payload offsets (docs/calibration.md has the table): 0 cal_id, 4 accel, 40 gyro, 76 mag (each
 * SF[3] M[3] B[3] float32), 112 accel_sigma[9], 148 gyro_bias_sigma[3], 160 rms_before, 164
 * rms_after, 168 gravity, 172 poses u16, 174 flags u16 | version 2: 176 mag_sigma[9], 212
 * mag_rms_before_ut, 216 mag_rms_after_ut, 220 mag_field_ut, 224 gyro_sm_sigma[6], 248
 * gyro_rot_rms_before_rad, 252 gyro_rot_rms_after_rad, 256 mag_poses u16, 258 gyro_segments u16.
 * A version 1 record loads with the version 2 fields "not available" (calib_record_init: NaN
 * statistics, zero counts, CALIB_REC_GYRO_SM clear).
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
#define CALIB_STORE_VERSION 2u
#define CALIB_STORE_HDR 12u
#define CALIB_STORE_PAYLOAD 260u      /* version 2 */
#define CALIB_STORE_PAYLOAD_V1 176u   /* version 1 (still loaded) */
#define CALIB_STORE_CHUNK 32u         /* bytes per program step */

typedef struct calib_record {
    uint32_t cal_id;                  /* written into the native log header */
    ibb_triad_cal_t accel, gyro, mag;
    /* Statistics of the parameters in use: NaN (counts 0) where not available (never estimated,
     * or a version 1 record's version 2 fields). */
    float accel_sigma[9];             /* standard deviations of zeta (SF, M rad, B m/s^2) */
    float gyro_bias_sigma[3];         /* rad/s */
    float rms_before, rms_after;      /* accelerometer norm error, m/s^2 */
    float gravity;                    /* reference used, m/s^2 */
    uint16_t poses;                   /* orientations used (accelerometer) */
    uint16_t flags;                   /* CALIB_REC_* */
    /* version 2 */
    float mag_sigma[9];               /* standard deviations of the mag zeta (SF, M rad, B uT) */
    float mag_rms_before_ut, mag_rms_after_ut; /* magnetometer norm error |f| - F */
    float mag_field_ut;               /* field magnitude F used */
    float gyro_sm_sigma[6];           /* sx sy sz (SF - 1), Mx My Mz (rad): gyro_fit_t.sigma */
    float gyro_rot_rms_before_rad, gyro_rot_rms_after_rad; /* direction error over the turns */
    uint16_t mag_poses;               /* orientations used (magnetometer) */
    uint16_t gyro_segments;           /* turns used by the scale/misalignment fit */
} calib_record_t;

#define CALIB_REC_ACCEL 0x0001u       /* accel parameters estimated (not identity) */
#define CALIB_REC_GYRO_BIAS 0x0002u
#define CALIB_REC_MAG 0x0004u
#define CALIB_REC_GYRO_SM 0x0008u     /* gyro scale/misalignment estimated and applied (version 2) */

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

/* Nothing known: identity triads, cal_id 0, every statistic NaN, counts and flags 0. */
void calib_record_init(calib_record_t *r);

/* Serialisation, exposed for tests. encode writes version 2 (CALIB_STORE_PAYLOAD bytes); decode
 * reads version 2 or version 1 (CALIB_STORE_PAYLOAD_V1 bytes; the rest as calib_record_init). */
void calib_record_encode(const calib_record_t *r, uint8_t *out);
void calib_record_decode(const uint8_t *in, uint16_t version, calib_record_t *r);

#ifdef __cplusplus
}
#endif
#endif
