// hal/linux portable parts: the termios UART against a pseudo-terminal pair, the file-backed flash
// against the file's own bytes, and the monotonic clock.
//
// The pty's slave side is opened by linux_uart_open exactly as /dev/ttyS0 would be; the master side
// plays the receiver. Raw mode is checked by sending the bytes a cooked terminal would change
// (CR, LF, ^C, ^S/^Q, DEL, 0x00, 0xFF) and comparing byte for byte.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <poll.h>
#include <stdlib.h>
#include <sys/stat.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

extern "C" {
#include "hal/err.h"
#include "hal/hal.h"
#include "hal_linux/linux_clock.h"
#include "hal_linux/linux_flash.h"
#include "hal_linux/linux_uart.h"
}

namespace {

using Clock = std::chrono::steady_clock;

class Pty : public ::testing::Test {
protected:
    void SetUp() override
    {
        master_ = posix_openpt(O_RDWR | O_NOCTTY);
        if (master_ < 0 && (errno == ENOENT || errno == ENODEV)) {
            GTEST_SKIP() << "no pseudo-terminals on this machine (/dev/ptmx): " << std::strerror(errno);
        }
        ASSERT_GE(master_, 0) << "posix_openpt: " << std::strerror(errno);
        ASSERT_EQ(grantpt(master_), 0) << std::strerror(errno);
        ASSERT_EQ(unlockpt(master_), 0) << std::strerror(errno);
        const char *name = ptsname(master_);
        ASSERT_NE(name, nullptr);
        slave_path_ = name;
        int fl = fcntl(master_, F_GETFL);
        ASSERT_EQ(fcntl(master_, F_SETFL, fl | O_NONBLOCK), 0);
        ASSERT_EQ(linux_uart_open(&u_, slave_path_.c_str(), 9600), IBB_OK)
            << slave_path_ << ": " << std::strerror(u_.sys_errno);
        linux_uart_bind(&u_, &hal_);
    }
    void TearDown() override
    {
        linux_uart_close(&u_);
        if (master_ >= 0) {
            close(master_);
        }
    }

    void master_write(const std::vector<uint8_t> &bytes)
    {
        size_t done = 0;
        auto deadline = Clock::now() + std::chrono::seconds(2);
        while (done < bytes.size() && Clock::now() < deadline) {
            ssize_t n = write(master_, bytes.data() + done, bytes.size() - done);
            if (n > 0) {
                done += static_cast<size_t>(n);
            }
        }
        ASSERT_EQ(done, bytes.size());
    }

    // Reads through the hal_uart_t until want bytes arrived or 2 s passed, chunk bytes at a time.
    std::vector<uint8_t> uart_read_all(size_t want, size_t chunk)
    {
        std::vector<uint8_t> got;
        std::vector<uint8_t> buf(chunk);
        auto deadline = Clock::now() + std::chrono::seconds(2);
        while (got.size() < want && Clock::now() < deadline) {
            int n = hal_.read(hal_.ctx, buf.data(), buf.size());
            EXPECT_GE(n, 0);
            EXPECT_LE(n, static_cast<int>(chunk));
            if (n < 0) {
                break;
            }
            got.insert(got.end(), buf.begin(), buf.begin() + n);
            if (n == 0) {
                usleep(1000);
            }
        }
        return got;
    }

    std::vector<uint8_t> master_read_all(size_t want)
    {
        std::vector<uint8_t> got;
        uint8_t buf[512];
        auto deadline = Clock::now() + std::chrono::seconds(2);
        while (got.size() < want && Clock::now() < deadline) {
            struct pollfd p = {master_, POLLIN, 0};
            if (poll(&p, 1, 50) <= 0) {
                continue;
            }
            ssize_t n = read(master_, buf, sizeof buf);
            if (n > 0) {
                got.insert(got.end(), buf, buf + n);
            }
        }
        return got;
    }

