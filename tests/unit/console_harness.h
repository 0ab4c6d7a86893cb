// Test rig for the console tests: the firmware application on the host board, with a console
// UART whose bytes the test types and reads, a virtual clock advanced one epoch at a time, and
// in-memory board hooks (key store, reboot counter). Shared by tests/unit/console_*_test.cpp.
#ifndef IBB_TESTS_CONSOLE_HARNESS_H
#define IBB_TESTS_CONSOLE_HARNESS_H

#include <algorithm>
#include <cstring>
#include <memory>
#include <string>

extern "C" {
#include "app/app.h"
#include "console/console.h"
#include "console/console_int.h"
#include "console/sha256.h"
#include "hal_host/host_board.h"
}

struct ConsoleRig {
    host_board_t hb;
    ibb_app_t app;
    ibb_app_config_t cfg;
    std::string rx;             // bytes typed, not yet read by the console
    std::string tx;             // everything the console wrote
    size_t write_limit = 0;     // bytes accepted per write() call; 0 = all
    size_t epoch_budget = 0;    // bytes accepted per epoch (a slow line); 0 = no limit
    size_t epoch_written = 0;
    size_t max_write_call = 0;  // largest single write() seen
    size_t polls_with_output = 0;
    uint64_t t_us = 0;
    bool have_key = false;
    uint8_t key[CONSOLE_KEY_LEN];
    int reboots = 0;
    uint32_t lockout_ms = 0;
    uint8_t rnd = 0;

    // The calibration session and its flash save have one owner device-wide (the console scratch
    // is shared); a rig destroyed while its console owns one must not leave the next test's
    // console "busy" (calib_mag_test run as one process failed so).
    ~ConsoleRig()
    {
        if (g_console_cal_owner == &app.console) g_console_cal_owner = nullptr;
        if (g_console_save_owner == &app.console) g_console_save_owner = nullptr;
    }

    static int u_read(void *ctx, uint8_t *buf, size_t max)
    {
        auto *r = static_cast<ConsoleRig *>(ctx);
        const size_t n = std::min(max, r->rx.size());
        std::memcpy(buf, r->rx.data(), n);
        r->rx.erase(0, n);
        return (int)n;
    }
    static int u_write(void *ctx, const uint8_t *buf, size_t len)
    {
        auto *r = static_cast<ConsoleRig *>(ctx);
        size_t n = len;
        if (r->write_limit != 0 && n > r->write_limit) n = r->write_limit;
        if (r->epoch_budget != 0) {
            n = std::min(n, r->epoch_budget - std::min(r->epoch_budget, r->epoch_written));
            r->epoch_written += n;
        }
        r->tx.append(reinterpret_cast<const char *>(buf), n);
        r->max_write_call = std::max(r->max_write_call, n);
        return (int)n;
    }
    static void h_reboot(void *ctx) { static_cast<ConsoleRig *>(ctx)->reboots++; }
    static int h_load(void *ctx, uint8_t k[CONSOLE_KEY_LEN])
    {
        auto *r = static_cast<ConsoleRig *>(ctx);
        if (!r->have_key) return IBB_ENOENT;
        std::memcpy(k, r->key, CONSOLE_KEY_LEN);
        return IBB_OK;
    }
    static int h_store(void *ctx, const uint8_t k[CONSOLE_KEY_LEN])
    {
        auto *r = static_cast<ConsoleRig *>(ctx);
        std::memcpy(r->key, k, CONSOLE_KEY_LEN);
        r->have_key = true;
        return IBB_OK;
    }

    void start()
    {
        host_board_init(&hb);
        hb.hal.console = hal_uart_t{u_read, u_write, nullptr, this};
        ibb_app_config_default(&cfg);
        cfg.gnss_configure = false;
        std::strcpy(cfg.device_id, "rig");
        ASSERT_EQ(ibb_app_init(&app, &hb.hal, &cfg, nullptr), IBB_OK);
        console_hooks_t h{};
        h.reboot = h_reboot;
        h.key_load = h_load;
        h.key_store = h_store;
        h.reset_cause = "test";
        h.lockout_base_ms = lockout_ms;
        h.ctx = this;
        console_set_hooks(&app.console, &h);
    }

    // One epoch of the application (the console polls at its end), at rest: 1 g on -z.
    void epoch()
    {
        const float g[3] = {0.0f, 0.0f, -9.80665f}, w[3] = {0, 0, 0}, m[3] = {20.0f, -5.0f, 45.0f};
        host_lsm303_set_accel(&hb, g);
        host_lsm303_set_mag(&hb, m);
        host_l3gd20_set_rate(&hb, w);
        host_clock_set_us(&hb, t_us);
        const size_t before = tx.size();
        epoch_written = 0;
        (void)ibb_app_epoch(&app);
        if (tx.size() > before) polls_with_output++;
        t_us += 5000;
    }

    void epochs(int n)
    {
        for (int i = 0; i < n; i++) epoch();
    }

    // Type a line, run epochs until the console is idle again; returns what it wrote meanwhile.
    std::string cmd(const std::string &line, int max_epochs = 2000)
    {
        const size_t from = tx.size();
        rx += line + "\r";
        int k = 0;
        do {
            epoch();
        } while (k++ < max_epochs && !(rx.empty() && console_idle(&app.console)));
        return tx.substr(from);
    }

    // The answer lines of one command (echo and prompt removed).
    std::string answer(const std::string &line)
    {
        std::string out = cmd(line);
        const std::string echo = line + "\r\n";
        if (out.compare(0, echo.size(), echo) == 0) out.erase(0, echo.size());
        const std::string prompt = CONSOLE_PROMPT;
        if (out.size() >= prompt.size() && out.compare(out.size() - prompt.size(), prompt.size(), prompt) == 0)
            out.erase(out.size() - prompt.size());
        return out;
    }
};

inline std::unique_ptr<ConsoleRig> make_rig(uint32_t lockout_ms = 0)
{
    auto r = std::make_unique<ConsoleRig>();
    r->lockout_ms = lockout_ms;
    r->start();
    r->epochs(2); // the start-up prompt
    return r;
}

inline std::string to_hex(const uint8_t *b, size_t n)
{
    static const char d[] = "0123456789abcdef";
    std::string s;
    for (size_t i = 0; i < n; i++) {
        s += d[b[i] >> 4];
        s += d[b[i] & 15];
    }
    return s;
}

#endif
