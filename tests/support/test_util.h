// Shared helpers of the test suites: data locations, temporary folders, running the CLI as a
// user does, and near-equality for motion types.
#pragma once

#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <vector>

#include "motion/math.h"

namespace df::test {

inline constexpr double kTolExact = 1e-9;

// A 16-bit mono WAV of 1 kHz clicks (exponentially decaying bursts) every `period_s` from
// `first_s`, or silence: the music of the small prepared datasets of the data, train and CLI
// tests (beats the tracker finds, features that change with time).
struct ClickWav {
  double first_s = 0.25;
  double click_s = 0.03;   // length of one burst
  double decay_s = 0.008;  // its exponential decay
  bool silent = false;
  int rate = 22050;
};
void write_click_wav(const std::filesystem::path& path, double seconds, double period_s, const ClickWav& c = {});

// ../shared/data, or empty when it is absent (a clone elsewhere).
std::filesystem::path shared_data_dir();
// The checkout's root folder.
std::filesystem::path source_dir();

// Skips the current test with a clear message when ../shared/data/<sub> is absent.
#define DF_REQUIRE_SHARED_DATA(sub)                                                        \
  do {                                                                                     \
    if (::df::test::shared_data_dir().empty() ||                                           \
        !std::filesystem::exists(::df::test::shared_data_dir() / (sub))) {                 \
      GTEST_SKIP() << "needs ../shared/data/" << (sub) << ", which is absent here";       \
    }                                                                                      \
  } while (0)

// A fresh temporary folder, removed with its contents at the end of the scope.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }
  // The names of the files in the folder (to check that no partial output was left).
  std::vector<std::string> files() const;

 private:
  std::filesystem::path path_;
};

struct CliResult {
  int exit_code = -1;
  std::string out;  // stdout
  std::string err;  // stderr
};

// Runs build/bin/danceformer with the arguments (no shell), in `cwd` when given.
CliResult run_cli(const std::vector<std::string>& args, const std::filesystem::path& cwd = {});
// Runs any program the same way (used for python3, node, blender, ffprobe...).
CliResult run_program(const std::vector<std::string>& argv, const std::filesystem::path& cwd = {},
                      double timeout_s = 600);
// Runs Blender (found on the PATH) with `args`, its bundled system Python first on the PATH.
CliResult run_blender(const std::vector<std::string>& args, double timeout_s = 600);
// True when `program` is on the PATH.
bool have_program(const std::string& program);

void write_text(const std::filesystem::path& path, const std::string& text);
std::string read_text(const std::filesystem::path& path);

::testing::AssertionResult near(const motion::Vec3& a, const motion::Vec3& b, double tol);
// Equal as rotations (q and -q are the same rotation).
::testing::AssertionResult same_rotation(const motion::Quat& a, const motion::Quat& b, double tol);

}  // namespace df::test
