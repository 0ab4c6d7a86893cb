// Host (simulation) board specification: the register models' bus behaviour, their status bits and
// quantization, the UART ring buffer and its faults, the clock, GPIO and the flash rules.
#include <gtest/gtest.h>

#include <memory>
#include <vector>

extern "C" {
#include "hal_host/host_board.h"
}

namespace {

const float kZero[3] = { 0.0f, 0.0f, 0.0f };
const float kOneGz[3] = { 0.0f, 0.0f, 9.80665f };
const float kTenthGz[3] = { 0.0f, 0.0f, 0.1f * 9.80665f };

class Board : public ::testing::Test {
protected:
    void SetUp() override
    {
        hb = std::make_unique<host_board_t>();
        host_board_init(hb.get());
        i2c = &hb->hal.i2c;
        spi = &hb->hal.spi_gyro;
    }
    int i2c_rd(uint8_t addr, uint8_t reg, uint8_t *b, size_t n) { return i2c->read(i2c->ctx, addr, reg, b, n); }
    int i2c_wr(uint8_t addr, uint8_t reg, uint8_t v) { return i2c->write(i2c->ctx, addr, reg, &v, 1); }
    std::vector<uint8_t> spi_rd(uint8_t addr_byte, size_t n)
    {
        std::vector<uint8_t> tx(n + 1, 0), rx(n + 1, 0);
        tx[0] = addr_byte;
        EXPECT_EQ(spi->transfer(spi->ctx, tx.data(), rx.data(), tx.size()), IBB_OK);
        return std::vector<uint8_t>(rx.begin() + 1, rx.end());
    }
    void spi_wr(uint8_t reg, uint8_t v)
    {
        const uint8_t tx[2] = { reg, v };
        ASSERT_EQ(spi->transfer(spi->ctx, tx, nullptr, 2), IBB_OK);
    }
    std::unique_ptr<host_board_t> hb;
    const hal_i2c_t *i2c = nullptr;
    const hal_spi_t *spi = nullptr;
};

} // namespace

// ------------------------------------------------------------------ I2C ----

TEST_F(Board, OnlyTheTwoLsm303AddressesAnswer)
{
    uint8_t b = 0;
    EXPECT_EQ(i2c_rd(0x19, 0x0F, &b, 1), IBB_OK);
    EXPECT_EQ(b, 0x33);
    EXPECT_EQ(i2c_rd(0x1E, 0x0F, &b, 1), IBB_OK);
    EXPECT_EQ(b, 0x3C);
    EXPECT_EQ(i2c_rd(0x18, 0x0F, &b, 1), IBB_EIO);
    EXPECT_EQ(i2c_rd(0x6B, 0x0F, &b, 1), IBB_EIO);
    EXPECT_EQ(i2c_wr(0x1D, 0x20, 0x67), IBB_EIO);
}

TEST_F(Board, AccelSubAddressMsbSelectsAutoIncrement)
{
    ASSERT_EQ(i2c_wr(0x19, 0x20, 0x67), IBB_OK);
    ASSERT_EQ(i2c_wr(0x19, 0x23, 0x88), IBB_OK); // +-2 g, HR: 1 mg per 12-bit count
    const float a[3] = { 0.001f * 9.80665f * 0x12, 0.001f * 9.80665f * 0x34, 0.0f }; // 0x12, 0x34 counts
    host_lsm303_set_accel(hb.get(), a);
    uint8_t b[6];
    ASSERT_EQ(i2c_rd(0x19, 0x28 | 0x80, b, 6), IBB_OK);
    EXPECT_EQ(b[0], 0x20); // X = 0x12 << 4 = 0x0120, little-endian
    EXPECT_EQ(b[1], 0x01);
    EXPECT_EQ(b[2], 0x40); // Y = 0x0340
    EXPECT_EQ(b[3], 0x03);
    ASSERT_EQ(i2c_rd(0x19, 0x28, b, 3), IBB_OK); // no MSB: the same register three times
    EXPECT_EQ(b[0], 0x20);
    EXPECT_EQ(b[1], 0x20);
    EXPECT_EQ(b[2], 0x20);
}

