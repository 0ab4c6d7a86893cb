// Calibration store: two slots, version, CRC, and a power cut at every flash operation of a save
// (the previous parameters must survive every one), on a RAM flash with the STM32F3 rules.
#include <gtest/gtest.h>

#include <cstring>
#include <vector>

extern "C" {
#include "calib/calib.h"
#include "calib/calib_store.h"
#include "hal/err.h"
#include "hal_host/host_board.h"
}

namespace {

constexpr uint32_t kPage = 2048, kSize = 8 * 2048;

// RAM flash: erase -> 0xFF, program ANDs half-words, and a power cut at operation `cut_at`:
// that operation is half done (half the bytes programmed, or half the page erased) and every
// later one fails without effect.
struct Flash {
    std::vector<uint8_t> mem = std::vector<uint8_t>(kSize, 0xFF);
    long ops = 0, cut_at = -1;
    bool dead = false;
    hal_flash_t hal{};

    Flash() { hal = hal_flash_t{read, program, erase, kPage, kSize, this}; }
    bool cut_now()
    {
        if (dead) return true;
        if (ops++ == cut_at) {
            dead = true;
            return true;
        }
        return false;
    }
    static int read(void *ctx, uint32_t off, uint8_t *buf, size_t len)
    {
        Flash *f = static_cast<Flash *>(ctx);
        if (off + len > kSize) return IBB_EINVAL;
        std::memcpy(buf, &f->mem[off], len);
        return 0;
    }
    static int program(void *ctx, uint32_t off, const uint8_t *buf, size_t len)
    {
        Flash *f = static_cast<Flash *>(ctx);
        if ((off & 1u) || (len & 1u) || off + len > kSize) return IBB_EINVAL;
        const bool was_dead = f->dead;
        if (f->cut_now()) {
            if (!was_dead) {
                for (size_t i = 0; i < ((len / 2) & ~size_t(1)); i++) f->mem[off + i] &= buf[i];
            }
            return IBB_EIO;
        }
        for (size_t i = 0; i < len; i++) f->mem[off + i] &= buf[i];
        return 0;
    }
    static int erase(void *ctx, uint32_t off)
    {
        Flash *f = static_cast<Flash *>(ctx);
        const uint32_t base = off - off % kPage;
        const bool was_dead = f->dead;
        if (f->cut_now()) {
            if (!was_dead) std::memset(&f->mem[base], 0xFF, kPage / 2);
            return IBB_EIO;
        }
        std::memset(&f->mem[base], 0xFF, kPage);
        return 0;
    }
};

calib_record_t record(float k)
{
    calib_record_t r{};
    r.cal_id = (uint32_t)(k * 10);
    calib_identity(&r.accel);
    calib_identity(&r.gyro);
    calib_identity(&r.mag);
    for (int i = 0; i < 3; i++) {
        r.accel.sf[i] = 1.0f + 0.001f * k * (float)(i + 1);
        r.accel.m[i] = 0.0001f * k;
        r.accel.b[i] = -0.01f * k;
        r.gyro.b[i] = 0.001f * k;
    }
    for (int j = 0; j < 9; j++) r.accel_sigma[j] = 1e-5f * (float)j;
    r.rms_before = 0.15f;
    r.rms_after = 0.004f;
    r.gravity = 9.806667f;
    r.poses = 27;
    r.flags = CALIB_REC_ACCEL | CALIB_REC_GYRO_BIAS;
    return r;
}

bool same(const calib_record_t &a, const calib_record_t &b)
{
    uint8_t x[CALIB_STORE_PAYLOAD], y[CALIB_STORE_PAYLOAD];
    calib_record_encode(&a, x);
    calib_record_encode(&b, y);
    return std::memcmp(x, y, sizeof(x)) == 0;
}

// independent bitwise CRC-32 (IEEE 802.3, reflected, as zlib)
uint32_t crc32_ref(const uint8_t *p, size_t n)
{
    uint32_t c = 0xFFFFFFFFu;
    for (size_t i = 0; i < n; i++) {
        c ^= p[i];
        for (int k = 0; k < 8; k++) c = (c >> 1) ^ (0xEDB88320u & (0u - (c & 1u)));
    }
    return ~c;
}

}  // namespace

