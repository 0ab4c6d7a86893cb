// L3GD20 driver specification, run against the host board's SPI register model.
//
// Expected counts are computed by hand: 100 dps at +-250 dps = 100 / 0.00875 = 11428.6 -> 11429.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>

extern "C" {
#include "drivers/l3gd20.h"
#include "hal_host/host_board.h"
}

namespace {

constexpr float kDegToRad = 3.14159265358979f / 180.0f;

class Gyro : public ::testing::Test {
protected:
    void SetUp() override
    {
        hb = std::make_unique<host_board_t>();
        host_board_init(hb.get());
        cfg.bus = &hb->hal.spi_gyro;
        cfg.fs = L3GD20_FS_500DPS;
        cfg.odr_hz = 0; // driver default
        cfg.use_fifo = false;
    }
    int init()
    {
        return l3gd20_init(&dev, &cfg, &id);
    }
    void set_dps(float x, float y, float z)
    {
        const float r[3] = { x * kDegToRad, y * kDegToRad, z * kDegToRad };
        host_l3gd20_set_rate(hb.get(), r);
    }
    void set_counts(int x, int y, int z)
    {
        const float r[3] = { x * dev.rads_per_count, y * dev.rads_per_count, z * dev.rads_per_count };
        host_l3gd20_set_rate(hb.get(), r);
    }
    l3gd20_sample_t read_ok()
    {
        l3gd20_sample_t s;
        EXPECT_EQ(l3gd20_read(&dev, &s), IBB_OK);
        return s;
    }
    std::unique_ptr<host_board_t> hb;
    l3gd20_config_t cfg{};
    l3gd20_t dev{};
    uint8_t id = 0;
};

} // namespace

TEST_F(Gyro, InitWritesTheExpectedRegistersWithThe380HzDefault)
{
    ASSERT_EQ(init(), IBB_OK);
    EXPECT_EQ(id, 0xD4);
    const uint8_t *r = hb->l3gd20.regs;
    EXPECT_EQ(r[0x20], 0xAF); // DR 380 Hz 0x80 | BW 0x20 | PD 0x08 | Z/Y/X 0x07
    EXPECT_EQ(r[0x23], 0x90); // BDU 0x80 | +-500 dps 0x10
    EXPECT_EQ(r[0x22], 0x08); // I2_DRDY
    EXPECT_EQ(r[0x24], 0x00); // FIFO off
    EXPECT_EQ(r[0x2E], 0x00); // bypass
}

TEST_F(Gyro, EveryRateRangeAndTheFifoMapToTheirBits)
{
    const struct { uint16_t hz; uint8_t ctrl1; } odr[] = { { 95, 0x2F }, { 190, 0x6F }, { 380, 0xAF }, { 760, 0xEF } };
    for (auto &o : odr) {
        cfg.odr_hz = o.hz;
        ASSERT_EQ(init(), IBB_OK);
        EXPECT_EQ(hb->l3gd20.regs[0x20], o.ctrl1) << o.hz;
    }
    const struct { l3gd20_fs_t fs; uint8_t ctrl4; } fs[] = {
        { L3GD20_FS_250DPS, 0x80 }, { L3GD20_FS_500DPS, 0x90 }, { L3GD20_FS_2000DPS, 0xA0 } };
    for (auto &f : fs) {
        cfg.fs = f.fs;
        ASSERT_EQ(init(), IBB_OK);
        EXPECT_EQ(hb->l3gd20.regs[0x23], f.ctrl4);
    }
    cfg.use_fifo = true;
    ASSERT_EQ(init(), IBB_OK);
    EXPECT_EQ(hb->l3gd20.regs[0x24], 0x40); // FIFO_EN
    EXPECT_EQ(hb->l3gd20.regs[0x2E], 0x40); // stream mode
    cfg.odr_hz = 200; // the chip has no 200 Hz
    EXPECT_EQ(init(), IBB_EINVAL);
}

