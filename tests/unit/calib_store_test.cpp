// Calibration store: two slots, version, CRC, and a power cut at every flash operation of a save
// (the previous parameters must survive every one), on a RAM flash with the STM32F3 rules.
// Version 2 records (magnetometer and gyro scale/misalignment statistics) round trip; a version 1
// slot written byte by byte here (not by the encoder) still loads, its new fields "not available".
#include <gtest/gtest.h>

#include <cmath>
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
    long ignore_at = -1;  // a byte the programming silently does not take (returns success)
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
        for (size_t i = 0; i < len; i++)
            if ((long)(off + i) != f->ignore_at) f->mem[off + i] &= buf[i];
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
    r.flags = CALIB_REC_ACCEL | CALIB_REC_GYRO_BIAS | CALIB_REC_MAG | CALIB_REC_GYRO_SM;
    for (int i = 0; i < 3; i++) {
        r.mag.sf[i] = 1.0f + 0.01f * (float)(i + 1);
        r.mag.m[i] = -0.002f * (float)(i + 1);
        r.mag.b[i] = 3.0f * k + (float)i;
        r.gyro.sf[i] = 1.0f - 0.001f * (float)(i + 1);
        r.gyro.m[i] = 0.0005f * (float)(i + 1);
        r.gyro_bias_sigma[i] = 2e-5f * (float)(i + 1);
    }
    for (int j = 0; j < 9; j++) r.mag_sigma[j] = 0.001f * (float)(j + 1) + 0.0001f * k;
    r.mag_rms_before_ut = 9.5f + k;
    r.mag_rms_after_ut = 0.21f;
    r.mag_field_ut = 52.5f;
    for (int j = 0; j < 6; j++) r.gyro_sm_sigma[j] = 1e-4f * (float)(j + 1);
    r.gyro_rot_rms_before_rad = 0.012f;
    r.gyro_rot_rms_after_rad = 0.0004f;
    r.mag_poses = 22;
    r.gyro_segments = (uint16_t)(19 + (int)k);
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
    EXPECT_EQ(f.mem[4] | (f.mem[5] << 8), 2);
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
    f.mem[kPage + 4] = 3;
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
    ASSERT_EQ(total, 1 + 9 + 1);  // erase, 272 body bytes in 32-byte chunks, the CRC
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
    EXPECT_EQ(steps + 1, 11);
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

