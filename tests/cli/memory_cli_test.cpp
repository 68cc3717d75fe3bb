// Peak memory of `generate` on a long song: the child's maximum resident set size (wait4's
// ru_maxrss), so that a step that holds the decoded samples, the frame analysis or a copy of
// the dense motion past its use fails here (docs/PERFORMANCE.md, "Long work").
#include <gtest/gtest.h>
#include <fcntl.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>

#include <cstdlib>
#include <string>
#include <vector>

#include "test_util.h"

extern char** environ;

namespace fs = std::filesystem;
using df::test::TempDir;

namespace {

struct MeasuredRun {
  int exit_code = -1;
  long peak_rss_kb = 0;  // ru_maxrss: kilobytes on Linux (getrusage(2))
  std::string err;
};

// Runs the CLI with `args` (stdout to /dev/null, stderr to err.txt in `dir`) and waits for it.
MeasuredRun run_measured(const std::vector<std::string>& args, const fs::path& dir) {
  const char* b = std::getenv("DANCEFORMER_BIN");
  std::vector<std::string> all = {b ? b : "danceformer"};
  all.insert(all.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : all) argv.push_back(a.data());
  argv.push_back(nullptr);
  const fs::path err_path = dir / "err.txt";
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 2, err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
  pid_t pid = 0;
  MeasuredRun r;
  const int rc = posix_spawnp(&pid, argv[0], &fa, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) return r;
  int status = 0;
  rusage ru{};
  if (::wait4(pid, &status, 0, &ru) != pid) return r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  r.peak_rss_kb = ru.ru_maxrss;
  r.err = df::test::read_text(err_path);
  return r;
}

}  // namespace

// 10 minutes of clicks at 128 BPM, 22 050 Hz: the decoded samples alone are 53 MB, the dense
// 60 fps motion 36 000 frames. Measured on the 2-vCPU VM (docs/PERFORMANCE.md, "Long work"):
// a peak of 116 MiB with the samples and the frame analysis freed as soon as they are used,
// 190 MiB when they are held to the end (the build before that). The 1-hour MP3's 468 MiB over
// 6, plus the fixed part (the binary, its libraries and the mapped model: about 50 MiB), is about
// 120 MiB; the bound leaves 30 % headroom above the measured figure and fails well before the
// samples held to the end.
TEST(MemoryCli, TenMinuteSongPeaksUnderBound) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "peak memory under AddressSanitizer (its quarantine and shadow memory) is not a user's: "
                  "measured by the plain build";
#endif
  TempDir d;
  const double seconds = 600;
  df::test::write_click_wav(d / "song.wav", seconds, 60.0 / 128);
  const fs::path model = df::test::source_dir() / "models" / "danceformer-default.dfm";
  const MeasuredRun r = run_measured({"generate", (d / "song.wav").string(), "--model", model.string(), "-o",
                              (d / "dance.glb").string(), "--quiet"},
                             d.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  ASSERT_TRUE(fs::exists(d / "dance.glb"));
  constexpr long kBoundKb = 150 * 1024;
  EXPECT_GT(r.peak_rss_kb, 10 * 1024) << "ru_maxrss not measured";
  EXPECT_LT(r.peak_rss_kb, kBoundKb) << "generate of a 10-minute song peaked at " << r.peak_rss_kb / 1024
                                     << " MiB (bound " << kBoundKb / 1024 << " MiB)\n"
                                     << r.err;
}
