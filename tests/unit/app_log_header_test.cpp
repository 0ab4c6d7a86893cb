// The native-log header the application writes (ibb_app_log_header: `stream raw` on the console,
// ibb-sim's raw logs) against the log module's own defaults, and read back into a configuration.
#include <gtest/gtest.h>

#include <cstring>

extern "C" {
#include "app/app.h"
#include "log/ibb_log.h"
}

TEST(AppLogHeader, DefaultConfigurationGivesTheLogDefaults)
{
    ibb_app_config_t cfg;
    ibb_app_config_default(&cfg);
    ibb_log_header_t got, want;
    std::memset(&got, 0xA5, sizeof(got)); // every byte must be written
    ibb_app_log_header(&cfg, &got);
    ibb_log_header_default(&want);
    EXPECT_EQ(std::memcmp(&got, &want, sizeof(got)), 0);
}

TEST(AppLogHeader, EveryFieldFromTheConfiguration)
{
    ibb_app_config_t cfg;
    ibb_app_config_default(&cfg);
    cfg.epoch_hz = 100;
    cfg.accel_fs = LSM303_ACCEL_FS_16G;
    cfg.accel_hr = false;
    cfg.accel_odr_hz = 200;
    cfg.gyro_fs = L3GD20_FS_2000DPS;
    cfg.gyro_odr_hz = 760;
    cfg.mag_gain = LSM303_MAG_GN_4_0;
    cfg.mag_odr_dhz = 750;
    cfg.mount_c_vb[1] = 0.25f;
    cfg.cal_id = 7;
    cfg.cal_gyro.b[2] = 0.01f;
    std::memcpy(cfg.device_id, "0123456789abcde", 16);
    ibb_log_header_t h;
    std::memset(&h, 0xA5, sizeof(h));
    ibb_app_log_header(&cfg, &h);
    EXPECT_STREQ(h.fw_version, "ibb " IBB_FW_VERSION);
    EXPECT_EQ(h.fw_version[sizeof(h.fw_version) - 1], '\0');
    EXPECT_EQ(std::memcmp(h.device_id, cfg.device_id, 16), 0);
    EXPECT_EQ(h.epoch_hz, 100);
    EXPECT_EQ(h.accel_fs_g, 16);
    EXPECT_EQ(h.accel_flags, 0);
    EXPECT_EQ(h.accel_odr_hz, 200);
    EXPECT_EQ(h.gyro_fs_dps, 2000);
    EXPECT_EQ(h.gyro_odr_hz, 760);
    EXPECT_EQ(h.mag_gain_code, (uint8_t)LSM303_MAG_GN_4_0);
    EXPECT_EQ(h.mag_odr_dhz, 750);
    EXPECT_EQ(h.flags, IBB_HDR_MAG_PRESENT | IBB_HDR_TEMP_PRESENT | IBB_HDR_GNSS_PRESENT);
    EXPECT_EQ(h.mount_c_vb[1], 0.25f);
    EXPECT_EQ(h.cal_id, 7u);
    EXPECT_EQ(h.cal_gyro.b[2], 0.01f);

    ibb_app_config_t back;
    ibb_app_config_default(&back);
    ASSERT_EQ(ibb_app_config_from_header(&back, &h), IBB_OK);
    EXPECT_EQ(back.epoch_hz, 100);
    EXPECT_EQ(back.accel_fs, LSM303_ACCEL_FS_16G);
    EXPECT_FALSE(back.accel_hr);
    EXPECT_EQ(back.gyro_fs, L3GD20_FS_2000DPS);
    EXPECT_EQ(back.mag_gain, LSM303_MAG_GN_4_0);
    EXPECT_EQ(std::memcmp(back.mount_c_vb, cfg.mount_c_vb, sizeof(cfg.mount_c_vb)), 0);
    EXPECT_EQ(back.cal_id, 7u);
}
