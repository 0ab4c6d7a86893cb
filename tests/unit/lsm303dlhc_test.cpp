// LSM303DLHC driver specification, run against the host board's register models.
//
// The expected numbers are computed by hand from the datasheet figures, not from the driver's
// tables: 1 g at +-8 g, high resolution = 1000 mg / 4 mg = 250 12-bit counts = 4000 register
// counts; 0.1 gauss on X at +-1.3 gauss = 110 counts; 0.3 gauss on Z = 294 counts (980 LSB/gauss).
#include <gtest/gtest.h>

#include <cmath>
#include <memory>

extern "C" {
#include "drivers/lsm303dlhc.h"
#include "hal_host/host_board.h"
}

namespace {

constexpr float kG = 9.80665f;

lsm303dlhc_config_t base_config(const hal_i2c_t *bus)
{
    lsm303dlhc_config_t c{};
    c.bus = bus;
    c.accel_fs = LSM303_ACCEL_FS_8G;
    c.accel_odr_hz = 200;
    c.accel_hr = true;
    c.mag_gain = LSM303_MAG_GN_1_3;
    c.mag_odr_dhz = 2200;
    c.temp_enable = true;
    return c;
}

class Lsm303 : public ::testing::Test {
protected:
    void SetUp() override
    {
        hb = std::make_unique<host_board_t>();
        host_board_init(hb.get());
        cfg = base_config(&hb->hal.i2c);
    }
    int init()
    {
        return lsm303dlhc_init(&dev, &cfg, ids);
    }
    void set_accel_g(float x, float y, float z)
    {
        const float a[3] = { x * kG, y * kG, z * kG };
        host_lsm303_set_accel(hb.get(), a);
    }
    void set_mag(float x, float y, float z)
    {
        const float m[3] = { x, y, z };
        host_lsm303_set_mag(hb.get(), m);
    }
    lsm303dlhc_sample_t read_ok()
    {
        lsm303dlhc_sample_t s;
        EXPECT_EQ(lsm303dlhc_read(&dev, &s), IBB_OK);
        return s;
    }
    std::unique_ptr<host_board_t> hb;
    lsm303dlhc_config_t cfg;
    lsm303dlhc_t dev;
    uint8_t ids[2] = { 0, 0 };
};

} // namespace

// ------------------------------------------------------------------ configuration ----

TEST_F(Lsm303, InitWritesTheExpectedRegisters)
{
    ASSERT_EQ(init(), IBB_OK);
    EXPECT_EQ(ids[0], 0x33);
    EXPECT_EQ(ids[1], 0x3C);
    const uint8_t *a = hb->lsm303.accel_regs, *m = hb->lsm303.mag_regs;
    EXPECT_EQ(a[0x20], 0x67); // 200 Hz (0x6 << 4), normal power, X/Y/Z enabled
    EXPECT_EQ(a[0x23], 0xA8); // BDU 0x80 | +-8 g 0x20 | HR 0x08
    EXPECT_EQ(a[0x22], 0x10); // I1_DRDY1
    EXPECT_EQ(m[0x00], 0x9C); // TEMP_EN 0x80 | 220 Hz 0x1C
    EXPECT_EQ(m[0x01], 0x20); // +-1.3 gauss
    EXPECT_EQ(m[0x02], 0x00); // continuous conversion
    EXPECT_TRUE(dev.ready);
}

