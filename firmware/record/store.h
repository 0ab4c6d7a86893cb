/*
 * The event-record store: an append-only journal in the flash region reserved for events
 * (hal_flash_t: pages erase to 0xFF, 16-bit programming of erased half-words only).
 *
 * Entry at an 4-byte aligned offset:
 *   header  16 B: magic "IBBR", sequence number, payload length, CRC-32 of these 12 bytes
 *   payload len B (record_encode), padded with 0xFF to a multiple of 4
 *   trailer  8 B: CRC-32 of the payload, commit word "COMT"
 * Written in that order (header, payload chunks, trailer), so a power cut at any point leaves an
 * entry that is either complete (both CRCs and the commit word right) or detectably incomplete;
 * earlier entries are never touched again (no in-place updates, no overwrites: every record is
 * locked). When the next entry does not fit, the store reports full (IBB_ENOSPC, `full`, the
 * dropped count) and keeps everything; only the guarded erase-all frees it.
 *
 * Mount (at boot, reads only): walks the entries from the region start. A valid header gives the
 * entry's extent (a torn entry is skipped); a corrupt header ends that page (the writer resumes at
 * the next page, so the walk goes on at the next page that starts with a valid header, or ends
 * there); the first all-0xFF header slot is the end of the journal. Every page from there on that
 * is not blank is marked for erase.
 *
 * Writing never stalls the epoch beyond one flash operation: store_step() does at most one
 * program of chunk_bytes (32 B = 16 half-words, ~1 ms on the F3) or one page erase per call.
 * Erases are needed only on pages that were not blank at mount; they are done ahead of time, when
 * the caller says erasing is acceptable (allow_erase: no collision in progress for a while), so a
 * record normally streams into pages erased long before. A page erase stops the F3's CPU for
 * 20-40 ms (hal/stm32f303/flash.c); the UART rings cover that.
 */
#ifndef IBB_STORE_H
#define IBB_STORE_H

#include <stdbool.h>
#include <stdint.h>

#include "hal/hal.h"
#include "record/record.h"
#include "record/record_mac.h"

#ifdef __cplusplus
extern "C" {
#endif

#define STORE_MAGIC 0x52424249u   /* "IBBR" little endian */
#define STORE_COMMIT 0x544D4F43u  /* "COMT" */
#define STORE_HDR 16u
#define STORE_TRL 8u
#define STORE_INDEX_MAX 64u
/* One encoded record waiting or being written (2,816 B). A record finished while the previous one
 * is still being written (~90 program steps, 0.45 s at 200 Hz, longer when pages must be erased)
 * waits in the recorder instead: the caller takes it only when store_can_append() is true. */
#define STORE_QUEUE 1u
#define STORE_MAX_PAGES 256u
#define STORE_ERASE_GUARD 0x45524153u /* "SARE": the erase-all token a console must pass */

typedef struct store_config {
    const hal_flash_t *flash;
    uint32_t offset, size;      /* the region inside the flash, page aligned */
    uint16_t chunk_bytes;       /* per program step (even), 32 */
    uint32_t reserve_bytes;     /* kept erased ahead of the write position when erasing is allowed */
} store_config_t;

typedef struct store_entry {
    uint32_t off, seq, len;
} store_entry_t;

typedef enum { STORE_IDLE = 0, STORE_HEADER, STORE_PAYLOAD, STORE_TRAILER, STORE_ERASE_ALL } store_state_t;

typedef struct store_status {
    uint32_t records;           /* complete records */
    uint32_t capacity_left;     /* bytes left for entries */
    bool full;                  /* a record did not fit (it was dropped, none was overwritten) */
    bool busy;                  /* a write or an erase is in progress */
    uint32_t dropped_full, dropped_queue;
    uint32_t torn, corrupt;     /* incomplete entries / corrupt headers seen at mount */
    uint32_t programs, erases, erases_in_write, errors;
    int last_err;
    uint32_t next_seq;
} store_status_t;

typedef struct store {
    store_config_t cfg;
    uint32_t page;
    bool mounted;
    store_entry_t index[STORE_INDEX_MAX];
    uint16_t n_index;
    uint32_t index_overflow;
    uint32_t head;              /* next entry offset, relative to the region */
    uint32_t next_seq;
    uint8_t dirty[STORE_MAX_PAGES / 8u]; /* pages that must be erased before programming */
    uint32_t torn, corrupt;
    bool full;
    uint32_t dropped_full, dropped_queue;
    /* queue of encoded payloads */
    uint8_t q[STORE_QUEUE][RECORD_MAX_BYTES];
    uint16_t q_len[STORE_QUEUE];
    uint32_t q_seq[STORE_QUEUE];
    uint8_t q_head, q_n, q_tries;
    /* writer */
    store_state_t state;
    uint32_t w_off, w_pos, w_ext;
    uint32_t w_crc;             /* payload CRC-32 so far: computed chunk by chunk as it is programmed */
    uint32_t erase_next;
    uint32_t programs, erases, erases_in_write, errors;
    int last_err;
    record_mac_t mac;           /* the record chain (record_mac.h); keyed by the application */
} store_t;

/* Reads the region and rebuilds the index. IBB_EINVAL for a bad configuration or region. */
int store_mount(store_t *s, const store_config_t *cfg);
/* True when store_append() would accept a record now (mounted, queue not full). */
bool store_can_append(const store_t *s);
/* Queue a record: assigns rec->seq, encodes it. IBB_ENOSPC when the queue is full (counted),
 * IBB_EINVAL when not mounted. The record reaches flash through store_step(). */
int store_append(store_t *s, ibb_record_t *rec);
/* At most one flash operation. Returns 1 if it did one, 0 if idle, or a negative error of that
 * operation (also kept in last_err; IBB_ENOSPC when a record was dropped because the store is full). */
int store_step(store_t *s, bool allow_erase);
void store_get_status(const store_t *s, store_status_t *st);
/* True when a complete record with journal sequence number seq is in the index (the first
 * STORE_INDEX_MAX records). */
bool store_has_seq(const store_t *s, uint32_t seq);
/* Nothing queued and no write or erase in progress. */
bool store_idle(const store_t *s);
/* Complete records, oldest first: 0 .. store_count()-1. */
uint32_t store_count(const store_t *s);
/* Read and check (CRC) record i into rec using buf (RECORD_MAX_BYTES) as scratch. */
int store_read(const store_t *s, uint32_t i, ibb_record_t *rec, uint8_t *buf, size_t cap);
/* Start erasing the whole region (one page per store_step). guard must be STORE_ERASE_GUARD;
 * IBB_EBUSY while a record is being written. */
int store_erase_all(store_t *s, uint32_t guard);

#ifdef __cplusplus
}
#endif
#endif
