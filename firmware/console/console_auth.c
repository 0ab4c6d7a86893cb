/*
 * Console authentication: challenge-response with the device key, and the key's one-time
 * provisioning. docs/security.md has the threat model; docs/console.md the exchange.
 *
 *   host: auth                         device: auth challenge <64 hex: nonce N, 32 bytes>
 *   host: auth <64 hex: HMAC-SHA256(K, N)>
 *   device: auth ok | error: auth failed; locked out for T s
 *
 * Each challenge answers one response, within CONSOLE_CHALLENGE_TTL_US. After the n-th consecutive
 * failure no challenge is issued for base * 2^(n-1) (capped at base * 2^CONSOLE_LOCKOUT_MAX_SHIFT);
 * a success clears the count. The lockout state is in RAM: a power cycle clears it (stated in
 * docs/security.md; with a 256-bit key the lockout slows guessing, the key length is what stops it).
 *
 * Nonces: SHA-256 over an entropy pool, a counter and the clock. The pool takes the board's random
 * source when it has one (the host: the OS), and always the microsecond arrival time of every
 * received byte and a word folded from the clock at every poll. On a board without a random
 * source (the STM32F303 has no TRNG) unpredictability rests on that timing; the counter and clock
 * keep nonces from repeating within a boot.
 */
#include <string.h>

#include "app/app.h"
#include "console/console_int.h"
#include "hal/err.h"

static uint32_t lockout_base_ms(const console_t *c)
{
    return c->hooks.lockout_base_ms != 0u ? c->hooks.lockout_base_ms : CONSOLE_LOCKOUT_BASE_MS;
}

void auth_init(console_t *c)
{
    sha256_init(&c->pool);
    static const uint8_t tag[] = "ibb-console-pool";
    sha256_update(&c->pool, tag, sizeof(tag));
}

void auth_mix(console_t *c, uint64_t now_us, uint32_t byte)
{
    uint8_t b[9];
    for (unsigned i = 0; i < 8u; i++) {
        b[i] = (uint8_t)(now_us >> (8u * i));
    }
    b[8] = (uint8_t)byte;
    sha256_update(&c->pool, b, sizeof(b));
}

void auth_tick(console_t *c)
{
    if (c->authed && c->now_us > c->last_cmd_us + CONSOLE_SESSION_IDLE_US) {
        c->authed = false;
        c->notes |= CON_NOTE_AUTH_END; /* written by console_poll when it fits */
    }
}

static void put_u32_le(uint8_t *p, uint32_t v)
{
    for (unsigned i = 0; i < 4u; i++) {
        p[i] = (uint8_t)(v >> (8u * i));
    }
}

static void make_nonce(console_t *c, uint8_t out[CONSOLE_NONCE_LEN])
{
    uint8_t extra[16 + CONSOLE_NONCE_LEN];
    size_t n = 0;
    put_u32_le(extra + n, c->nonce_ctr++);
    n += 4;
    put_u32_le(extra + n, c->jitter);
    n += 4;
    put_u32_le(extra + n, (uint32_t)c->now_us);
    n += 4;
    put_u32_le(extra + n, (uint32_t)(c->now_us >> 32));
    n += 4;
    if (c->hooks.random != NULL && c->hooks.random(c->hooks.ctx, extra + n, CONSOLE_NONCE_LEN) == IBB_OK) {
        n += CONSOLE_NONCE_LEN;
    }
    sha256_update(&c->pool, extra, n);
    sha256_t snap = c->pool; /* the pool keeps absorbing; the nonce is a digest of a copy */
    static const uint8_t tag[] = "nonce";
    sha256_update(&snap, tag, sizeof(tag));
    sha256_final(&snap, out);
    sha256_update(&c->pool, out, CONSOLE_NONCE_LEN);
    secure_zero(extra, sizeof(extra));
}

__attribute__((noinline)) static float seconds_of(uint64_t us)
{
    return (float)(us / 1000u) * 1e-3f;
}

static int locked_error(console_t *c)
{
    const float left_s = seconds_of(c->locked_until_us - c->now_us);
    (void)con_fmt(c, "error: auth: locked out for another %1 s after %u failure%s", &left_s, c->failures,
                  c->failures == 1u ? "" : "s");
    c->errors++;
    return IBB_EBUSY;
}

static int load_key(console_t *c, uint8_t key[CONSOLE_KEY_LEN])
{
    if (c->hooks.key_load == NULL) {
        return IBB_ENOTSUP;
    }
    return c->hooks.key_load(c->hooks.ctx, key);
}

