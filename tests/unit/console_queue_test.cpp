// The console's output queue is small (CONSOLE_OUTQ, 512 B on the STM32F303): whatever does not fit
// now must wait, not be lost. Lines that come from outside a command (the calibration session's
// events, the end of the raw stream) are notes written when there is room; these tests hold the
// UART back and check that every line still arrives, whole and in order.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>
#include <vector>

#include "console_session.h"

extern "C" {
#include "console/console_int.h"
#include "log/ibb_log.h"
}

namespace {

std::vector<std::string> lines_with(const std::string &s, const std::string &what)
{
    std::vector<std::string> out;
    for (size_t i = 0; (i = s.find(what, i)) != std::string::npos;) {
        const size_t e = s.find("\r\n", i);
        out.push_back(s.substr(i, e - i));
        i = e == std::string::npos ? s.size() : e;
    }
    return out;
}

struct Stall {
    static int w(void *, const uint8_t *, size_t) { return 0; }
};

}  // namespace

TEST(ConsoleQueue, SessionLinesWaitForAStalledUart)
{
    // reference: a UART that takes everything
    auto fast = make_rig();
    ASSERT_EQ(fast->answer("cal accel 45 0").rfind("cal accel: site lat 45.0000 deg", 0), 0u);
    drive_session(*fast, 8);
    fast->epochs(10);
    const std::vector<std::string> want = lines_with(fast->tx, "cal: captured orientation ");
    ASSERT_EQ(want.size(), (size_t)g_console_scratch.cal.session.n_poses);
    ASSERT_GE(want.size(), 6u);
    ASSERT_EQ(fast->answer("cal abort"), "ok: session ended, nothing changed\r\n");  // one session per unit

    // the same session with the UART stalled throughout: the queue fills within the first lines
    auto slow = make_rig();
    ASSERT_EQ(slow->answer("cal accel 45 0").rfind("cal accel: site lat 45.0000 deg", 0), 0u);
    const size_t from = slow->tx.size();
    slow->hb.hal.console.write = Stall::w;
    drive_session(*slow, 8);
    EXPECT_LT(con_free(&slow->app.console), (size_t)CONSOLE_OUT_LINE + 2u);
    EXPECT_NE(slow->app.console.notes, 0u);  // what did not fit is still due
    EXPECT_FALSE(console_idle(&slow->app.console));
    slow->hb.hal.console.write = ConsoleRig::u_write;
    slow->epochs(100);
    EXPECT_TRUE(console_idle(&slow->app.console));
    const std::string late = slow->tx.substr(from);
    EXPECT_EQ(lines_with(late, "cal: captured orientation "), want) << late;
    EXPECT_EQ(lines_with(late, "cal: noise measured").size(), 1u) << late;
    EXPECT_EQ(lines_with(late, "cal: orientations wanted first: ").size(), 1u) << late;
    EXPECT_GE(lines_with(late, "cal: still missing: ").size(), 1u) << late;
    EXPECT_EQ(slow->app.console.text_dropped, 0u);
    // the session is intact and answers
    EXPECT_NE(slow->answer("cal status").find(" orientations ("), std::string::npos);
    EXPECT_EQ(slow->answer("cal abort"), "ok: session ended, nothing changed\r\n");
}

TEST(ConsoleQueue, StreamOffSummaryFollowsTheFramesOnASlowLine)
{
    // 40 bytes per epoch (8 kB/s): less than the stream needs, so frames are dropped and counted,
    // while the summary line of `stream off` waits for the frames queued before it
    auto r = make_rig();
    r->epoch_budget = 40;
    const std::string on = r->cmd("stream raw");
    ASSERT_NE(on.find("ok: raw stream on"), std::string::npos) << on;
    r->epochs(200);
    r->rx += "stream off\r";
    r->epochs(100);
    const size_t end = r->tx.find("\r\nstream off: ");
    ASSERT_NE(end, std::string::npos);
    EXPECT_EQ(r->tx.compare(r->tx.size() - 5, 5, CONSOLE_PROMPT), 0);
    const std::string tail = r->tx.substr(end);
    EXPECT_EQ(lines_with(tail, "stream off: ").size(), 1u);
    const console_t &c = r->app.console;
    EXPECT_GT(c.stream_dropped, 0u);
    EXPECT_NE(tail.find("stream off: " + std::to_string(c.stream_frames) + " frames, " +
                        std::to_string(c.stream_dropped) + " dropped"),
              std::string::npos)
        << tail;
    // every frame counted as sent is in the bytes before the summary
    const size_t start = r->tx.find("(native log; `stream off` stops)\r\n");
    ASSERT_NE(start, std::string::npos);
    const size_t log0 = start + std::strlen("(native log; `stream off` stops)\r\n");
    const std::string log = r->tx.substr(log0, end - log0);
    struct Count {
        uint32_t frames = 0;
        static void cb(void *u, uint8_t, const uint8_t *, size_t, uint64_t) { static_cast<Count *>(u)->frames++; }
    } cnt;
    ASSERT_EQ(ibb_log_check_prologue(reinterpret_cast<const uint8_t *>(log.data()), log.size(), nullptr), IBB_OK);
    ibb_log_reader_t rd;
    ibb_log_reader_init(&rd, IBB_LOG_FILE_HDR_LEN, Count::cb, &cnt);
    ibb_log_reader_feed(&rd, reinterpret_cast<const uint8_t *>(log.data()) + IBB_LOG_FILE_HDR_LEN,
                        log.size() - IBB_LOG_FILE_HDR_LEN);
    ibb_log_reader_finish(&rd);
    EXPECT_EQ(cnt.frames, c.stream_frames + 1u);  // + the HEADER record
    EXPECT_EQ(rd.stats.bad_records, 0u);
    EXPECT_EQ(r->app.console.text_dropped, 0u);
}
