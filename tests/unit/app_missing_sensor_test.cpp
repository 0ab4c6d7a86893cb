// The application with a sensor missing or stuck (firmware/app/app.c), on the host board's register
// models (hal/host): what reaches the navigator, whether collisions are still recorded, and what
// is reported. The crash pulse is a rectangle of -5 g for 100 ms: delta-V 5 * 9.80665 * 0.1 m/s
// = 4.903 m/s = 17.65 km/h.
#include "app_rig.h"

namespace {

constexpr float kG = kAppRigG;
constexpr double kPulseKmh = 5.0 * 9.80665 * 0.1 * 3.6;

class App : public AppRig {
protected:
    // 3 s at rest, the pulse, 2 s at rest.
    void drive_with_a_crash()
    {
        for (int i = 0; i < 600; i++) epoch(0.0f);
        for (int i = 0; i < 20; i++) epoch(-5.0f * kG);
        for (int i = 0; i < 400; i++) epoch(0.0f);
    }
};

} // namespace

TEST_F(App, AllSensorsPresentRecordTheCrashWithItsDeltaV)
{
    ASSERT_EQ(boot(), IBB_OK);
    drive_with_a_crash();
    EXPECT_EQ(app->stats.parts_missing, 0u);
    ASSERT_EQ(cap.events.size(), 1u);
    EXPECT_NEAR(cap.events[0].max_dv_kmh, kPulseKmh, 1.0);
    EXPECT_EQ(app->nav.stats.bad_samples, 0u);
}

TEST_F(App, AWrongMagnetometerIdentityKeepsTheAccelerometerAndTheCollision)
{
    hb->faults.mag_whoami = 0x11;
    EXPECT_EQ(boot(), IBB_ENODEV);
    EXPECT_EQ(app->stats.parts_missing, IBB_APP_MISSING_MAG);
    EXPECT_TRUE(diag_has("magnetometer identity mismatch"));
    EXPECT_TRUE(diag_has("the accelerometer is kept"));
    drive_with_a_crash();
    EXPECT_EQ(app->stats.accel_errors, 0u);
    EXPECT_EQ(app->stats.mag_errors, app->stats.epochs);
    ASSERT_EQ(cap.events.size(), 1u);
    EXPECT_NEAR(cap.events[0].max_dv_kmh, kPulseKmh, 1.0);
}

TEST_F(App, WithoutTheGyroTheNavigatorGetsNanAndTheCrashIsStillRecorded)
{
    hb->faults.gyro_whoami = 0xD7; // an L3GD20H
    EXPECT_EQ(boot(), IBB_ENODEV);
    EXPECT_EQ(app->stats.parts_missing, IBB_APP_MISSING_GYRO);
    drive_with_a_crash();
    // every epoch's sample was refused by the navigator as non-finite: no zero rate was integrated
    EXPECT_EQ(app->nav.stats.bad_samples, app->stats.epochs);
    EXPECT_EQ(app->stats.gyro_missing_epochs, app->stats.epochs);
    EXPECT_EQ(app->stats.accel_missing_epochs, 0u);
    // the collision path works on the accelerometer alone
    ASSERT_EQ(cap.events.size(), 1u);
    EXPECT_NEAR(cap.events[0].max_dv_kmh, kPulseKmh, 1.0);
}

TEST_F(App, WithoutTheAccelerometerNoEventIsInventedAndTheMagnetometerWorks)
{
    hb->faults.accel_whoami = 0x32;
    EXPECT_EQ(boot(), IBB_ENODEV);
    EXPECT_EQ(app->stats.parts_missing, IBB_APP_MISSING_ACCEL);
    drive_with_a_crash();
    EXPECT_EQ(app->nav.stats.bad_samples, app->stats.epochs);
    EXPECT_EQ(app->stats.accel_missing_epochs, app->stats.epochs);
    EXPECT_EQ(app->stats.mag_errors, 0u);
    EXPECT_TRUE(cap.events.empty());
}

TEST_F(App, AGyroThatFailsMidDriveStopsFeedingTheNavigatorButNotTheCrashPath)
{
    ASSERT_EQ(boot(), IBB_OK);
    for (int i = 0; i < 600; i++) epoch(0.0f);
    const uint32_t bad_before = app->nav.stats.bad_samples;
    hb->faults.spi_garbage = true;
    for (int i = 0; i < 20; i++) epoch(-5.0f * kG);
    for (int i = 0; i < 400; i++) epoch(0.0f);
    EXPECT_EQ(bad_before, 0u);
    EXPECT_EQ(app->nav.stats.bad_samples, 420u);
    EXPECT_EQ(app->stats.gyro_errors, 420u);
    ASSERT_EQ(cap.events.size(), 1u);
    EXPECT_NEAR(cap.events[0].max_dv_kmh, kPulseKmh, 1.0);
}

TEST_F(App, AFrozenMagnetometerIsCountedBeyondItsOutputPeriod)
{
    // 7.5 Hz (75 in 0.1 Hz): one sample lasts 200 / 7.5 = 26.7 epochs, so 27 + 1 are allowed.
    cfg.mag_odr_dhz = 75;
    ASSERT_EQ(boot(), IBB_OK);
    EXPECT_EQ(app->mag_max_epochs, 28u);
    for (int i = 0; i < 400; i++) epoch(0.0f, i % 27 == 0); // a new sample at the ODR: never stale
    EXPECT_EQ(app->stats.mag_stale, 0u);
    EXPECT_FALSE(diag_has("magnetometer frozen"));
    // frozen for 200 epochs after the last new sample (epoch 378 of the 400 had one)
    for (int i = 0; i < 200; i++) epoch(0.0f, false);
    // epochs since the last new sample: 21 .. 221; counted once beyond 28: 221 - 28 = 193
    EXPECT_EQ(app->stats.mag_stale, 193u);
    EXPECT_TRUE(diag_has("magnetometer frozen"));
    epoch(0.0f, true);
    EXPECT_FALSE(app->mag_frozen);
}

TEST_F(App, AFrozenMagnetometerAtTheDefaultRateIsCountedAlmostEveryEpoch)
{
    // 220 Hz at a 200 Hz epoch: a new sample every epoch; 1 + 1 epochs allowed
    ASSERT_EQ(boot(), IBB_OK);
    EXPECT_EQ(app->mag_max_epochs, 2u);
    for (int i = 0; i < 100; i++) epoch(0.0f);
    EXPECT_EQ(app->stats.mag_stale, 0u);
    hb->faults.mag_frozen = true;
    for (int i = 0; i < 200; i++) epoch(0.0f);
    EXPECT_EQ(app->stats.mag_stale, 198u);
    EXPECT_EQ(app->stats.mag_errors, 0u);
}