    int master_ = -1;
    std::string slave_path_;
    linux_uart_t u_{};
    hal_uart_t hal_{};
};

// Bytes a cooked terminal would translate or swallow: CR (ICRNL), LF (ONLCR on output), ^C (ISIG),
// ^S/^Q (IXON), ^D (ICANON EOF), DEL (VERASE), 0x00, 0xFF (PARMRK), plus a UBX CFG-PRT frame.
std::vector<uint8_t> awkward_bytes()
{
    std::vector<uint8_t> v = {'$', 'G', 'P', 0x0D, 0x0A, 0x03, 0x13, 0x11, 0x04, 0x7F, 0x00, 0xFF, 0x1A, 0x1C};
    const uint8_t cfg_prt[] = {0xB5, 0x62, 0x06, 0x00, 0x14, 0x00, 0x01, 0x00, 0x00, 0x00, 0xD0, 0x08, 0x00, 0x00,
                               0x00, 0xC2, 0x01, 0x00, 0x03, 0x00, 0x03, 0x00, 0x00, 0x00, 0x00, 0x00, 0xBC, 0x5E};
    v.insert(v.end(), cfg_prt, cfg_prt + sizeof cfg_prt);
    return v;
}

TEST_F(Pty, OpenSetsRaw8N1At9600)
{
    struct termios t;
    ASSERT_EQ(tcgetattr(u_.fd, &t), 0);
    EXPECT_EQ(t.c_lflag & (ICANON | ECHO | ISIG | IEXTEN), 0u);
    EXPECT_EQ(t.c_iflag & (ICRNL | IXON | IXOFF | ISTRIP | INLCR | IGNCR), 0u);
    EXPECT_EQ(t.c_oflag & OPOST, 0u);
    EXPECT_EQ(t.c_cflag & CSIZE, static_cast<tcflag_t>(CS8));
    EXPECT_EQ(t.c_cflag & (PARENB | CSTOPB | CRTSCTS), 0u);
    EXPECT_NE(t.c_cflag & CLOCAL, 0u);
    EXPECT_NE(t.c_cflag & CREAD, 0u);
    EXPECT_EQ(t.c_cc[VMIN], 1); // with O_NONBLOCK: empty -> EAGAIN, hang-up -> EOF
    EXPECT_EQ(t.c_cc[VTIME], 0);
    EXPECT_EQ(cfgetospeed(&t), static_cast<speed_t>(B9600));
    EXPECT_EQ(cfgetispeed(&t), static_cast<speed_t>(B9600));
    EXPECT_NE(fcntl(u_.fd, F_GETFL) & O_NONBLOCK, 0);
    EXPECT_EQ(u_.baud, 9600u);
}

TEST_F(Pty, EmptyReadReturnsZeroAndDoesNotBlock)
{
    uint8_t buf[64];
    auto t0 = Clock::now();
    for (int i = 0; i < 100; i++) {
        ASSERT_EQ(hal_.read(hal_.ctx, buf, sizeof buf), 0);
    }
    auto us = std::chrono::duration_cast<std::chrono::microseconds>(Clock::now() - t0).count();
    // 100 reads of an empty pty take microseconds each; a blocking read would never return.
    EXPECT_LT(us, 200000) << "100 empty reads took " << us << " us";
    EXPECT_EQ(hal_.read(hal_.ctx, buf, 0), 0);
}

TEST_F(Pty, MasterBytesArriveUnchanged)
{
    const std::vector<uint8_t> sent = awkward_bytes();
    master_write(sent);
    EXPECT_EQ(uart_read_all(sent.size(), 64), sent);
    uint8_t buf[8];
    EXPECT_EQ(hal_.read(hal_.ctx, buf, sizeof buf), 0) << "nothing more than what was sent";
}

TEST_F(Pty, ReadsInSmallChunksKeepOrder)
{
    std::vector<uint8_t> sent(3000);
    for (size_t i = 0; i < sent.size(); i++) {
        sent[i] = static_cast<uint8_t>((i * 37u + 11u) & 0xFFu);
    }
    master_write(sent);
    EXPECT_EQ(uart_read_all(sent.size(), 7), sent);
}

TEST_F(Pty, WrittenBytesReachMasterUnchanged)
{
    const std::vector<uint8_t> sent = awkward_bytes();
    size_t done = 0;
    auto deadline = Clock::now() + std::chrono::seconds(2);
    while (done < sent.size() && Clock::now() < deadline) {
        int n = hal_.write(hal_.ctx, sent.data() + done, sent.size() - done);
        ASSERT_GE(n, 0);
        done += static_cast<size_t>(n);
    }
    ASSERT_EQ(done, sent.size());
    EXPECT_EQ(master_read_all(sent.size()), sent);
    EXPECT_EQ(hal_.write(hal_.ctx, sent.data(), 0), 0);
}

TEST_F(Pty, FullQueueAcceptsPartOrNothingAndNeverBlocks)
{
    // Nobody reads the master: the kernel's queue fills, and write() must report what it took
    // (possibly 0) instead of waiting. What it took arrives in order.
    std::vector<uint8_t> chunk(16384);
    for (size_t i = 0; i < chunk.size(); i++) {
        chunk[i] = static_cast<uint8_t>((i * 131u + 7u) & 0xFFu);
    }
    size_t accepted = 0;
    int zero_writes = 0;
    auto t0 = Clock::now();
    for (int i = 0; i < 200 && zero_writes < 3; i++) {
        const size_t off = accepted % chunk.size();
        int n = hal_.write(hal_.ctx, chunk.data() + off, chunk.size() - off);
        ASSERT_GE(n, 0);
        accepted += static_cast<size_t>(n);
        zero_writes += (n == 0);
    }
    auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - t0).count();
    EXPECT_EQ(zero_writes, 3) << "the queue never filled after " << accepted << " bytes";
    EXPECT_GT(accepted, 0u);
    EXPECT_LT(ms, 1000);
    std::vector<uint8_t> got = master_read_all(accepted);
    ASSERT_EQ(got.size(), accepted);
    for (size_t i = 0; i < got.size(); i++) {
        ASSERT_EQ(got[i], chunk[i % chunk.size()]) << "byte " << i;
    }
}

