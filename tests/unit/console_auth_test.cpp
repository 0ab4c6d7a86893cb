// Console authentication: the challenge-response with HMAC-SHA256 (the HMAC itself is checked in
// console_sha256_test), one response per challenge, expiry, lockout doubling on the virtual clock,
// and key provisioning once.
#include <gtest/gtest.h>

#include "console_harness.h"

namespace {

const uint8_t kKey[32] = {0x10, 0x32, 0x54, 0x76, 0x98, 0xba, 0xdc, 0xfe, 0x01, 0x23, 0x45,
                          0x67, 0x89, 0xab, 0xcd, 0xef, 0xf0, 0xe1, 0xd2, 0xc3, 0xb4, 0xa5,
                          0x96, 0x87, 0x78, 0x69, 0x5a, 0x4b, 0x3c, 0x2d, 0x1e, 0x0f};

std::unique_ptr<ConsoleRig> provisioned(uint32_t lockout_ms = 0)
{
    auto r = make_rig(lockout_ms);
    std::memcpy(r->key, kKey, 32);
    r->have_key = true;
    return r;
}

// The challenge's nonce bytes from "auth challenge <hex>\r\n".
std::vector<uint8_t> challenge(ConsoleRig &r)
{
    const std::string a = r.answer("auth");
    EXPECT_EQ(a.rfind("auth challenge ", 0), 0u) << a;
    EXPECT_EQ(a.size(), 15u + 64u + 2u) << a;
    std::vector<uint8_t> n(32);
    EXPECT_EQ(console_parse_hex(a.substr(15, 64).c_str(), n.data(), 32), IBB_OK);
    return n;
}

std::string response(const uint8_t *key, const std::vector<uint8_t> &nonce)
{
    uint8_t mac[32];
    hmac_sha256(key, 32, nonce.data(), nonce.size(), mac);
    return to_hex(mac, 32);
}

uint8_t kWrong[32] = {1};

}  // namespace

TEST(ConsoleAuth, ChallengeResponseUnlocksAndLogoutLocks)
{
    auto r = provisioned();
    EXPECT_FALSE(r->app.console.authed);
    const auto n = challenge(*r);
    EXPECT_EQ(r->answer("auth " + response(kKey, n)),
              "auth ok (until logout, reboot or 10 min idle)\r\n");
    EXPECT_TRUE(r->app.console.authed);
    EXPECT_EQ(r->answer("reboot"), "ok: rebooting\r\n");
    EXPECT_EQ(r->reboots, 1);
    EXPECT_FALSE(r->app.console.authed);  // a reboot ends the session
    const auto n2 = challenge(*r);
    EXPECT_NE(n, n2);  // a fresh nonce every time
    ASSERT_EQ(r->answer("auth " + response(kKey, n2)).rfind("auth ok", 0), 0u);
    EXPECT_EQ(r->answer("logout"), "ok: logged out\r\n");
    EXPECT_EQ(r->answer("reboot"), "error: 'reboot' needs authentication: run auth first (help auth)\r\n");
}

TEST(ConsoleAuth, UppercaseHexIsAccepted)
{
    auto r = provisioned();
    std::string resp = response(kKey, challenge(*r));
    for (char &ch : resp) ch = (char)toupper((unsigned char)ch);
    EXPECT_EQ(r->answer("auth " + resp).rfind("auth ok", 0), 0u);
}

TEST(ConsoleAuth, EachChallengeAnswersOnceAndExpires)
{
    auto r = provisioned();
    EXPECT_EQ(r->answer("auth " + std::string(64, '0')),
              "error: auth: no challenge (send `auth` first)\r\n");
    const auto n = challenge(*r);
    const std::string good = response(kKey, n);
    ASSERT_EQ(r->answer("auth " + good).rfind("auth ok", 0), 0u);
    ASSERT_EQ(r->answer("logout"), "ok: logged out\r\n");
    // replaying the same response does not work: the challenge is spent
    EXPECT_EQ(r->answer("auth " + good), "error: auth: no challenge (send `auth` first)\r\n");
    EXPECT_FALSE(r->app.console.authed);
    // a malformed response is not a guess: nothing counted, the challenge stays open
    const auto n2 = challenge(*r);
    EXPECT_EQ(r->answer("auth 1234"), "error: auth: the response is 64 hex digits\r\n");
    EXPECT_EQ(r->app.console.failures, 0u);
    // 60 s later it has expired
    r->t_us += 60000000u + 5000u;
    EXPECT_EQ(r->answer("auth " + response(kKey, n2)), "error: auth: challenge expired (60 s); send `auth` again\r\n");
    EXPECT_FALSE(r->app.console.authed);
}