TEST_F(Lsm303, EveryRangeAndRateMapsToItsRegisterBits)
{
    const struct { lsm303_accel_fs_t fs; bool hr; uint8_t ctrl4; } fs[] = {
        { LSM303_ACCEL_FS_2G, false, 0x80 }, { LSM303_ACCEL_FS_4G, true, 0x98 },
        { LSM303_ACCEL_FS_8G, false, 0xA0 }, { LSM303_ACCEL_FS_16G, true, 0xB8 },
    };
    for (auto &f : fs) {
        cfg.accel_fs = f.fs;
        cfg.accel_hr = f.hr;
        ASSERT_EQ(init(), IBB_OK);
        EXPECT_EQ(hb->lsm303.accel_regs[0x23], f.ctrl4) << f.fs;
    }
    const struct { uint16_t hz; uint8_t ctrl1; } odr[] = {
        { 1, 0x17 }, { 10, 0x27 }, { 25, 0x37 }, { 50, 0x47 }, { 100, 0x57 }, { 200, 0x67 }, { 400, 0x77 }, { 1344, 0x97 },
    };
    for (auto &o : odr) {
        cfg.accel_odr_hz = o.hz;
        ASSERT_EQ(init(), IBB_OK);
        EXPECT_EQ(hb->lsm303.accel_regs[0x20], o.ctrl1) << o.hz;
    }
    const struct { uint16_t dhz; uint8_t cra; } modr[] = {
        { 7, 0x80 }, { 15, 0x84 }, { 30, 0x88 }, { 75, 0x8C }, { 150, 0x90 }, { 300, 0x94 }, { 750, 0x98 }, { 2200, 0x9C },
    };
    for (auto &o : modr) {
        cfg.mag_odr_dhz = o.dhz;
        ASSERT_EQ(init(), IBB_OK);
        EXPECT_EQ(hb->lsm303.mag_regs[0x00], o.cra) << o.dhz;
    }
    cfg.temp_enable = false;
    ASSERT_EQ(init(), IBB_OK);
    EXPECT_EQ(hb->lsm303.mag_regs[0x00], 0x1C);
    for (unsigned gn = 1; gn <= 7; gn++) {
        cfg.mag_gain = static_cast<lsm303_mag_gain_t>(gn);
        ASSERT_EQ(init(), IBB_OK);
        EXPECT_EQ(hb->lsm303.mag_regs[0x01], gn << 5) << gn;
    }
}

TEST_F(Lsm303, InvalidConfigurationIsRefusedBeforeTouchingTheBus)
{
    const uint32_t before = hb->i2c_transfers;
    cfg.accel_odr_hz = 300;
    EXPECT_EQ(init(), IBB_EINVAL);
    cfg = base_config(&hb->hal.i2c);
    cfg.mag_odr_dhz = 220; // 22 Hz is not a rate (220 Hz is 2200)
    EXPECT_EQ(init(), IBB_EINVAL);
    cfg = base_config(&hb->hal.i2c);
    cfg.mag_gain = static_cast<lsm303_mag_gain_t>(0);
    EXPECT_EQ(init(), IBB_EINVAL);
    cfg = base_config(&hb->hal.i2c);
    cfg.accel_fs = static_cast<lsm303_accel_fs_t>(4);
    EXPECT_EQ(init(), IBB_EINVAL);
    EXPECT_EQ(hb->i2c_transfers, before);
    lsm303dlhc_sample_t s;
    EXPECT_EQ(lsm303dlhc_read(&dev, &s), IBB_EINVAL); // never initialised successfully
}

// ------------------------------------------------------------------ scale tables ----