namespace {

// little-endian byte writer of the test's own (independent of calib_record_encode)
struct Bytes {
    std::vector<uint8_t> b;
    void u16(uint32_t v)
    {
        b.push_back((uint8_t)v);
        b.push_back((uint8_t)(v >> 8));
    }
    void u32(uint32_t v)
    {
        u16(v & 0xFFFFu);
        u16(v >> 16);
    }
    void f32(float v)
    {
        uint32_t u;
        std::memcpy(&u, &v, 4);
        u32(u);
    }
};

// the values of the hand-built version 1 record
struct V1 {
    uint32_t cal_id = 77, seq = 5;
    float accel_sf[3] = {1.0166f, 0.9812f, 1.0021f}, accel_m[3] = {0.0012f, -0.0034f, 0.0066f},
          accel_b[3] = {0.051f, -0.082f, 0.179f};
    float gyro_b[3] = {0.0046f, -0.0011f, 0.0023f};
    float mag_sf[3] = {1.03f, 0.97f, 1.01f}, mag_m[3] = {0.015f, -0.023f, 0.0087f}, mag_b[3] = {12.4f, -7.9f, 4.6f};
    float accel_sigma[9] = {1e-5f, 2e-5f, 3e-5f, 4e-5f, 5e-5f, 6e-5f, 7e-4f, 8e-4f, 9e-4f};
    float gyro_bias_sigma[3] = {6e-5f, 7e-5f, 8e-5f};
    float rms_before = 0.151f, rms_after = 0.0042f, gravity = 9.80619f;
    uint16_t poses = 27, flags = CALIB_REC_ACCEL | CALIB_REC_GYRO_BIAS | CALIB_REC_MAG;
};

// a version 1 slot as the version 1 firmware wrote it: header, 176 B payload, CRC
std::vector<uint8_t> v1_slot(const V1 &v, uint16_t extra_flags = 0)
{
    Bytes p;
    p.u32(v.cal_id);
    const float one[3] = {1, 1, 1}, zero[3] = {0, 0, 0};
    const float *tri[3][3] = {{v.accel_sf, v.accel_m, v.accel_b}, {one, zero, v.gyro_b}, {v.mag_sf, v.mag_m, v.mag_b}};
    for (auto &t : tri)
        for (auto *a : t)
            for (int i = 0; i < 3; i++) p.f32(a[i]);
    for (float x : v.accel_sigma) p.f32(x);
    for (float x : v.gyro_bias_sigma) p.f32(x);
    p.f32(v.rms_before);
    p.f32(v.rms_after);
    p.f32(v.gravity);
    p.u16(v.poses);
    p.u16(v.flags | extra_flags);
    EXPECT_EQ(p.b.size(), 176u);
    Bytes s;
    s.u32(0x43424249u);  // "IBBC"
    s.u16(1);
    s.u16(176);
    s.u32(v.seq);
    s.b.insert(s.b.end(), p.b.begin(), p.b.end());
    s.u32(crc32_ref(s.b.data(), s.b.size()));
    return s.b;
}

void expect_v1_values(const calib_record_t &r, const V1 &v)
{
    EXPECT_EQ(r.cal_id, v.cal_id);
    for (int i = 0; i < 3; i++) {
        EXPECT_EQ(r.accel.sf[i], v.accel_sf[i]);
        EXPECT_EQ(r.accel.m[i], v.accel_m[i]);
        EXPECT_EQ(r.accel.b[i], v.accel_b[i]);
        EXPECT_EQ(r.gyro.sf[i], 1.0f);
        EXPECT_EQ(r.gyro.m[i], 0.0f);
        EXPECT_EQ(r.gyro.b[i], v.gyro_b[i]);
        EXPECT_EQ(r.mag.sf[i], v.mag_sf[i]);
        EXPECT_EQ(r.mag.m[i], v.mag_m[i]);
        EXPECT_EQ(r.mag.b[i], v.mag_b[i]);
        EXPECT_EQ(r.gyro_bias_sigma[i], v.gyro_bias_sigma[i]);
    }
    for (int j = 0; j < 9; j++) EXPECT_EQ(r.accel_sigma[j], v.accel_sigma[j]);
    EXPECT_EQ(r.rms_before, v.rms_before);
    EXPECT_EQ(r.rms_after, v.rms_after);
    EXPECT_EQ(r.gravity, v.gravity);
    EXPECT_EQ(r.poses, v.poses);
    EXPECT_EQ(r.flags, v.flags);  // CALIB_REC_GYRO_SM is not a version 1 flag: clear
    // what version 1 does not carry: not available
    for (int j = 0; j < 9; j++) EXPECT_TRUE(std::isnan(r.mag_sigma[j])) << j;
    for (int j = 0; j < 6; j++) EXPECT_TRUE(std::isnan(r.gyro_sm_sigma[j])) << j;
    EXPECT_TRUE(std::isnan(r.mag_rms_before_ut));
    EXPECT_TRUE(std::isnan(r.mag_rms_after_ut));
    EXPECT_TRUE(std::isnan(r.mag_field_ut));
    EXPECT_TRUE(std::isnan(r.gyro_rot_rms_before_rad));
    EXPECT_TRUE(std::isnan(r.gyro_rot_rms_after_rad));
    EXPECT_EQ(r.mag_poses, 0);
    EXPECT_EQ(r.gyro_segments, 0);
}

float f32_at(const uint8_t *p)
{
    float v;
    const uint32_t u = (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
    std::memcpy(&v, &u, 4);
    return v;
}

}  // namespace

TEST(CalibStore, Version2RoundTripsEveryFieldAtItsDocumentedOffset)
{
    const calib_record_t a = record(3);
    uint8_t buf[CALIB_STORE_PAYLOAD];
    std::memset(buf, 0, sizeof(buf));
    calib_record_encode(&a, buf);
    // offsets as docs/calibration.md gives them
    EXPECT_EQ(f32_at(buf + 4), a.accel.sf[0]);
    EXPECT_EQ(f32_at(buf + 40 + 12), a.gyro.m[0]);
    EXPECT_EQ(f32_at(buf + 76 + 24 + 8), a.mag.b[2]);
    EXPECT_EQ(f32_at(buf + 112 + 32), a.accel_sigma[8]);
    EXPECT_EQ(f32_at(buf + 148), a.gyro_bias_sigma[0]);
    EXPECT_EQ(f32_at(buf + 168), a.gravity);
    EXPECT_EQ(buf[172] | (buf[173] << 8), a.poses);
    EXPECT_EQ(buf[174] | (buf[175] << 8), a.flags);
    for (int j = 0; j < 9; j++) EXPECT_EQ(f32_at(buf + 176 + 4 * j), a.mag_sigma[j]);
    EXPECT_EQ(f32_at(buf + 212), a.mag_rms_before_ut);
    EXPECT_EQ(f32_at(buf + 216), a.mag_rms_after_ut);
    EXPECT_EQ(f32_at(buf + 220), a.mag_field_ut);
    for (int j = 0; j < 6; j++) EXPECT_EQ(f32_at(buf + 224 + 4 * j), a.gyro_sm_sigma[j]);
    EXPECT_EQ(f32_at(buf + 248), a.gyro_rot_rms_before_rad);
    EXPECT_EQ(f32_at(buf + 252), a.gyro_rot_rms_after_rad);
    EXPECT_EQ(buf[256] | (buf[257] << 8), a.mag_poses);
    EXPECT_EQ(buf[258] | (buf[259] << 8), a.gyro_segments);
    // decode gives every field back (compared field by field, not through the encoder)
    calib_record_t b;
    calib_record_decode(buf, CALIB_STORE_VERSION, &b);
    EXPECT_EQ(b.cal_id, a.cal_id);
    EXPECT_EQ(std::memcmp(&b.accel, &a.accel, sizeof(a.accel)), 0);
    EXPECT_EQ(std::memcmp(&b.gyro, &a.gyro, sizeof(a.gyro)), 0);
    EXPECT_EQ(std::memcmp(&b.mag, &a.mag, sizeof(a.mag)), 0);
    for (int j = 0; j < 9; j++) {
        EXPECT_EQ(b.accel_sigma[j], a.accel_sigma[j]);
        EXPECT_EQ(b.mag_sigma[j], a.mag_sigma[j]);
    }
    for (int j = 0; j < 6; j++) EXPECT_EQ(b.gyro_sm_sigma[j], a.gyro_sm_sigma[j]);
    for (int j = 0; j < 3; j++) EXPECT_EQ(b.gyro_bias_sigma[j], a.gyro_bias_sigma[j]);
    EXPECT_EQ(b.rms_before, a.rms_before);
    EXPECT_EQ(b.rms_after, a.rms_after);
    EXPECT_EQ(b.gravity, a.gravity);
    EXPECT_EQ(b.mag_rms_before_ut, a.mag_rms_before_ut);
    EXPECT_EQ(b.mag_rms_after_ut, a.mag_rms_after_ut);
    EXPECT_EQ(b.mag_field_ut, a.mag_field_ut);
    EXPECT_EQ(b.gyro_rot_rms_before_rad, a.gyro_rot_rms_before_rad);
    EXPECT_EQ(b.gyro_rot_rms_after_rad, a.gyro_rot_rms_after_rad);
    EXPECT_EQ(b.poses, a.poses);
    EXPECT_EQ(b.mag_poses, a.mag_poses);
    EXPECT_EQ(b.gyro_segments, a.gyro_segments);
    EXPECT_EQ(b.flags, a.flags);
    // "not available" survives the flash: NaN in, NaN out
    calib_record_t n;
    calib_record_init(&n);
    Flash f;
    ASSERT_EQ(calib_store_save(&f.hal, 0, &n), 0);
    calib_record_t out;
    ASSERT_EQ(calib_store_load(&f.hal, 0, &out, nullptr, nullptr), 0);
    EXPECT_TRUE(std::isnan(out.mag_sigma[4]));
    EXPECT_TRUE(std::isnan(out.accel_sigma[0]));
    EXPECT_TRUE(std::isnan(out.gyro_rot_rms_after_rad));
    EXPECT_EQ(out.flags, 0);
}

TEST(CalibStore, AHandBuiltVersion1SlotLoadsWithTheNewFieldsNotAvailable)
{
    const V1 v;
    for (int slot = 0; slot < 2; slot++) {
        Flash f;
        const std::vector<uint8_t> img = v1_slot(v, CALIB_REC_GYRO_SM);  // a stray bit 3 is ignored
        std::memcpy(&f.mem[(size_t)slot * kPage], img.data(), img.size());
        calib_record_t out;
        int got_slot = -1;
        uint32_t seq = 0;
        ASSERT_EQ(calib_store_load(&f.hal, 0, &out, &got_slot, &seq), 0) << slot;
        EXPECT_EQ(got_slot, slot);
        EXPECT_EQ(seq, v.seq);
        expect_v1_values(out, v);
        // a torn version 1 slot (CRC wrong) is not loaded
        f.mem[(size_t)slot * kPage + 100] ^= 0x10;
        EXPECT_EQ(calib_store_load(&f.hal, 0, &out, nullptr, nullptr), IBB_ENOENT);
    }
    // a version 1 header claiming the version 2 length is not read as either
    Flash f;
    std::vector<uint8_t> img = v1_slot(v);
    img[6] = (uint8_t)CALIB_STORE_PAYLOAD;
    img[7] = (uint8_t)(CALIB_STORE_PAYLOAD >> 8);
    std::memcpy(&f.mem[0], img.data(), img.size());
    calib_record_t out;
    EXPECT_EQ(calib_store_load(&f.hal, 0, &out, nullptr, nullptr), IBB_ENOENT);
}

TEST(CalibStore, AVersion2SaveOverAVersion1RecordGoesToTheOtherSlotAndWins)
{
    const V1 v;
    Flash f;
    const std::vector<uint8_t> img = v1_slot(v);
    std::memcpy(&f.mem[0], img.data(), img.size());
    const calib_record_t b = record(2);
    ASSERT_EQ(calib_store_save(&f.hal, 0, &b), 0);
    for (size_t i = 0; i < img.size(); i++) ASSERT_EQ(f.mem[i], img[i]) << i;  // untouched
    calib_record_t out;
    int slot;
    uint32_t seq;
    ASSERT_EQ(calib_store_load(&f.hal, 0, &out, &slot, &seq), 0);
    EXPECT_EQ(slot, 1);
    EXPECT_EQ(seq, v.seq + 1u);
    EXPECT_TRUE(same(out, b));
    // the next save replaces the version 1 record (slot 0): the version 2 one stays
    const calib_record_t c = record(3);
    ASSERT_EQ(calib_store_save(&f.hal, 0, &c), 0);
    ASSERT_EQ(calib_store_load(&f.hal, 0, &out, &slot, &seq), 0);
    EXPECT_EQ(slot, 0);
    EXPECT_TRUE(same(out, c));
}

TEST(CalibStore, PowerCutAtEveryStepOfAVersion2SaveOverAVersion1RecordKeepsIt)
{
    const V1 v;
    const std::vector<uint8_t> img = v1_slot(v);
    const calib_record_t next = record(9);
    long total = -1;
    for (long cut = 0; total < 0 || cut < total; cut++) {
        Flash f;
        std::memcpy(&f.mem[0], img.data(), img.size());
        if (total < 0) {  // count the operations of one save first
            ASSERT_EQ(calib_store_save(&f.hal, 0, &next), 0);
            total = f.ops;
            ASSERT_EQ(total, 1 + 9 + 1);
            cut = -1;
            continue;
        }
        f.cut_at = cut;
        EXPECT_LT(calib_store_save(&f.hal, 0, &next), 0) << "cut " << cut;
        f.dead = false;
        f.cut_at = -1;
        calib_record_t out;
        uint32_t seq;
        ASSERT_EQ(calib_store_load(&f.hal, 0, &out, nullptr, &seq), 0) << "cut " << cut;
        EXPECT_EQ(seq, v.seq);
        expect_v1_values(out, v);
        ASSERT_EQ(calib_store_save(&f.hal, 0, &next), 0) << "cut " << cut;
        ASSERT_EQ(calib_store_load(&f.hal, 0, &out, nullptr, &seq), 0);
        EXPECT_TRUE(same(out, next));
        EXPECT_EQ(seq, v.seq + 1u);
    }
}

TEST(CalibStore, AFlashThatDoesNotTakeTheBitsFailsTheReadBack)
{
    // a byte of the body (one that is not 0xFF in the image) or of the CRC silently not programmed
    for (long at : {(long)kPage + 20, (long)(kPage + CALIB_STORE_HDR + CALIB_STORE_PAYLOAD)}) {
        Flash f;
        const calib_record_t a = record(1), b = record(2);
        ASSERT_EQ(calib_store_save(&f.hal, 0, &a), 0);
        f.ignore_at = at;
        EXPECT_EQ(calib_store_save(&f.hal, 0, &b), IBB_EIO) << at;
        calib_record_t out;
        uint32_t seq;
        ASSERT_EQ(calib_store_load(&f.hal, 0, &out, nullptr, &seq), 0);
        EXPECT_EQ(seq, 1u);
        EXPECT_TRUE(same(out, a));
    }
}