TEST_F(Pty, BaudSwitchAcceptsTheTableAndRejectsTheRest)
{
    const struct {
        uint32_t baud;
        speed_t code;
    } ok[] = {{9600, B9600},     {19200, B19200},   {38400, B38400},   {57600, B57600},
              {115200, B115200}, {230400, B230400}, {460800, B460800}, {921600, B921600}};
    for (const auto &r : ok) {
        ASSERT_EQ(hal_.set_baud(hal_.ctx, r.baud), IBB_OK) << r.baud;
        struct termios t;
        ASSERT_EQ(tcgetattr(u_.fd, &t), 0);
        EXPECT_EQ(cfgetospeed(&t), r.code) << r.baud;
        EXPECT_EQ(cfgetispeed(&t), r.code) << r.baud;
        EXPECT_EQ(u_.baud, r.baud);
        EXPECT_TRUE(linux_uart_baud_supported(r.baud));
    }
    ASSERT_EQ(hal_.set_baud(hal_.ctx, 115200), IBB_OK);
    const uint32_t bad[] = {0, 300, 4800, 14400, 28800, 76800, 100000, 115201, 1000000, 1500000, 0xFFFFFFFFu};
    for (uint32_t b : bad) {
        EXPECT_EQ(hal_.set_baud(hal_.ctx, b), IBB_EINVAL) << b;
        EXPECT_FALSE(linux_uart_baud_supported(b)) << b;
        struct termios t;
        ASSERT_EQ(tcgetattr(u_.fd, &t), 0);
        EXPECT_EQ(cfgetospeed(&t), static_cast<speed_t>(B115200)) << "rate changed by a rejected " << b;
        EXPECT_EQ(u_.baud, 115200u);
    }
    // Still raw after the switches: the settings other than speed were kept.
    const std::vector<uint8_t> sent = awkward_bytes();
    master_write(sent);
    EXPECT_EQ(uart_read_all(sent.size(), 64), sent);
}

TEST_F(Pty, ClosedMasterIsAnErrorNotABlock)
{
    close(master_);
    master_ = -1;
    uint8_t buf[16];
    auto t0 = Clock::now();
    int n = hal_.read(hal_.ctx, buf, sizeof buf);
    auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - t0).count();
    EXPECT_EQ(n, IBB_EIO) << "a hung-up terminal (EOF) must not look like a silent receiver";
    EXPECT_EQ(u_.sys_errno, EIO);
    EXPECT_EQ(u_.read_errors, 1u);
    EXPECT_LT(ms, 100);
}

