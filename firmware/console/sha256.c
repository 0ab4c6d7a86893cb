/* SHA-256 and HMAC-SHA256, written from FIPS 180-4 sections 4.1.2, 4.2.2, 5.3.3, 6.2 and RFC 2104. */
#include "console/sha256.h"

#include <string.h>

static const uint32_t k_round[64] = {
    0x428a2f98u, 0x71374491u, 0xb5c0fbcfu, 0xe9b5dba5u, 0x3956c25bu, 0x59f111f1u, 0x923f82a4u, 0xab1c5ed5u,
    0xd807aa98u, 0x12835b01u, 0x243185beu, 0x550c7dc3u, 0x72be5d74u, 0x80deb1feu, 0x9bdc06a7u, 0xc19bf174u,
    0xe49b69c1u, 0xefbe4786u, 0x0fc19dc6u, 0x240ca1ccu, 0x2de92c6fu, 0x4a7484aau, 0x5cb0a9dcu, 0x76f988dau,
    0x983e5152u, 0xa831c66du, 0xb00327c8u, 0xbf597fc7u, 0xc6e00bf3u, 0xd5a79147u, 0x06ca6351u, 0x14292967u,
    0x27b70a85u, 0x2e1b2138u, 0x4d2c6dfcu, 0x53380d13u, 0x650a7354u, 0x766a0abbu, 0x81c2c92eu, 0x92722c85u,
    0xa2bfe8a1u, 0xa81a664bu, 0xc24b8b70u, 0xc76c51a3u, 0xd192e819u, 0xd6990624u, 0xf40e3585u, 0x106aa070u,
    0x19a4c116u, 0x1e376c08u, 0x2748774cu, 0x34b0bcb5u, 0x391c0cb3u, 0x4ed8aa4au, 0x5b9cca4fu, 0x682e6ff3u,
    0x748f82eeu, 0x78a5636fu, 0x84c87814u, 0x8cc70208u, 0x90befffau, 0xa4506cebu, 0xbef9a3f7u, 0xc67178f2u,
};

static uint32_t rotr(uint32_t x, unsigned n)
{
    return (x >> n) | (x << (32u - n));
}

static void compress(uint32_t h[8], const uint8_t p[64])
{
    uint32_t w[64];
    for (unsigned t = 0; t < 16u; t++) {
        w[t] = ((uint32_t)p[4u * t] << 24) | ((uint32_t)p[4u * t + 1u] << 16) | ((uint32_t)p[4u * t + 2u] << 8) |
               (uint32_t)p[4u * t + 3u];
    }
    for (unsigned t = 16; t < 64u; t++) {
        const uint32_t s0 = rotr(w[t - 15u], 7) ^ rotr(w[t - 15u], 18) ^ (w[t - 15u] >> 3);
        const uint32_t s1 = rotr(w[t - 2u], 17) ^ rotr(w[t - 2u], 19) ^ (w[t - 2u] >> 10);
        w[t] = w[t - 16u] + s0 + w[t - 7u] + s1;
    }
    uint32_t a = h[0], b = h[1], c = h[2], d = h[3], e = h[4], f = h[5], g = h[6], hh = h[7];
    for (unsigned t = 0; t < 64u; t++) {
        const uint32_t S1 = rotr(e, 6) ^ rotr(e, 11) ^ rotr(e, 25);
        const uint32_t ch = (e & f) ^ (~e & g);
        const uint32_t t1 = hh + S1 + ch + k_round[t] + w[t];
        const uint32_t S0 = rotr(a, 2) ^ rotr(a, 13) ^ rotr(a, 22);
        const uint32_t maj = (a & b) ^ (a & c) ^ (b & c);
        const uint32_t t2 = S0 + maj;
        hh = g;
        g = f;
        f = e;
        e = d + t1;
        d = c;
        c = b;
        b = a;
        a = t1 + t2;
    }
    h[0] += a;
    h[1] += b;
    h[2] += c;
    h[3] += d;
    h[4] += e;
    h[5] += f;
    h[6] += g;
    h[7] += hh;
}

void sha256_init(sha256_t *s)
{
    static const uint32_t iv[8] = {0x6a09e667u, 0xbb67ae85u, 0x3c6ef372u, 0xa54ff53au,
                                   0x510e527fu, 0x9b05688cu, 0x1f83d9abu, 0x5be0cd19u};
    memcpy(s->h, iv, sizeof(iv));
    s->total = 0;
    s->fill = 0;
}

