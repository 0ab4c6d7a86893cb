// The record chain (firmware/record/record_mac.c) as the store writes it: every tag of the journal,
// computed chunk by chunk while the payload is programmed, equals a one-pass HMAC-SHA256 of
// content || previous tag (the HMAC code itself is checked against RFC 4231 and Python in
// console_sha256_test; tools/tests/test_verify.py recomputes the tags with Python's hmac); the chain
// starts from zeros on an empty store, after an erase-all, and after an untagged record; the tag
// survives a remount (the next record chains to the last one on flash); tagged records decode.
#include <gtest/gtest.h>

#include <cstring>
#include <vector>

extern "C" {
#include "console/sha256.h"
#include "hal/err.h"
#include "record/record.h"
#include "record/record_mac.h"
#include "record/store.h"
}

namespace {

constexpr uint32_t kPage = 2048, kPages = 8;

struct Flash {
    std::vector<uint8_t> mem = std::vector<uint8_t>(kPage * kPages, 0xFF);
    hal_flash_t hal{};
    static int rd(void *c, uint32_t o, uint8_t *b, size_t n)
    {
        auto *f = static_cast<Flash *>(c);
        std::memcpy(b, &f->mem[o], n);
        return IBB_OK;
    }
    static int pr(void *c, uint32_t o, const uint8_t *b, size_t n)
    {
        auto *f = static_cast<Flash *>(c);
        for (size_t i = 0; i < n; i++) f->mem[o + i] &= b[i];
        return IBB_OK;
    }
    static int er(void *c, uint32_t o)
    {
        auto *f = static_cast<Flash *>(c);
        std::memset(&f->mem[o], 0xFF, kPage);
        return IBB_OK;
    }
    Flash() { hal = hal_flash_t{rd, pr, er, kPage, kPage * kPages, this}; }
};

const uint8_t kKey[32] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16,
                          17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32};

store_config_t cfg(Flash &f)
{
    return store_config_t{&f.hal, 0, kPage * kPages, 32, RECORD_MAX_BYTES + STORE_HDR + STORE_TRL};
}

void write_one(store_t *s, uint16_t ev, uint16_t raw_n)
{
    static ibb_record_t r;
    std::memset(&r, 0, sizeof(r));
    r.event_no = ev;
    r.raw_n = raw_n;
    r.raw_pre = raw_n / 2;
    for (uint16_t i = 0; i < raw_n; i++) r.raw[i].accel[0] = static_cast<int16_t>(i * 7 + ev);
    std::strcpy(r.fw_version, "test");
    ASSERT_EQ(store_append(s, &r), IBB_OK);
    for (int k = 0; k < 100000 && store_step(s, true) > 0; k++) {
    }
}

std::vector<uint8_t> payload(const Flash &f, const store_t *s, uint32_t i)
{
    const store_entry_t &e = s->index[i];
    return std::vector<uint8_t>(f.mem.begin() + e.off + STORE_HDR, f.mem.begin() + e.off + STORE_HDR + e.len);
}

// Tag check with a one-pass HMAC; returns the tag.
std::vector<uint8_t> check_tag(const std::vector<uint8_t> &p, const std::vector<uint8_t> &prev)
{
    EXPECT_EQ(p[0], RECORD_FORMAT_MAC);
    EXPECT_GT(p.size(), RECORD_MAC_LEN);
    std::vector<uint8_t> msg(p.begin(), p.end() - RECORD_MAC_LEN);
    msg.insert(msg.end(), prev.begin(), prev.end());
    uint8_t want[32];
    hmac_sha256(kKey, sizeof(kKey), msg.data(), msg.size(), want);
    std::vector<uint8_t> tag(p.end() - RECORD_MAC_LEN, p.end());
    EXPECT_EQ(tag, std::vector<uint8_t>(want, want + 32));
    return tag;
}