TEST_F(Pty, EmptyPortWithVminZeroStillReadsAsEmpty)
{
    // Another program (stty) may set VMIN=0, after which an empty port also reads 0 bytes like a
    // hang-up does: the UART must tell the two apart.
    struct termios t;
    ASSERT_EQ(tcgetattr(u_.fd, &t), 0);
    t.c_cc[VMIN] = 0;
    ASSERT_EQ(tcsetattr(u_.fd, TCSANOW, &t), 0);
    uint8_t buf[16];
    EXPECT_EQ(hal_.read(hal_.ctx, buf, sizeof buf), 0);
    EXPECT_EQ(u_.read_errors, 0u);
    const std::vector<uint8_t> sent = {'$', 'G', 'P', 'G', 'G', 'A', '\r', '\n'};
    master_write(sent);
    EXPECT_EQ(uart_read_all(sent.size(), 16), sent);
    close(master_);
    master_ = -1;
    EXPECT_EQ(hal_.read(hal_.ctx, buf, sizeof buf), IBB_EIO);
}

TEST(LinuxUartOpen, RejectsBadRateMissingPathAndNonTerminal)
{
    linux_uart_t u;
    EXPECT_EQ(linux_uart_open(&u, "/dev/null", 12345), IBB_EINVAL);
    EXPECT_EQ(u.fd, -1);
    EXPECT_EQ(linux_uart_open(&u, "/nonexistent/ttyX", 9600), IBB_EIO);
    EXPECT_EQ(u.sys_errno, ENOENT);
    EXPECT_EQ(u.fd, -1);
    EXPECT_EQ(linux_uart_open(&u, "/dev/null", 9600), IBB_ENOTSUP);
    EXPECT_EQ(u.sys_errno, ENOTTY);
    EXPECT_EQ(u.fd, -1);
    EXPECT_EQ(linux_uart_open(&u, nullptr, 9600), IBB_EINVAL);
    // Operations on a closed port fail cleanly.
    uint8_t b[4] = {0};
    EXPECT_EQ(linux_uart_read(&u, b, sizeof b), IBB_EINVAL);
    EXPECT_EQ(linux_uart_write(&u, b, sizeof b), IBB_EINVAL);
    EXPECT_EQ(linux_uart_set_baud(&u, 9600), IBB_EINVAL);
}

// ---------------------------------------------------------------- file-backed flash

class FileFlash : public ::testing::Test {
protected:
    void SetUp() override
    {
        std::string tmpl = ::testing::TempDir() + "ibbflashXXXXXX"; // TempDir() ends with '/'
        if (tmpl.find('/') == std::string::npos) {
            tmpl = "./" + tmpl;
        }
        std::vector<char> buf(tmpl.begin(), tmpl.end());
        buf.push_back('\0');
        ASSERT_NE(mkdtemp(buf.data()), nullptr) << std::strerror(errno);
        dir_ = buf.data();
        path_ = dir_ + "/store.bin";
    }
    void TearDown() override
    {
        linux_flash_close(&f_);
        unlink(path_.c_str());
        rmdir(dir_.c_str());
    }

    // The file's bytes read with stdio, independent of linux_flash_read.
    std::vector<uint8_t> file_bytes() const
    {
        std::vector<uint8_t> v;
        FILE *fp = std::fopen(path_.c_str(), "rb");
        if (fp == nullptr) {
            return v;
        }
        uint8_t b[4096];
        size_t n;
        while ((n = std::fread(b, 1, sizeof b, fp)) > 0) {
            v.insert(v.end(), b, b + n);
        }
        std::fclose(fp);
        return v;
    }

    std::string dir_, path_;
    linux_flash_t f_{};
};

constexpr uint32_t kSize = LINUX_FLASH_DEFAULT_SIZE;
constexpr uint32_t kPage = LINUX_FLASH_DEFAULT_PAGE;

