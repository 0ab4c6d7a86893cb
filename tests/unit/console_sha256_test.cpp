// SHA-256 and HMAC-SHA256 of the console (firmware/console/sha256.c) against the FIPS 180-4
// examples, the RFC 4231 test cases, and digests printed by Python's hashlib/hmac for messages and
// keys around the 55/56/64-byte padding and block boundaries.
#include <gtest/gtest.h>

#include <cstring>
#include <string>
#include <vector>

extern "C" {
#include "console/sha256.h"
}

namespace {

std::string hex(const uint8_t *b, size_t n)
{
    static const char d[] = "0123456789abcdef";
    std::string s;
    for (size_t i = 0; i < n; i++) {
        s += d[b[i] >> 4];
        s += d[b[i] & 15];
    }
    return s;
}

std::string sha_hex(const std::vector<uint8_t> &m)
{
    uint8_t out[32];
    sha256(m.data(), m.size(), out);
    return hex(out, 32);
}

std::string hmac_hex(const std::vector<uint8_t> &k, const std::vector<uint8_t> &m)
{
    uint8_t out[32];
    hmac_sha256(k.data(), k.size(), m.data(), m.size(), out);
    return hex(out, 32);
}

std::vector<uint8_t> bytes(const char *s)
{
    return std::vector<uint8_t>(s, s + std::strlen(s));
}

std::vector<uint8_t> rep(uint8_t b, size_t n)
{
    return std::vector<uint8_t>(n, b);
}

// The generated patterns (same formulas in the Python that printed the expected values).
std::vector<uint8_t> msg(size_t n)
{
    std::vector<uint8_t> m(n);
    for (size_t i = 0; i < n; i++) m[i] = (uint8_t)((i * 31 + 7) & 0xff);
    return m;
}

std::vector<uint8_t> key(size_t n)
{
    std::vector<uint8_t> k(n);
    for (size_t i = 0; i < n; i++) k[i] = (uint8_t)((i * 13 + 101) & 0xff);
    return k;
}

}  // namespace