TEST(GyroTables, SensitivityInRadiansPerSecondPerCount)
{
    EXPECT_FLOAT_EQ(l3gd20_rads_per_count(L3GD20_FS_250DPS), 8.75e-3f * kDegToRad);
    EXPECT_FLOAT_EQ(l3gd20_rads_per_count(L3GD20_FS_500DPS), 17.5e-3f * kDegToRad);
    EXPECT_FLOAT_EQ(l3gd20_rads_per_count(L3GD20_FS_2000DPS), 70e-3f * kDegToRad);
    l3gd20_fs_t fs;
    EXPECT_EQ(l3gd20_fs_from_dps(2000, &fs), IBB_OK);
    EXPECT_EQ(fs, L3GD20_FS_2000DPS);
    EXPECT_EQ(l3gd20_fs_from_dps(245, &fs), IBB_EINVAL);
}

TEST_F(Gyro, CountsForEveryRangeHandComputed)
{
    // 100, -50, 1 dps; counts = round(dps / (mdps/1000))
    const struct { l3gd20_fs_t fs; int16_t raw[3]; } v[] = {
        { L3GD20_FS_250DPS, { 11429, -5714, 114 } },  // 11428.57, -5714.29, 114.29
        { L3GD20_FS_500DPS, { 5714, -2857, 57 } },    // 5714.29, -2857.14, 57.14
        { L3GD20_FS_2000DPS, { 1429, -714, 14 } },    // 1428.57, -714.29, 14.29
    };
    for (auto &c : v) {
        cfg.fs = c.fs;
        ASSERT_EQ(init(), IBB_OK);
        set_dps(100, -50, 1);
        l3gd20_sample_t s = read_ok();
        EXPECT_TRUE(s.flags & L3GD20_F_NEW);
        EXPECT_FALSE(s.flags & L3GD20_F_CLIP);
        for (int i = 0; i < 3; i++) EXPECT_EQ(s.gyro_raw[i], c.raw[i]) << c.fs << " axis " << i;
        EXPECT_NEAR(s.gyro_raw[0] * dev.rads_per_count, 100 * kDegToRad, 0.5f * dev.rads_per_count + 1e-6f);
    }
}

TEST_F(Gyro, FullScaleClipsAndIsFlagged)
{
    cfg.fs = L3GD20_FS_250DPS;
    ASSERT_EQ(init(), IBB_OK);
    set_dps(400, -400, 0);
    l3gd20_sample_t s = read_ok();
    EXPECT_EQ(s.gyro_raw[0], 32767);
    EXPECT_EQ(s.gyro_raw[1], -32768);
    EXPECT_TRUE(s.flags & L3GD20_F_CLIP);
}

TEST_F(Gyro, TemperatureByteIsSignedMinusOneCountPerDegree)
{
    ASSERT_EQ(init(), IBB_OK);
    hb->l3gd20.temp_c = 30.0f; // the model puts 0 at 25 deg C
    set_dps(0, 0, 0);
    EXPECT_EQ(read_ok().temp_raw, -5);
    hb->l3gd20.temp_c = 10.0f;
    set_dps(0, 0, 0);
    EXPECT_EQ(read_ok().temp_raw, 15);
}

TEST_F(Gyro, NewFlagDataReadyLineAndFrozenSensor)
{
    ASSERT_EQ(init(), IBB_OK);
    EXPECT_EQ(hb->hal.gpio.read(hb->hal.gpio.ctx, HAL_LINE_GYRO_DRDY), 0);
    set_dps(10, 0, 0);
    EXPECT_EQ(hb->hal.gpio.read(hb->hal.gpio.ctx, HAL_LINE_GYRO_DRDY), 1);
    l3gd20_sample_t s = read_ok();
    EXPECT_TRUE(s.flags & L3GD20_F_NEW);
    EXPECT_EQ(hb->hal.gpio.read(hb->hal.gpio.ctx, HAL_LINE_GYRO_DRDY), 0);
    s = read_ok();
    EXPECT_FALSE(s.flags & L3GD20_F_NEW);
    hb->faults.gyro_frozen = true;
    set_dps(20, 0, 0);
    s = read_ok();
    EXPECT_FALSE(s.flags & L3GD20_F_NEW);
    EXPECT_EQ(s.gyro_raw[0], 571); // 10 / 0.0175 = 571.4: the old sample
}