TEST(RecordMac, ChainOfTaggedRecordsAcrossRemountAndErase)
{
    Flash f;
    static store_t s;
    const store_config_t c = cfg(f);
    ASSERT_EQ(store_mount(&s, &c), IBB_OK);
    record_mac_set_key(&s.mac, kKey);
    write_one(&s, 1, 0);
    write_one(&s, 2, 37);   // a payload length that is not a multiple of the 32-byte step
    ASSERT_EQ(store_count(&s), 2u);
    std::vector<uint8_t> prev(32, 0);
    for (uint32_t i = 0; i < 2; i++) prev = check_tag(payload(f, &s, i), prev);
    // remount (a reboot): the next record chains to the last one on flash
    ASSERT_EQ(store_mount(&s, &c), IBB_OK);
    record_mac_set_key(&s.mac, kKey);
    write_one(&s, 3, 160);
    ASSERT_EQ(store_count(&s), 3u);
    prev = check_tag(payload(f, &s, 2), prev);
    // tagged records decode with their fields
    static ibb_record_t r;
    static uint8_t buf[RECORD_MAX_BYTES];
    for (uint32_t i = 0; i < 3; i++) {
        ASSERT_EQ(store_read(&s, i, &r, buf, sizeof(buf)), IBB_OK) << i;
        EXPECT_EQ(r.event_no, i + 1);
    }
    EXPECT_EQ(r.raw_n, 160);
    EXPECT_EQ(r.raw[159].accel[0], 159 * 7 + 3);
    // after an erase-all the chain starts from zeros again
    ASSERT_EQ(store_erase_all(&s, STORE_ERASE_GUARD), IBB_OK);
    for (int k = 0; k < 1000 && store_step(&s, true) > 0; k++) {
    }
    write_one(&s, 4, 5);
    ASSERT_EQ(store_count(&s), 1u);
    check_tag(payload(f, &s, 0), std::vector<uint8_t>(32, 0));
}

TEST(RecordMac, UntaggedBeforeTheKeyThenAChainFromZeros)
{
    Flash f;
    static store_t s;
    const store_config_t c = cfg(f);
    ASSERT_EQ(store_mount(&s, &c), IBB_OK);
    write_one(&s, 1, 3);
    const std::vector<uint8_t> p0 = payload(f, &s, 0);
    EXPECT_EQ(p0[0], RECORD_FORMAT);
    record_mac_set_key(&s.mac, kKey);
    write_one(&s, 2, 3);
    const std::vector<uint8_t> p1 = payload(f, &s, 1);
    EXPECT_EQ(p1.size(), p0.size() + RECORD_MAC_LEN);
    check_tag(p1, std::vector<uint8_t>(32, 0));
    // the content of the tagged record is the untagged encoding with format byte 2
    EXPECT_TRUE(std::equal(p0.begin() + 1, p0.begin() + 6, p1.begin() + 1));
}

TEST(RecordMac, DecoderReadsBothFormatsAndRejectsAShortTag)
{
    static ibb_record_t r, d;
    std::memset(&r, 0, sizeof(r));
    r.event_no = 9;
    r.raw_n = 2;
    std::vector<uint8_t> b(RECORD_MAX_BYTES);
    const int n = record_encode(&r, b.data(), b.size());
    ASSERT_GT(n, 0);
    record_mac_t m{};
    record_mac_set_key(&m, kKey);
    const int n2 = record_mac_reserve(&m, b.data(), static_cast<size_t>(n), b.size());
    ASSERT_EQ(n2, n + 32);
    EXPECT_EQ(record_decode(b.data(), static_cast<size_t>(n2), &d), IBB_OK);
    EXPECT_EQ(d.event_no, 9);
    EXPECT_EQ(record_decode(b.data(), static_cast<size_t>(n2 - 1), &d), IBB_EBADMSG);
    EXPECT_EQ(record_mac_reserve(&m, b.data(), static_cast<size_t>(n), static_cast<size_t>(n) + 31u), IBB_ENOSPC);
}

}  // namespace