TEST(ConsoleAuth, LockoutDoublesOnTheVirtualClock)
{
    auto r = provisioned();  // base 1 s
    uint64_t expect_us = 1000000u;
    for (int fail = 1; fail <= 4; fail++) {
        const auto n = challenge(*r);
        const std::string a = r->answer("auth " + response(kWrong, n));
        const uint64_t t_fail = r->app.console.now_us;
        std::ostringstream want;
        want << "error: auth failed; locked out for " << expect_us / 1000000u << ".0 s\r\n";
        EXPECT_EQ(a, want.str()) << fail;
        EXPECT_EQ(r->app.console.failures, (uint32_t)fail);
        EXPECT_EQ(r->app.console.locked_until_us, t_fail + expect_us);
        // just before the end: still locked
        r->t_us = t_fail + expect_us - 10000u;
        EXPECT_EQ(r->answer("auth").rfind("error: auth: locked out for another", 0), 0u) << fail;
        // at the end: a challenge again
        r->t_us = t_fail + expect_us;
        if (fail < 4) expect_us *= 2;
    }
    // the correct answer after failures clears the count
    const auto n = challenge(*r);
    ASSERT_EQ(r->answer("auth " + response(kKey, n)).rfind("auth ok", 0), 0u);
    EXPECT_EQ(r->app.console.failures, 0u);
    EXPECT_EQ(r->app.console.locked_until_us, 0u);
}

TEST(ConsoleAuth, LockoutIsCappedAndConfigurable)
{
    auto r = provisioned(50);  // base 50 ms
    for (int fail = 1; fail <= 14; fail++) {
        const auto n = challenge(*r);
        (void)r->answer("auth " + response(kWrong, n));
        const uint64_t d = r->app.console.locked_until_us - r->app.console.now_us;
        const uint64_t want = 50000ull << std::min(fail - 1, (int)CONSOLE_LOCKOUT_MAX_SHIFT);
        EXPECT_EQ(d, want) << fail;
        r->t_us = r->app.console.locked_until_us;
    }
}

TEST(ConsoleAuth, NoKeyNoAuthAndProvisioningOnce)
{
    auto r = make_rig();
    EXPECT_EQ(r->answer("key status"), "key: not provisioned\r\n");
    EXPECT_EQ(r->answer("auth"), "error: auth: no device key (key provision)\r\n");
    EXPECT_EQ(r->answer("key provision 1234"), "error: key provision: the key is 64 hex digits (32 bytes)\r\n");
    EXPECT_EQ(r->answer("key provision " + std::string(64, '0')),
              "error: key provision: refusing an all-zero or all-ones key\r\n");
    EXPECT_EQ(r->answer("key provision " + std::string(64, 'f')),
              "error: key provision: refusing an all-zero or all-ones key\r\n");
    EXPECT_FALSE(r->have_key);
    EXPECT_EQ(r->answer("key provision " + to_hex(kKey, 32)),
              "ok: key provisioned (it cannot be read back or replaced)\r\n");
    ASSERT_TRUE(r->have_key);
    EXPECT_EQ(std::memcmp(r->key, kKey, 32), 0);
    EXPECT_EQ(r->answer("key status"), "key: provisioned\r\n");
    // never readable back: no answer ever contains the key
    EXPECT_EQ(r->tx.find(to_hex(kKey, 32), r->tx.find("ok: key provisioned")), std::string::npos);
    // a second provisioning is refused, even authenticated
    const auto n = challenge(*r);
    ASSERT_EQ(r->answer("auth " + response(kKey, n)).rfind("auth ok", 0), 0u);
    uint8_t other[32];
    for (int i = 0; i < 32; i++) other[i] = (uint8_t)(0xA0 + i);
    EXPECT_EQ(r->answer("key provision " + to_hex(other, 32)),
              "error: key provision: a key is already provisioned (not replaceable)\r\n");
    EXPECT_EQ(std::memcmp(r->key, kKey, 32), 0);
}

TEST(ConsoleAuth, BoardWithoutKeyStorage)
{
    auto r = make_rig();
    console_hooks_t h{};
    console_set_hooks(&r->app.console, &h);
    EXPECT_EQ(r->answer("auth"), "error: auth: this board has no key storage\r\n");
    EXPECT_EQ(r->answer("key status"), "key: this board has no key storage\r\n");
    EXPECT_EQ(r->answer("reboot"), "error: 'reboot' needs authentication: run auth first (help auth)\r\n");
}

TEST(ConsoleAuth, SessionEndsAfterIdle)
{
    auto r = provisioned();
    const auto n = challenge(*r);
    ASSERT_EQ(r->answer("auth " + response(kKey, n)).rfind("auth ok", 0), 0u);
    r->t_us += CONSOLE_SESSION_IDLE_US - 100000u;
    r->epoch();
    EXPECT_TRUE(r->app.console.authed);
    r->t_us += 200000u;
    r->epochs(2);
    EXPECT_FALSE(r->app.console.authed);
    EXPECT_NE(r->tx.find("auth: session ended (10 min idle)"), std::string::npos);
}