TEST(Lsm303Tables, ScaleFactorsFromTheDatasheetFigures)
{
    // mg per 12-bit LSB / 16 register counts per LSB * 9.80665e-3 m/s^2 per mg
    EXPECT_FLOAT_EQ(lsm303dlhc_accel_mps2_per_count(LSM303_ACCEL_FS_2G), 1.0f / 16 * 9.80665e-3f);
    EXPECT_FLOAT_EQ(lsm303dlhc_accel_mps2_per_count(LSM303_ACCEL_FS_4G), 2.0f / 16 * 9.80665e-3f);
    EXPECT_FLOAT_EQ(lsm303dlhc_accel_mps2_per_count(LSM303_ACCEL_FS_8G), 4.0f / 16 * 9.80665e-3f);
    EXPECT_FLOAT_EQ(lsm303dlhc_accel_mps2_per_count(LSM303_ACCEL_FS_16G), 12.0f / 16 * 9.80665e-3f);
    EXPECT_FLOAT_EQ(lsm303dlhc_accel_full_scale_mps2(LSM303_ACCEL_FS_16G), 16 * kG);
    const float xy[] = { 1100, 855, 670, 450, 400, 330, 230 }, z[] = { 980, 760, 600, 400, 355, 295, 205 };
    for (unsigned gn = 1; gn <= 7; gn++) {
        float k[3];
        lsm303dlhc_mag_ut_per_count(static_cast<lsm303_mag_gain_t>(gn), k);
        EXPECT_FLOAT_EQ(k[0], 100.0f / xy[gn - 1]) << gn;
        EXPECT_FLOAT_EQ(k[1], 100.0f / xy[gn - 1]) << gn; // Y uses the X/Y gain, not Z's
        EXPECT_FLOAT_EQ(k[2], 100.0f / z[gn - 1]) << gn;
    }
    lsm303_accel_fs_t fs;
    EXPECT_EQ(lsm303dlhc_accel_fs_from_g(16, &fs), IBB_OK);
    EXPECT_EQ(fs, LSM303_ACCEL_FS_16G);
    EXPECT_EQ(lsm303dlhc_accel_fs_from_g(6, &fs), IBB_EINVAL);
    lsm303_mag_gain_t g;
    EXPECT_EQ(lsm303dlhc_mag_gain_from_code(7, &g), IBB_OK);
    EXPECT_EQ(g, LSM303_MAG_GN_8_1);
    EXPECT_EQ(lsm303dlhc_mag_gain_from_code(0, &g), IBB_EINVAL);
}

// ------------------------------------------------------------------ data ----

TEST_F(Lsm303, AccelerationCountsForEveryRangeHandComputed)
{
    // +0.5 g, -1 g, +1.5 g. Counts = round(g * 1000 / mg_per_lsb) (12-bit; 10-bit in normal mode
    // rounds to a multiple of 4), times 16 for the left-justified register.
    const struct { lsm303_accel_fs_t fs; bool hr; int16_t raw[3]; } v[] = {
        { LSM303_ACCEL_FS_2G, true, { 8000, -16000, 24000 } },   // 500, -1000, 1500 counts
        { LSM303_ACCEL_FS_4G, true, { 4000, -8000, 12000 } },    // 250, -500, 750
        { LSM303_ACCEL_FS_8G, true, { 2000, -4000, 6000 } },     // 125, -250, 375
        { LSM303_ACCEL_FS_16G, true, { 672, -1328, 2000 } },     // 41.67->42, -83.33->-83, 125
        { LSM303_ACCEL_FS_16G, false, { 640, -1344, 1984 } },    // 10-bit, 48 mg steps: 10.4->10, -20.8->-21, 31.25->31
        { LSM303_ACCEL_FS_2G, false, { 8000, -16000, 24000 } },  // multiples of 4 already
    };
    for (auto &c : v) {
        cfg.accel_fs = c.fs;
        cfg.accel_hr = c.hr;
        ASSERT_EQ(init(), IBB_OK);
        set_accel_g(0.5f, -1.0f, 1.5f);
        lsm303dlhc_sample_t s = read_ok();
        EXPECT_TRUE(s.flags & LSM303_F_ACCEL_NEW);
        EXPECT_FALSE(s.flags & LSM303_F_ACCEL_CLIP);
        for (int i = 0; i < 3; i++) {
            EXPECT_EQ(s.accel_raw[i], c.raw[i]) << "fs " << c.fs << " hr " << c.hr << " axis " << i;
            // and back to SI: within half a 12-bit step (a 10-bit step in normal mode)
            float step = lsm303dlhc_accel_mps2_per_count(c.fs) * 16.0f * (c.hr ? 1.0f : 4.0f);
            const float want[3] = { 0.5f * kG, -1.0f * kG, 1.5f * kG };
            EXPECT_NEAR(s.accel_raw[i] * dev.accel_mps2_per_count, want[i], 0.5f * step + 1e-4f);
        }
    }
}