TEST_F(Board, MagPointerFollowsTheDatasheetWrapRules)
{
    ASSERT_EQ(i2c_wr(0x1E, 0x02, 0x00), IBB_OK);
    const float m[3] = { 1.0f, 2.0f, 3.0f };
    host_lsm303_set_mag(hb.get(), m);
    uint8_t b[8];
    ASSERT_EQ(i2c_rd(0x1E, 0x03, b, 8), IBB_OK); // 03..08 then back to 03, 04
    // +-1.3 gauss: X 0.01 G * 1100 = 11, Y 0.02 * 1100 = 22, Z 0.03 * 980 = 29.4 -> 29;
    // big-endian in the order X, Z, Y
    EXPECT_EQ(b[0], 0);
    EXPECT_EQ(b[1], 11);
    EXPECT_EQ(b[2], 0);
    EXPECT_EQ(b[3], 29);
    EXPECT_EQ(b[4], 0);
    EXPECT_EQ(b[5], 22);
    EXPECT_EQ(b[6], b[0]);
    EXPECT_EQ(b[7], b[1]);
    const float neg[3] = { -1.0f, 0.0f, 0.0f }; // -11 = 0xFFF5
    host_lsm303_set_mag(hb.get(), neg);
    ASSERT_EQ(i2c_rd(0x1E, 0x03, b, 2), IBB_OK);
    EXPECT_EQ(b[0], 0xFF);
    EXPECT_EQ(b[1], 0xF5);
    ASSERT_EQ(i2c_rd(0x1E, 0x0A, b, 4), IBB_OK); // IRA, IRB, IRC, then 12 -> 00 (CRA)
    EXPECT_EQ(b[0], 'H');
    EXPECT_EQ(b[1], '4');
    EXPECT_EQ(b[2], '3');
    EXPECT_EQ(b[3], hb->lsm303.mag_regs[0x00]);
    ASSERT_EQ(i2c_wr(0x1E, 0x09, 0xAA), IBB_OK); // SR_REG_M is read-only
    EXPECT_NE(hb->lsm303.mag_regs[0x09], 0xAA);
    ASSERT_EQ(i2c_wr(0x19, 0x0F, 0x00), IBB_OK); // WHO_AM_I is read-only
    ASSERT_EQ(i2c_rd(0x19, 0x0F, b, 1), IBB_OK);
    EXPECT_EQ(b[0], 0x33);
}

TEST_F(Board, StatusBitsAreSetBySamplesAndClearedByDataReads)
{
    uint8_t st = 0xFF, b[6];
    host_lsm303_set_accel(hb.get(), kZero);
    ASSERT_EQ(i2c_rd(0x19, 0x27, &st, 1), IBB_OK);
    EXPECT_EQ(st, 0x00); // power-down (reset value of CTRL_REG1_A): no conversions
    ASSERT_EQ(i2c_wr(0x19, 0x20, 0x57), IBB_OK);
    host_lsm303_set_accel(hb.get(), kZero);
    ASSERT_EQ(i2c_rd(0x19, 0x27, &st, 1), IBB_OK);
    EXPECT_EQ(st, 0x0F); // ZYXDA and the three axis bits
    host_lsm303_set_accel(hb.get(), kZero);
    ASSERT_EQ(i2c_rd(0x19, 0x27, &st, 1), IBB_OK);
    EXPECT_EQ(st, 0xFF); // a sample overwritten before it was read: ZYXOR and the axis OR bits
    ASSERT_EQ(i2c_rd(0x19, 0xA8, b, 6), IBB_OK);
    ASSERT_EQ(i2c_rd(0x19, 0x27, &st, 1), IBB_OK);
    EXPECT_EQ(st, 0x00);

    host_lsm303_set_mag(hb.get(), kZero);
    EXPECT_EQ(hb->lsm303.mag_regs[0x09] & 1, 0); // MR reset value 0x03 = sleep
    ASSERT_EQ(i2c_wr(0x1E, 0x02, 0x01), IBB_OK); // single conversion
    host_lsm303_set_mag(hb.get(), kZero);
    EXPECT_EQ(hb->lsm303.mag_regs[0x09] & 1, 1);
    EXPECT_EQ(hb->hal.gpio.read(hb->hal.gpio.ctx, HAL_LINE_MAG_DRDY), 1);
    EXPECT_EQ(hb->lsm303.mag_regs[0x02] & 3, 3); // and back to sleep
    ASSERT_EQ(i2c_rd(0x1E, 0x03, b, 6), IBB_OK);
    EXPECT_EQ(hb->lsm303.mag_regs[0x09] & 1, 0);
    EXPECT_EQ(hb->hal.gpio.read(hb->hal.gpio.ctx, HAL_LINE_MAG_DRDY), 0);
}

