// Event-record journal (firmware/record/store.c) on a flash model with the STM32F3 rules: 2 KB pages
// erased to 0xFF, half-word programming of erased half-words only (a refused program is a test
// failure), erase counts per page (wear), and power cuts at any operation.
//
// The power-cut test writes a record and cuts the power at EVERY flash operation of its write
// sequence (header, every payload chunk, the trailer and the page erases it needs), in three ways
// each (operation not started, half done with a half-word partly programmed / a page partly
// erased, done but not acknowledged); after each cut it reboots (mounts again) and checks that the
// earlier records are byte-identical, that the new one is either complete and identical or absent
// (present only when its commit word was fully programmed), and that the store then writes and
// reads a further record.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstring>
#include <vector>

extern "C" {
#include "hal/err.h"
#include "record/record.h"
#include "record/store.h"
}

namespace {

constexpr uint32_t kPage = 2048;
constexpr uint32_t kPages = 16;

struct SimFlash {
    std::vector<uint8_t> mem = std::vector<uint8_t>(kPage * kPages, 0xFF);
    std::vector<uint32_t> erases = std::vector<uint32_t>(kPages, 0);
    long ops = 0;       // flash operations (program or erase calls) so far
    long cut_at = -1;   // operation index at which the power fails
    int cut_mode = 0;   // 0 not started, 1 half done, 2 done but not acknowledged
    bool dead = false;
    uint32_t rng = 12345;
    uint32_t violations = 0;  // programs of a half-word that was neither erased nor equal
    hal_flash_t hal{};

    uint32_t rand()
    {
        rng = rng * 1664525u + 1013904223u;
        return rng >> 8;
    }

    static int read(void *ctx, uint32_t off, uint8_t *buf, size_t len)
    {
        auto *f = static_cast<SimFlash *>(ctx);
        if (off > f->mem.size() || len > f->mem.size() - off) return IBB_EINVAL;
        std::memcpy(buf, &f->mem[off], len);
        return IBB_OK;
    }

    static int program(void *ctx, uint32_t off, const uint8_t *buf, size_t len)
    {
        auto *f = static_cast<SimFlash *>(ctx);
        if (f->dead) return IBB_EIO;
        if (off > f->mem.size() || len > f->mem.size() - off || (off & 1u) || (len & 1u)) return IBB_EINVAL;
        for (size_t i = 0; i < len; i += 2) {  // the F3 driver refuses the whole call first
            const uint16_t old = static_cast<uint16_t>(f->mem[off + i] | (f->mem[off + i + 1] << 8));
            const uint16_t v = static_cast<uint16_t>(buf[i] | (buf[i + 1] << 8));
            if (old != 0xFFFFu && old != v) {
                f->violations++;
                return IBB_EINVAL;
            }
        }
        const long op = f->ops++;
        size_t n = len;
        if (op == f->cut_at) {
            f->dead = true;
            if (f->cut_mode == 0) return IBB_EIO;
            if (f->cut_mode == 1) {
                n = (len / 2 / 2) * 2;  // half of the half-words complete ...
                for (size_t i = 0; i < n; i++) f->mem[off + i] &= buf[i];
                if (n < len) {          // ... and the next one only partly: a subset of its zero bits
                    f->mem[off + n] &= static_cast<uint8_t>(buf[n] | (f->rand() & 0xFFu));
                    f->mem[off + n + 1] &= static_cast<uint8_t>(buf[n + 1] | (f->rand() & 0xFFu));
                }
                return IBB_EIO;
            }
        }
        for (size_t i = 0; i < n; i++) f->mem[off + i] &= buf[i];
        return op == f->cut_at ? IBB_EIO : IBB_OK;
    }

    static int erase(void *ctx, uint32_t off)
    {
        auto *f = static_cast<SimFlash *>(ctx);
        if (f->dead) return IBB_EIO;
        if (off >= f->mem.size()) return IBB_EINVAL;
        const uint32_t p = off / kPage;
        const long op = f->ops++;
        if (op == f->cut_at) {
            f->dead = true;
            if (f->cut_mode == 0) return IBB_EIO;
            if (f->cut_mode == 1) {  // interrupted erase: some bytes erased, the rest as they were
                for (uint32_t i = 0; i < kPage; i++)
                    if (f->rand() & 1u) f->mem[p * kPage + i] = 0xFF;
                return IBB_EIO;
            }
        }
        std::memset(&f->mem[p * kPage], 0xFF, kPage);
        f->erases[p]++;
        return op == f->cut_at ? IBB_EIO : IBB_OK;
    }

