// Test rig for the application tests (firmware/app/app.c on the host board's register models,
// hal/host): the board and application, the sinks captured (events, diagnostics, records), and one
// epoch of a vehicle at rest with a specific force along x. Shared by app_missing_sensor_test.cpp
// and app_reset_recovery_test.cpp.
#ifndef IBB_TESTS_APP_RIG_H
#define IBB_TESTS_APP_RIG_H

#include <gtest/gtest.h>

#include <memory>
#include <string>
#include <vector>

extern "C" {
#include "app/app.h"
#include "hal_host/host_board.h"
}

constexpr float kAppRigG = 9.80665f;
constexpr uint64_t kAppRigEpochUs = 5000;

struct AppCaptured {
    std::vector<deltav_event_t> events;
    std::vector<std::string> diag;
    std::vector<ibb_record_t> records;

    static void on_event(void *ctx, const deltav_event_t *ev, const nav_output_t *)
    {
        static_cast<AppCaptured *>(ctx)->events.push_back(*ev);
    }
    static void on_diag(void *ctx, int, const char *what)
    {
        static_cast<AppCaptured *>(ctx)->diag.push_back(what);
    }
    static void on_record(void *ctx, const ibb_record_t *r)
    {
        static_cast<AppCaptured *>(ctx)->records.push_back(*r);
    }
};

class AppRig : public ::testing::Test {
protected:
    void SetUp() override
    {
        hb = std::make_unique<host_board_t>();
        host_board_init(hb.get());
        app = std::make_unique<ibb_app_t>();
        ibb_app_config_default(&cfg);
        cfg.gnss_configure = false;
    }
    int boot()
    {
        const ibb_app_sinks_t sinks = { nullptr, nullptr, AppCaptured::on_event, AppCaptured::on_diag, &cap,
                                        AppCaptured::on_record };
        return ibb_app_init(app.get(), &hb->hal, &cfg, &sinks);
    }
    // One epoch: specific force along x on top of gravity, the vehicle otherwise at rest; new_mag
    // false leaves the magnetometer's registers as they were.
    void epoch(float fx_mps2, bool new_mag = true)
    {
        t += kAppRigEpochUs;
        const float f[3] = { fx_mps2, 0.0f, -kAppRigG };
        const float zero[3] = { 0.0f, 0.0f, 0.0f };
        const float mag[3] = { 20.0f, 0.0f, 40.0f };
        host_clock_set_us(hb.get(), t);
        host_lsm303_set_accel(hb.get(), f);
        if (new_mag) host_lsm303_set_mag(hb.get(), mag);
        host_l3gd20_set_rate(hb.get(), zero);
        (void)ibb_app_epoch(app.get());
    }
    bool diag_has(const std::string &s) const
    {
        for (const std::string &d : cap.diag)
            if (d.find(s) != std::string::npos) return true;
        return false;
    }
    std::unique_ptr<host_board_t> hb;
    std::unique_ptr<ibb_app_t> app;
    ibb_app_config_t cfg;
    AppCaptured cap;
    uint64_t t = 0;
};

#endif