TEST_F(Board, QuantizationFollowsTheControlRegistersAtReadTime)
{
    ASSERT_EQ(i2c_wr(0x19, 0x20, 0x67), IBB_OK);
    host_lsm303_set_accel(hb.get(), kOneGz);
    uint8_t b[6];
    const struct { uint8_t ctrl4; int16_t z; } v[] = {
        { 0x08, 1000 * 16 }, // +-2 g HR: 1 mg
        { 0x18, 500 * 16 },  // +-4 g: 2 mg
        { 0x28, 250 * 16 },  // +-8 g: 4 mg
        { 0x38, 83 * 16 },   // +-16 g: 12 mg, 83.3
        { 0x30, 84 * 16 },   // +-16 g normal: 48 mg steps, 20.8 -> 21 * 4
        { 0x48 | 0x00, 0 },  // BLE: big-endian, checked below
    };
    for (auto &c : v) {
        ASSERT_EQ(i2c_wr(0x19, 0x23, c.ctrl4), IBB_OK);
        ASSERT_EQ(i2c_rd(0x19, 0xA8, b, 6), IBB_OK);
        if (c.ctrl4 & 0x40) {
            EXPECT_EQ(static_cast<int16_t>((b[4] << 8) | b[5]), 1000 * 16);
        } else {
            EXPECT_EQ(static_cast<int16_t>(b[4] | (b[5] << 8)), c.z) << std::hex << int(c.ctrl4);
        }
    }
    ASSERT_EQ(i2c_wr(0x19, 0x23, 0x08), IBB_OK);
    ASSERT_EQ(i2c_wr(0x19, 0x20, 0x63), IBB_OK); // Zen clear: Z reads 0
    ASSERT_EQ(i2c_rd(0x19, 0xA8, b, 6), IBB_OK);
    EXPECT_EQ(b[4] | b[5], 0);
    ASSERT_EQ(i2c_wr(0x19, 0x23, 0x00), IBB_OK);
    ASSERT_EQ(i2c_wr(0x19, 0x20, 0x6F), IBB_OK); // LPen: 8-bit, 16 mg steps at +-2 g
    host_lsm303_set_accel(hb.get(), kTenthGz);
    ASSERT_EQ(i2c_rd(0x19, 0xA8, b, 6), IBB_OK);
    EXPECT_EQ(static_cast<int16_t>(b[4] | (b[5] << 8)), 96 * 16); // 100 mg -> 6 steps of 16 mg
}

TEST_F(Board, StuckBusTimesOutUntilRecoveredAndNackIsEio)
{
    uint8_t b;
    hb->faults.i2c_stuck = true;
    EXPECT_EQ(i2c_rd(0x19, 0x0F, &b, 1), IBB_ETIMEDOUT);
    EXPECT_EQ(i2c_rd(0x19, 0x0F, &b, 1), IBB_ETIMEDOUT);
    ASSERT_NE(i2c->recover, nullptr);
    EXPECT_EQ(i2c->recover(i2c->ctx), IBB_OK);
    EXPECT_EQ(i2c_rd(0x19, 0x0F, &b, 1), IBB_OK);
    hb->faults.i2c_nack = true;
    EXPECT_EQ(i2c_rd(0x19, 0x0F, &b, 1), IBB_EIO);
    EXPECT_EQ(i2c->recover(i2c->ctx), IBB_OK); // recovery does not cure a NACK
    EXPECT_EQ(i2c_rd(0x19, 0x0F, &b, 1), IBB_EIO);
    hb->faults.i2c_nack = false;
    hb->faults.accel_whoami = 0x32;
    EXPECT_EQ(i2c_rd(0x19, 0x0F, &b, 1), IBB_OK);
    EXPECT_EQ(b, 0x32);
}

// ------------------------------------------------------------------ SPI ----