TEST(CalibStore, BlankFlashHasNothingAndRecordsRoundTrip)
{
    Flash f;
    calib_record_t out;
    EXPECT_EQ(calib_store_load(&f.hal, 0, &out, nullptr, nullptr), IBB_ENOENT);
    const calib_record_t a = record(1);
    ASSERT_EQ(calib_store_save(&f.hal, 0, &a), 0);
    int slot = -1;
    uint32_t seq = 0;
    ASSERT_EQ(calib_store_load(&f.hal, 0, &out, &slot, &seq), 0);
    EXPECT_TRUE(same(out, a));
    EXPECT_EQ(slot, 0);
    EXPECT_EQ(seq, 1u);
    // the layout, checked byte by byte with an independent CRC
    EXPECT_EQ(std::memcmp(&f.mem[0], "IBBC", 4), 0);
    EXPECT_EQ(f.mem[4] | (f.mem[5] << 8), 1);
    EXPECT_EQ(f.mem[6] | (f.mem[7] << 8), (int)CALIB_STORE_PAYLOAD);
    const size_t body = CALIB_STORE_HDR + CALIB_STORE_PAYLOAD;
    uint32_t stored;
    std::memcpy(&stored, &f.mem[body], 4);  // little-endian host
    EXPECT_EQ(stored, crc32_ref(&f.mem[0], body));
    float sf0;
    std::memcpy(&sf0, &f.mem[CALIB_STORE_HDR + 4], 4);
    EXPECT_EQ(sf0, a.accel.sf[0]);
}

TEST(CalibStore, SavesAlternateSlotsAndTheNewestWins)
{
    Flash f;
    for (int k = 1; k <= 5; k++) {
        const calib_record_t r = record((float)k);
        ASSERT_EQ(calib_store_save(&f.hal, 0, &r), 0);
        calib_record_t out;
        int slot;
        uint32_t seq;
        ASSERT_EQ(calib_store_load(&f.hal, 0, &out, &slot, &seq), 0);
        EXPECT_TRUE(same(out, r));
        EXPECT_EQ(slot, (k - 1) % 2);
        EXPECT_EQ(seq, (uint32_t)k);
    }
    // corrupt the newest (slot 0, seq 5): the previous one (seq 4) is loaded
    f.mem[CALIB_STORE_HDR + 10] ^= 0x01;
    calib_record_t out;
    uint32_t seq;
    ASSERT_EQ(calib_store_load(&f.hal, 0, &out, nullptr, &seq), 0);
    EXPECT_EQ(seq, 4u);
    EXPECT_TRUE(same(out, record(4)));
    // a record of an unknown version is not read either
    f.mem[kPage + 4] = 2;
    EXPECT_EQ(calib_store_load(&f.hal, 0, &out, nullptr, nullptr), IBB_ENOENT);
}

TEST(CalibStore, SequenceNumbersWrap)
{
    Flash f;
    const calib_record_t a = record(1), b = record(2);
    ASSERT_EQ(calib_store_save(&f.hal, 0, &a), 0);
    // rewrite slot 0's sequence to 0xFFFFFFFF (and its CRC), then save: the new one has seq 0
    const size_t body = CALIB_STORE_HDR + CALIB_STORE_PAYLOAD;
    std::vector<uint8_t> img(f.mem.begin(), f.mem.begin() + body);
    img[8] = img[9] = img[10] = img[11] = 0xFF;
    const uint32_t crc = crc32_ref(img.data(), body);
    std::fill(f.mem.begin(), f.mem.begin() + kPage, 0xFF);
    std::memcpy(&f.mem[0], img.data(), body);
    std::memcpy(&f.mem[body], &crc, 4);
    uint32_t seq;
    calib_record_t out;
    ASSERT_EQ(calib_store_load(&f.hal, 0, &out, nullptr, &seq), 0);
    EXPECT_EQ(seq, 0xFFFFFFFFu);
    ASSERT_EQ(calib_store_save(&f.hal, 0, &b), 0);
    int slot;
    ASSERT_EQ(calib_store_load(&f.hal, 0, &out, &slot, &seq), 0);
    EXPECT_EQ(seq, 0u);
    EXPECT_EQ(slot, 1);
    EXPECT_TRUE(same(out, b));
}

