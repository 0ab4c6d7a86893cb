// The device-key stores of the boards: the STM32F303's write-once flash page (hal/stm32f303/key_slot.c)
// on a simulated NOR flash that can lose power after any half-word, and the Linux board's key file
// (hal/linux/linux_key.c) in a temporary directory.
#include <gtest/gtest.h>

#include <stdlib.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

extern "C" {
#include "hal/err.h"
#include "hal/hal.h"
#include "hal_linux/linux_key.h"
#include "log/ibb_log.h"
#include "stm32f303/key_slot.h"
}

namespace {

// NOR flash with the STM32F3 rules (erase to 0xFF, program half-words that were 0xFFFF or already
// equal, only clearing bits) and a power cut: after `budget` half-word programs, the next program
// (or erase) writes nothing more and every call fails, as if the chip lost power there.
struct NorFlash {
    static constexpr uint32_t kPage = 2048;
    std::vector<uint8_t> mem;
    long budget = -1;  // half-word programs left before the cut; -1: no cut
    bool cut = false;
    bool erase_cut_half = false;  // a cut during an erase leaves the page half erased
    int programs = 0, erases = 0;
    hal_flash_t hal{};

    explicit NorFlash(uint32_t pages) : mem(pages * kPage, 0xFF)
    {
        hal.read = &NorFlash::read;
        hal.program = &NorFlash::program;
        hal.erase_page = &NorFlash::erase;
        hal.page_size = kPage;
        hal.size = static_cast<uint32_t>(mem.size());
        hal.ctx = this;
    }
    static int read(void *ctx, uint32_t off, uint8_t *buf, size_t len)
    {
        auto *f = static_cast<NorFlash *>(ctx);
        if (off > f->mem.size() || len > f->mem.size() - off) {
            return IBB_EINVAL;
        }
        std::memcpy(buf, f->mem.data() + off, len);
        return IBB_OK;
    }
    static int program(void *ctx, uint32_t off, const uint8_t *buf, size_t len)
    {
        auto *f = static_cast<NorFlash *>(ctx);
        if (f->cut) {
            return IBB_EIO;
        }
        if ((off & 1u) || (len & 1u) || off > f->mem.size() || len > f->mem.size() - off) {
            return IBB_EINVAL;
        }
        for (size_t i = 0; i < len; i += 2) {
            const uint16_t old = static_cast<uint16_t>(f->mem[off + i] | (f->mem[off + i + 1] << 8));
            const uint16_t v = static_cast<uint16_t>(buf[i] | (buf[i + 1] << 8));
            if (old != 0xFFFF && old != v) {
                return IBB_EINVAL;
            }
        }
        for (size_t i = 0; i < len; i += 2) {
            if (f->budget == 0) {
                f->cut = true;
                return IBB_EIO;
            }
            if (f->budget > 0) {
                f->budget--;
            }
            f->mem[off + i] &= buf[i];
            f->mem[off + i + 1] &= buf[i + 1];
            f->programs++;
        }
        return IBB_OK;
    }
    static int erase(void *ctx, uint32_t off)
    {
        auto *f = static_cast<NorFlash *>(ctx);
        if (f->cut) {
            return IBB_EIO;
        }
        if (off % kPage || off >= f->mem.size()) {
            return IBB_EINVAL;
        }
        if (f->erase_cut_half) {
            std::memset(f->mem.data() + off, 0xFF, kPage / 2);
            f->cut = true;
            return IBB_EIO;
        }
        std::memset(f->mem.data() + off, 0xFF, kPage);
        f->erases++;
        return IBB_OK;
    }
    void power_on()
    {
        cut = false;
        budget = -1;
        erase_cut_half = false;
    }
};

std::vector<uint8_t> test_key(uint8_t seed)
{
    std::vector<uint8_t> k(KEY_SLOT_KEY_LEN);
    for (size_t i = 0; i < k.size(); i++) {
        k[i] = static_cast<uint8_t>(seed * 37u + i * 11u + 1u);
    }
    return k;
}

TEST(KeySlotCrc, MatchesTheLogCrcAndTheCheckValue)
{
    // The CRC-32 check value of "123456789" (zlib polynomial) and the independent table-driven
    // ibb_crc32 of firmware/log over a few lengths.
    const uint8_t check[] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
    EXPECT_EQ(key_slot_crc32(check, sizeof(check)), 0xCBF43926u);
    std::vector<uint8_t> data(100);
    for (size_t i = 0; i < data.size(); i++) {
        data[i] = static_cast<uint8_t>(i * 7u + 3u);
    }
    for (size_t n : {0u, 1u, 40u, 100u}) {
        EXPECT_EQ(key_slot_crc32(data.data(), n), ibb_crc32(0, data.data(), n)) << n;
    }
}

TEST(KeySlot, InitChecksTheGeometry)
{
    NorFlash f(2);
    key_slot_t s;
    EXPECT_EQ(key_slot_init(&s, &f.hal, 0), IBB_OK);
    EXPECT_EQ(key_slot_init(&s, &f.hal, NorFlash::kPage), IBB_OK);
    EXPECT_EQ(key_slot_init(&s, &f.hal, 100), IBB_EINVAL);              // not page-aligned
    EXPECT_EQ(key_slot_init(&s, &f.hal, 2 * NorFlash::kPage), IBB_EINVAL);  // past the end
    hal_flash_t no_erase = f.hal;
    no_erase.erase_page = nullptr;
    EXPECT_EQ(key_slot_init(&s, &no_erase, 0), IBB_EINVAL);
    EXPECT_EQ(key_slot_init(&s, nullptr, 0), IBB_EINVAL);
}

TEST(KeySlot, EmptyProvisionLoadAndRefuseASecondKey)
{
    NorFlash f(2);
    key_slot_t s;
    ASSERT_EQ(key_slot_init(&s, &f.hal, NorFlash::kPage), IBB_OK);
    key_slot_state_t st;
    ASSERT_EQ(key_slot_state(&s, &st), IBB_OK);
    EXPECT_EQ(st, KEY_SLOT_EMPTY);
    uint8_t got[KEY_SLOT_KEY_LEN];
    EXPECT_EQ(key_slot_load(&s, got), IBB_ENOENT);

    const auto k = test_key(1);
    ASSERT_EQ(key_slot_store(&s, k.data()), IBB_OK);
    EXPECT_EQ(f.erases, 0);  // an erased page is programmed without an erase
    ASSERT_EQ(key_slot_state(&s, &st), IBB_OK);
    EXPECT_EQ(st, KEY_SLOT_VALID);
    ASSERT_EQ(key_slot_load(&s, got), IBB_OK);
    EXPECT_EQ(std::vector<uint8_t>(got, got + KEY_SLOT_KEY_LEN), k);

    // The record's bytes, as documented in key_slot.h.
    const uint8_t *r = f.mem.data() + NorFlash::kPage;
    EXPECT_EQ(r[0] | r[1] << 8 | r[2] << 16 | static_cast<uint32_t>(r[3]) << 24, KEY_SLOT_MAGIC);
    EXPECT_EQ(r[4], 1);
    EXPECT_EQ(r[6], 32);
    EXPECT_EQ(std::memcmp(r + 8, k.data(), 32), 0);
    const uint32_t crc = r[40] | r[41] << 8 | r[42] << 16 | static_cast<uint32_t>(r[43]) << 24;
    EXPECT_EQ(crc, ibb_crc32(0, r, 40));
    EXPECT_EQ(r[44] | r[45] << 8 | r[46] << 16 | static_cast<uint32_t>(r[47]) << 24, KEY_SLOT_COMMIT);
    for (uint32_t i = KEY_SLOT_RECORD_LEN; i < NorFlash::kPage; i++) {
        ASSERT_EQ(r[i], 0xFF) << i;
    }
    // The other page is untouched.
    for (uint32_t i = 0; i < NorFlash::kPage; i++) {
        ASSERT_EQ(f.mem[i], 0xFF) << i;
    }

    // Write-once: a second key is refused and changes nothing (not even an erase).
    const std::vector<uint8_t> before = f.mem;
    const int progs = f.programs;
    EXPECT_EQ(key_slot_store(&s, test_key(2).data()), IBB_EBUSY);
    EXPECT_EQ(key_slot_store(&s, k.data()), IBB_EBUSY);
    EXPECT_EQ(f.mem, before);
    EXPECT_EQ(f.programs, progs);
    EXPECT_EQ(f.erases, 0);
}

TEST(KeySlot, RefusesTrivialKeys)
{
    NorFlash f(1);
    key_slot_t s;
    ASSERT_EQ(key_slot_init(&s, &f.hal, 0), IBB_OK);
    std::vector<uint8_t> zero(32, 0x00), ones(32, 0xFF);
    EXPECT_EQ(key_slot_store(&s, zero.data()), IBB_EINVAL);
    EXPECT_EQ(key_slot_store(&s, ones.data()), IBB_EINVAL);
    EXPECT_EQ(f.programs, 0);
}

// A power cut after every possible number of half-words of a provisioning: the slot never yields a
// key other than the complete one, and provisioning can be repeated until it succeeds.
TEST(KeySlot, PowerCutAtEveryHalfWordLeavesNoKeyOrTheWholeKey)
{
    const auto k = test_key(3);
    const int total = KEY_SLOT_RECORD_LEN / 2;  // 24 half-words
    for (int cut = 0; cut <= total; cut++) {
        NorFlash f(1);
        key_slot_t s;
        ASSERT_EQ(key_slot_init(&s, &f.hal, 0), IBB_OK);
        f.budget = cut;
        const int rc = key_slot_store(&s, k.data());
        f.power_on();
        uint8_t got[KEY_SLOT_KEY_LEN];
        const int lrc = key_slot_load(&s, got);
        if (cut < total) {
            EXPECT_NE(rc, IBB_OK) << cut;
            EXPECT_EQ(lrc, IBB_ENOENT) << "cut after " << cut << " half-words";
            for (uint8_t b : got) {
                ASSERT_EQ(b, 0) << "key buffer not cleared, cut " << cut;
            }
            key_slot_state_t st;
            ASSERT_EQ(key_slot_state(&s, &st), IBB_OK);
            EXPECT_EQ(st, cut == 0 ? KEY_SLOT_EMPTY : KEY_SLOT_INVALID) << cut;
            // Provision again after the power returns: the half-written page is erased first.
            ASSERT_EQ(key_slot_store(&s, k.data()), IBB_OK) << cut;
            EXPECT_EQ(f.erases, cut == 0 ? 0 : 1) << cut;
            ASSERT_EQ(key_slot_load(&s, got), IBB_OK) << cut;
        } else {
            EXPECT_EQ(rc, IBB_OK);
            ASSERT_EQ(lrc, IBB_OK);
        }
        EXPECT_EQ(std::memcmp(got, k.data(), KEY_SLOT_KEY_LEN), 0) << cut;
    }
}

// Only the commit word missing (the cut came between the record and the commit word), and a cut in
// the middle of the commit word: both "no key".
TEST(KeySlot, CommitWordDecides)
{
    const auto k = test_key(4);
    for (int cut : {22, 23}) {
        NorFlash f(1);
        key_slot_t s;
        ASSERT_EQ(key_slot_init(&s, &f.hal, 0), IBB_OK);
        f.budget = cut;
        EXPECT_NE(key_slot_store(&s, k.data()), IBB_OK);
        f.power_on();
        // The key and its CRC are all there, and still the slot holds no key.
        EXPECT_EQ(std::memcmp(f.mem.data() + 8, k.data(), 32), 0);
        uint8_t got[KEY_SLOT_KEY_LEN];
        EXPECT_EQ(key_slot_load(&s, got), IBB_ENOENT) << cut;
    }
}

TEST(KeySlot, DamageMakesTheSlotInvalid)
{
    const auto k = test_key(5);
    for (size_t byte = 0; byte < KEY_SLOT_RECORD_LEN; byte++) {
        NorFlash f(1);
        key_slot_t s;
        ASSERT_EQ(key_slot_init(&s, &f.hal, 0), IBB_OK);
        ASSERT_EQ(key_slot_store(&s, k.data()), IBB_OK);
        f.mem[byte] ^= 0x10;  // one bit changed anywhere in the record (a weak cell, a tamper)
        uint8_t got[KEY_SLOT_KEY_LEN];
        EXPECT_EQ(key_slot_load(&s, got), IBB_ENOENT) << byte;
        key_slot_state_t st;
        ASSERT_EQ(key_slot_state(&s, &st), IBB_OK);
        EXPECT_EQ(st, KEY_SLOT_INVALID) << byte;
    }
}

TEST(KeySlot, GarbagePageIsErasedBeforeProvisioning)
{
    NorFlash f(1);
    for (size_t i = 0; i < f.mem.size(); i++) {
        f.mem[i] = static_cast<uint8_t>(i * 13u);
    }
    key_slot_t s;
    ASSERT_EQ(key_slot_init(&s, &f.hal, 0), IBB_OK);
    uint8_t got[KEY_SLOT_KEY_LEN];
    EXPECT_EQ(key_slot_load(&s, got), IBB_ENOENT);
    const auto k = test_key(6);
    ASSERT_EQ(key_slot_store(&s, k.data()), IBB_OK);
    EXPECT_EQ(f.erases, 1);
    ASSERT_EQ(key_slot_load(&s, got), IBB_OK);
    EXPECT_EQ(std::memcmp(got, k.data(), 32), 0);
}

TEST(KeySlot, PowerCutDuringTheEraseLeavesNoKey)
{
    NorFlash f(1);
    std::memset(f.mem.data(), 0x00, 64);  // invalid record: forces an erase
    key_slot_t s;
    ASSERT_EQ(key_slot_init(&s, &f.hal, 0), IBB_OK);
    f.erase_cut_half = true;
    const auto k = test_key(7);
    EXPECT_EQ(key_slot_store(&s, k.data()), IBB_EIO);
    f.power_on();
    uint8_t got[KEY_SLOT_KEY_LEN];
    EXPECT_EQ(key_slot_load(&s, got), IBB_ENOENT);
    ASSERT_EQ(key_slot_store(&s, k.data()), IBB_OK);
    ASSERT_EQ(key_slot_load(&s, got), IBB_OK);
}

TEST(KeySlot, ReadFailureIsReportedNotTakenAsEmpty)
{
    NorFlash f(1);
    key_slot_t s;
    ASSERT_EQ(key_slot_init(&s, &f.hal, 0), IBB_OK);
    hal_flash_t broken = f.hal;
    broken.read = [](void *, uint32_t, uint8_t *, size_t) { return static_cast<int>(IBB_EIO); };
    key_slot_t b;
    ASSERT_EQ(key_slot_init(&b, &broken, 0), IBB_OK);
    uint8_t got[KEY_SLOT_KEY_LEN];
    EXPECT_EQ(key_slot_load(&b, got), IBB_EIO);
    EXPECT_EQ(key_slot_store(&b, test_key(8).data()), IBB_EIO);
    EXPECT_EQ(f.programs, 0);
}

// ---- Linux key file ----

class LinuxKey : public ::testing::Test {
protected:
    void SetUp() override
    {
        char tmpl[] = "/tmp/ibb-key-XXXXXX";
        ASSERT_NE(mkdtemp(tmpl), nullptr);
        dir_ = tmpl;
        path_ = dir_ + "/device.key";
    }
    void TearDown() override
    {
        unlink(path_.c_str());
        unlink((path_ + ".tmp").c_str());
        rmdir(dir_.c_str());
    }
    std::string dir_, path_;
};

TEST_F(LinuxKey, StoreOnceMode0600AndLoadBack)
{
    linux_key_t k;
    ASSERT_EQ(linux_key_init(&k, path_.c_str()), IBB_OK);
    uint8_t got[LINUX_KEY_LEN];
    EXPECT_EQ(linux_key_load(&k, got), IBB_ENOENT);
    const auto key = test_key(9);
    const mode_t old = umask(0);  // the file must be 0600 whatever the umask
    const int rc = linux_key_store(&k, key.data());
    umask(old);
    ASSERT_EQ(rc, IBB_OK);
    struct stat st;
    ASSERT_EQ(stat(path_.c_str(), &st), 0);
    EXPECT_EQ(st.st_mode & 0777, 0600u);
    EXPECT_NE(stat((path_ + ".tmp").c_str(), &st), 0);  // no temporary file left
    ASSERT_EQ(linux_key_load(&k, got), IBB_OK);
    EXPECT_EQ(std::memcmp(got, key.data(), 32), 0);

    // The same text format as ibb-sim --key-file: 64 lower-case hex digits and a newline.
    FILE *f = std::fopen(path_.c_str(), "r");
    ASSERT_NE(f, nullptr);
    char text[80] = {0};
    const size_t n = std::fread(text, 1, sizeof(text) - 1, f);
    std::fclose(f);
    ASSERT_EQ(n, 65u);
    char want[3];
    std::snprintf(want, sizeof(want), "%02x", key[0]);
    EXPECT_EQ(std::string(text, 2), std::string(want));
    EXPECT_EQ(text[64], '\n');

    // Write-once.
    EXPECT_EQ(linux_key_store(&k, test_key(10).data()), IBB_EBUSY);
    ASSERT_EQ(linux_key_load(&k, got), IBB_OK);
    EXPECT_EQ(std::memcmp(got, key.data(), 32), 0);
}

TEST_F(LinuxKey, RefusesAKeyOthersCanRead)
{
    linux_key_t k;
    ASSERT_EQ(linux_key_init(&k, path_.c_str()), IBB_OK);
    ASSERT_EQ(linux_key_store(&k, test_key(11).data()), IBB_OK);
    ASSERT_EQ(chmod(path_.c_str(), 0644), 0);
    uint8_t got[LINUX_KEY_LEN];
    EXPECT_EQ(linux_key_load(&k, got), IBB_EINVAL);
    ASSERT_NE(k.why, nullptr);
}

TEST_F(LinuxKey, BadContentAndStaleTemporary)
{
    linux_key_t k;
    ASSERT_EQ(linux_key_init(&k, path_.c_str()), IBB_OK);
    // A temporary file left by a cut store is not a key and does not block the next store.
    FILE *t = std::fopen((path_ + ".tmp").c_str(), "w");
    ASSERT_NE(t, nullptr);
    std::fputs("0011", t);
    std::fclose(t);
    uint8_t got[LINUX_KEY_LEN];
    EXPECT_EQ(linux_key_load(&k, got), IBB_ENOENT);
    ASSERT_EQ(linux_key_store(&k, test_key(12).data()), IBB_OK);
    ASSERT_EQ(linux_key_load(&k, got), IBB_OK);
    unlink(path_.c_str());

    FILE *f = std::fopen(path_.c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fputs("00112233 not hex\n", f);
    std::fclose(f);
    ASSERT_EQ(chmod(path_.c_str(), 0600), 0);
    EXPECT_EQ(linux_key_load(&k, got), IBB_EINVAL);
    EXPECT_EQ(linux_key_init(&k, ""), IBB_EINVAL);
    std::vector<uint8_t> zero(32, 0);
    linux_key_t k2;
    ASSERT_EQ(linux_key_init(&k2, (dir_ + "/other.key").c_str()), IBB_OK);
    EXPECT_EQ(linux_key_store(&k2, zero.data()), IBB_EINVAL);
}

}  // namespace

// The STM32 image's strcmp (hal/stm32f303/strcmp_small.c) against the C library's: same sign.
extern "C" {
#include "stm32f303/strcmp_small.h"
}

namespace {

int sign(int v) { return (v > 0) - (v < 0); }

TEST(StrcmpSmall, SameSignAsTheCLibrary)
{
    const char *s[] = {"", "a", "b", "ab", "abc", "abd", "params set", "params get", "params", "\x80", "\x7f",
                       "\xff\xfe", "key provision", "key status", "cal", "cal solve"};
    for (const char *a : s) {
        for (const char *b : s) {
            EXPECT_EQ(sign(ibb_strcmp_small(a, b)), sign(std::strcmp(a, b))) << '"' << a << "\" \"" << b << '"';
        }
    }
}

}  // namespace
