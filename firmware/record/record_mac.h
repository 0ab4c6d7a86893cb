/*
 * Tamper-evident event records: a chain of HMAC-SHA256 tags (docs/security.md, "Record chain").
 *
 * With a device key set, every record the store writes carries a 32-byte tag as the last bytes of
 * its payload, and its format byte (the first payload byte) says RECORD_FORMAT_MAC (4) instead of
 * RECORD_FORMAT (3) (format 2 instead of 1 for records of older firmware):
 *
 *     payload = content || tag          content: record_encode()'s bytes with byte 0 = RECORD_FORMAT_MAC
 *     tag     = HMAC-SHA256(device key, content || previous tag)
 *
 * "previous tag" is the tag of the last complete record in the journal when this one is written;
 * 32 zero bytes when the journal holds no complete record (a new or erased store) or when that last
 * record carries no tag (format 1, written before a key was provisioned). Without a key the store
 * writes format 1 records as before. record_decode() reads both formats (it ignores the tag);
 * tools/ibb-verify checks the chain of a store image against the key.
 *
 * Cost in the epoch: the HMAC runs incrementally as the store programs the payload (store_step),
 * on the bytes of that step only, plus one flash read of the previous tag when a record starts;
 * no pass over the whole record at once. RAM: the key, the running HMAC and the previous tag in
 * store_t (about 300 B).
 */
#ifndef IBB_RECORD_MAC_H
#define IBB_RECORD_MAC_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "console/sha256.h"

#ifdef __cplusplus
extern "C" {
#endif

#define RECORD_MAC_LEN 32u

struct store;

typedef struct record_mac {
    bool keyed;
    uint8_t key[RECORD_MAC_LEN];
    /* the record being written */
    hmac_sha256_t h;
    uint8_t prev[RECORD_MAC_LEN];
    uint32_t content_len;        /* payload bytes before the tag; 0: this payload has no tag */
    uint32_t fed;                /* content bytes fed to the HMAC so far */
} record_mac_t;

/* Key the chain (the device key of `key provision`). Records queued from now on carry a tag. */
void record_mac_set_key(record_mac_t *m, const uint8_t key[RECORD_MAC_LEN]);
/* Forget the key (wiped). */
void record_mac_clear(record_mac_t *m);
/* store_append, after record_encode() wrote n bytes into buf (cap bytes): keyed, it marks the record
 * RECORD_FORMAT_MAC and reserves the tag's room; returns the payload length (n + RECORD_MAC_LEN),
 * or IBB_ENOSPC. Not keyed: returns n unchanged. */
int record_mac_reserve(const record_mac_t *m, uint8_t *buf, size_t n, size_t cap);
/* store_step, when the payload of a queued record (buf, len bytes) starts: takes the previous tag
 * from the journal (the last complete record of s) and starts the HMAC. IBB_OK or a flash error. */
int record_mac_begin(record_mac_t *m, const struct store *s, const uint8_t *buf, uint32_t len);
/* store_step, before programming payload bytes [pos, pos + n) of buf: feeds the content bytes of that
 * span; when the span reaches the tag, finishes the HMAC and writes the tag into buf. */
void record_mac_chunk(record_mac_t *m, uint8_t *buf, uint32_t pos, uint32_t n);

#ifdef __cplusplus
}
#endif
#endif