int cmd_auth(console_t *c, int argc, char **argv)
{
    uint8_t key[CONSOLE_KEY_LEN];
    const int rc = load_key(c, key);
    if (rc == IBB_ENOTSUP) {
        return con_err(c, "auth: this board has no key storage");
    }
    if (rc == IBB_ENOENT) {
        return con_err(c, "auth: no device key (key provision)");
    }
    if (rc != IBB_OK) {
        return con_err(c, "auth: cannot read the device key: %s", ibb_strerror(rc));
    }
    int ret = IBB_OK;
    if (argc == 0) {
        if (c->now_us < c->locked_until_us) {
            ret = locked_error(c);
        } else {
            make_nonce(c, c->nonce);
            c->challenge_open = true;
            c->challenge_us = c->now_us;
            con_line_t l;
            cl_init(&l);
            cl_str(&l, "auth challenge ");
            cl_hex(&l, c->nonce, CONSOLE_NONCE_LEN);
            (void)con_emit(c, &l);
        }
    } else if (!c->challenge_open) {
        ret = con_err(c, "auth: no challenge (send `auth` first)");
    } else if (c->now_us > c->challenge_us + CONSOLE_CHALLENGE_TTL_US) {
        c->challenge_open = false;
        ret = con_err(c, "auth: challenge expired (60 s); send `auth` again");
    } else {
        uint8_t resp[SHA256_DIGEST_LEN];
        if (console_parse_hex(argv[0], resp, sizeof(resp)) != IBB_OK) {
            /* a typo is not a guess: the challenge stays open and nothing is counted */
            ret = con_err(c, "auth: the response is 64 hex digits");
        } else {
            uint8_t want[SHA256_DIGEST_LEN];
            hmac_sha256(key, sizeof(key), c->nonce, CONSOLE_NONCE_LEN, want);
            c->challenge_open = false;
            secure_zero(c->nonce, sizeof(c->nonce));
            if (ct_equal(want, resp, sizeof(want))) {
                c->authed = true;
                c->failures = 0;
                c->locked_until_us = 0;
                c->last_cmd_us = c->now_us;
                (void)con_puts(c, "auth ok (until logout, reboot or 10 min idle)");
            } else {
                c->authed = false;
                if (c->failures < 0xFFFFFFFFu) {
                    c->failures++;
                }
                const uint32_t shift =
                    c->failures - 1u > CONSOLE_LOCKOUT_MAX_SHIFT ? CONSOLE_LOCKOUT_MAX_SHIFT : c->failures - 1u;
                const uint64_t delay_us = (uint64_t)lockout_base_ms(c) * 1000u << shift;
                c->locked_until_us = c->now_us + delay_us;
                const float delay_s = seconds_of(delay_us);
                (void)con_fmt(c, "error: auth failed; locked out for %1 s", &delay_s);
                c->errors++;
                ret = IBB_EINVAL;
            }
            secure_zero(want, sizeof(want));
        }
    }
    secure_zero(key, sizeof(key));
    return ret;
}

int cmd_logout(console_t *c, int argc, char **argv)
{
    (void)argc;
    (void)argv;
    const bool was = c->authed;
    c->authed = false;
    c->challenge_open = false;
    return con_puts(c, was ? "ok: logged out" : "ok: was not authenticated");
}

int cmd_key_status(console_t *c, int argc, char **argv)
{
    (void)argc;
    (void)argv;
    uint8_t key[CONSOLE_KEY_LEN];
    const int rc = load_key(c, key);
    secure_zero(key, sizeof(key));
    if (rc == IBB_ENOTSUP) {
        return con_puts(c, "key: this board has no key storage");
    }
    if (rc == IBB_ENOENT) {
        return con_puts(c, "key: not provisioned");
    }
    if (rc != IBB_OK) {
        return con_err(c, "key: cannot read the key store: %s", ibb_strerror(rc));
    }
    return con_puts(c, "key: provisioned");
}

int cmd_key_provision(console_t *c, int argc, char **argv)
{
    (void)argc;
    if (c->hooks.key_load == NULL || c->hooks.key_store == NULL) {
        return con_err(c, "key provision: this board has no key storage");
    }
    uint8_t key[CONSOLE_KEY_LEN];
    int rc = load_key(c, key);
    if (rc == IBB_OK) {
        secure_zero(key, sizeof(key));
        return con_err(c, "key provision: a key is already provisioned (not replaceable)");
    }
    if (rc != IBB_ENOENT) {
        return con_err(c, "key provision: cannot read the key store: %s", ibb_strerror(rc));
    }
    if (console_parse_hex(argv[0], key, sizeof(key)) != IBB_OK) {
        return con_err(c, "key provision: the key is 64 hex digits (32 bytes)");
    }
    bool all00 = true, allff = true;
    for (size_t i = 0; i < sizeof(key); i++) {
        all00 = all00 && key[i] == 0x00u;
        allff = allff && key[i] == 0xFFu;
    }
    if (all00 || allff) {
        secure_zero(key, sizeof(key));
        return con_err(c, "key provision: refusing an all-zero or all-ones key");
    }
    rc = c->hooks.key_store(c->hooks.ctx, key);
    uint8_t back[CONSOLE_KEY_LEN];
    const int rb = rc == IBB_OK ? load_key(c, back) : rc;
    const bool same = rb == IBB_OK && ct_equal(back, key, sizeof(key));
    secure_zero(key, sizeof(key));
    secure_zero(back, sizeof(back));
    if (rc != IBB_OK) {
        return con_err(c, "key provision: storing the key failed: %s", ibb_strerror(rc));
    }
    if (!same) {
        return con_err(c, "key provision: the stored key does not read back");
    }
    return con_puts(c, "ok: key provisioned (it cannot be read back or replaced)");
}
