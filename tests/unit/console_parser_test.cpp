// Console line editor and parsers: line endings, backspace, overflow, Ctrl-C, tokens, numbers, hex.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "console_harness.h"

TEST(ConsoleParse, Tokenize)
{
    char line[] = "  params   set\ttrigger_kmh  9.5  ";
    char *argv[8];
    ASSERT_EQ(console_tokenize(line, argv, 8), 4);
    EXPECT_STREQ(argv[0], "params");
    EXPECT_STREQ(argv[1], "set");
    EXPECT_STREQ(argv[2], "trigger_kmh");
    EXPECT_STREQ(argv[3], "9.5");
    char empty[] = "   \t ";
    EXPECT_EQ(console_tokenize(empty, argv, 8), 0);
    char many[] = "a b c d e f g h i";
    EXPECT_EQ(console_tokenize(many, argv, 8), IBB_ERANGE);
}

TEST(ConsoleParse, Floats)
{
    struct { const char *s; double want; } ok[] = {
        {"0", 0.0}, {"9.5", 9.5}, {"-3.25", -3.25}, {"+7", 7.0}, {".5", 0.5}, {"5.", 5.0},
        {"1e3", 1000.0}, {"2.5E-2", 0.025}, {"0.000123", 0.000123}, {"123456789012345678901234", 1.2345678901234568e23},
        {"3.4028234e38", 3.4028234e38},
    };
    for (const auto &c : ok) {
        float v = -1.0f;
        ASSERT_EQ(console_parse_float(c.s, &v), IBB_OK) << c.s;
        EXPECT_EQ(v, (float)c.want) << c.s;  // correctly rounded to the nearest float
    }
    const char *bad[] = {"", "-", ".", "e5", "1e", "1e+", "1.2.3", "abc", "9,5", "1 2", "0x10", "nan", "inf", "--1"};
    for (const char *s : bad) {
        float v = 42.0f;
        EXPECT_EQ(console_parse_float(s, &v), IBB_EINVAL) << s;
        EXPECT_EQ(v, 42.0f) << s;
    }
    float v;
    EXPECT_EQ(console_parse_float("1e39", &v), IBB_ERANGE);
    EXPECT_EQ(console_parse_float("1e999", &v), IBB_ERANGE);
    EXPECT_EQ(console_parse_float("1e-999", &v), IBB_OK);
    EXPECT_EQ(v, 0.0f);
}

TEST(ConsoleParse, IntegersAndHex)
{
    uint32_t u = 0;
    EXPECT_EQ(console_parse_u32("0", &u), IBB_OK);
    EXPECT_EQ(u, 0u);
    EXPECT_EQ(console_parse_u32("4294967295", &u), IBB_OK);
    EXPECT_EQ(u, 4294967295u);
    EXPECT_EQ(console_parse_u32("4294967296", &u), IBB_ERANGE);
    EXPECT_EQ(console_parse_u32("-1", &u), IBB_EINVAL);
    EXPECT_EQ(console_parse_u32("12a", &u), IBB_EINVAL);
    EXPECT_EQ(console_parse_u32("", &u), IBB_EINVAL);
    uint8_t b[4];
    EXPECT_EQ(console_parse_hex("00aBfF7e", b, 4), IBB_OK);
    EXPECT_EQ(b[0], 0x00);
    EXPECT_EQ(b[1], 0xAB);
    EXPECT_EQ(b[2], 0xFF);
    EXPECT_EQ(b[3], 0x7E);
    EXPECT_EQ(console_parse_hex("00aBfF7", b, 4), IBB_EINVAL);
    EXPECT_EQ(console_parse_hex("00aBfF7e0", b, 4), IBB_EINVAL);
    EXPECT_EQ(console_parse_hex("00aBfG7e", b, 4), IBB_EINVAL);
}

TEST(ConsoleParse, FixedPointText)
{
    char buf[40];
    struct { float v; unsigned d; const char *want; } c[] = {
        {0.0f, 2, "0.00"}, {9.5f, 2, "9.50"}, {-3.25f, 1, "-3.3"}, {1234.5f, 0, "1235"}, {0.004f, 2, "0.00"},
        {-0.004f, 2, "0.00"}, {0.125f, 3, "0.125"}, {7.0f, 6, "7.000000"}, {-12.0f, 0, "-12"},
    };
    for (const auto &k : c) {
        console_format_fix(buf, sizeof(buf), k.v, k.d);
        EXPECT_STREQ(buf, k.want) << k.v;
    }
    console_format_fix(buf, sizeof(buf), NAN, 2);
    EXPECT_STREQ(buf, "nan");
    console_format_fix(buf, sizeof(buf), -INFINITY, 2);
    EXPECT_STREQ(buf, "-inf");
    console_format_fix(buf, sizeof(buf), INFINITY, 2);
    EXPECT_STREQ(buf, "inf");
    console_format_fix(buf, sizeof(buf), -1e30f, 2);
    EXPECT_STREQ(buf, "-big");
    console_format_fix(buf, sizeof(buf), 1e19f, 1);
    EXPECT_STREQ(buf, "big");
    console_format_fix(buf, sizeof(buf), 1e18f, 0);
    EXPECT_STREQ(buf, "999999984306749440");  // the float nearest 1e18, every digit
    console_format_fix(buf, sizeof(buf), -0.0f, 2);
    EXPECT_STREQ(buf, "0.00");
    console_format_fix(buf, sizeof(buf), -0.005f, 2);
    EXPECT_STREQ(buf, "-0.01");
    console_format_fix(buf, 4, 123456.0f, 2);
    EXPECT_STREQ(buf, "123");  // truncated to the buffer, terminated
}

