// The progress line (base/progress.h): its text, the throttle that still shows every stage, and
// silence when it is not enabled.
#include <gtest/gtest.h>
#include <fcntl.h>
#include <unistd.h>

#include <string>

#include "base/progress.h"
#include "test_util.h"

namespace df {
namespace {

// Runs `work` with stderr (fd 2) sent to a file and returns what was written there.
template <class F>
std::string captured_stderr(F work) {
  test::TempDir d;
  const std::string path = (d / "stderr.txt").string();
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
  const int saved = ::dup(2);
  ::dup2(fd, 2);
  ::close(fd);
  work();
  ::dup2(saved, 2);
  ::close(saved);
  return test::read_text(d / "stderr.txt");
}

TEST(ProgressLine, TextNamesTheStageWithFractionAndEta) {
  EXPECT_EQ(ProgressLine::line_text("decode", 0.5, 10.0), "decode  50%  ETA 10 s");
  EXPECT_EQ(ProgressLine::line_text("analysis", 0.25, 30.0), "analysis  25%  ETA 1 min 30 s");
  // No fraction: the stage and the time spent in it.
  EXPECT_EQ(ProgressLine::line_text("export", -1, 3.0), "export  3 s");
  // Too early for an estimate.
  EXPECT_EQ(ProgressLine::line_text("beats", 0.01, 3.0), "beats   1%");
  EXPECT_EQ(ProgressLine::duration_text(3725), "1 h 02 min");
}

TEST(ProgressLine, EveryStageIsShownEvenInsideTheThrottle) {
  const std::string err = captured_stderr([] {
    ProgressLine line(true, 0.0);
    // Stages that follow each other faster than the line's 5 updates a second.
    report_progress("features", 0, 0);
    report_progress("dance (stages 1 and 2)", 0, 0);
    report_progress("motion and cleanup", 0, 0);
    report_progress("export", 0, 0);
    // Updates of one stage inside the throttle are dropped.
    report_progress("export", 1, 10);
    report_progress("export", 2, 10);
    report_progress("export", 10, 10);
  });
  for (const char* stage : {"features", "dance (stages 1 and 2)", "motion and cleanup", "export"})
    EXPECT_NE(err.find(std::string("\r") + stage), std::string::npos) << stage << " missing from: " << err;
  EXPECT_EQ(err.find("export  10%"), std::string::npos) << err;
  // Cleared at the end: the last thing written is a blanked line.
  ASSERT_FALSE(err.empty());
  EXPECT_EQ(err.back(), '\r');
}

TEST(ProgressLine, SilentWhenNotEnabledOrBeforeTheDelay) {
  EXPECT_EQ(captured_stderr([] {
              ProgressLine line(false, 0.0);
              report_progress("decode", 1, 2);
            }),
            "");
  EXPECT_EQ(captured_stderr([] {
              ProgressLine line(true, 60.0);
              report_progress("decode", 1, 2);
              report_progress("export", 0, 0);
            }),
            "");
  // Not a terminal (a file): not wanted.
  captured_stderr([] { EXPECT_FALSE(ProgressLine::wanted(false)); });
  EXPECT_FALSE(ProgressLine::wanted(true));
}

}  // namespace
}  // namespace df