TEST_F(Gyro, L3gd20hAndOtherIdentitiesAreRejected)
{
    hb->faults.gyro_whoami = 0xD7; // L3GD20H: different part, different tables
    EXPECT_EQ(init(), IBB_ENODEV);
    EXPECT_EQ(id, 0xD7);
    EXPECT_FALSE(dev.ready);
    l3gd20_sample_t s;
    EXPECT_EQ(l3gd20_read(&dev, &s), IBB_EINVAL);
    hb->faults.gyro_whoami = 0;
    hb->faults.spi_garbage = true; // no chip answering: MISO floats high
    EXPECT_EQ(init(), IBB_ENODEV);
    EXPECT_EQ(id, 0xFF);
    hb->faults.spi_garbage = false;
    EXPECT_EQ(init(), IBB_OK);
}

TEST_F(Gyro, GarbageOnTheBusOrAResetChipIsDetectedOnRead)
{
    ASSERT_EQ(init(), IBB_OK);
    hb->faults.spi_garbage = true;
    l3gd20_sample_t s;
    EXPECT_EQ(l3gd20_read(&dev, &s), IBB_EIO);
    EXPECT_TRUE(s.flags & L3GD20_F_ERR);
    EXPECT_FALSE(s.flags & L3GD20_F_NEW);
    EXPECT_EQ(s.gyro_raw[0], 0);
    hb->faults.spi_garbage = false;
    set_dps(10, 0, 0);
    EXPECT_EQ(read_ok().gyro_raw[0], 571);
    hb->l3gd20.regs[0x20] = 0x07; // brown-out: back to the power-down reset value
    EXPECT_EQ(l3gd20_read(&dev, &s), IBB_EIO);
    EXPECT_GE(dev.errors, 2u);
}

// The application reads through l3gd20_read_latest (its gyro runs without the FIFO): the same
// sample, flags and errors as l3gd20_read on such a device, and no read of an uninitialised one.
TEST_F(Gyro, ReadLatestIsTheReadOfADeviceWithoutTheFifo)
{
    l3gd20_sample_t a, b;
    EXPECT_EQ(l3gd20_read_latest(&dev, &a), IBB_EINVAL); // not initialised
    EXPECT_EQ(l3gd20_read_latest(nullptr, &a), IBB_EINVAL);
    ASSERT_EQ(init(), IBB_OK);
    const float rates[][3] = { { 10, -20, 30 }, { 499, -499, 0.5f }, { 600, 0, -600 } };
    for (auto &r : rates) {
        set_dps(r[0], r[1], r[2]); // a new sample for each read (a read takes its data-ready flag)
        ASSERT_EQ(l3gd20_read(&dev, &a), IBB_OK);
        set_dps(r[0], r[1], r[2]);
        ASSERT_EQ(l3gd20_read_latest(&dev, &b), IBB_OK);
        EXPECT_TRUE(b.flags & L3GD20_F_NEW);
        for (int i = 0; i < 3; i++) EXPECT_EQ(a.gyro_raw[i], b.gyro_raw[i]) << r[0];
        EXPECT_EQ(a.flags, b.flags) << r[0];
        EXPECT_EQ(a.temp_raw, b.temp_raw);
    }
    EXPECT_TRUE(b.flags & L3GD20_F_CLIP); // 600 dps on the 500 dps range
    hb->faults.spi_garbage = true;
    EXPECT_EQ(l3gd20_read_latest(&dev, &b), IBB_EIO);
    EXPECT_TRUE(b.flags & L3GD20_F_ERR);
    EXPECT_FALSE(b.flags & (L3GD20_F_NEW | L3GD20_F_CLIP));
    EXPECT_EQ(b.gyro_raw[0], 0);
}

