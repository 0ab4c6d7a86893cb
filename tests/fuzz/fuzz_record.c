/*
 * libFuzzer target: the event-record decoder and the flash journal reader (firmware/record).
 *
 * 1. record_decode() on the input as one payload; a record it accepts must give its JSON and summary
 *    without overrunning the buffers, and must encode again to a payload that decodes to the same
 *    bytes once more (encode(decode(x)) is a fixed point).
 * 2. The input as a flash image (16 pages of 512 B, the rest erased): store_mount() and
 *    store_read() of every indexed record; then one more record is appended and written with
 *    store_step() and the region mounted again: every record indexed before must still be there with
 *    the same sequence number, and at most the new one may have been added (the store's promise:
 *    earlier entries are never touched).
 *
 * Any crash, sanitizer report or broken property is a finding (abort()).
 */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "hal/err.h"
#include "record/record.h"
#include "record/store.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

#define PAGE 512u
#define PAGES 16u
#define FLASH_BYTES (PAGE * PAGES)

static uint8_t g_flash[FLASH_BYTES];

static int f_read(void *ctx, uint32_t off, uint8_t *buf, size_t len)
{
    (void)ctx;
    if (off > FLASH_BYTES || len > FLASH_BYTES - off) {
        abort(); /* the store read outside its region */
    }
    memcpy(buf, g_flash + off, len);
    return IBB_OK;
}

static int f_program(void *ctx, uint32_t off, const uint8_t *buf, size_t len)
{
    (void)ctx;
    if (off > FLASH_BYTES || len > FLASH_BYTES - off || (off & 1u) != 0u || (len & 1u) != 0u) {
        abort(); /* outside the region, or not half-word programming */
    }
    for (size_t i = 0; i < len; i += 2u) {
        if (g_flash[off + i] != 0xFFu || g_flash[off + i + 1u] != 0xFFu) {
            return IBB_EIO; /* programming a half-word that is not erased fails, as on the F3 */
        }
    }
    memcpy(g_flash + off, buf, len);
    return IBB_OK;
}

static int f_erase(void *ctx, uint32_t off)
{
    (void)ctx;
    if (off % PAGE != 0u || off >= FLASH_BYTES) {
        abort();
    }
    memset(g_flash + off, 0xFF, PAGE);
    return IBB_OK;
}

static const hal_flash_t g_hal_flash = {f_read, f_program, f_erase, PAGE, FLASH_BYTES, NULL};

static store_t g_store, g_store2;
static ibb_record_t g_rec, g_rec2;
static uint8_t g_buf[RECORD_MAX_BYTES], g_buf2[RECORD_MAX_BYTES];
static char g_json[16384];

static void check_decoded(const ibb_record_t *r)
{
    if (r->raw_n > RECORD_RAW_MAX || r->raw_pre > r->raw_n || r->pre_n > RECORD_PRE_N ||
        r->fw_version[sizeof(r->fw_version) - 1u] != '\0') {
        abort();
    }
    const int nj = record_to_json(r, g_json, sizeof(g_json));
    if (nj >= 0 && ((size_t)nj >= sizeof(g_json) || g_json[nj] != '\0')) {
        abort();
    }
    char line[256];
    const int ns = record_summary(r, line, sizeof(line));
    if (ns >= 0 && ((size_t)ns >= sizeof(line) || line[ns] != '\0')) {
        abort();
    }
}

static void decode_payload(const uint8_t *data, size_t size)
{
    if (record_decode(data, size, &g_rec) != IBB_OK) {
        return;
    }
    check_decoded(&g_rec);
    const int n1 = record_encode(&g_rec, g_buf, sizeof(g_buf));
    if (n1 < 0) {
        abort(); /* a record the decoder accepted must encode */
    }
    if (record_decode(g_buf, (size_t)n1, &g_rec2) != IBB_OK) {
        abort();
    }
    const int n2 = record_encode(&g_rec2, g_buf2, sizeof(g_buf2));
    if (n2 != n1 || memcmp(g_buf, g_buf2, (size_t)n1) != 0) {
        abort();
    }
}

static void journal(const uint8_t *data, size_t size)
{
    memset(g_flash, 0xFF, sizeof(g_flash));
    memcpy(g_flash, data, size < sizeof(g_flash) ? size : sizeof(g_flash));
    const store_config_t cfg = {&g_hal_flash, 0u, FLASH_BYTES, 32u, RECORD_MAX_BYTES + STORE_HDR + STORE_TRL};
    if (store_mount(&g_store, &cfg) != IBB_OK) {
        abort(); /* any image of a valid region mounts (damage is counted, not fatal) */
    }
    const uint32_t n = store_count(&g_store);
    if (n > STORE_INDEX_MAX) {
        abort();
    }
    for (uint32_t i = 0; i < n; i++) {
        if (store_read(&g_store, i, &g_rec, g_buf, sizeof(g_buf)) == IBB_OK) {
            check_decoded(&g_rec);
        }
    }
    /* Append a small record and let the writer finish (or give up). */
    memset(&g_rec, 0, sizeof(g_rec));
    g_rec.event_no = 1;
    g_rec.raw_n = 2;
    strcpy(g_rec.fw_version, "fuzz");
    (void)store_append(&g_store, &g_rec);
    for (int k = 0; k < 4000 && store_step(&g_store, true) != 0; k++) {
    }
    if (store_mount(&g_store2, &cfg) != IBB_OK) {
        abort();
    }
    const uint32_t n2 = store_count(&g_store2);
    if (n < STORE_INDEX_MAX && (n2 < n || n2 > n + 1u)) {
        abort(); /* a record disappeared, or more than the one written appeared */
    }
    for (uint32_t i = 0; i < n && i < n2; i++) {
        if (g_store2.index[i].seq != g_store.index[i].seq || g_store2.index[i].off != g_store.index[i].off) {
            abort(); /* an earlier record changed */
        }
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    decode_payload(data, size);
    journal(data, size);
    return 0;
}