TEST_F(Board, SpiAddressByteReadBitAndAutoIncrement)
{
    EXPECT_EQ(spi_rd(0x80 | 0x0F, 1), (std::vector<uint8_t>{ 0xD4 }));
    spi_wr(0x20, 0xAF);
    spi_wr(0x23, 0x90);
    EXPECT_EQ(spi_rd(0xC0 | 0x20, 4), (std::vector<uint8_t>{ 0xAF, 0x00, 0x00, 0x90 }));
    EXPECT_EQ(spi_rd(0x80 | 0x20, 3), (std::vector<uint8_t>{ 0xAF, 0xAF, 0xAF })); // no MS bit
    spi_wr(0x0F, 0x00); // read-only
    EXPECT_EQ(spi_rd(0x8F, 1), (std::vector<uint8_t>{ 0xD4 }));
    hb->faults.spi_garbage = true;
    EXPECT_EQ(spi_rd(0x8F, 2), (std::vector<uint8_t>{ 0xFF, 0xFF }));
}

TEST_F(Board, GyroQuantizesWithCtrlReg4AndSetsStatus)
{
    spi_wr(0x20, 0x0F); // PD + axes
    const float r[3] = { 100.0f * 3.14159265f / 180.0f, 0, 0 };
    host_l3gd20_set_rate(hb.get(), r);
    const struct { uint8_t ctrl4; int16_t x; } v[] = { { 0x00, 11429 }, { 0x10, 5714 }, { 0x20, 1429 }, { 0x30, 1429 } };
    for (auto &c : v) {
        spi_wr(0x23, c.ctrl4);
        auto b = spi_rd(0xC0 | 0x28, 2);
        EXPECT_EQ(static_cast<int16_t>(b[0] | (b[1] << 8)), c.x);
    }
    EXPECT_EQ(spi_rd(0xA7, 1)[0], 0x00); // cleared by the data reads
    host_l3gd20_set_rate(hb.get(), r);
    EXPECT_EQ(spi_rd(0xA7, 1)[0], 0x0F);
}

TEST_F(Board, GyroFifoStreamAndFifoModes)
{
    spi_wr(0x20, 0x0F);
    spi_wr(0x24, 0x40); // FIFO_EN
    spi_wr(0x2E, 0x40); // stream
    const float one_count = 8.75e-3f * 3.14159265f / 180.0f;
    for (int k = 0; k < 40; k++) {
        const float r[3] = { k * one_count, 0, 0 };
        host_l3gd20_set_rate(hb.get(), r);
    }
    EXPECT_EQ(hb->l3gd20.fifo_level, 32);
    uint8_t src = spi_rd(0xAF, 1)[0];
    EXPECT_TRUE(src & 0x40); // OVRN
    EXPECT_EQ(src & 0x1F, 31);
    auto b = spi_rd(0xC0 | 0x28, 12); // two samples in one burst: the address wraps to 0x28
    EXPECT_EQ(b[0], 8);               // the oldest kept sample is k = 8 (0..7 were discarded)
    EXPECT_EQ(b[6], 9);
    EXPECT_EQ(hb->l3gd20.fifo_level, 30);

    spi_wr(0x2E, 0x00); // bypass mode resets the FIFO
    EXPECT_EQ(hb->l3gd20.fifo_level, 0);
    EXPECT_EQ(spi_rd(0xAF, 1)[0] & 0x60, 0x20); // EMPTY, no OVRN
    spi_wr(0x2E, 0x20); // FIFO mode: stops collecting when full
    for (int k = 0; k < 40; k++) {
        const float r[3] = { k * one_count, 0, 0 };
        host_l3gd20_set_rate(hb.get(), r);
    }
    EXPECT_EQ(hb->l3gd20.fifo_level, 32);
    b = spi_rd(0xC0 | 0x28, 2);
    EXPECT_EQ(b[0], 0); // the first 32 were kept
    EXPECT_EQ(spi_rd(0xAF, 1)[0] & 0x20, 0); // not empty
}

// ------------------------------------------------------------------ UART ----