TEST(ConsoleLine, EndingsAndEcho)
{
    auto r = make_rig();
    EXPECT_EQ(r->tx, "ibb> ");
    // CR, LF and CR LF each end one line (CR LF is not two lines)
    r->rx += "logout\r\nlogout\nlogout\r";
    r->epochs(30);
    size_t n = 0, pos = 0;
    while ((pos = r->tx.find("ok: was not authenticated", pos)) != std::string::npos) {
        n++;
        pos++;
    }
    EXPECT_EQ(n, 3u);
    EXPECT_EQ(r->app.console.lines, 3u);
    // an empty line only gives a new prompt
    const std::string out = r->cmd("");
    EXPECT_EQ(out, "\r\nibb> ");
}

TEST(ConsoleLine, BackspaceAndDelete)
{
    auto r = make_rig();
    const std::string out = r->cmd("statux\bs");
    EXPECT_NE(out.find("\b \b"), std::string::npos);  // the terminal erases the character
    EXPECT_NE(out.find("firmware: ibb"), std::string::npos) << out;
    const std::string out2 = r->cmd("helq\x7fp key");
    EXPECT_NE(out2.find("key provision"), std::string::npos) << out2;
    // backspace on an empty line does nothing
    const std::string out3 = r->cmd("\b\b\blogout");
    EXPECT_NE(out3.find("ok: was not authenticated"), std::string::npos) << out3;
}

TEST(ConsoleLine, CtrlCDropsTheLine)
{
    auto r = make_rig();
    r->rx += "params set track_hz 1\x03";
    r->epochs(40);
    EXPECT_NE(r->tx.find("^C\r\nibb> "), std::string::npos);
    EXPECT_EQ(r->app.cfg.nav_output_decim, 20u);  // the line never ran
    EXPECT_EQ(r->app.console.lines, 0u);
}

TEST(ConsoleLine, OverlongLineIsRefusedWhole)
{
    auto r = make_rig();
    std::string line = "params set track_hz 1 ";
    line += std::string(CONSOLE_LINE_MAX, 'x');
    const std::string out = r->answer(line);
    EXPECT_NE(out.find("error: line too long (at most 120 characters); ignored"), std::string::npos) << out;
    EXPECT_EQ(r->app.cfg.nav_output_decim, 20u);
    // the next line is fine again
    EXPECT_NE(r->answer("params get track_hz").find("track_hz = 10.00 Hz"), std::string::npos);
}

TEST(ConsoleLine, ControlAndEightBitBytesAreDropped)
{
    auto r = make_rig();
    const std::string out = r->answer(std::string("log\x01o\x1b\xc3ut"));
    EXPECT_NE(out.find("ok: was not authenticated"), std::string::npos) << out;
}

TEST(ConsoleLine, OneCommandPerPoll)
{
    auto r = make_rig();
    r->rx += "logout\rlogout\rlogout\rlogout\r";
    r->epoch();  // the first line is read but runs in the next poll
    EXPECT_EQ(r->app.console.lines, 0u);
    r->epoch();
    EXPECT_EQ(r->app.console.lines, 1u);
    r->epoch();
    EXPECT_EQ(r->app.console.lines, 2u);
    r->epochs(4);
    EXPECT_EQ(r->app.console.lines, 4u);
}

TEST(ConsoleLine, RandomBytesNeverBreakIt)
{
    // Line noise on the console port (a bad cable, a wrong baud rate): every byte value, random
    // line lengths, command words mixed in. The console must keep the epochs running, answer with
    // errors, and work normally afterwards (ASan/UBSan build: any overrun aborts the test).
    auto r = make_rig();
    uint32_t x = 12345u;
    auto next = [&x]() {
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        return x;
    };
    static const char *const words[] = {"help ", "params ", "set ", "get ", "cal ", "event ", "auth ", "key ",
                                        "provision ", "stream ", "raw", "off", "trigger_kmh ", "1e38 ", "-0 ",
                                        "99999999999999999999 ", "export "};
    const uint32_t ep0 = r->app.stats.epochs;
    for (int block = 0; block < 300; block++) {
        std::string s;
        const int n = (int)(next() % 200u);
        for (int i = 0; i < n; i++) {
            const uint32_t v = next();
            if (v % 7u == 0u) s += words[(v >> 8) % (sizeof(words) / sizeof(words[0]))];
            else if (v % 11u == 0u) s += '\r';
            else s += (char)(v >> 16);
        }
        r->rx += s;
        r->epochs(3);
    }
    r->rx += "\x03stream off\r";  // in case the noise started the raw stream
    r->epochs(3000);
    EXPECT_EQ(r->app.stats.epochs, ep0 + 300u * 3u + 3000u);
    EXPECT_EQ(r->app.stats.missed_epochs, 0u);
    EXPECT_GT(r->app.console.errors, 10u);
    EXPECT_FALSE(r->app.console.authed);
    EXPECT_FALSE(r->have_key) << "noise must not provision a key";  // a random 64-hex word is not plausible
    r->rx.clear();
    const std::string out = r->answer("params get track_hz");
    EXPECT_NE(out.find("track_hz = "), std::string::npos) << out;
}