TEST(CalibStore, PowerCutAtEveryFlashOperationKeepsThePreviousParameters)
{
    // count the operations of one save
    long total;
    {
        Flash f;
        const calib_record_t a = record(1), b = record(2);
        ASSERT_EQ(calib_store_save(&f.hal, 0, &a), 0);
        const long before = f.ops;
        ASSERT_EQ(calib_store_save(&f.hal, 0, &b), 0);
        total = f.ops - before;
    }
    ASSERT_EQ(total, 1 + 6 + 1);  // erase, 188 body bytes in 32-byte chunks, the CRC
    for (int previous_saves = 1; previous_saves <= 2; previous_saves++) {
        for (long cut = 0; cut < total; cut++) {
            Flash f;
            for (int k = 1; k <= previous_saves; k++) {
                const calib_record_t r = record((float)k);
                ASSERT_EQ(calib_store_save(&f.hal, 0, &r), 0);
            }
            const calib_record_t last = record((float)previous_saves);
            const calib_record_t next = record(9);
            f.cut_at = f.ops + cut;
            EXPECT_LT(calib_store_save(&f.hal, 0, &next), 0) << "cut " << cut;
            // reboot: power back, nothing cut any more
            f.dead = false;
            f.cut_at = -1;
            calib_record_t out;
            uint32_t seq;
            ASSERT_EQ(calib_store_load(&f.hal, 0, &out, nullptr, &seq), 0) << "cut " << cut;
            EXPECT_TRUE(same(out, last)) << "cut " << cut;
            EXPECT_EQ(seq, (uint32_t)previous_saves);
            // and the next save after the reboot works and wins
            ASSERT_EQ(calib_store_save(&f.hal, 0, &next), 0);
            ASSERT_EQ(calib_store_load(&f.hal, 0, &out, nullptr, &seq), 0);
            EXPECT_TRUE(same(out, next));
            EXPECT_EQ(seq, (uint32_t)previous_saves + 1u);
        }
    }
}

TEST(CalibStore, StepwiseSaveDoesOneOperationPerStep)
{
    Flash f;
    const calib_record_t a = record(3);
    calib_store_save_t s;
    ASSERT_EQ(calib_store_save_begin(&s, &f.hal, 0, &a), 0);
    int steps = 0, rc;
    long ops = f.ops;
    while ((rc = calib_store_save_step(&s)) == 1) {
        EXPECT_EQ(f.ops - ops, 1);
        ops = f.ops;
        steps++;
    }
    EXPECT_EQ(rc, 0);
    EXPECT_EQ(steps + 1, 8);
    EXPECT_EQ(calib_store_save_step(&s), IBB_EINVAL);  // finished
}

TEST(CalibStore, RefusesImplausibleRecordsAndBadRegions)
{
    Flash f;
    calib_record_t bad = record(1);
    bad.accel.sf[1] = 0.0f;
    EXPECT_EQ(calib_store_save(&f.hal, 0, &bad), IBB_EINVAL);
    const calib_record_t a = record(1);
    EXPECT_EQ(calib_store_save(&f.hal, 100, &a), IBB_EINVAL);        // not page aligned
    EXPECT_EQ(calib_store_save(&f.hal, kSize - kPage, &a), IBB_EINVAL);  // one page only
    hal_flash_t none{};
    calib_record_t out;
    EXPECT_EQ(calib_store_load(&none, 0, &out, nullptr, nullptr), IBB_EINVAL);
    EXPECT_EQ(calib_store_default_offset(&f.hal), kSize - 2 * kPage);
}

TEST(CalibStore, WorksOnTheHostBoardFlash)
{
    static host_board_t hb;
    host_board_init(&hb);
    const hal_flash_t *fl = &hb.hal.flash;
    const uint32_t off = calib_store_default_offset(fl);
    EXPECT_EQ(off, HOST_FLASH_SIZE - 2 * HOST_FLASH_PAGE);
    const calib_record_t a = record(4);
    ASSERT_EQ(calib_store_save(fl, off, &a), 0);
    calib_record_t out;
    ASSERT_EQ(calib_store_load(fl, off, &out, nullptr, nullptr), 0);
    EXPECT_TRUE(same(out, a));
    // the event store's region (below off) is untouched
    for (uint32_t i = 0; i < off; i++) ASSERT_EQ(hb.flash[i], 0xFF);
}
