// Console command table and dispatch: every command documented, unknown commands and bad arguments
// give one clear error line, needs_auth commands refuse, params are range-checked and applied.
#include <gtest/gtest.h>

#include <set>
#include <sstream>

#include "console_harness.h"

extern "C" {
#include "console/console_int.h"
}

namespace {

int count_lines(const std::string &s)
{
    int n = 0;
    for (size_t i = 0; (i = s.find("\r\n", i)) != std::string::npos; i += 2) n++;
    return n;
}

}  // namespace

TEST(ConsoleTable, EveryCommandIsUniqueDocumentedAndListed)
{
    const size_t n = console_command_count();
    ASSERT_GT(n, 10u);
    std::set<std::string> names;
    auto r = make_rig();
    const std::string help = r->answer("help");
    for (size_t i = 0; i < n; i++) {
        const console_cmd_t *c = console_command_at(i);
        ASSERT_NE(c, nullptr);
        EXPECT_TRUE(names.insert(c->name).second) << "duplicate " << c->name;
        EXPECT_GT(std::strlen(c->help), 10u) << c->name;
        EXPECT_LE(c->min_args, c->max_args) << c->name;
        EXPECT_NE(c->run, nullptr) << c->name;
        // one or two lowercase words
        int spaces = 0;
        for (const char *p = c->name; *p; p++) {
            if (*p == ' ') spaces++;
            else EXPECT_TRUE(*p >= 'a' && *p <= 'z') << c->name;
        }
        EXPECT_LE(spaces, 1) << c->name;
        EXPECT_NE(help.find(std::string("  ") + c->name), std::string::npos) << c->name;
    }
    EXPECT_EQ(console_command_at(n), nullptr);
    // what the issues ask for is there
    for (const char *must : {"help", "status", "params", "params get", "params set", "stream raw", "stream off",
                             "reboot", "auth", "events", "event", "event export", "cal accel", "cal gyro",
                             "cal solve", "cal save", "cal show", "cal reset"}) {
        EXPECT_EQ(names.count(must), 1u) << must;
    }
    // one line per command plus the heading
    EXPECT_EQ(count_lines(help), (int)n + 1);
}

TEST(ConsoleTable, ChangingCommandsNeedAuth)
{
    for (const char *name : {"reboot", "cal save", "cal reset"}) {
        bool found = false;
        for (size_t i = 0; i < console_command_count(); i++) {
            const console_cmd_t *c = console_command_at(i);
            if (std::strcmp(c->name, name) == 0) {
                EXPECT_TRUE(c->needs_auth) << name;
                found = true;
            }
        }
        EXPECT_TRUE(found) << name;
    }
    // reading stays open
    for (const char *name : {"status", "events", "event", "params", "params get", "help"}) {
        for (size_t i = 0; i < console_command_count(); i++) {
            const console_cmd_t *c = console_command_at(i);
            if (std::strcmp(c->name, name) == 0) {
                EXPECT_FALSE(c->needs_auth) << name;
            }
        }
    }
    auto r = make_rig();
    EXPECT_EQ(r->answer("reboot"), "error: 'reboot' needs authentication: run auth first (help auth)\r\n");
    EXPECT_EQ(r->reboots, 0);
    EXPECT_EQ(r->answer("cal reset"), "error: 'cal reset' needs authentication: run auth first (help auth)\r\n");
}

TEST(ConsoleTable, UnknownCommandsAndBadArguments)
{
    auto r = make_rig();
    EXPECT_EQ(r->answer("frobnicate"), "error: unknown command 'frobnicate' (try help)\r\n");
    EXPECT_EQ(r->answer("params frob"), "error: unknown subcommand 'frob' of 'params'; expected one of: get set\r\n");
    EXPECT_EQ(r->answer("stream"), "error: 'stream' needs one of: raw off\r\n");
    EXPECT_EQ(r->answer("stream sideways"),
              "error: unknown subcommand 'sideways' of 'stream'; expected one of: raw off\r\n");
    EXPECT_EQ(r->answer("params get"), "error: usage: params get NAME\r\n");
    EXPECT_EQ(r->answer("params set track_hz"), "error: usage: params set NAME VALUE\r\n");
    EXPECT_EQ(r->answer("status now"), "error: usage: status\r\n");
    EXPECT_EQ(r->answer("event"), "error: usage: event N\r\n");
    EXPECT_EQ(r->answer("help nothing"), "error: help: no command 'nothing' (try help)\r\n");
    EXPECT_EQ(r->answer("a b c d e f g h i j"), "error: too many arguments\r\n");
    EXPECT_EQ(r->app.console.errors, 10u);
}

