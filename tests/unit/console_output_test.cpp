// Bounded work per epoch: long answers go out across polls through the output queue, never more
// than CONSOLE_TX_PER_POLL bytes or CONSOLE_LINES_PER_POLL lines of an answer per poll, and a UART
// that takes a few bytes at a time still gets the whole answer, byte for byte.
#include <gtest/gtest.h>

#include "console_harness.h"

namespace {

size_t count(const std::string &s, const std::string &what)
{
    size_t n = 0;
    for (size_t i = 0; (i = s.find(what, i)) != std::string::npos; i += what.size()) n++;
    return n;
}

}  // namespace

TEST(ConsoleOutput, LongAnswerSpreadsOverPolls)
{
    auto r = make_rig();
    r->rx += "help\r";
    r->epoch();  // line read
    const size_t lines_total = console_command_count() + 1;
    size_t polls = 0, seen = 0, max_lines = 0;
    while (!(r->rx.empty() && console_idle(&r->app.console)) && polls < 100) {
        const size_t before = count(r->tx, "\r\n");
        r->epoch();
        const size_t now = count(r->tx, "\r\n");
        max_lines = std::max(max_lines, now - before);
        seen = now;
        polls++;
    }
    // the echo's CR LF comes with the first lines; an answer never emits more than the bound per poll
    EXPECT_LE(max_lines, (size_t)CONSOLE_LINES_PER_POLL + 1);
    EXPECT_GE(polls, lines_total / CONSOLE_LINES_PER_POLL);
    EXPECT_GE(seen, lines_total);
    EXPECT_LE(r->app.console.max_tx_per_poll, (uint32_t)CONSOLE_TX_PER_POLL);
}

TEST(ConsoleOutput, SlowUartGetsEverything)
{
    // Reference: a UART that takes everything at once.
    auto fast = make_rig();
    const std::string want = fast->cmd("help") + fast->cmd("params") + fast->cmd("help cal");

    auto slow = make_rig();
    slow->write_limit = 3;  // 3 bytes per write() call, like a nearly full TX ring
    slow->max_write_call = 0;
    std::string got = slow->cmd("help", 20000);
    got += slow->cmd("params", 20000);
    got += slow->cmd("help cal", 20000);
    EXPECT_EQ(got, want);
    EXPECT_LE(slow->max_write_call, 3u);
    EXPECT_EQ(slow->app.console.text_dropped, 0u);
}

TEST(ConsoleOutput, StalledUartDelaysAnswersNeverDropsThem)
{
    auto r = make_rig();
    r->write_limit = 0;
    // A UART that accepts nothing: the queue fills, the epochs keep running, and the console waits
    // (answers resume line by line, input stays in the UART) instead of blocking or dropping text.
    struct Stall {
        static int w(void *, const uint8_t *, size_t) { return 0; }
    };
    r->hb.hal.console.write = Stall::w;
    const uint32_t ep0 = r->app.stats.epochs;
    for (int i = 0; i < 40; i++) {
        r->rx += "status\r";
        r->epochs(20);
    }
    EXPECT_EQ(r->app.stats.epochs, ep0 + 800u);
    EXPECT_EQ(r->app.stats.missed_epochs, 0u);
    // at most one answer is pending, as a continuation; the other lines wait in the UART
    EXPECT_LT(r->app.console.lines, 40u);
    EXPECT_FALSE(r->rx.empty());
    // once the UART drains again every answer that was started comes out whole
    const size_t from = r->tx.size();
    r->hb.hal.console.write = ConsoleRig::u_write;
    r->rx.clear();
    r->epochs(2000);
    const std::string late = r->tx.substr(from);
    EXPECT_EQ(count(late, "firmware: ibb "), (size_t)r->app.console.lines) << late;
    EXPECT_EQ(count(late, "\r\nconsole: "), (size_t)r->app.console.lines) << late;
    EXPECT_EQ(r->app.console.text_dropped, 0u);
    const std::string out = r->answer("logout");
    EXPECT_NE(out.find("ok: was not authenticated"), std::string::npos) << out;
}

TEST(ConsoleOutput, InactiveWithoutUart)
{
    // ibb-sim replay's board has no console: polling costs nothing and writes nothing
    auto r = std::make_unique<ConsoleRig>();
    host_board_init(&r->hb);
    ibb_app_config_default(&r->cfg);
    r->cfg.gnss_configure = false;
    ASSERT_EQ(ibb_app_init(&r->app, &r->hb.hal, &r->cfg, nullptr), IBB_OK);
    r->epochs(10);
    EXPECT_TRUE(r->tx.empty());
    EXPECT_EQ(r->app.console.lines, 0u);
}

TEST(ConsoleOutput, RawStreamIsAValidLogAndTextStaysOut)
{
    auto r = make_rig();
    const std::string on = r->cmd("stream raw");
    const std::string ok = "stream raw\r\nok: raw stream on (native log; `stream off` stops)\r\n";
    ASSERT_EQ(on.compare(0, ok.size(), ok), 0) << on;
    EXPECT_TRUE(r->app.cfg.stream_raw_log);
    const size_t start = r->tx.size() - (on.size() - ok.size());
    r->epochs(100);
    // typed text is not echoed into the binary stream; other commands are ignored
    r->rx += "status\r";
    r->epochs(10);
    r->rx += "stream off\r";
    r->epochs(10);
    EXPECT_FALSE(r->app.cfg.stream_raw_log);
    const size_t end = r->tx.find("\r\nstream off: ", start);
    ASSERT_NE(end, std::string::npos);
    const std::string log = r->tx.substr(start, end - start);
    // read it back with the firmware's own resynchronising reader
    struct Count {
        int header = 0, imu = 0;
        uint32_t first = 0, last = 0;
        static void cb(void *u, uint8_t type, const uint8_t *p, size_t len, uint64_t)
        {
            auto *c = static_cast<Count *>(u);
            if (type == IBB_REC_HEADER) c->header++;
            if (type == IBB_REC_IMU) {
                ibb_log_imu_t rec;
                ASSERT_EQ(ibb_log_decode_imu(p, len, &rec), IBB_OK);
                if (c->imu == 0) c->first = rec.seq;
                else EXPECT_EQ(rec.seq, c->last + 1);
                c->last = rec.seq;
                c->imu++;
            }
        }
    } cnt;
    uint16_t version = 0;
    ASSERT_EQ(ibb_log_check_prologue(reinterpret_cast<const uint8_t *>(log.data()), log.size(), &version), IBB_OK);
    ibb_log_reader_t rd;
    ibb_log_reader_init(&rd, IBB_LOG_FILE_HDR_LEN, Count::cb, &cnt);
    ibb_log_reader_feed(&rd, reinterpret_cast<const uint8_t *>(log.data()) + IBB_LOG_FILE_HDR_LEN,
                        log.size() - IBB_LOG_FILE_HDR_LEN);
    ibb_log_reader_finish(&rd);
    EXPECT_EQ(cnt.header, 1);
    EXPECT_GE(cnt.imu, 110);
    EXPECT_EQ(rd.stats.bad_records, 0u);
    EXPECT_EQ(rd.stats.skipped_bytes, 0u);
    EXPECT_EQ((uint32_t)cnt.imu, r->app.console.stream_frames);
    EXPECT_EQ(r->app.console.stream_dropped, 0u);
    EXPECT_EQ(r->app.console.stream_ignored_lines, 1u);
    // back to text
    EXPECT_NE(r->answer("params get track_hz").find("track_hz = 10.00 Hz"), std::string::npos);
}