TEST_F(Board, UartRingBufferAndOverflowCount)
{
    const hal_uart_t *u = &hb->hal.gnss;
    std::vector<uint8_t> in(HOST_UART_FIFO + 100);
    for (size_t i = 0; i < in.size(); i++) in[i] = static_cast<uint8_t>(i * 7);
    size_t q = host_uart_push(hb.get(), in.data(), in.size());
    EXPECT_EQ(q, HOST_UART_FIFO - 1);
    EXPECT_EQ(hb->uart_overflow, 101u);
    EXPECT_EQ(host_uart_pending(hb.get()), HOST_UART_FIFO - 1);
    std::vector<uint8_t> out(HOST_UART_FIFO);
    int n = u->read(u->ctx, out.data(), 1000);
    EXPECT_EQ(n, 1000);
    n += u->read(u->ctx, out.data() + 1000, out.size() - 1000);
    EXPECT_EQ(n, static_cast<int>(HOST_UART_FIFO - 1));
    EXPECT_TRUE(std::equal(out.begin(), out.begin() + n, in.begin()));
    EXPECT_EQ(u->read(u->ctx, out.data(), 10), 0); // never blocks
    const uint8_t w[3] = { 1, 2, 3 };
    EXPECT_EQ(u->write(u->ctx, w, 3), 3);
    EXPECT_EQ(hb->uart_tx_len, 3u);
    EXPECT_EQ(u->set_baud(u->ctx, 115200), IBB_OK);
    EXPECT_EQ(hb->uart_baud, 115200u);
    EXPECT_EQ(u->set_baud(u->ctx, 0), IBB_EINVAL);
}

TEST_F(Board, UartKeepsTheLastBytesWritten)
{
    const hal_uart_t *u = &hb->hal.gnss;
    for (int i = 0; i < 300; i++) {
        const uint8_t b = static_cast<uint8_t>(i);
        u->write(u->ctx, &b, 1);
    }
    ASSERT_EQ(hb->uart_tx_len, 256u);
    EXPECT_EQ(hb->uart_tx[0], 44); // 300 - 256
    EXPECT_EQ(hb->uart_tx[255], static_cast<uint8_t>(299));
}

TEST_F(Board, UartFaultsSilentLossAndNoiseAreDeterministic)
{
    std::vector<uint8_t> in(100000, 0x55);
    hb->faults.uart_silent = true;
    EXPECT_EQ(host_uart_push(hb.get(), in.data(), 100), 0u);
    EXPECT_EQ(host_uart_pending(hb.get()), 0u);
    hb->faults.uart_silent = false;

    auto run = [&](uint32_t seed, uint32_t loss, uint32_t noise, std::vector<uint8_t> *got) {
        host_board_init(hb.get());
        hb->faults.seed = seed;
        hb->faults.uart_loss_ppm = loss;
        hb->faults.uart_noise_ppm = noise;
        got->clear();
        const hal_uart_t *u = &hb->hal.gnss;
        for (size_t off = 0; off < in.size(); off += 4000) {
            host_uart_push(hb.get(), in.data() + off, 4000);
            uint8_t buf[4096];
            int n;
            while ((n = u->read(u->ctx, buf, sizeof buf)) > 0) got->insert(got->end(), buf, buf + n);
        }
    };
    std::vector<uint8_t> a, b, c;
    run(7, 100000, 0, &a); // 10 % loss
    run(7, 100000, 0, &b);
    run(8, 100000, 0, &c);
    EXPECT_EQ(a, b);          // same seed, same bytes
    EXPECT_NE(a, c);          // another seed, another pattern
    EXPECT_NEAR(static_cast<double>(a.size()), 90000.0, 1000.0); // binomial sd 95 bytes
    run(7, 0, 1000000, &a); // every byte gets exactly one flipped bit
    ASSERT_EQ(a.size(), in.size());
    int single_bit = 0;
    for (uint8_t v : a) single_bit += __builtin_popcount(v ^ 0x55u) == 1;
    EXPECT_EQ(single_bit, static_cast<int>(in.size()));
    run(7, 0, 10000, &a); // 1 %
    int flipped = 0;
    for (uint8_t v : a) flipped += v != 0x55;
    EXPECT_NEAR(flipped, 1000, 150);
}

// ------------------------------------------------------------------ clock, GPIO, flash ----