TEST_F(Lsm303, AccelerationClipsAtFullScaleAndIsFlagged)
{
    cfg.accel_fs = LSM303_ACCEL_FS_2G;
    ASSERT_EQ(init(), IBB_OK);
    set_accel_g(3.0f, -3.0f, 0.0f);
    lsm303dlhc_sample_t s = read_ok();
    EXPECT_EQ(s.accel_raw[0], 2047 * 16);
    EXPECT_EQ(s.accel_raw[1], -2048 * 16);
    EXPECT_TRUE(s.flags & LSM303_F_ACCEL_CLIP);
    set_accel_g(1.9f, -1.9f, 0.0f); // inside the range: no clip
    s = read_ok();
    EXPECT_FALSE(s.flags & LSM303_F_ACCEL_CLIP);
    cfg.accel_hr = false; // 10-bit: the largest value is 2044 (12-bit units)
    ASSERT_EQ(init(), IBB_OK);
    set_accel_g(2.5f, 0.0f, 0.0f);
    s = read_ok();
    EXPECT_EQ(s.accel_raw[0], 2044 * 16);
    EXPECT_TRUE(s.flags & LSM303_F_ACCEL_CLIP);
}

TEST_F(Lsm303, MagnetometerAxesComeBackXYZFromTheChipsXZYOrder)
{
    ASSERT_EQ(init(), IBB_OK);
    set_mag(10.0f, 20.0f, 30.0f); // uT: 0.1, 0.2, 0.3 gauss
    // the bytes on the wire, big-endian X, Z, Y from 0x03
    uint8_t wire[6];
    ASSERT_EQ(hb->hal.i2c.read(hb->hal.i2c.ctx, 0x1E, 0x03, wire, 6), IBB_OK);
    EXPECT_EQ(wire[0], 0);
    EXPECT_EQ(wire[1], 110); // X = 0.1 * 1100
    EXPECT_EQ(wire[2], 1);   // Z = 0.3 * 980 = 294 = 0x0126
    EXPECT_EQ(wire[3], 0x26);
    EXPECT_EQ(wire[4], 0);
    EXPECT_EQ(wire[5], 220); // Y = 0.2 * 1100
    set_mag(10.0f, 20.0f, 30.0f);
    lsm303dlhc_sample_t s = read_ok();
    EXPECT_EQ(s.mag_raw[0], 110);
    EXPECT_EQ(s.mag_raw[1], 220);
    EXPECT_EQ(s.mag_raw[2], 294);
    EXPECT_TRUE(s.flags & LSM303_F_MAG_NEW);
    EXPECT_NEAR(s.mag_raw[2] * dev.mag_ut_per_count[2], 30.0f, 1e-4f);
}

TEST_F(Lsm303, MagnetometerCountsForEveryGainHandComputed)
{
    // 25, -40, 45 uT = 0.25, -0.40, 0.45 gauss; counts = round(gauss * LSB/gauss)
    const struct { unsigned gn; int16_t raw[3]; } v[] = {
        { 1, { 275, -440, 441 } }, // 1100, 1100, 980 (441.0)
        { 2, { 214, -342, 342 } }, // 855: 213.75, -342; 760: 342
        { 3, { 168, -268, 270 } }, // 670: 167.5 -> 168, -268; 600: 270
        { 4, { 113, -180, 180 } }, // 450: 112.5 -> 113
        { 5, { 100, -160, 160 } }, // 400; 355: 159.75
        { 6, { 83, -132, 133 } },  // 330: 82.5 -> 83 (half away from zero), -132; 295: 132.75
        { 7, { 58, -92, 92 } },    // 230: 57.5 -> 58, -92; 205: 92.25
    };
    for (auto &c : v) {
        cfg.mag_gain = static_cast<lsm303_mag_gain_t>(c.gn);
        ASSERT_EQ(init(), IBB_OK);
        set_mag(25.0f, -40.0f, 45.0f);
        lsm303dlhc_sample_t s = read_ok();
        for (int i = 0; i < 3; i++) EXPECT_EQ(s.mag_raw[i], c.raw[i]) << "gain " << c.gn << " axis " << i;
    }
}