TEST(Sha256, Fips180Examples)
{
    EXPECT_EQ(sha_hex(bytes("abc")), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
    EXPECT_EQ(sha_hex({}), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
    EXPECT_EQ(sha_hex(bytes("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq")),
              "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
    EXPECT_EQ(sha_hex(bytes("abcdefghbcdefghicdefghijdefghijkefghijklfghijklmghijklmnhijklmnoijklmnopjklmnopqklmnopqrlmnopqrs"
                            "mnopqrstnopqrstu")),
              "cf5b16a778af8380036ce59e7b0492370b249b11e8f07a51afac45037afee9d1");
    // one million 'a', fed in uneven pieces through the incremental interface
    sha256_t s;
    sha256_init(&s);
    const std::vector<uint8_t> a = rep('a', 1000);
    size_t fed = 0, piece = 1;
    while (fed < 1000000) {
        size_t n = std::min(piece, (size_t)1000000 - fed);
        n = std::min(n, a.size());
        sha256_update(&s, a.data(), n);
        fed += n;
        piece = piece * 7 % 997 + 1;
    }
    uint8_t out[32];
    sha256_final(&s, out);
    EXPECT_EQ(hex(out, 32), "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

TEST(Sha256, PythonHashlibAroundBlockBoundaries)
{
    // python3 -c "import hashlib; m=lambda L: bytes(((i*31+7)&0xff) for i in range(L)); print(hashlib.sha256(m(L)).hexdigest())"
    const struct { size_t len; const char *hex; } v[] = {
        {1, "ca358758f6d27e6cf45272937977a748fd88391db679ceda7dc7bf1f005ee879"},
        {55, "8aa994584139d128848eeebc4e815639ba5ab6e6e39574195a63ac4f14f7c43b"},
        {56, "ad574708f75c044c9b85de64cb568ee7711ff4f36448c6242f053ba8f6cc2b63"},
        {57, "5b46e502092be01b1100193e089fdda95638c12e19a1d24f308eb2c3d3ae849d"},
        {63, "280ed3e8ff1df845b2e7dfe6ac6cee817bef20e783cc65abc41b818b4d2fe076"},
        {64, "c6ab9724ade5b6a7a1edfffb12f3aa9181351355af8fd08c919952ad211339dd"},
        {65, "788367c73c7ddf4c53f65e68cc0d943e6227ab55b0e78ba63ace822b1c6301c0"},
        {119, "3d610547d68216dedf7435a4fb6260353911f6b3fd3f18805ddb8be285d726fe"},
        {120, "1f80156a804cb7862ad113e8200e9d74499723e7c7854d5f48776d3148e09656"},
        {127, "192409cd280e14b743642ad1343fbd3e82d9305de72c078117745a679210cc3d"},
        {128, "cc548ca2dec1f6fe4f58b2e27aa9c7521607df1130d140b55a4dad0665302356"},
        {129, "81e89a7b2911aaa7795f9e3d4910cb47d6cd2b00d83b8399481527261a1a7519"},
        {1000, "5097e7d587352f5097062ae679f37bda5802d9f875aba14c8cb4d1a188ada179"},
    };
    for (const auto &c : v) {
        EXPECT_EQ(sha_hex(msg(c.len)), c.hex) << "length " << c.len;
        // every split point of the incremental interface gives the same digest
        const std::vector<uint8_t> m = msg(c.len);
        for (size_t cut = 0; cut <= m.size(); cut += (m.size() / 7) + 1) {
            sha256_t s;
            sha256_init(&s);
            sha256_update(&s, m.data(), cut);
            sha256_update(&s, m.data() + cut, m.size() - cut);
            uint8_t out[32];
            sha256_final(&s, out);
            EXPECT_EQ(hex(out, 32), c.hex) << "length " << c.len << " cut " << cut;
        }
    }
}

TEST(HmacSha256, Rfc4231)
{
    EXPECT_EQ(hmac_hex(rep(0x0b, 20), bytes("Hi There")),
              "b0344c61d8db38535ca8afceaf0bf12b881dc200c9833da726e9376c2e32cff7");
    EXPECT_EQ(hmac_hex(bytes("Jefe"), bytes("what do ya want for nothing?")),
              "5bdcc146bf60754e6a042426089575c75a003f089d2739839dec58b964ec3843");
    EXPECT_EQ(hmac_hex(rep(0xaa, 20), rep(0xdd, 50)),
              "773ea91e36800e46854db8ebd09181a72959098b3ef8c122d9635514ced565fe");
    std::vector<uint8_t> k4;
    for (int i = 1; i <= 25; i++) k4.push_back((uint8_t)i);
    EXPECT_EQ(hmac_hex(k4, rep(0xcd, 50)), "82558a389a443c0ea4cc819899f2083a85f0faa3e578f8077a2e3ff46729665b");
    // test case 5 is specified truncated to 128 bits
    EXPECT_EQ(hmac_hex(rep(0x0c, 20), bytes("Test With Truncation")).substr(0, 32),
              "a3b6167473100ee06e0c796c2955552b");
    EXPECT_EQ(hmac_hex(rep(0xaa, 131), bytes("Test Using Larger Than Block-Size Key - Hash Key First")),
              "60e431591ee0b67f0d8a26aacbf5b77f8e0bc6213728c5140546040f0ee37f54");
    EXPECT_EQ(hmac_hex(rep(0xaa, 131), bytes("This is a test using a larger than block-size key and a larger than "
                                             "block-size data. The key needs to be hashed before being used by the "
                                             "HMAC algorithm.")),
              "9b09ffa71b942fcb27635fbcd5b0e944bfdc63644f0713938a7f51535c3a35e2");
}

TEST(HmacSha256, PythonHmacKeyLengths)
{
    // python3: hmac.new(key(kl), msg(L), hashlib.sha256).hexdigest(), key(n) = bytes(((i*13+101)&0xff) ...)
    const struct { size_t kl, ml; const char *hex; } v[] = {
        {0, 0, "b613679a0814d9ec772f95d778c35fc5ff1697c493715653c6c712144292c5ad"},
        {0, 200, "8c542413cc9381e16b70afa9c97603588209c7695052cc5e599cf45777b64068"},
        {20, 32, "f2b76f3eb26bb2d01f4002e617820fa320873bfeddc494ad8c87063c3545dc5f"},
        {32, 0, "e0b268a33a006c8771627fe3b2374ca2842081f516d80fbf55625e1341c461d1"},
        {32, 32, "9f1097ac616f1d4be1b70b607777df157e2f61193f7e705a02bc53487c90b325"},
        {32, 64, "dc975282b4fbc4a6c1b8ed07c42bfd054f5f0855e2ec4dbaa8afa3bb29a3f2ad"},
        {32, 200, "24439674dff714b291c4f4d69969301024ca72536676cdd83255ba18fb163c66"},
        {64, 64, "e8aad0debfe12018c4d2c3b7037dc7c86ebc257c0e1ad86593e019193f43b84e"},
        {65, 32, "f9e7f57a948149b30be45d99297a7005982fae40fc7b049be2defa5b1704b09c"},
        {131, 200, "f89c244da0dd5a1eed849d6c4c14f80229ad648eb1d5b98a69fd94f0cf433285"},
    };
    for (const auto &c : v) {
        EXPECT_EQ(hmac_hex(key(c.kl), msg(c.ml)), c.hex) << "key " << c.kl << " msg " << c.ml;
    }
}

TEST(HmacSha256, ConstantTimeCompareAndZero)
{
    uint8_t a[32], b[32];
    for (int i = 0; i < 32; i++) a[i] = b[i] = (uint8_t)i;
    EXPECT_EQ(ct_equal(a, b, 32), 1);
    for (int i = 0; i < 32; i++) {
        b[i] ^= 0x80;
        EXPECT_EQ(ct_equal(a, b, 32), 0) << i;
        b[i] ^= 0x80;
    }
    secure_zero(a, sizeof(a));
    for (int i = 0; i < 32; i++) EXPECT_EQ(a[i], 0);
}