TEST_F(Board, ClockIsSettableAndMonotonic)
{
    const hal_clock_t *c = &hb->hal.clock;
    EXPECT_EQ(c->now_us(c->ctx), 0u);
    host_clock_set_us(hb.get(), 5000);
    EXPECT_EQ(c->now_us(c->ctx), 5000u);
    host_clock_set_us(hb.get(), 4000); // never backwards
    EXPECT_EQ(c->now_us(c->ctx), 5000u);
}

TEST_F(Board, GpioLedsAreOutputsDataReadyLinesAreInputs)
{
    const hal_gpio_t *g = &hb->hal.gpio;
    EXPECT_EQ(g->write(g->ctx, HAL_LINE_LED_EVENT, 1), IBB_OK);
    EXPECT_EQ(g->read(g->ctx, HAL_LINE_LED_EVENT), 1);
    EXPECT_EQ(g->read(g->ctx, HAL_LINE_LED_STATUS), 0);
    EXPECT_EQ(g->write(g->ctx, HAL_LINE_GYRO_DRDY, 1), IBB_EINVAL);
    EXPECT_EQ(g->read(g->ctx, HAL_LINE_COUNT), IBB_EINVAL);
    // accelerometer INT1 shows data-ready only when CTRL_REG3_A routes it there
    ASSERT_EQ(i2c_wr(0x19, 0x20, 0x67), IBB_OK);
    host_lsm303_set_accel(hb.get(), kZero);
    EXPECT_EQ(g->read(g->ctx, HAL_LINE_ACCEL_INT1), 0);
    ASSERT_EQ(i2c_wr(0x19, 0x22, 0x10), IBB_OK);
    EXPECT_EQ(g->read(g->ctx, HAL_LINE_ACCEL_INT1), 1);
}

TEST_F(Board, FlashErasesToFfAndProgrammingOnlyClearsBits)
{
    const hal_flash_t *f = &hb->hal.flash;
    EXPECT_EQ(f->size, HOST_FLASH_SIZE);
    EXPECT_EQ(f->page_size, HOST_FLASH_PAGE);
    uint8_t b[4];
    ASSERT_EQ(f->read(f->ctx, 100, b, 4), IBB_OK);
    EXPECT_EQ(b[0], 0xFF);
    const uint8_t p1[4] = { 0xF0, 0x0F, 0x12, 0x34 };
    ASSERT_EQ(f->program(f->ctx, 100, p1, 4), IBB_OK);
    const uint8_t p2[4] = { 0x3C, 0xFF, 0xFF, 0x00 };
    ASSERT_EQ(f->program(f->ctx, 100, p2, 4), IBB_OK); // AND: 0xF0 & 0x3C = 0x30, 0xFF cannot set bits
    ASSERT_EQ(f->read(f->ctx, 100, b, 4), IBB_OK);
    EXPECT_EQ(b[0], 0x30);
    EXPECT_EQ(b[1], 0x0F);
    EXPECT_EQ(b[2], 0x12);
    EXPECT_EQ(b[3], 0x00);
    EXPECT_EQ(f->program(f->ctx, 101, p1, 2), IBB_EINVAL); // half-words only: odd offset
    EXPECT_EQ(f->program(f->ctx, 100, p1, 3), IBB_EINVAL); // odd length
    EXPECT_EQ(f->program(f->ctx, HOST_FLASH_SIZE - 2, p1, 4), IBB_EINVAL);
    EXPECT_EQ(f->read(f->ctx, HOST_FLASH_SIZE, b, 1), IBB_EINVAL);
    ASSERT_EQ(f->program(f->ctx, HOST_FLASH_PAGE, p1, 2), IBB_OK);
    ASSERT_EQ(f->erase_page(f->ctx, 150), IBB_OK); // erases the page containing offset 150 only
    ASSERT_EQ(f->read(f->ctx, 100, b, 4), IBB_OK);
    EXPECT_EQ(b[0], 0xFF);
    EXPECT_EQ(b[3], 0xFF);
    ASSERT_EQ(f->read(f->ctx, HOST_FLASH_PAGE, b, 2), IBB_OK);
    EXPECT_EQ(b[0], 0xF0);
    EXPECT_EQ(f->erase_page(f->ctx, HOST_FLASH_SIZE), IBB_EINVAL);
}