TEST(ConsoleParams, GetSetValidation)
{
    auto r = make_rig();
    EXPECT_EQ(r->answer("params get track_hz"), "track_hz = 10.00 Hz\r\n");
    EXPECT_EQ(r->answer("params set track_hz 5"), "ok: track_hz = 5.00 Hz\r\n");
    EXPECT_EQ(r->app.cfg.nav_output_decim, 40u);
    // the nearest whole divisor of the epoch rate: 200 / 3 = 66.7 -> 67
    EXPECT_EQ(r->answer("params set track_hz 3"), "ok: track_hz = 2.99 Hz\r\n");
    EXPECT_EQ(r->app.cfg.nav_output_decim, 67u);
    EXPECT_EQ(r->answer("params set track_hz 0.1"), "ok: track_hz = 0.10 Hz\r\n");
    EXPECT_EQ(r->app.cfg.nav_output_decim, 2000u);
    EXPECT_EQ(r->answer("params set track_hz 5"), "ok: track_hz = 5.00 Hz\r\n");
    EXPECT_EQ(r->answer("params set track_hz 0"), "error: params set track_hz: out of range (0.10 .. 200.00 Hz)\r\n");
    EXPECT_EQ(r->answer("params set track_hz 5x"), "error: params set track_hz: '5x' is not a number\r\n");
    EXPECT_EQ(r->answer("params set nothing 1"), "error: params: no parameter 'nothing' (params lists them)\r\n");
    EXPECT_EQ(r->answer("params get nothing"), "error: params: no parameter 'nothing' (params lists them)\r\n");
    EXPECT_EQ(r->app.cfg.nav_output_decim, 40u);
    // detection parameters need auth: refused before the value is even looked at
    const float before = r->app.cfg.deltav.trigger_kmh;
    EXPECT_EQ(r->answer("params set trigger_kmh 9"),
              "error: 'params set trigger_kmh' needs authentication: run auth first (help auth)\r\n");
    EXPECT_EQ(r->app.cfg.deltav.trigger_kmh, before);
    EXPECT_EQ(r->app.deltav.cfg.trigger_kmh, before);
    // the list has every parameter once, with its range
    const std::string list = r->answer("params");
    size_t np;
    const console_param_t *p = console_params(&np);
    EXPECT_EQ(count_lines(list), (int)np);
    for (size_t i = 0; i < np; i++) {
        EXPECT_NE(list.find(std::string("  ") + p[i].name + " = "), std::string::npos) << p[i].name;
        EXPECT_LT(p[i].min, p[i].max) << p[i].name;
    }
}