TEST_F(Lsm303, MagnetometerOverflowReadsMinus4096AndIsFlagged)
{
    ASSERT_EQ(init(), IBB_OK);
    set_mag(200.0f, 0.0f, 0.0f); // 2 gauss at +-1.3: 2200 counts > 2047
    lsm303dlhc_sample_t s = read_ok();
    EXPECT_EQ(s.mag_raw[0], -4096);
    EXPECT_EQ(s.mag_raw[1], 0);
    EXPECT_TRUE(s.flags & LSM303_F_MAG_CLIP);
    cfg.mag_gain = LSM303_MAG_GN_8_1; // the same field fits at +-8.1 gauss
    ASSERT_EQ(init(), IBB_OK);
    set_mag(200.0f, 0.0f, 0.0f);
    s = read_ok();
    EXPECT_EQ(s.mag_raw[0], 460);
    EXPECT_FALSE(s.flags & LSM303_F_MAG_CLIP);
}

TEST_F(Lsm303, TemperatureIsTwelveBitsBigEndianEightCountsPerDegree)
{
    ASSERT_EQ(init(), IBB_OK);
    host_lsm303_set_temp(hb.get(), 24.5f);
    lsm303dlhc_sample_t s = read_ok();
    EXPECT_TRUE(s.flags & LSM303_F_TEMP_VALID);
    EXPECT_EQ(s.temp_raw, 196);
    host_lsm303_set_temp(hb.get(), -10.0f);
    s = read_ok();
    EXPECT_EQ(s.temp_raw, -80);
    // A 2-byte burst from 0x31 would follow the datasheet's pointer rule to 0x00 (CRA_REG_M):
    uint8_t burst[2];
    ASSERT_EQ(hb->hal.i2c.read(hb->hal.i2c.ctx, 0x1E, 0x31, burst, 2), IBB_OK);
    EXPECT_EQ(burst[1], hb->lsm303.mag_regs[0x00]);
    cfg.temp_enable = false;
    ASSERT_EQ(init(), IBB_OK);
    s = read_ok();
    EXPECT_FALSE(s.flags & LSM303_F_TEMP_VALID);
}

TEST_F(Lsm303, NewFlagsFollowTheStatusRegistersAndFrozenDataHasNone)
{
    ASSERT_EQ(init(), IBB_OK);
    set_accel_g(0, 0, 1);
    set_mag(1, 2, 3);
    lsm303dlhc_sample_t s = read_ok();
    EXPECT_TRUE(s.flags & LSM303_F_ACCEL_NEW);
    EXPECT_TRUE(s.flags & LSM303_F_MAG_NEW);
    s = read_ok(); // no new sample since
    EXPECT_FALSE(s.flags & LSM303_F_ACCEL_NEW);
    EXPECT_FALSE(s.flags & LSM303_F_MAG_NEW);
    EXPECT_EQ(s.accel_raw[2], 4000);

    hb->faults.accel_frozen = true;
    hb->faults.mag_frozen = true;
    set_accel_g(0, 0, -1);
    set_mag(4, 5, 6);
    s = read_ok();
    EXPECT_FALSE(s.flags & LSM303_F_ACCEL_NEW);
    EXPECT_FALSE(s.flags & LSM303_F_MAG_NEW);
    EXPECT_EQ(s.accel_raw[2], 4000); // the registers kept the old sample
    EXPECT_EQ(hb->hal.gpio.read(hb->hal.gpio.ctx, HAL_LINE_ACCEL_INT1), 0);
    hb->faults.accel_frozen = false;
    set_accel_g(0, 0, -1);
    EXPECT_EQ(hb->hal.gpio.read(hb->hal.gpio.ctx, HAL_LINE_ACCEL_INT1), 1);
    s = read_ok();
    EXPECT_TRUE(s.flags & LSM303_F_ACCEL_NEW);
    EXPECT_EQ(s.accel_raw[2], -4000);
}

