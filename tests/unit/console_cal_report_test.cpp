// The calibration reports of the console, pinned line for line on one deterministic session (an
// accelerometer session, its save, `cal show` with the stored record, then a gyro session against
// the accelerometer calibration in use): the text a technician and tools/tests/test_console.py read.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>

#include "console_session.h"

namespace {

void authenticate(ConsoleRig &R)
{
    uint8_t key[32];
    for (int i = 0; i < 32; i++) key[i] = (uint8_t)(i * 5 + 3);
    ASSERT_EQ(R.answer("key provision " + to_hex(key, 32)).rfind("ok: key provisioned", 0), 0u);
    const std::string ch = R.answer("auth");
    ASSERT_EQ(ch.rfind("auth challenge ", 0), 0u) << ch;
    uint8_t nonce[32], mac[32];
    ASSERT_EQ(console_parse_hex(ch.substr(15, 64).c_str(), nonce, 32), IBB_OK);
    hmac_sha256(key, 32, nonce, 32, mac);
    ASSERT_EQ(R.answer("auth " + to_hex(mac, 32)).rfind("auth ok", 0), 0u);
}

// The answers as the console printed them before its text went through cl_fmt and tables (an
// echo-less start line comes twice: once from answer(), once from the capture that follows).
const char *const k_want = R"(cal accel: site lat 45.5000 deg, h -7 m, as given
cal: keep still 5 s (noise), then >= 12 orientations; progress: cal status
cal accel 45.5 -7
cal accel: site lat 45.5000 deg, h -7 m, as given
cal: keep still 5 s (noise), then >= 12 orientations; progress: cal status
ibb> cal: noise measured; hold each orientation still >= 2 s
cal: orientations wanted first: +Y+Z, +Y, -Y, -Y+Z, -X, +X, ... (25 in all)
cal: captured orientation 1 (+Z)
cal: 1 orientations (1 distinct of 26), static now for 0.3 s; not enough yet
cal: still missing: -X+Z, -X, +X, +X+Z, +Y, -Y, ... (25 in all)
cal: captured orientation 2 (between canonical ones)
cal: 2 orientations (1 distinct of 26), static now for 0.3 s; not enough yet
cal: still missing: -X, +X, -X-Y, -X+Y, +X+Y, -X+Z, ... (25 in all)
cal: captured orientation 3 (between canonical ones)
cal: 3 orientations (1 distinct of 26), static now for 0.3 s; not enough yet
cal: still missing: -X, +X, -X-Y, +X+Y, -X+Y, +Y-Z, ... (25 in all)
cal: captured orientation 4 (between canonical ones)
cal: 4 orientations (1 distinct of 26), static now for 0.3 s; not enough yet
cal: still missing: +X, -X, -X-Y, +X+Y, -Y-Z, +Y+Z, ... (25 in all)
cal: captured orientation 5 (between canonical ones)
cal: 5 orientations (1 distinct of 26), static now for 0.3 s; not enough yet
cal: still missing: +X, -X, -X-Y, +X+Z, +X+Y, -X+Z, ... (25 in all)
cal: captured orientation 6 (between canonical ones)
cal: 6 orientations (1 distinct of 26), static now for 0.3 s; not enough yet
cal: still missing: +X-Y-Z, -X+Y+Z, +X+Y-Z, -Y+Z, +Y, -X-Y, ... (25 in all)
cal: captured orientation 7 (between canonical ones)
cal: 7 orientations (1 distinct of 26), static now for 0.3 s; not enough yet
cal: still missing: -X+Z, +X+Y+Z, +X+Y-Z, +X-Y-Z, -Y, -X-Y, ... (25 in all)
cal: captured orientation 8 (between canonical ones)
cal: 8 orientations (1 distinct of 26), static now for 0.3 s; not enough yet
cal: still missing: +X-Z, +Y+Z, -Y, -Y+Z, +X+Y, -X-Y, ... (25 in all)
cal: captured orientation 9 (between canonical ones)
cal: 9 orientations (1 distinct of 26), static now for 0.3 s; not enough yet
cal: still missing: +X-Z, +X+Y+Z, -X-Y+Z, -X-Y, -Y, +X+Y, ... (25 in all)
cal: captured orientation 10 (between canonical ones)
cal: 10 orientations (1 distinct of 26), static now for 0.3 s; not enough yet
cal: still missing: +X+Z, +Y, -X-Y, -X+Z, +X+Y-Z, -Y+Z, ... (25 in all)
cal: captured orientation 11 (between canonical ones)
cal: 11 orientations (1 distinct of 26), static now for 0.3 s; not enough yet
cal: still missing: +Y, +X+Z, -X-Y+Z, +X+Y, +Y+Z, +X-Z, ... (25 in all)
cal: captured orientation 12 (-X-Y+Z)
cal: 12 orientations (2 distinct of 26), static now for 0.3 s; ready: cal solve
cal: still missing: +Y, +X+Z, -X+Z, -Y+Z, +Y+Z, +X+Y, ... (24 in all)
cal: captured orientation 13 (between canonical ones)
cal: 13 orientations (2 distinct of 26), static now for 0.3 s; ready: cal solve
cal: still missing: +X+Z, -X+Z, +Y+Z, -Y+Z, -X-Y, +X-Y-Z, ... (24 in all)
cal: captured orientation 14 (between canonical ones)
cal: 14 orientations (2 distinct of 26), static now for 0.3 s; ready: cal solve
cal: still missing: +X+Z, -Y+Z, +Y+Z, -X-Y, -X+Z, +X-Y-Z, ... (24 in all)
cal: captured orientation 15 (-Z)
cal: 15 orientations (3 distinct of 26), static now for 0.3 s; ready: cal solve
cal: still missing: +Y+Z, +X+Z, -X-Y, +X-Z, -Y, -Y+Z, ... (23 in all)
cal: captured orientation 16 (between canonical ones)
cal: 16 orientations (3 distinct of 26), static now for 0.3 s; ready: cal solve
cal: still missing: -X-Y, +X+Z, +X-Z, +Y+Z, -Y+Z, -Y, ... (23 in all)
cal: captured orientation 17 (between canonical ones)
cal: 17 orientations (3 distinct of 26), moving; ready: cal solve
cal: still missing: -X-Y, +X+Z, +Y, -Y, -Y+Z, +X+Y, ... (23 in all)
cal: accelerometer from 17 orientations against gravity 9.80667 m/s^2; dog leg 3 iterations, stopped on step
  SFx = 1.000024 +- 0.000091
  SFy = 1.000043 +- 0.000124
  SFz = 0.999902 +- 0.000080
  Mx = -0.3179 +- 0.1817 mrad
  My = 0.0305 +- 0.1950 mrad
  Mz = 0.2672 +- 0.1844 mrad
  Bx = -0.00035 +- 0.00062 m/s^2
  By = -0.00104 +- 0.00084 m/s^2
  Bz = 0.00013 +- 0.00067 m/s^2
  residual |f| - g RMS: before 0.00137 m/s^2, after 0.00099 (max 0.00204)
  gyro bias = -0.0562 +- 0.0889, -0.0196 +- 0.1103, 0.0380 +- 0.0901 mrad/s
cal: cal save (needs auth) puts these accelerometer parameters in use
ok: calibration id 1 in use; writing it to flash
calibration id 1 in use (X = M SF^-1 (X~ - B); M in mrad)
  accel SF 1.000024 1.000043 0.999902  M -0.3179 0.0305 0.2672  B -0.00035 -0.00104 0.00013
  gyro  SF 1.000000 1.000000 1.000000  M 0.0000 0.0000 0.0000  B 0.00000 0.00000 0.00000
  mag   SF 1.000000 1.000000 1.000000  M 0.0000 0.0000 0.0000  B 0.00000 0.00000 0.00000
flash: calibration id 1 stored (slot 0, sequence 1, 17 orientations, residual 0.00099 m/s^2)
  flash accel SF 1.000024 +- 0.000091, 1.000043 +- 0.000124, 0.999902 +- 0.000080
  flash accel M  -0.3179 +- 0.1817, 0.0305 +- 0.1950, 0.2672 +- 0.1844 mrad
  flash accel B  -0.00035 +- 0.00062, -0.00104 +- 0.00084, 0.00013 +- 0.00067 m/s^2
  flash accel residual |f| - g RMS: before 0.00137, after 0.00099 m/s^2 (17 orientations, g 9.80667)
  flash gyro  SF 1.000000 +- n/a, 1.000000 +- n/a, 1.000000 +- n/a
  flash gyro  M  0.0000 +- n/a, 0.0000 +- n/a, 0.0000 +- n/a mrad
  flash gyro  B  0.00000 +- n/a, 0.00000 +- n/a, 0.00000 +- n/a mrad/s
  flash gyro  bias not estimated; scale/misalignment not estimated
  flash mag   SF 1.000000 +- n/a, 1.000000 +- n/a, 1.000000 +- n/a
  flash mag   M  0.0000 +- n/a, 0.0000 +- n/a, 0.0000 +- n/a mrad
  flash mag   B  0.000 +- n/a, 0.000 +- n/a, 0.000 +- n/a uT
  flash mag   (not calibrated) residual: before n/a, after n/a uT (0 orientations, F n/a uT)
cal gyro: bias, scale, misalignment; site lat 45.0000 deg, h 0 m, default (give LAT_DEG H_M for this site)
cal: keep still 5 s (noise), then >= 12 orientations; progress: cal status
cal gyro
cal gyro: bias, scale, misalignment; site lat 45.0000 deg, h 0 m, default (give LAT_DEG H_M for this site)
cal: keep still 5 s (noise), then >= 12 orientations; progress: cal status
ibb> cal: noise measured; hold each orientation still >= 2 s
cal: orientations wanted first: +Y+Z, +Y, -Y, -Y+Z, -X, +X, ... (25 in all)
cal: captured orientation 1 (+Z)
cal: 1 orientations (1 distinct of 26), static now for 0.3 s; not enough yet
cal: still missing: -X+Z, -X, +X, +X+Z, +Y, -Y, ... (25 in all)
cal: captured orientation 2 (between canonical ones)
cal: 2 orientations (1 distinct of 26), static now for 0.3 s; not enough yet
cal: still missing: -X, +X, -X-Y, -X+Y, +X+Y, -X+Z, ... (25 in all)
cal: captured orientation 3 (between canonical ones)
cal: 3 orientations (1 distinct of 26), static now for 0.3 s; not enough yet
cal: still missing: -X, +X, -X-Y, +X+Y, -X+Y, +Y-Z, ... (25 in all)
cal: captured orientation 4 (between canonical ones)
cal: 4 orientations (1 distinct of 26), static now for 0.3 s; not enough yet
cal: still missing: +X, -X, -X-Y, +X+Y, -Y-Z, +Y+Z, ... (25 in all)
cal: captured orientation 5 (between canonical ones)
cal: 5 orientations (1 distinct of 26), static now for 0.3 s; not enough yet
cal: still missing: +X, -X, -X-Y, +X+Z, +X+Y, -X+Z, ... (25 in all)
cal: captured orientation 6 (between canonical ones)
cal: 6 orientations (1 distinct of 26), static now for 0.3 s; not enough yet
cal: still missing: +X-Y-Z, -X+Y+Z, +X+Y-Z, -Y+Z, +Y, -X-Y, ... (25 in all)
cal: captured orientation 7 (between canonical ones)
cal: 7 orientations (1 distinct of 26), static now for 0.3 s; not enough yet
cal: still missing: -X+Z, +X+Y+Z, +X+Y-Z, +X-Y-Z, -Y, -X-Y, ... (25 in all)
cal: captured orientation 8 (between canonical ones)
cal: 8 orientations (1 distinct of 26), static now for 0.3 s; not enough yet
cal: still missing: +X-Z, +Y+Z, -Y, -Y+Z, +X+Y, -X-Y, ... (25 in all)
cal: captured orientation 9 (between canonical ones)
cal: 9 orientations (1 distinct of 26), static now for 0.3 s; not enough yet
cal: still missing: +X-Z, +X+Y+Z, -X-Y+Z, -X-Y, -Y, +X+Y, ... (25 in all)
cal: captured orientation 10 (between canonical ones)
cal: 10 orientations (1 distinct of 26), static now for 0.3 s; not enough yet
cal: still missing: +X+Z, +Y, -X-Y, -X+Z, +X+Y-Z, -Y+Z, ... (25 in all)
cal: captured orientation 11 (between canonical ones)
cal: 11 orientations (1 distinct of 26), static now for 0.3 s; not enough yet
cal: still missing: +Y, +X+Z, -X-Y+Z, +X+Y, +Y+Z, +X-Z, ... (25 in all)
cal: captured orientation 12 (-X-Y+Z)
cal: 12 orientations (2 distinct of 26), static now for 0.3 s; ready: cal solve
cal: still missing: +Y, +X+Z, -X+Z, -Y+Z, +Y+Z, +X+Y, ... (24 in all)
cal: captured orientation 13 (between canonical ones)
cal: 13 orientations (2 distinct of 26), static now for 0.3 s; ready: cal solve
cal: still missing: +X+Z, -X+Z, +Y+Z, -Y+Z, -X-Y, +X-Y-Z, ... (24 in all)
cal: captured orientation 14 (between canonical ones)
cal: 14 orientations (2 distinct of 26), static now for 0.3 s; ready: cal solve
cal: still missing: +X+Z, -Y+Z, +Y+Z, -X-Y, -X+Z, +X-Y-Z, ... (24 in all)
cal: captured orientation 15 (-Z)
cal: 15 orientations (3 distinct of 26), static now for 0.3 s; ready: cal solve
cal: still missing: +Y+Z, +X+Z, -X-Y, +X-Z, -Y, -Y+Z, ... (23 in all)
cal: captured orientation 16 (between canonical ones)
cal: 16 orientations (3 distinct of 26), static now for 0.3 s; ready: cal solve
cal: still missing: -X-Y, +X+Z, +X-Z, +Y+Z, -Y+Z, -Y, ... (23 in all)
cal: captured orientation 17 (between canonical ones)
  gyro bias = -0.0562 +- 0.0889, -0.0196 +- 0.1103, 0.0380 +- 0.0901 mrad/s
  gyro rotations: 16 used, direction error RMS 1.81 -> 1.48 mrad; applied
  gyro SFx = 1.000434 +- 0.000348
  gyro SFy = 0.999986 +- 0.000238
  gyro SFz = 0.999140 +- 0.000373
  gyro Mx = -0.6442 +- 0.3956 mrad
  gyro My = 0.0891 +- 0.4358 mrad
  gyro Mz = 0.2951 +- 0.2849 mrad
cal: cal save (needs auth) puts these gyro parameters in use
ok: session ended, nothing changed
)";

}  // namespace