TEST_F(FileFlash, NewFileIsErasedToFF)
{
    ASSERT_EQ(linux_flash_open(&f_, path_.c_str(), kSize, kPage), IBB_OK) << std::strerror(f_.sys_errno);
    EXPECT_EQ(f_.created, 1);
    std::vector<uint8_t> raw = file_bytes();
    ASSERT_EQ(raw.size(), kSize);
    for (size_t i = 0; i < raw.size(); i++) {
        ASSERT_EQ(raw[i], 0xFF) << "offset " << i;
    }
    hal_flash_t hal{};
    linux_flash_bind(&f_, &hal);
    EXPECT_EQ(hal.size, kSize);
    EXPECT_EQ(hal.page_size, kPage);
    uint8_t b[16];
    ASSERT_EQ(hal.read(hal.ctx, kSize - 16, b, sizeof b), IBB_OK);
    for (uint8_t x : b) {
        EXPECT_EQ(x, 0xFF);
    }
}

TEST_F(FileFlash, ProgramAndsBitsAndLandsInTheFile)
{
    ASSERT_EQ(linux_flash_open(&f_, path_.c_str(), kSize, kPage), IBB_OK);
    hal_flash_t hal{};
    linux_flash_bind(&f_, &hal);
    const uint8_t a[4] = {0xF0, 0xF0, 0x12, 0x34};
    const uint8_t b[4] = {0x0F, 0xFF, 0xFF, 0x00};
    ASSERT_EQ(hal.program(hal.ctx, 100, a, sizeof a), IBB_OK);
    ASSERT_EQ(hal.program(hal.ctx, 100, b, sizeof b), IBB_OK);
    // Hand-computed: F0&0F=00, F0&FF=F0, 12&FF=12, 34&00=00; programming cannot set a bit back.
    const uint8_t want[4] = {0x00, 0xF0, 0x12, 0x00};
    uint8_t got[4];
    ASSERT_EQ(hal.read(hal.ctx, 100, got, sizeof got), IBB_OK);
    EXPECT_EQ(0, std::memcmp(got, want, sizeof want));
    std::vector<uint8_t> raw = file_bytes();
    ASSERT_EQ(raw.size(), kSize);
    EXPECT_EQ(0, std::memcmp(raw.data() + 100, want, sizeof want));
    EXPECT_EQ(raw[99], 0xFF);
    EXPECT_EQ(raw[104], 0xFF);

    // A program longer than the internal 256-byte step, across a page boundary.
    std::vector<uint8_t> big(1000);
    for (size_t i = 0; i < big.size(); i++) {
        big[i] = static_cast<uint8_t>(i * 7u);
    }
    const uint32_t off = kPage - 500;
    ASSERT_EQ(hal.program(hal.ctx, off, big.data(), big.size()), IBB_OK);
    raw = file_bytes();
    EXPECT_EQ(0, std::memcmp(raw.data() + off, big.data(), big.size()));
}

TEST_F(FileFlash, RejectsMisalignedAndOutOfRange)
{
    ASSERT_EQ(linux_flash_open(&f_, path_.c_str(), kSize, kPage), IBB_OK);
    const uint8_t z[4] = {0, 0, 0, 0};
    uint8_t r[4];
    EXPECT_EQ(linux_flash_program(&f_, 1, z, 2), IBB_EINVAL);        // odd offset
    EXPECT_EQ(linux_flash_program(&f_, 2, z, 3), IBB_EINVAL);        // odd length
    EXPECT_EQ(linux_flash_program(&f_, kSize - 2, z, 4), IBB_EINVAL); // past the end
    EXPECT_EQ(linux_flash_program(&f_, 0xFFFFFFFEu, z, 4), IBB_EINVAL);
    EXPECT_EQ(linux_flash_read(&f_, kSize - 3, r, 4), IBB_EINVAL);
    EXPECT_EQ(linux_flash_read(&f_, 0xFFFFFFFFu, r, 2), IBB_EINVAL);
    EXPECT_EQ(linux_flash_read(&f_, kSize, r, 0), IBB_OK);           // empty read at the end
    EXPECT_EQ(linux_flash_erase_page(&f_, kSize), IBB_EINVAL);
    EXPECT_EQ(linux_flash_read(&f_, kSize - 4, r, 4), IBB_OK);
    std::vector<uint8_t> raw = file_bytes();
    for (size_t i = 0; i < raw.size(); i++) {
        ASSERT_EQ(raw[i], 0xFF) << "a rejected call changed offset " << i;
    }
}