// ------------------------------------------------------------------ faults ----

TEST_F(Lsm303, AChipThatLostItsConfigurationIsAnErrorNotAFrozenSensor)
{
    ASSERT_EQ(init(), IBB_OK);
    set_accel_g(0, 0, 1);
    set_mag(10, 0, 0);
    read_ok();
    hb->lsm303.accel_regs[0x20] = 0x07; // brown-out: reset values (power-down, sleep)
    hb->lsm303.mag_regs[0x02] = 0x03;
    lsm303dlhc_sample_t s;
    EXPECT_EQ(lsm303dlhc_read(&dev, &s), IBB_EIO);
    EXPECT_TRUE(s.flags & LSM303_F_ACCEL_ERR);
    EXPECT_TRUE(s.flags & LSM303_F_MAG_ERR);
    EXPECT_EQ(s.accel_raw[2], 0);
    EXPECT_EQ(s.mag_raw[0], 0);
    ASSERT_EQ(init(), IBB_OK); // the application re-initialises
    set_accel_g(0, 0, 1);
    EXPECT_EQ(read_ok().accel_raw[2], 4000);
}

TEST_F(Lsm303, MagnetometerFailureDoesNotHideTheAccelerometerSample)
{
    ASSERT_EQ(init(), IBB_OK);
    set_accel_g(0, 0, 1);
    hb->lsm303.mag_regs[0x01] = 0x40; // CRB changed behind the driver's back, no new mag sample
    lsm303dlhc_sample_t s;
    EXPECT_EQ(lsm303dlhc_read(&dev, &s), IBB_EIO);
    EXPECT_TRUE(s.flags & LSM303_F_ACCEL_NEW);
    EXPECT_FALSE(s.flags & LSM303_F_ACCEL_ERR);
    EXPECT_EQ(s.accel_raw[2], 4000);
    EXPECT_TRUE(s.flags & LSM303_F_MAG_ERR);
}

TEST_F(Lsm303, WrongIdentityIsEnodevWithTheIdsRead)
{
    hb->faults.accel_whoami = 0x32; // e.g. an LIS3DH-like part
    EXPECT_EQ(init(), IBB_ENODEV);
    EXPECT_EQ(ids[0], 0x32);
    EXPECT_EQ(ids[1], 0x3C);
    EXPECT_FALSE(dev.accel_ready);
    EXPECT_TRUE(dev.mag_ready);
    hb->faults.accel_whoami = 0;
    hb->faults.mag_whoami = 0x40;
    EXPECT_EQ(init(), IBB_ENODEV);
    EXPECT_EQ(ids[1], 0x40);
    hb->faults.mag_whoami = 0;
    EXPECT_EQ(init(), IBB_OK);
    EXPECT_TRUE(dev.accel_ready && dev.mag_ready && dev.ready);
}