void sha256_update(sha256_t *s, const uint8_t *data, size_t len)
{
    s->total += len;
    while (len > 0) {
        if (s->fill == 0 && len >= SHA256_BLOCK_LEN) {
            compress(s->h, data);
            data += SHA256_BLOCK_LEN;
            len -= SHA256_BLOCK_LEN;
            continue;
        }
        size_t n = SHA256_BLOCK_LEN - s->fill;
        if (n > len) {
            n = len;
        }
        memcpy(&s->block[s->fill], data, n);
        s->fill = (uint8_t)(s->fill + n);
        data += n;
        len -= n;
        if (s->fill == SHA256_BLOCK_LEN) {
            compress(s->h, s->block);
            s->fill = 0;
        }
    }
}

void sha256_final(sha256_t *s, uint8_t digest[SHA256_DIGEST_LEN])
{
    const uint64_t bits = s->total * 8u;
    s->block[s->fill++] = 0x80u;
    if (s->fill > 56u) {
        memset(&s->block[s->fill], 0, SHA256_BLOCK_LEN - s->fill);
        compress(s->h, s->block);
        s->fill = 0;
    }
    memset(&s->block[s->fill], 0, 56u - s->fill);
    for (unsigned i = 0; i < 8u; i++) {
        s->block[56u + i] = (uint8_t)(bits >> (56u - 8u * i));
    }
    compress(s->h, s->block);
    for (unsigned i = 0; i < 8u; i++) {
        digest[4u * i] = (uint8_t)(s->h[i] >> 24);
        digest[4u * i + 1u] = (uint8_t)(s->h[i] >> 16);
        digest[4u * i + 2u] = (uint8_t)(s->h[i] >> 8);
        digest[4u * i + 3u] = (uint8_t)s->h[i];
    }
    secure_zero(s, sizeof(*s));
}

void sha256(const uint8_t *data, size_t len, uint8_t digest[SHA256_DIGEST_LEN])
{
    sha256_t s;
    sha256_init(&s);
    sha256_update(&s, data, len);
    sha256_final(&s, digest);
}

void hmac_sha256_init(hmac_sha256_t *m, const uint8_t *key, size_t key_len)
{
    uint8_t k0[SHA256_BLOCK_LEN];
    memset(k0, 0, sizeof(k0));
    if (key_len > SHA256_BLOCK_LEN) {
        sha256(key, key_len, k0);
    } else if (key_len > 0) {
        memcpy(k0, key, key_len);
    }
    uint8_t pad[SHA256_BLOCK_LEN];
    for (unsigned i = 0; i < SHA256_BLOCK_LEN; i++) {
        pad[i] = (uint8_t)(k0[i] ^ 0x36u);
    }
    sha256_init(&m->inner);
    sha256_update(&m->inner, pad, sizeof(pad));
    for (unsigned i = 0; i < SHA256_BLOCK_LEN; i++) {
        pad[i] = (uint8_t)(k0[i] ^ 0x5cu);
    }
    sha256_init(&m->outer);
    sha256_update(&m->outer, pad, sizeof(pad));
    secure_zero(k0, sizeof(k0));
    secure_zero(pad, sizeof(pad));
}

void hmac_sha256_update(hmac_sha256_t *m, const uint8_t *data, size_t len)
{
    sha256_update(&m->inner, data, len);
}

void hmac_sha256_final(hmac_sha256_t *m, uint8_t mac[SHA256_DIGEST_LEN])
{
    uint8_t ih[SHA256_DIGEST_LEN];
    sha256_final(&m->inner, ih);
    sha256_update(&m->outer, ih, sizeof(ih));
    sha256_final(&m->outer, mac);
    secure_zero(ih, sizeof(ih));
}

void hmac_sha256(const uint8_t *key, size_t key_len, const uint8_t *data, size_t len,
                 uint8_t mac[SHA256_DIGEST_LEN])
{
    hmac_sha256_t m;
    hmac_sha256_init(&m, key, key_len);
    hmac_sha256_update(&m, data, len);
    hmac_sha256_final(&m, mac);
}

int ct_equal(const uint8_t *a, const uint8_t *b, size_t n)
{
    uint8_t d = 0;
    for (size_t i = 0; i < n; i++) {
        d = (uint8_t)(d | (a[i] ^ b[i]));
    }
    return d == 0u;
}

void secure_zero(void *p, size_t n)
{
    volatile uint8_t *v = (volatile uint8_t *)p;
    while (n-- > 0u) {
        *v++ = 0u;
    }
}