TEST_F(FileFlash, EraseClearsOnlyThePageHoldingTheOffset)
{
    ASSERT_EQ(linux_flash_open(&f_, path_.c_str(), kSize, kPage), IBB_OK);
    std::vector<uint8_t> zeros(3 * kPage, 0x00);
    ASSERT_EQ(linux_flash_program(&f_, 0, zeros.data(), zeros.size()), IBB_OK);
    ASSERT_EQ(linux_flash_erase_page(&f_, kPage + 100), IBB_OK); // any offset inside page 1
    std::vector<uint8_t> raw = file_bytes();
    for (uint32_t i = 0; i < 3 * kPage; i++) {
        const uint8_t want = (i >= kPage && i < 2 * kPage) ? 0xFF : 0x00;
        ASSERT_EQ(raw[i], want) << "offset " << i;
    }
    ASSERT_EQ(raw[3 * kPage], 0xFF);
    // After the erase the page programs again.
    const uint8_t v[2] = {0x5A, 0xA5};
    ASSERT_EQ(linux_flash_program(&f_, kPage + 100, v, 2), IBB_OK);
    uint8_t got[2];
    ASSERT_EQ(linux_flash_read(&f_, kPage + 100, got, 2), IBB_OK);
    EXPECT_EQ(got[0], 0x5A);
    EXPECT_EQ(got[1], 0xA5);
}

TEST_F(FileFlash, ContentSurvivesReopen)
{
    ASSERT_EQ(linux_flash_open(&f_, path_.c_str(), kSize, kPage), IBB_OK);
    const uint8_t v[6] = {1, 2, 3, 4, 5, 6};
    ASSERT_EQ(linux_flash_program(&f_, 4096, v, sizeof v), IBB_OK);
    linux_flash_close(&f_);
    ASSERT_EQ(linux_flash_open(&f_, path_.c_str(), kSize, kPage), IBB_OK);
    EXPECT_EQ(f_.created, 0);
    uint8_t got[8];
    ASSERT_EQ(linux_flash_read(&f_, 4095, got, sizeof got), IBB_OK);
    const uint8_t want[8] = {0xFF, 1, 2, 3, 4, 5, 6, 0xFF};
    EXPECT_EQ(0, std::memcmp(got, want, sizeof want));
}

TEST_F(FileFlash, AsyncModeKeepsTheSameSemanticsAndPersists)
{
    ASSERT_EQ(linux_flash_open(&f_, path_.c_str(), kSize, kPage), IBB_OK);
    EXPECT_EQ(f_.sync_each, 1) << "durable mode is the default";
    linux_flash_set_sync(&f_, 0);
    const uint8_t a[4] = {0x0F, 0xF0, 0xAA, 0x55};
    const uint8_t b[4] = {0xFF, 0x3C, 0x0F, 0xFF};
    ASSERT_EQ(linux_flash_program(&f_, kPage * 3, a, 4), IBB_OK);
    ASSERT_EQ(linux_flash_program(&f_, kPage * 3, b, 4), IBB_OK);
    const uint8_t want[4] = {0x0F, 0x30, 0x0A, 0x55}; // a AND b, by hand
    std::vector<uint8_t> raw = file_bytes();            // page cache: visible to other readers at once
    EXPECT_EQ(0, std::memcmp(raw.data() + kPage * 3, want, 4));
    ASSERT_EQ(linux_flash_erase_page(&f_, kPage * 2 + 7), IBB_OK); // the page before: untouched data
    linux_flash_close(&f_);
    ASSERT_EQ(linux_flash_open(&f_, path_.c_str(), kSize, kPage), IBB_OK);
    uint8_t got[4];
    ASSERT_EQ(linux_flash_read(&f_, kPage * 3, got, 4), IBB_OK);
    EXPECT_EQ(0, std::memcmp(got, want, 4));
}

