/*
 * SHA-256 (FIPS 180-4) and HMAC-SHA256 (RFC 2104), fixed-size state, no heap.
 * Used by the console's challenge-response (console_auth.c); small enough for any other part of
 * the firmware that needs a keyed digest. Checked against the FIPS 180-4 and RFC 4231 vectors and
 * against Python's hashlib/hmac (tests/unit/console_sha256_test.cpp).
 */
#ifndef IBB_CONSOLE_SHA256_H
#define IBB_CONSOLE_SHA256_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define SHA256_DIGEST_LEN 32u
#define SHA256_BLOCK_LEN 64u

typedef struct sha256_ctx {
    uint32_t h[8];
    uint64_t total;                 /* bytes hashed so far */
    uint8_t block[SHA256_BLOCK_LEN];
    uint8_t fill;                   /* bytes waiting in block[] */
} sha256_t;

void sha256_init(sha256_t *s);
void sha256_update(sha256_t *s, const uint8_t *data, size_t len);
void sha256_final(sha256_t *s, uint8_t digest[SHA256_DIGEST_LEN]);
void sha256(const uint8_t *data, size_t len, uint8_t digest[SHA256_DIGEST_LEN]);

typedef struct hmac_sha256_ctx {
    sha256_t inner, outer;
} hmac_sha256_t;

/* Any key length (keys longer than a block are hashed first, as RFC 2104 says). */
void hmac_sha256_init(hmac_sha256_t *m, const uint8_t *key, size_t key_len);
void hmac_sha256_update(hmac_sha256_t *m, const uint8_t *data, size_t len);
void hmac_sha256_final(hmac_sha256_t *m, uint8_t mac[SHA256_DIGEST_LEN]);
void hmac_sha256(const uint8_t *key, size_t key_len, const uint8_t *data, size_t len,
                 uint8_t mac[SHA256_DIGEST_LEN]);

/* Compare n bytes in time independent of where they differ. Returns 1 when equal. */
int ct_equal(const uint8_t *a, const uint8_t *b, size_t n);
/* Overwrite n bytes with zeros in a way the compiler does not drop. */
void secure_zero(void *p, size_t n);

#ifdef __cplusplus
}
#endif
#endif
