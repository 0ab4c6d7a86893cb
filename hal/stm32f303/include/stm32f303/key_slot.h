/*
 * The device-key slot: one flash page that holds the 32-byte device key (console `key provision`,
 * the record chain), written once. Portable: it works on any hal_flash_t with NOR semantics
 * (erased = 0xFF, programming only clears bits, even offsets and lengths, page erase), so the
 * same code runs on the STM32F303's reserved key page (hal/stm32f303/main.c) and in the host tests
 * (tests/unit/key_slot_test.cpp) on a simulated flash with power cuts.
 *
 * On-flash record, at the start of the page, little-endian:
 *   0   u32  magic 0x4B424249 ("IBBK")
 *   4   u16  layout version (1)
 *   6   u16  key length (32)
 *   8   32 B the key
 *   40  u32  CRC-32 (zlib polynomial, reflected, init and final xor 0xFFFFFFFF) of bytes 0..39
 *   44  u32  commit word 0x5AFEC0DE, programmed last, after bytes 0..43 were read back and match
 * The rest of the page stays erased.
 *
 * States: EMPTY (the whole record area reads 0xFF), VALID (magic, version, length, CRC and commit
 * word all right), INVALID (anything else: a power cut during provisioning or during an erase, a
 * damaged page). Only VALID yields a key: a half-written key is never used. key_slot_store()
 * refuses when the slot is VALID (write-once), erases an INVALID page first, and programs an
 * EMPTY one. A power cut at any point of a store leaves EMPTY or INVALID ("no key", provisioning
 * can be repeated) or VALID with the complete key; never a partial key that loads.
 */
#ifndef IBB_STM32F303_KEY_SLOT_H
#define IBB_STM32F303_KEY_SLOT_H

#include <stddef.h>
#include <stdint.h>

#include "hal/hal.h"

#ifdef __cplusplus
extern "C" {
#endif

#define KEY_SLOT_KEY_LEN 32u
#define KEY_SLOT_RECORD_LEN 48u
#define KEY_SLOT_MAGIC 0x4B424249u
#define KEY_SLOT_VERSION 1u
#define KEY_SLOT_COMMIT 0x5AFEC0DEu

typedef enum key_slot_state {
    KEY_SLOT_EMPTY = 0,
    KEY_SLOT_VALID = 1,
    KEY_SLOT_INVALID = 2,
} key_slot_state_t;

typedef struct key_slot {
    const hal_flash_t *flash;
    uint32_t offset;             /* page-aligned offset of the slot's page in flash */
} key_slot_t;

/* Attach the slot to one page of a flash. IBB_EINVAL when the flash lacks a function, the offset is
 * not page-aligned, the page is outside the flash or smaller than a record. */
int key_slot_init(key_slot_t *s, const hal_flash_t *flash, uint32_t offset);
/* Read the page and classify it (IBB_OK and *state, or the flash read's error). */
int key_slot_state(const key_slot_t *s, key_slot_state_t *state);
/* IBB_OK with the key when VALID; IBB_ENOENT when EMPTY or INVALID; a read error otherwise.
 * key is left zeroed unless IBB_OK. */
int key_slot_load(const key_slot_t *s, uint8_t key[KEY_SLOT_KEY_LEN]);
/* Write-once store: IBB_EBUSY when a valid key exists (nothing is written), IBB_EINVAL for an
 * all-0x00 or all-0xFF key; erases an INVALID page, programs record and commit word, reads back.
 * IBB_OK when the slot is VALID with this key; a flash error (IBB_EIO, IBB_ETIMEDOUT, ...)
 * otherwise, the slot then being EMPTY or INVALID. Takes one page erase (20-40 ms on the F3) when
 * the page was not erased, and 24 half-word programs. */
int key_slot_store(const key_slot_t *s, const uint8_t key[KEY_SLOT_KEY_LEN]);

/* CRC-32 as used in the record (exposed for the tests). */
uint32_t key_slot_crc32(const uint8_t *data, size_t len);

#ifdef __cplusplus
}
#endif
#endif