TEST_F(Lsm303, AWrongMagnetometerIdentityKeepsTheAccelerometer)
{
    // The accelerometer is the crash sensor: a magnetometer that is not ours must not cost it.
    hb->faults.mag_whoami = 0x11;
    EXPECT_EQ(init(), IBB_ENODEV);
    EXPECT_TRUE(dev.ready);
    EXPECT_TRUE(dev.accel_ready);
    EXPECT_FALSE(dev.mag_ready);
    // the accelerometer was configured as with a good magnetometer (register model, hal/host)
    EXPECT_EQ(hb->lsm303.accel_regs[0x20], 0x67); // CTRL_REG1_A: 200 Hz, XYZ on
    EXPECT_EQ(hb->lsm303.accel_regs[0x23], 0xA8); // CTRL_REG4_A: BDU, +-8 g, HR
    // the magnetometer was left alone: still in its reset state (MR_REG_M 0x03, sleep)
    EXPECT_EQ(hb->lsm303.mag_regs[0x02], 0x03);
    set_accel_g(0, 0, 1);
    set_mag(20, 0, 40);
    lsm303dlhc_sample_t s;
    EXPECT_EQ(lsm303dlhc_read(&dev, &s), IBB_OK); // a missing part is not an error of each read
    EXPECT_TRUE(s.flags & LSM303_F_ACCEL_NEW);
    EXPECT_FALSE(s.flags & LSM303_F_ACCEL_ERR);
    EXPECT_EQ(s.accel_raw[2], 4000); // 1 g at 4 mg per 12-bit count, left-justified: 250 * 16
    EXPECT_TRUE(s.flags & LSM303_F_MAG_ERR);
    EXPECT_FALSE(s.flags & (LSM303_F_MAG_NEW | LSM303_F_TEMP_VALID));
    EXPECT_EQ(s.mag_raw[0], 0);
    EXPECT_EQ(s.mag_raw[2], 0);
}

TEST_F(Lsm303, AWrongAccelerometerIdentityKeepsTheMagnetometer)
{
    hb->faults.accel_whoami = 0x32;
    EXPECT_EQ(init(), IBB_ENODEV);
    EXPECT_TRUE(dev.ready);
    EXPECT_FALSE(dev.accel_ready);
    EXPECT_TRUE(dev.mag_ready);
    EXPECT_EQ(hb->lsm303.mag_regs[0x02], 0x00); // MR_REG_M: continuous conversion
    set_mag(11.0f, -22.0f, 33.0f);
    lsm303dlhc_sample_t s;
    EXPECT_EQ(lsm303dlhc_read(&dev, &s), IBB_OK);
    EXPECT_TRUE(s.flags & LSM303_F_ACCEL_ERR);
    EXPECT_FALSE(s.flags & LSM303_F_ACCEL_NEW);
    EXPECT_TRUE(s.flags & LSM303_F_MAG_NEW);
    // +-1.3 gauss: 1100 LSB/gauss on X/Y, 980 on Z; 1 gauss = 100 uT
    EXPECT_EQ(s.mag_raw[0], 121);  // 11 uT * 11 = 121
    EXPECT_EQ(s.mag_raw[1], -242);
    EXPECT_NEAR(s.mag_raw[2], 323, 1); // 33 * 9.8 = 323.4
}

TEST_F(Lsm303, NackIsEioAndRecoversWhenTheBusAnswersAgain)
{
    hb->faults.i2c_nack = true;
    EXPECT_EQ(init(), IBB_EIO);
    hb->faults.i2c_nack = false;
    ASSERT_EQ(init(), IBB_OK);
    hb->faults.i2c_nack = true;
    lsm303dlhc_sample_t s;
    EXPECT_EQ(lsm303dlhc_read(&dev, &s), IBB_EIO);
    EXPECT_TRUE(s.flags & LSM303_F_ACCEL_ERR);
    EXPECT_TRUE(s.flags & LSM303_F_MAG_ERR);
    EXPECT_EQ(s.accel_raw[0], 0);
    EXPECT_GE(dev.errors, 2u);
    hb->faults.i2c_nack = false;
    set_accel_g(0, 0, 1);
    s = read_ok();
    EXPECT_EQ(s.accel_raw[2], 4000);
}