TEST(ConsoleCalReport, AccelSaveShowGyro)
{
    auto r = make_rig();
    ConsoleRig &R = *r;
    authenticate(R);
    std::string all;
    size_t from = R.tx.size();
    all += R.answer("cal accel 45.5 -7");
    drive_session(R, 16);
    R.epochs(10);
    all += R.tx.substr(from);
    all += R.answer("cal status");
    all += R.answer("cal solve");
    all += R.answer("cal save");
    R.epochs(200);
    all += R.answer("cal show");
    from = R.tx.size();
    all += R.answer("cal gyro");
    drive_session(R, 16);
    R.epochs(10);
    all += R.tx.substr(from);
    all += R.answer("cal solve");
    all += R.answer("cal abort");
    std::string text;
    for (char ch : all)
        if (ch != '\r') text += ch;
    EXPECT_EQ(text, k_want) << text;
}

TEST(ConsoleCalReport, NothingUsesTheScratchWhileASaveIsWritten)
{
    // the flash save takes the released session's place in the console's scratch for a few
    // epochs: a new session and the record commands wait for it
    auto r = make_rig();
    ConsoleRig &R = *r;
    authenticate(R);
    ASSERT_EQ(R.answer("cal accel 45 0").rfind("cal accel: ", 0), 0u);
    drive_session(R, 13);
    ASSERT_NE(R.answer("cal solve").find("cal: cal save (needs auth)"), std::string::npos);
    const size_t from = R.tx.size();
    R.rx += "cal save\revents\rcal accel\r";
    R.epochs(400);
    const std::string out = R.tx.substr(from);
    EXPECT_NE(out.find("ok: calibration id 1 in use; writing it to flash"), std::string::npos) << out;
    EXPECT_NE(out.find("error: events: a calibration is being saved; retry"), std::string::npos) << out;
    EXPECT_NE(out.find("error: cal: a save is still being written; retry"), std::string::npos) << out;
    EXPECT_NE(out.find("cal: saved to flash (loaded at boot)"), std::string::npos) << out;
    // afterwards both work again, and the stored record is the one solved
    EXPECT_EQ(R.answer("events").rfind("0 records, ", 0), 0u);
    EXPECT_NE(R.answer("cal show").find("flash: calibration id 1 stored"), std::string::npos);
}
