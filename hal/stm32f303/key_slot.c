/*
 * The write-once device-key slot (key_slot.h has the layout and the states). No hardware access:
 * only the hal_flash_t it is given, so the host tests run it on a simulated NOR flash.
 */
#include "stm32f303/key_slot.h"

#include <stdbool.h>
#include <string.h>

#include "hal/err.h"

#define OFF_KEY 8u
#define OFF_CRC 40u
#define OFF_COMMIT 44u

static void wipe(void *p, size_t n)
{
    volatile uint8_t *b = p;
    for (size_t i = 0; i < n; i++) {
        b[i] = 0u;
    }
}

static void put_u32(uint8_t *p, uint32_t v)
{
    for (unsigned i = 0; i < 4u; i++) {
        p[i] = (uint8_t)(v >> (8u * i));
    }
}

static uint32_t get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

uint32_t key_slot_crc32(const uint8_t *data, size_t len)
{
    /* Bitwise, no table: 48 bytes once per boot and per provisioning do not need one. */
    uint32_t crc = 0xFFFFFFFFu;
    for (size_t i = 0; i < len; i++) {
        crc ^= data[i];
        for (unsigned b = 0; b < 8u; b++) {
            crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
        }
    }
    return crc ^ 0xFFFFFFFFu;
}

int key_slot_init(key_slot_t *s, const hal_flash_t *flash, uint32_t offset)
{
    if (s == NULL || flash == NULL || flash->read == NULL || flash->program == NULL || flash->erase_page == NULL ||
        flash->page_size < KEY_SLOT_RECORD_LEN || offset % flash->page_size != 0u || offset > flash->size ||
        flash->size - offset < flash->page_size) {
        return IBB_EINVAL;
    }
    s->flash = flash;
    s->offset = offset;
    return IBB_OK;
}

static key_slot_state_t classify(const uint8_t r[KEY_SLOT_RECORD_LEN])
{
    bool erased = true;
    for (size_t i = 0; i < KEY_SLOT_RECORD_LEN; i++) {
        erased = erased && r[i] == 0xFFu;
    }
    if (erased) {
        return KEY_SLOT_EMPTY;
    }
    if (get_u32(r) != KEY_SLOT_MAGIC || (r[4] | (r[5] << 8)) != (int)KEY_SLOT_VERSION ||
        (r[6] | (r[7] << 8)) != (int)KEY_SLOT_KEY_LEN || get_u32(r + OFF_COMMIT) != KEY_SLOT_COMMIT ||
        get_u32(r + OFF_CRC) != key_slot_crc32(r, OFF_CRC)) {
        return KEY_SLOT_INVALID;
    }
    return KEY_SLOT_VALID;
}

static int read_record(const key_slot_t *s, uint8_t r[KEY_SLOT_RECORD_LEN], key_slot_state_t *state)
{
    if (s == NULL || s->flash == NULL) {
        return IBB_EINVAL;
    }
    const int rc = s->flash->read(s->flash->ctx, s->offset, r, KEY_SLOT_RECORD_LEN);
    if (rc != IBB_OK) {
        return rc;
    }
    *state = classify(r);
    return IBB_OK;
}

int key_slot_state(const key_slot_t *s, key_slot_state_t *state)
{
    uint8_t r[KEY_SLOT_RECORD_LEN];
    key_slot_state_t st = KEY_SLOT_INVALID;
    const int rc = state == NULL ? IBB_EINVAL : read_record(s, r, &st);
    wipe(r, sizeof(r));
    if (rc == IBB_OK) {
        *state = st;
    }
    return rc;
}

int key_slot_load(const key_slot_t *s, uint8_t key[KEY_SLOT_KEY_LEN])
{
    if (key == NULL) {
        return IBB_EINVAL;
    }
    wipe(key, KEY_SLOT_KEY_LEN);
    uint8_t r[KEY_SLOT_RECORD_LEN];
    key_slot_state_t st = KEY_SLOT_INVALID;
    int rc = read_record(s, r, &st);
    if (rc == IBB_OK) {
        if (st == KEY_SLOT_VALID) {
            memcpy(key, r + OFF_KEY, KEY_SLOT_KEY_LEN);
        } else {
            rc = IBB_ENOENT;
        }
    }
    wipe(r, sizeof(r));
    return rc;
}

int key_slot_store(const key_slot_t *s, const uint8_t key[KEY_SLOT_KEY_LEN])
{
    if (key == NULL) {
        return IBB_EINVAL;
    }
    bool all00 = true, allff = true;
    for (size_t i = 0; i < KEY_SLOT_KEY_LEN; i++) {
        all00 = all00 && key[i] == 0x00u;
        allff = allff && key[i] == 0xFFu;
    }
    if (all00 || allff) {
        return IBB_EINVAL;
    }
    uint8_t r[KEY_SLOT_RECORD_LEN];
    key_slot_state_t st = KEY_SLOT_INVALID;
    int rc = read_record(s, r, &st);
    if (rc == IBB_OK && st == KEY_SLOT_VALID) {
        rc = IBB_EBUSY; /* write-once: an existing key is never replaced */
    }
    if (rc == IBB_OK && st == KEY_SLOT_INVALID) {
        /* Left by a cut provisioning or a damaged page: it holds no usable key, start over. */
        rc = s->flash->erase_page(s->flash->ctx, s->offset);
        if (rc == IBB_OK) {
            rc = read_record(s, r, &st);
            if (rc == IBB_OK && st != KEY_SLOT_EMPTY) {
                rc = IBB_EIO;
            }
        }
    }
    if (rc == IBB_OK) {
        put_u32(r, KEY_SLOT_MAGIC);
        r[4] = (uint8_t)KEY_SLOT_VERSION;
        r[5] = 0u;
        r[6] = (uint8_t)KEY_SLOT_KEY_LEN;
        r[7] = 0u;
        memcpy(r + OFF_KEY, key, KEY_SLOT_KEY_LEN);
        put_u32(r + OFF_CRC, key_slot_crc32(r, OFF_CRC));
        /* Everything but the commit word first; the commit word only once that reads back. */
        rc = s->flash->program(s->flash->ctx, s->offset, r, OFF_COMMIT);
    }
    if (rc == IBB_OK) {
        uint8_t back[OFF_COMMIT];
        rc = s->flash->read(s->flash->ctx, s->offset, back, sizeof(back));
        if (rc == IBB_OK && memcmp(back, r, sizeof(back)) != 0) {
            rc = IBB_EIO;
        }
        wipe(back, sizeof(back));
    }
    if (rc == IBB_OK) {
        uint8_t commit[4];
        put_u32(commit, KEY_SLOT_COMMIT);
        rc = s->flash->program(s->flash->ctx, s->offset + OFF_COMMIT, commit, sizeof(commit));
    }
    if (rc == IBB_OK) {
        rc = read_record(s, r, &st);
        if (rc == IBB_OK && (st != KEY_SLOT_VALID || memcmp(r + OFF_KEY, key, KEY_SLOT_KEY_LEN) != 0)) {
            rc = IBB_EIO;
        }
    }
    wipe(r, sizeof(r));
    return rc;
}