TEST_F(Lsm303, StuckBusIsTimedOutRecoveredOnceAndTheNextReadWorks)
{
    ASSERT_EQ(init(), IBB_OK);
    hb->faults.i2c_stuck = true;
    const uint32_t before = hb->i2c_transfers;
    lsm303dlhc_sample_t s;
    EXPECT_EQ(lsm303dlhc_read(&dev, &s), IBB_ETIMEDOUT);
    EXPECT_EQ(hb->i2c_transfers - before, 1u); // one timeout per epoch, not one per register
    EXPECT_FALSE(hb->faults.i2c_stuck);        // the driver ran the bus recovery
    set_accel_g(0, 0, 1);
    s = read_ok();
    EXPECT_EQ(s.accel_raw[2], 4000);
    EXPECT_TRUE(s.flags & LSM303_F_ACCEL_NEW);
}

// ------------------------------------------------------------------ replay exactness ----

TEST_F(Lsm303, ReplayOfLoggedCountsIsExactForEveryRange)
{
    // counts -> SI with the driver's table -> model -> the same counts through the driver
    for (int fs = 0; fs < 4; fs++) {
        for (int hr = 0; hr < 2; hr++) {
            cfg.accel_fs = static_cast<lsm303_accel_fs_t>(fs);
            cfg.accel_hr = hr != 0;
            ASSERT_EQ(init(), IBB_OK);
            const int step = hr ? 1 : 4;
            int mismatches = 0;
            for (int c = -2048; c <= 2047 - (step - 1); c += step) {
                const int16_t raw = static_cast<int16_t>(c * 16);
                const float si = raw * dev.accel_mps2_per_count;
                const float a[3] = { si, -si, 0.0f };
                host_lsm303_set_accel(hb.get(), a);
                lsm303dlhc_sample_t s = read_ok();
                mismatches += s.accel_raw[0] != raw;
                // -(-2048) is not representable: the model clips to the largest value
                const int16_t neg = static_cast<int16_t>(c == -2048 ? (2048 - step) * 16 : -c * 16);
                mismatches += s.accel_raw[1] != neg;
            }
            EXPECT_EQ(mismatches, 0) << "fs " << fs << " hr " << hr;
        }
    }
    for (unsigned gn = 1; gn <= 7; gn++) {
        cfg.mag_gain = static_cast<lsm303_mag_gain_t>(gn);
        ASSERT_EQ(init(), IBB_OK);
        int mismatches = 0;
        for (int c = -2048; c <= 2047; c++) {
            const float m[3] = { c * dev.mag_ut_per_count[0], c * dev.mag_ut_per_count[1], c * dev.mag_ut_per_count[2] };
            host_lsm303_set_mag(hb.get(), m);
            lsm303dlhc_sample_t s = read_ok();
            for (int i = 0; i < 3; i++) mismatches += s.mag_raw[i] != c;
        }
        EXPECT_EQ(mismatches, 0) << "gain " << gn;
    }
    int tmis = 0;
    for (int c = -2048; c <= 2047; c++) {
        host_lsm303_set_temp(hb.get(), c / 8.0f);
        lsm303dlhc_sample_t s = read_ok();
        tmis += s.temp_raw != c;
    }
    EXPECT_EQ(tmis, 0);
}

TEST_F(Lsm303, ADriverRangeDifferentFromTheModelsGivesDifferentCounts)
{
    // The model quantizes with what CTRL_REG4_A holds: if the chip were left at +-2 g while the log
    // says +-8 g, the counts would differ. This is what makes a wrong driver table visible.
    ASSERT_EQ(init(), IBB_OK); // +-8 g
    uint8_t v = 0x88;          // BDU + +-2 g + HR written behind the driver's back
    ASSERT_EQ(hb->hal.i2c.write(hb->hal.i2c.ctx, 0x19, 0x23, &v, 1), IBB_OK);
    set_accel_g(0, 0, 1);
    lsm303dlhc_sample_t s = read_ok();
    EXPECT_EQ(s.accel_raw[2], 16000); // 1000 counts at 1 mg, not 250 at 4 mg
}
