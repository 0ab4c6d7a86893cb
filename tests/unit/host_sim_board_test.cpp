// Host board register bursts as ibb-sim's drivers make them, and the byte orders: the output
// registers of a transfer come from one quantized sample made when the burst first reaches them
// (hal/host/host_board.c), so a burst that starts before them, crosses them, wraps back to them or
// pops FIFO samples must read what the register model defines (tests/unit/host_board_test.cpp has
// the rest of the model's specification).
#include <gtest/gtest.h>

#include <cstdint>
#include <memory>
#include <vector>

extern "C" {
#include "hal_host/host_board.h"
}

namespace {

constexpr float kPi = 3.14159265f;

class BoardBursts : public ::testing::Test {
protected:
    void SetUp() override
    {
        hb = std::make_unique<host_board_t>();
        host_board_init(hb.get());
    }
    int i2c_rd(uint8_t addr, uint8_t reg, uint8_t *b, size_t n) { return hb->hal.i2c.read(hb->hal.i2c.ctx, addr, reg, b, n); }
    void i2c_wr(uint8_t addr, uint8_t reg, uint8_t v) { ASSERT_EQ(hb->hal.i2c.write(hb->hal.i2c.ctx, addr, reg, &v, 1), IBB_OK); }
    std::vector<uint8_t> spi_rd(uint8_t addr_byte, size_t n)
    {
        std::vector<uint8_t> tx(n + 1, 0), rx(n + 1, 0);
        tx[0] = addr_byte;
        EXPECT_EQ(hb->hal.spi_gyro.transfer(hb->hal.spi_gyro.ctx, tx.data(), rx.data(), tx.size()), IBB_OK);
        return std::vector<uint8_t>(rx.begin() + 1, rx.end());
    }
    void spi_wr(uint8_t reg, uint8_t v)
    {
        const uint8_t tx[2] = { reg, v };
        ASSERT_EQ(hb->hal.spi_gyro.transfer(hb->hal.spi_gyro.ctx, tx, nullptr, 2), IBB_OK);
    }
    std::unique_ptr<host_board_t> hb;
};

int16_t le(const uint8_t *p) { return static_cast<int16_t>(p[0] | (p[1] << 8)); }
int16_t be(const uint8_t *p) { return static_cast<int16_t>((p[0] << 8) | p[1]); }

TEST_F(BoardBursts, AccelStatusThenOutputInOneBurstAndStatusCleared)
{
    i2c_wr(0x19, 0x20, 0x67);
    i2c_wr(0x19, 0x23, 0x88); // +-2 g HR, BDU: 1 mg per 12-bit count
    const float a[3] = { 0.001f * 9.80665f * 100, -0.001f * 9.80665f * 200, 0.001f * 9.80665f * 1000 };
    host_lsm303_set_accel(hb.get(), a);
    uint8_t b[7];
    ASSERT_EQ(i2c_rd(0x19, 0x27 | 0x80, b, 7), IBB_OK); // the driver's burst: STATUS_REG_A, X, Y, Z
    EXPECT_EQ(b[0], 0x0F);
    EXPECT_EQ(le(&b[1]), 100 * 16);
    EXPECT_EQ(le(&b[3]), -200 * 16);
    EXPECT_EQ(le(&b[5]), 1000 * 16);
    ASSERT_EQ(i2c_rd(0x19, 0x27, b, 1), IBB_OK);
    EXPECT_EQ(b[0], 0x00); // cleared by the data read
    // a burst that does not reach the output leaves the sample unread
    host_lsm303_set_accel(hb.get(), a);
    ASSERT_EQ(i2c_rd(0x19, 0x20 | 0x80, b, 4), IBB_OK);
    EXPECT_EQ(b[0], 0x67);
    EXPECT_EQ(b[3], 0x88);
    EXPECT_TRUE(hb->lsm303.accel_new);
    // BLE: the same sample big-endian, and a repeated output register without auto-increment
    i2c_wr(0x19, 0x23, 0xC8);
    ASSERT_EQ(i2c_rd(0x19, 0x28 | 0x80, b, 6), IBB_OK);
    EXPECT_EQ(be(&b[0]), 100 * 16);
    EXPECT_EQ(be(&b[2]), -200 * 16);
    EXPECT_EQ(be(&b[4]), 1000 * 16);
    ASSERT_EQ(i2c_rd(0x19, 0x2D, b, 3), IBB_OK);
    EXPECT_EQ(b[0], static_cast<uint8_t>((1000 * 16) & 0xFF));
    EXPECT_EQ(b[1], b[0]);
    EXPECT_EQ(b[2], b[0]);
}

TEST_F(BoardBursts, MagStatusOutputAndTemperatureReads)
{
    i2c_wr(0x1E, 0x00, 0x90); // TEMP_EN, 15 Hz
    i2c_wr(0x1E, 0x02, 0x00); // continuous
    const float m[3] = { 10.0f, -20.0f, 30.0f }; // uT: 0.1 G * 1100 = 110, -0.2 * 1100 = -220, 0.3 * 980 = 294
    host_lsm303_set_mag(hb.get(), m);
    host_lsm303_set_temp(hb.get(), 21.5f);
    uint8_t sr = 0, b[12];
    ASSERT_EQ(i2c_rd(0x1E, 0x09, &sr, 1), IBB_OK);
    EXPECT_EQ(sr & 1, 1);
    EXPECT_TRUE(hb->lsm303.mag_new); // SR alone does not read the data
    ASSERT_EQ(i2c_rd(0x1E, 0x03, b, 12), IBB_OK); // X, Z, Y, then the pointer wraps 08 -> 03
    EXPECT_EQ(be(&b[0]), 110);
    EXPECT_EQ(be(&b[2]), 294);
    EXPECT_EQ(be(&b[4]), -220);
    for (int i = 0; i < 6; i++) EXPECT_EQ(b[6 + i], b[i]) << i;
    EXPECT_FALSE(hb->lsm303.mag_new);
    ASSERT_EQ(i2c_rd(0x1E, 0x09, &sr, 1), IBB_OK);
    EXPECT_EQ(sr & 1, 0);
    uint8_t th = 0, tl = 0;
    ASSERT_EQ(i2c_rd(0x1E, 0x31, &th, 1), IBB_OK);
    ASSERT_EQ(i2c_rd(0x1E, 0x32, &tl, 1), IBB_OK);
    EXPECT_EQ(static_cast<int16_t>((th << 8) | tl) / 16, 172); // 21.5 C * 8
    // a burst from CRA_M reaches the output at 03: the configuration, then the sample
    ASSERT_EQ(i2c_rd(0x1E, 0x00, b, 5), IBB_OK);
    EXPECT_EQ(b[0], 0x90);
    EXPECT_EQ(b[2], 0x00);
    EXPECT_EQ(be(&b[3]), 110);
}

TEST_F(BoardBursts, GyroControlToOutputBurstAndBigEndian)
{
    spi_wr(0x20, 0x0F);
    spi_wr(0x23, 0x80); // BDU, 250 dps: 8.75 mdps per count
    const float r[3] = { 100.0f * kPi / 180.0f, -50.0f * kPi / 180.0f, 0.0f };
    host_l3gd20_set_rate(hb.get(), r);
    auto b = spi_rd(0xC0 | 0x20, 14); // the driver's burst: CTRL_REG1 .. OUT_Z_H
    EXPECT_EQ(b[0], 0x0F);
    EXPECT_EQ(b[3], 0x80);
    EXPECT_EQ(b[7], 0x0F); // STATUS_REG: new data
    EXPECT_EQ(le(&b[8]), 11429);
    EXPECT_EQ(le(&b[10]), -5714);
    EXPECT_EQ(le(&b[12]), 0);
    EXPECT_EQ(spi_rd(0xA7, 1)[0], 0x00); // cleared by the data read
    spi_wr(0x23, 0xC0);                 // BLE
    b = spi_rd(0xC0 | 0x28, 6);
    EXPECT_EQ(be(&b[0]), 11429);
    EXPECT_EQ(be(&b[2]), -5714);
    hb->faults.spi_garbage = true;
    b = spi_rd(0xC0 | 0x28, 2);
    EXPECT_EQ(b, (std::vector<uint8_t>{ 0xFF, 0xFF }));
}

TEST_F(BoardBursts, GyroWriteTransfersAndGarbageKeepTheirSideEffects)
{
    const uint8_t tx[3] = { 0x40 | 0x20, 0x0F, 0x00 }; // write CTRL_REG1, CTRL_REG2 with auto-increment
    uint8_t rx[3] = { 0x55, 0x55, 0x55 };
    ASSERT_EQ(hb->hal.spi_gyro.transfer(hb->hal.spi_gyro.ctx, tx, rx, 3), IBB_OK);
    EXPECT_EQ(rx[0] | rx[1] | rx[2], 0); // nothing driven during a write
    EXPECT_EQ(hb->l3gd20.regs[0x20], 0x0F);
    hb->faults.spi_garbage = true;
    const uint8_t tx2[2] = { 0x23, 0x80 };
    ASSERT_EQ(hb->hal.spi_gyro.transfer(hb->hal.spi_gyro.ctx, tx2, rx, 2), IBB_OK);
    EXPECT_EQ(rx[0], 0xFF);
    EXPECT_EQ(rx[1], 0xFF);
    EXPECT_EQ(hb->l3gd20.regs[0x23], 0x80); // the write still reaches the chip
    const float r[3] = { 0.5f, 0.0f, 0.0f };
    host_l3gd20_set_rate(hb.get(), r);
    EXPECT_EQ(spi_rd(0xC0 | 0x28, 6), std::vector<uint8_t>(6, 0xFF));
    EXPECT_FALSE(hb->l3gd20.new_data); // the garbled read still read the sample out
}

TEST_F(BoardBursts, GyroFifoBurstPopsEachSampleInItsByteOrder)
{
    spi_wr(0x20, 0x0F);
    spi_wr(0x23, 0x40); // BLE, 250 dps
    spi_wr(0x24, 0x40); // FIFO_EN
    spi_wr(0x2E, 0x40); // stream mode
    const float one_count = 8.75e-3f * kPi / 180.0f;
    for (int k = 1; k <= 3; k++) {
        const float r[3] = { 100.0f * k * one_count, -7.0f * k * one_count, 300.0f * k * one_count };
        host_l3gd20_set_rate(hb.get(), r);
    }
    auto b = spi_rd(0xC0 | 0x28, 18); // three samples: the address wraps from 0x2D to 0x28
    for (int k = 0; k < 3; k++) {
        EXPECT_EQ(be(&b[6 * k + 0]), 100 * (k + 1)) << k;
        EXPECT_EQ(be(&b[6 * k + 2]), -7 * (k + 1)) << k;
        EXPECT_EQ(be(&b[6 * k + 4]), 300 * (k + 1)) << k;
    }
    EXPECT_EQ(hb->l3gd20.fifo_level, 0);
    EXPECT_EQ(spi_rd(0xAF, 1)[0] & 0x20, 0x20); // EMPTY
}

} // namespace