    SimFlash()
    {
        hal.read = read;
        hal.program = program;
        hal.erase_page = erase;
        hal.page_size = kPage;
        hal.size = kPage * kPages;
        hal.ctx = this;
    }
};

store_config_t config(const SimFlash &f, uint32_t pages = kPages)
{
    store_config_t c{};
    c.flash = &f.hal;
    c.offset = 0;
    c.size = pages * kPage;
    c.chunk_bytes = 32;
    c.reserve_bytes = RECORD_MAX_BYTES + STORE_HDR + STORE_TRL;
    return c;
}

// A record with every field set from a seed (distinct records compare different).
ibb_record_t make_record(uint32_t seed, uint16_t raw_n = 150)
{
    ibb_record_t r;
    std::memset(&r, 0, sizeof(r));
    uint32_t x = seed * 2654435761u + 1u;
    auto nx = [&]() { x = x * 1103515245u + 12345u; return (x >> 8) & 0xFFFFu; };
    r.event_no = static_cast<uint16_t>(seed);
    r.crash_no = static_cast<uint16_t>(seed);
    r.mode = 0;
    r.tier = seed & 1u;
    r.nav_state = 1;
    r.flags = RECORD_F_COMPLETE | RECORD_F_UTC_VALID;
    r.t0_us = 1000000ull * seed + nx();
    r.trigger_us = r.t0_us + 45000;
    r.end_us = r.t0_us + 300000;
    r.utc_year = 2024; r.utc_month = 5; r.utc_day = 14; r.utc_hour = 9; r.utc_min = 1; r.utc_sec = 2.5f;
    r.lat_deg = 45.4946 + 1e-6 * nx();
    r.lon_deg = -73.5627 - 1e-6 * nx();
    r.h_m = -7.0f; r.sigma_h_m = 2.5f; r.heading_deg = 60.0f; r.speed_mps = 8.0f;
    r.dv_lon_kmh = -12.0f; r.dv_lat_kmh = 0.5f; r.max_dv_kmh = 12.01f; r.max_dv_ms = 95.0f;
    r.since_prev_s = -1.0f;
    r.clipped_samples = seed;
    for (unsigned i = 0; i < RECORD_PULSE_N; i++) { r.pulse_lon_kmh[i] = -0.5f * i; r.pulse_lat_kmh[i] = 0.01f * i; }
    r.pre_n = RECORD_PRE_N;
    for (unsigned i = 0; i < RECORD_PRE_N; i++) {
        r.pre_speed_mps[i] = 8.0f; r.pre_accel_mps2[i] = 0.1f * i; r.pre_yaw_rate_dps[i] = 1.0f;
        r.pre_lat_e7[i] = 454946000 + static_cast<int32_t>(i); r.pre_lon_e7[i] = -735627000;
    }
    r.accel_mps2_per_count = 0.0392266f; r.gyro_rads_per_count = 0.000305433f;
    r.raw_n = raw_n; r.raw_pre = raw_n / 3; r.raw_hz = 200;
    for (unsigned i = 0; i < raw_n; i++) {
        for (int k = 0; k < 3; k++) {
            r.raw[i].accel[k] = static_cast<int16_t>(nx());
            r.raw[i].gyro[k] = static_cast<int16_t>(nx());
        }
        r.raw[i].flags = static_cast<uint16_t>(nx());
    }
    std::strcpy(r.fw_version, "ibb 0.1.0");
    r.cal_id = 7;
    return r;
}

std::vector<uint8_t> enc(const ibb_record_t &r)
{
    std::vector<uint8_t> b(RECORD_MAX_BYTES);
    const int n = record_encode(&r, b.data(), b.size());
    EXPECT_GT(n, 0);
    b.resize(n > 0 ? n : 0);
    return b;
}

// Write until the store is idle; returns the flash operations used. Fails the test if any call
// did more than one operation.
long drain(store_t *s, SimFlash *f, bool allow_erase = false, int max_steps = 100000)
{
    const long start = f->ops;
    for (int i = 0; i < max_steps; i++) {
        const long before = f->ops;
        const int rc = store_step(s, allow_erase);
        EXPECT_LE(f->ops - before, 1) << "one flash operation per step";
        store_status_t st;
        store_get_status(s, &st);
        if (f->dead || (!st.busy && rc <= 0)) break;
    }
    return f->ops - start;
}

std::vector<uint8_t> read_back(const store_t *s, uint32_t i)
{
    ibb_record_t r;
    std::vector<uint8_t> buf(RECORD_MAX_BYTES);
    EXPECT_EQ(store_read(s, i, &r, buf.data(), buf.size()), IBB_OK) << "record " << i;
    return enc(r);
}

TEST(RecordStore, AppendsReadsBackAndRemounts)
{
    SimFlash f;
    store_t s;
    const store_config_t c = config(f);
    ASSERT_EQ(store_mount(&s, &c), IBB_OK);
    EXPECT_EQ(store_count(&s), 0u);
    std::vector<std::vector<uint8_t>> want;
    for (uint32_t k = 1; k <= 3; k++) {
        ibb_record_t r = make_record(k);
        ASSERT_EQ(store_append(&s, &r), IBB_OK);
        EXPECT_EQ(r.seq, k);
        EXPECT_TRUE(r.flags & RECORD_F_LOCKED);
        want.push_back(enc(r));
        drain(&s, &f);
    }
    EXPECT_EQ(f.violations, 0u);
    ASSERT_EQ(store_count(&s), 3u);
    for (uint32_t i = 0; i < 3; i++) EXPECT_EQ(read_back(&s, i), want[i]);
    store_t s2;
    ASSERT_EQ(store_mount(&s2, &c), IBB_OK);
    ASSERT_EQ(store_count(&s2), 3u);
    for (uint32_t i = 0; i < 3; i++) EXPECT_EQ(read_back(&s2, i), want[i]);
    store_status_t st;
    store_get_status(&s2, &st);
    EXPECT_EQ(st.next_seq, 4u);
    EXPECT_EQ(st.torn, 0u);
    // A flipped payload bit is caught by the CRC on read and at mount.
    f.mem[STORE_HDR + 40] ^= 0x01;
    ibb_record_t r;
    std::vector<uint8_t> buf(RECORD_MAX_BYTES);
    EXPECT_EQ(store_read(&s2, 0, &r, buf.data(), buf.size()), IBB_EBADMSG);
    store_t s3;
    ASSERT_EQ(store_mount(&s3, &c), IBB_OK);
    EXPECT_EQ(store_count(&s3), 2u);
    store_get_status(&s3, &st);
    EXPECT_EQ(st.torn, 1u);
}

TEST(RecordStore, OneRecordQueuedAtATime)
{
    SimFlash f;
    store_t s;
    const store_config_t c = config(f);
    s = store_t{};
    EXPECT_FALSE(store_can_append(&s)) << "not mounted";
    ASSERT_EQ(store_mount(&s, &c), IBB_OK);
    EXPECT_TRUE(store_can_append(&s));
    ibb_record_t r1 = make_record(1), r2 = make_record(2);
    ASSERT_EQ(store_append(&s, &r1), IBB_OK);
    EXPECT_FALSE(store_can_append(&s)) << "the queued record is being written";
    EXPECT_EQ(store_append(&s, &r2), IBB_ENOSPC);
    store_status_t st;
    store_get_status(&s, &st);
    EXPECT_EQ(st.dropped_queue, 1u);
    drain(&s, &f);
    EXPECT_TRUE(store_can_append(&s));
    ASSERT_EQ(store_append(&s, &r2), IBB_OK);
    drain(&s, &f);
    ASSERT_EQ(store_count(&s), 2u);
    EXPECT_EQ(read_back(&s, 0), enc(r1));
    EXPECT_EQ(read_back(&s, 1), enc(r2));
}

TEST(RecordStore, FullStoreIsReportedAndNothingIsOverwritten)
{
    SimFlash f;
    store_t s;
    const store_config_t c = config(f, 4);  // 8 KB: two records of ~2.7 KB and a bit
    ASSERT_EQ(store_mount(&s, &c), IBB_OK);
    std::vector<std::vector<uint8_t>> want;
    int full_at = -1;
    for (uint32_t k = 1; k <= 6; k++) {
        ibb_record_t r = make_record(k);
        ASSERT_EQ(store_append(&s, &r), IBB_OK);
        const std::vector<uint8_t> e = enc(r);
        const uint32_t before = store_count(&s);
        drain(&s, &f);
        if (store_count(&s) == before + 1) {
            want.push_back(e);
        } else if (full_at < 0) {
            full_at = static_cast<int>(k);
        }
    }
    // Entries are packed back to back (4-byte aligned), so as many fit as the region holds.
    const size_t ext = STORE_HDR + ((want[0].size() + 3u) & ~size_t(3)) + STORE_TRL;
    const size_t fits = 4u * kPage / ext;
    ASSERT_EQ(want.size(), fits);
    EXPECT_EQ(full_at, static_cast<int>(fits) + 1);
    store_status_t st;
    store_get_status(&s, &st);
    EXPECT_TRUE(st.full);
    EXPECT_EQ(st.dropped_full, 6u - fits);
    EXPECT_EQ(st.last_err, IBB_ENOSPC);
    for (uint32_t i = 0; i < fits; i++) EXPECT_EQ(read_back(&s, i), want[i]);
    for (uint32_t p = 0; p < 4; p++) EXPECT_EQ(f.erases[p], 0u) << "blank pages need no erase";
    store_t s2;  // still full after a reboot: the free tail is smaller than a record
    ASSERT_EQ(store_mount(&s2, &c), IBB_OK);
    ASSERT_EQ(store_count(&s2), fits);
}

TEST(RecordStore, EraseAllIsGuardedAndOnePagePerStep)
{
    SimFlash f;
    store_t s;
    const store_config_t c = config(f);
    ASSERT_EQ(store_mount(&s, &c), IBB_OK);
    ibb_record_t r = make_record(1);
    ASSERT_EQ(store_append(&s, &r), IBB_OK);
    EXPECT_EQ(store_erase_all(&s, STORE_ERASE_GUARD), IBB_EBUSY);  // a write is pending
    drain(&s, &f);
    EXPECT_EQ(store_erase_all(&s, 0u), IBB_EINVAL);
    EXPECT_EQ(store_count(&s), 1u);
    ASSERT_EQ(store_erase_all(&s, STORE_ERASE_GUARD), IBB_OK);
    const long ops = drain(&s, &f);
    EXPECT_EQ(ops, static_cast<long>(kPages));
    for (uint32_t p = 0; p < kPages; p++) EXPECT_EQ(f.erases[p], 1u);
    EXPECT_EQ(store_count(&s), 0u);
    store_t s2;
    ASSERT_EQ(store_mount(&s2, &c), IBB_OK);
    EXPECT_EQ(store_count(&s2), 0u);
}

TEST(RecordStore, DirtyPagesAreErasedAheadOnlyWhenAllowedAndOnce)
{
    SimFlash f;
    for (uint32_t i = 3 * kPage; i < kPages * kPage; i++) f.mem[i] = static_cast<uint8_t>(i * 7u);
    store_t s;
    const store_config_t c = config(f);
    ASSERT_EQ(store_mount(&s, &c), IBB_OK);
    EXPECT_EQ(drain(&s, &f, false), 0);  // nothing queued, erasing not allowed: no operation
    const long n = drain(&s, &f, true);  // reserve: pages within one record of the head
    EXPECT_EQ(n, 0) << "head at 0: the reserve (pages 0-1) is blank";
    for (uint32_t k = 1; k <= 4; k++) {
        ibb_record_t r = make_record(k);
        ASSERT_EQ(store_append(&s, &r), IBB_OK);
        drain(&s, &f, false);
        drain(&s, &f, true);
    }
    EXPECT_EQ(store_count(&s), 4u);
    EXPECT_EQ(f.violations, 0u);
    for (uint32_t p = 0; p < kPages; p++) EXPECT_LE(f.erases[p], 1u) << "page " << p;
    store_status_t st;
    store_get_status(&s, &st);
    EXPECT_GE(st.erases, 3u);
}

TEST(RecordStore, NeverErasedRegionMountsAndResumesAtTheNextPage)
{
    SimFlash f;
    for (auto &b : f.mem) b = 0x5A;  // never erased: page 0 reads as one corrupt header
    store_t s;
    const store_config_t c = config(f);
    ASSERT_EQ(store_mount(&s, &c), IBB_OK);
    EXPECT_EQ(store_count(&s), 0u);
    store_status_t st;
    store_get_status(&s, &st);
    EXPECT_EQ(st.corrupt, 1u);
    EXPECT_EQ(st.capacity_left, (kPages - 1) * kPage) << "page 0 is given up, not erased";
    ibb_record_t r = make_record(9);
    ASSERT_EQ(store_append(&s, &r), IBB_OK);
    const std::vector<uint8_t> want = enc(r);
    drain(&s, &f);
    ASSERT_EQ(store_count(&s), 1u);
    EXPECT_EQ(f.erases[0], 0u);
    EXPECT_EQ(f.erases[1], 1u);
    EXPECT_EQ(f.violations, 0u);
    store_t s2;
    ASSERT_EQ(store_mount(&s2, &c), IBB_OK);
    ASSERT_EQ(store_count(&s2), 1u);
    EXPECT_EQ(read_back(&s2, 0), want);
    // After the guarded erase the whole region is usable again.
    ASSERT_EQ(store_erase_all(&s2, STORE_ERASE_GUARD), IBB_OK);
    drain(&s2, &f);
    store_get_status(&s2, &st);
    EXPECT_EQ(st.capacity_left, kPages * kPage);
}

TEST(RecordStore, PowerCutDuringAnEraseAheadKeepsTheRecords)
{
    for (int mode = 0; mode < 3; mode++) {
        SimFlash f;
        for (uint32_t i = 2 * kPage; i < kPages * kPage; i++) f.mem[i] = static_cast<uint8_t>(i * 13u);
        const store_config_t c = config(f);
        store_t s;
        ASSERT_EQ(store_mount(&s, &c), IBB_OK);
        ibb_record_t r = make_record(1);
        ASSERT_EQ(store_append(&s, &r), IBB_OK);
        const std::vector<uint8_t> want = enc(r);
        drain(&s, &f, false);
        ASSERT_EQ(store_count(&s), 1u);
        f.cut_at = f.ops;  // the next operation: the erase of page 2 ahead of the head
        f.cut_mode = mode;
        EXPECT_LT(store_step(&s, true), 0);
        ASSERT_TRUE(f.dead);
        f.dead = false;
        f.cut_at = -1;
        store_t m;
        ASSERT_EQ(store_mount(&m, &c), IBB_OK);
        ASSERT_EQ(store_count(&m), 1u) << "mode " << mode;
        EXPECT_EQ(read_back(&m, 0), want);
        for (uint32_t k = 2; k <= 4; k++) {
            ibb_record_t q = make_record(k);
            ASSERT_EQ(store_append(&m, &q), IBB_OK);
            drain(&m, &f, false);
        }
        ASSERT_EQ(store_count(&m), 4u) << "mode " << mode;
        EXPECT_EQ(read_back(&m, 0), want);
        EXPECT_EQ(f.violations, 0u);
    }
}

TEST(RecordStore, PowerCutAtEveryFlashOperationOfAWrite)
{
    // Pages 3.. hold old data, so the record under test streams across page 2 into pages 3 and 4
    // and its write sequence includes two page erases.
    SimFlash base;
    for (uint32_t i = 3 * kPage; i < kPages * kPage; i++) base.mem[i] = static_cast<uint8_t>(0xA5 ^ i);
    const store_config_t c = config(base);
    std::vector<std::vector<uint8_t>> before;
    {
        store_t s;
        ASSERT_EQ(store_mount(&s, &c), IBB_OK);
        for (uint32_t k = 1; k <= 2; k++) {
            ibb_record_t r = make_record(k);
            ASSERT_EQ(store_append(&s, &r), IBB_OK);
            before.push_back(enc(r));
            drain(&s, &base);
        }
        ASSERT_EQ(store_count(&s), 2u);
    }
    const std::vector<uint8_t> image = base.mem;

    // The uninterrupted sequence: how many operations, and which.
    ibb_record_t rec3 = make_record(3);
    std::vector<uint8_t> want3;
    long n_ops = 0;
    {
        SimFlash f;
        f.mem = image;
        const store_config_t cf = config(f);
        store_t s;
        ASSERT_EQ(store_mount(&s, &cf), IBB_OK);
        ibb_record_t r = rec3;
        ASSERT_EQ(store_append(&s, &r), IBB_OK);
        want3 = enc(r);
        n_ops = drain(&s, &f);
        ASSERT_EQ(store_count(&s), 3u);
        store_status_t st;
        store_get_status(&s, &st);
        EXPECT_GE(st.erases_in_write, 1u);
        EXPECT_EQ(n_ops, static_cast<long>(st.programs + st.erases));
    }
    ASSERT_GT(n_ops, 80);  // header + ~84 chunks of 32 B + trailer + the erases
    RecordProperty("flash_operations_of_the_write", static_cast<int>(n_ops));
    std::printf("power-cut test: %ld flash operations in the write, %ld cuts\n", n_ops, 3 * n_ops);

    int checked = 0;
    for (long k = 0; k < n_ops; k++) {
        for (int mode = 0; mode < 3; mode++) {
            SimFlash f;
            f.mem = image;
            f.rng = static_cast<uint32_t>(k * 3 + mode + 1);
            const store_config_t cf = config(f);
            store_t s;
            ASSERT_EQ(store_mount(&s, &cf), IBB_OK);
            ibb_record_t r = rec3;
            ASSERT_EQ(store_append(&s, &r), IBB_OK);
            f.cut_at = k;
            f.cut_mode = mode;
            drain(&s, &f);
            ASSERT_TRUE(f.dead) << "cut " << k;
            // Reboot.
            f.dead = false;
            f.cut_at = -1;
            store_t m;
            ASSERT_EQ(store_mount(&m, &cf), IBB_OK) << "cut " << k << " mode " << mode;
            const uint32_t n = store_count(&m);
            // Only a fully programmed trailer commits the record.
            const bool committed = (k == n_ops - 1 && mode == 2);
            ASSERT_EQ(n, committed ? 3u : 2u) << "cut at op " << k << " mode " << mode;
            for (uint32_t i = 0; i < 2; i++) ASSERT_EQ(read_back(&m, i), before[i]) << "cut " << k;
            if (committed) {
                ASSERT_EQ(read_back(&m, 2), want3);
            }
            // The store goes on: a new record is written and read back, the old ones still intact.
            ibb_record_t r4 = make_record(4);
            ASSERT_EQ(store_append(&m, &r4), IBB_OK);
            const std::vector<uint8_t> want4 = enc(r4);
            drain(&m, &f);
            store_status_t sm;
            store_get_status(&m, &sm);
            ASSERT_EQ(store_count(&m), n + 1) << "cut " << k << " mode " << mode << " err " << sm.last_err
                                              << " full " << sm.full << " corrupt " << sm.corrupt << " torn "
                                              << sm.torn << " left " << sm.capacity_left;
            ASSERT_EQ(read_back(&m, n), want4);
            EXPECT_GT(r4.seq, 3u - (committed ? 0u : 1u));
            store_t m2;
            ASSERT_EQ(store_mount(&m2, &cf), IBB_OK);
            ASSERT_EQ(store_count(&m2), n + 1);
            for (uint32_t i = 0; i < 2; i++) ASSERT_EQ(read_back(&m2, i), before[i]);
            ASSERT_EQ(read_back(&m2, n), want4);
            ASSERT_EQ(f.violations, 0u) << "programmed a non-erased half-word after cut " << k;
            checked++;
        }
    }
    EXPECT_EQ(checked, 3 * n_ops);
}

}  // namespace