TEST_F(Gyro, FifoAveragesTheSamplesSinceTheLastRead)
{
    cfg.use_fifo = true;
    ASSERT_EQ(init(), IBB_OK);
    set_counts(100, -1, 7);
    set_counts(103, -2, 8);
    l3gd20_sample_t s = read_ok();
    EXPECT_EQ(s.fifo_samples, 2);
    EXPECT_TRUE(s.flags & L3GD20_F_NEW);
    EXPECT_EQ(s.gyro_raw[0], 102); // 101.5 rounds away from zero
    EXPECT_EQ(s.gyro_raw[1], -2);  // -1.5 likewise
    EXPECT_EQ(s.gyro_raw[2], 8);   // 7.5
    EXPECT_EQ(hb->l3gd20.fifo_level, 0);
    s = read_ok(); // empty FIFO: same values, no NEW
    EXPECT_FALSE(s.flags & L3GD20_F_NEW);
    EXPECT_EQ(s.fifo_samples, 0);
    EXPECT_EQ(s.gyro_raw[0], 102);
    set_counts(1, 2, 3);
    set_counts(2, 2, 3);
    set_counts(2, 2, 4);
    s = read_ok();
    EXPECT_EQ(s.fifo_samples, 3);
    EXPECT_EQ(s.gyro_raw[0], 2); // 5/3 = 1.67
    EXPECT_EQ(s.gyro_raw[2], 3); // 10/3 = 3.33
    // a re-init (MCU restart) does not average in the samples left from before it
    set_counts(1000, 0, 0);
    ASSERT_EQ(init(), IBB_OK);
    set_counts(10, 0, 0);
    s = read_ok();
    EXPECT_EQ(s.fifo_samples, 1);
    EXPECT_EQ(s.gyro_raw[0], 10);
}

TEST_F(Gyro, FifoAtTheEpochRateHoldsAboutTwoSamples)
{
    // 380 Hz samples read at 200 Hz: 1 or 2 samples per epoch, 1.9 on average, never 0.
    cfg.use_fifo = true;
    ASSERT_EQ(init(), IBB_OK);
    int total = 0, epochs = 0, empty = 0;
    long sample_t = 0; // sample times in us: k * 1e6 / 380
    int k = 0;
    for (long t = 5000; t <= 1000000; t += 5000) {
        while ((sample_t = (long)((k + 1) * 1000000.0 / 380.0)) <= t) {
            set_counts(k % 50, 0, 0);
            k++;
        }
        l3gd20_sample_t s = read_ok();
        total += s.fifo_samples;
        empty += s.fifo_samples == 0;
        epochs++;
    }
    EXPECT_EQ(empty, 0);
    EXPECT_EQ(total, k);
    EXPECT_NEAR(static_cast<double>(total) / epochs, 1.9, 0.01);
}

TEST_F(Gyro, ReplayOfLoggedCountsIsExactForEveryRange)
{
    for (int fs = 0; fs < 3; fs++) {
        cfg.fs = static_cast<l3gd20_fs_t>(fs);
        ASSERT_EQ(init(), IBB_OK);
        int mismatches = 0;
        for (int c = -32768; c <= 32767; c += 3) {
            const int y = c == -32768 ? 32767 : -c;
            set_counts(c, y, c / 2);
            l3gd20_sample_t s = read_ok();
            mismatches += (s.gyro_raw[0] != c) + (s.gyro_raw[1] != y) + (s.gyro_raw[2] != c / 2);
        }
        EXPECT_EQ(mismatches, 0) << "fs " << fs;
    }
}