TEST(ConsoleParams, AuthenticatedChangesReachTheFirmware)
{
    auto r = make_rig();
    // provision and authenticate (the exchange itself is console_auth_test's subject)
    uint8_t key[32];
    for (int i = 0; i < 32; i++) key[i] = (uint8_t)(i * 7 + 1);
    ASSERT_EQ(r->answer("key provision " + to_hex(key, 32)).rfind("ok: key provisioned", 0), 0u);
    const std::string ch = r->answer("auth");
    ASSERT_EQ(ch.rfind("auth challenge ", 0), 0u) << ch;
    uint8_t nonce[32], mac[32];
    ASSERT_EQ(console_parse_hex(ch.substr(15, 64).c_str(), nonce, 32), IBB_OK);
    hmac_sha256(key, 32, nonce, 32, mac);
    ASSERT_EQ(r->answer("auth " + to_hex(mac, 32)).rfind("auth ok", 0), 0u);

    EXPECT_EQ(r->answer("params set trigger_kmh 9.5"), "ok: trigger_kmh = 9.50 km/h\r\n");
    EXPECT_EQ(r->app.cfg.deltav.trigger_kmh, 9.5f);
    EXPECT_EQ(r->app.deltav.cfg.trigger_kmh, 9.5f);  // the running engine took it
    EXPECT_EQ(r->answer("params set trigger_kmh 51"),
              "error: params set trigger_kmh: out of range (2.00 .. 50.00 km/h)\r\n");
    EXPECT_EQ(r->app.deltav.cfg.trigger_kmh, 9.5f);
    // a combination the engine refuses is refused and the old one kept
    EXPECT_EQ(r->answer("params set trigger_window_ms 20").rfind("ok:", 0), 0u);
    EXPECT_EQ(r->answer("params set t0_window_ms 50").rfind("error: params set t0_window_ms: rejected: ", 0),
              0u);
    EXPECT_EQ(r->app.deltav.cfg.t0_window_ms, 20.0f);
    // sensor ranges: only the chip's values, and the driver is re-configured
    EXPECT_EQ(r->answer("params set accel_range_g 3"),
              "error: params set accel_range_g: not supported (one of 2, 4, 8, 16 g)\r\n");
    EXPECT_EQ(r->answer("params set accel_range_g 16"), "ok: accel_range_g = 16 g\r\n");
    EXPECT_EQ(r->app.cfg.accel_fs, LSM303_ACCEL_FS_16G);
    EXPECT_FLOAT_EQ(r->app.lsm.accel_mps2_per_count, lsm303dlhc_accel_mps2_per_count(LSM303_ACCEL_FS_16G));
    EXPECT_EQ(r->answer("params set gyro_range_dps 2000"), "ok: gyro_range_dps = 2000 dps\r\n");
    EXPECT_FLOAT_EQ(r->app.gyro.rads_per_count, l3gd20_rads_per_count(L3GD20_FS_2000DPS));
    EXPECT_EQ(r->answer("params set gyro_range_dps 250.5"), "error: params set gyro_range_dps: expected a whole number\r\n");
    EXPECT_EQ(r->answer("params set gyro_range_dps 1e30"),
              "error: params set gyro_range_dps: out of range (one of 250, 500, 2000 dps)\r\n");
    EXPECT_EQ(r->answer("params set gyro_range_dps -0.5"), "error: params set gyro_range_dps: expected a whole number\r\n");
    // the firmware keeps running on the new ranges
    r->epochs(50);
    EXPECT_EQ(r->app.stats.accel_errors, 0u);
    EXPECT_EQ(r->app.stats.gyro_errors, 0u);
    // reboot is now allowed and goes through the board hook
    EXPECT_EQ(r->answer("reboot"), "ok: rebooting\r\n");
    EXPECT_EQ(r->reboots, 1);
}

TEST(ConsoleStatus, ReportsTheApplication)
{
    auto r = make_rig();
    r->epochs(400);  // two seconds: a measured rate
    const std::string s = r->answer("status");
    EXPECT_NE(s.find("firmware: ibb " IBB_FW_VERSION "  board: host  device: rig  reset cause: test"), std::string::npos) << s;
    EXPECT_NE(s.find("rate: 200.0 Hz measured, 200 Hz nominal"), std::string::npos) << s;
    EXPECT_NE(s.find("missed: 0"), std::string::npos) << s;
    EXPECT_NE(s.find("accel: LSM303DLHC found  +-8 g @ 400 Hz"), std::string::npos) << s;
    EXPECT_NE(s.find("gyro: L3GD20 found  500 dps @ 380 Hz"), std::string::npos) << s;
    EXPECT_NE(s.find("gnss: NO DATA"), std::string::npos) << s;
    EXPECT_NE(s.find("fix: none yet  navigation: NONE"), std::string::npos) << s;
    EXPECT_NE(s.find("calibration: id 0  accel identity"), std::string::npos) << s;
    // missed epochs: the clock jumps 3 periods
    r->t_us += 15000;
    r->epoch();
    EXPECT_NE(r->answer("status").find("missed: 3"), std::string::npos);
    // a sensor that is not there is reported as such
    auto r2 = std::make_unique<ConsoleRig>();
    host_board_init(&r2->hb);
    r2->hb.faults.gyro_whoami = 0x42;
    r2->hb.hal.console = hal_uart_t{ConsoleRig::u_read, ConsoleRig::u_write, nullptr, r2.get()};
    ibb_app_config_default(&r2->cfg);
    r2->cfg.gnss_configure = false;
    EXPECT_NE(ibb_app_init(&r2->app, &r2->hb.hal, &r2->cfg, nullptr), IBB_OK);
    r2->epochs(2);
    EXPECT_NE(r2->answer("status").find("gyro: L3GD20 NOT FOUND"), std::string::npos);
}