TEST_F(FileFlash, SecondOpenIsBusy)
{
    ASSERT_EQ(linux_flash_open(&f_, path_.c_str(), kSize, kPage), IBB_OK);
    linux_flash_t other;
    EXPECT_EQ(linux_flash_open(&other, path_.c_str(), kSize, kPage), IBB_EBUSY);
    EXPECT_EQ(other.fd, -1);
}

TEST_F(FileFlash, WrongSizedFileIsRefusedAndLeftAlone)
{
    FILE *fp = std::fopen(path_.c_str(), "wb");
    ASSERT_NE(fp, nullptr);
    std::fputs("not a store", fp);
    std::fclose(fp);
    EXPECT_EQ(linux_flash_open(&f_, path_.c_str(), kSize, kPage), IBB_EINVAL);
    EXPECT_EQ(f_.sys_errno, 0);
    std::vector<uint8_t> raw = file_bytes();
    EXPECT_EQ(std::string(raw.begin(), raw.end()), "not a store");
}

TEST_F(FileFlash, BadGeometryAndPaths)
{
    EXPECT_EQ(linux_flash_open(&f_, path_.c_str(), kSize, 3), IBB_EINVAL);        // odd page
    EXPECT_EQ(linux_flash_open(&f_, path_.c_str(), kSize + 2, kPage), IBB_EINVAL); // not whole pages
    EXPECT_EQ(linux_flash_open(&f_, path_.c_str(), 0, kPage), IBB_EINVAL);
    EXPECT_EQ(linux_flash_open(&f_, (dir_ + "/no/such/dir/x").c_str(), kSize, kPage), IBB_EIO);
    EXPECT_EQ(f_.sys_errno, ENOENT);
    EXPECT_EQ(linux_flash_open(&f_, dir_.c_str(), kSize, kPage), IBB_EIO); // a directory: EISDIR
    EXPECT_EQ(f_.sys_errno, EISDIR);
}

TEST(RamFlash, SameRulesAsTheFile)
{
    static uint8_t mem[4 * 256];
    std::memset(mem, 0x00, sizeof mem);
    linux_flash_t f;
    ASSERT_EQ(linux_flash_open_ram(&f, mem, sizeof mem, 256), IBB_OK);
    for (uint8_t x : mem) {
        ASSERT_EQ(x, 0xFF);
    }
    const uint8_t a[2] = {0xC3, 0x3C};
    const uint8_t b[2] = {0x81, 0xFF};
    ASSERT_EQ(linux_flash_program(&f, 256, a, 2), IBB_OK);
    ASSERT_EQ(linux_flash_program(&f, 256, b, 2), IBB_OK);
    EXPECT_EQ(mem[256], 0x81); // C3 & 81
    EXPECT_EQ(mem[257], 0x3C); // 3C & FF
    EXPECT_EQ(linux_flash_program(&f, 255, a, 2), IBB_EINVAL);
    ASSERT_EQ(linux_flash_erase_page(&f, 511), IBB_OK);
    EXPECT_EQ(mem[256], 0xFF);
    EXPECT_EQ(linux_flash_open_ram(&f, nullptr, 256, 256), IBB_EINVAL);
}

// ---------------------------------------------------------------- clock

TEST(LinuxClock, StartsNearZeroAndFollowsSleep)
{
    linux_clock_t c;
    linux_clock_init(&c);
    hal_clock_t hal{};
    linux_clock_bind(&c, &hal);
    const uint64_t t0 = hal.now_us(hal.ctx);
    EXPECT_LT(t0, 100000u);
    struct timespec ts = {0, 20 * 1000 * 1000};
    nanosleep(&ts, nullptr);
    const uint64_t t1 = hal.now_us(hal.ctx);
    EXPECT_GE(t1 - t0, 20000u);
    EXPECT_LT(t1 - t0, 2000000u);
    uint64_t prev = t1;
    for (int i = 0; i < 10000; i++) {
        const uint64_t t = hal.now_us(hal.ctx);
        ASSERT_GE(t, prev);
        prev = t;
    }
}

} // namespace
