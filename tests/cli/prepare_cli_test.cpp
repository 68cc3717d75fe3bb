// danceformer prepare, run as a user runs it: a BVH fixture folder, the cache (up to date,
// corrupt -> rebuilt), bad input (exit codes, messages, no output), and --retarget-only on a real
// Dance with Melody pair.
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "base/file.h"
#include "io/motion_io.h"
#include "test_util.h"

using df::test::run_cli;
using df::test::TempDir;
using df::test::write_click_wav;
namespace fs = std::filesystem;

namespace {


df::motion::MotionClip stepping_clip(double seconds) {
  df::motion::MotionClip clip;
  clip.fps = 30;
  for (int k = 0; k < static_cast<int>(seconds * 30); ++k) {
    const double t = k / 30.0;
    df::motion::Pose p;
    p.root_translation_m = {0.1 * t, 0.9 + 0.03 * std::cos(4 * M_PI * t), 0};
    p.local_rotations[4] = df::motion::from_axis_angle(df::motion::Vec3{0.4 + 0.3 * std::sin(2 * M_PI * t), 0, 0});
    clip.frames.push_back(p);
  }
  return clip;
}

}  // namespace

TEST(prepare_cli_test, prepares_a_folder_reports_and_reuses_the_cache) {
  TempDir tmp;
  fs::create_directories(tmp / "src");
  df::io::write_motion(tmp / "src" / "one.bvh", stepping_clip(6));
  write_click_wav(tmp / "src" / "one.wav", 7, 0.5);
  df::io::write_motion(tmp / "src" / "orphan.bvh", stepping_clip(3));
  const fs::path out = tmp / "set.dfdata";
  const auto r = run_cli({"prepare", "--format", "bvh", (tmp / "src").string(), "-o", out.string(),
                          "--report", (tmp / "report.json").string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("kept 1 of 2 pairs"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("skipped"), std::string::npos) << r.out;
  EXPECT_NE(r.err.find("orphan.bvh: no matching music file"), std::string::npos) << r.err;
  ASSERT_TRUE(fs::exists(out));
  const auto report = nlohmann::json::parse(df::test::read_text(tmp / "report.json"));
  EXPECT_EQ(report["kept"], 1);
  EXPECT_EQ(report["pairs"][0]["name"], "one");
  EXPECT_GE(report["pairs"][0]["beats"].get<int>(), 8);

  const auto again = run_cli({"prepare", "--format", "bvh", (tmp / "src").string(), "-o", out.string()});
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_NE(again.out.find("is up to date: 1 pairs"), std::string::npos) << again.out;

  // Corrupt the cache: detected by its checksum and rebuilt.
  auto bytes = df::read_file_bytes(out);
  bytes[bytes.size() - 20] ^= 0xff;
  df::write_file_atomic(out, std::string(bytes.begin(), bytes.end()));
  const auto fixed = run_cli({"prepare", "--format", "bvh", (tmp / "src").string(), "-o", out.string()});
  ASSERT_EQ(fixed.exit_code, 0) << fixed.err;
  EXPECT_NE(fixed.err.find("checksum mismatch"), std::string::npos) << fixed.err;
  EXPECT_NE(fixed.out.find("kept 1 of 2 pairs"), std::string::npos) << fixed.out;
}

TEST(prepare_cli_test, bad_input_gives_clear_errors_and_no_output) {
  TempDir tmp;
  fs::create_directories(tmp / "empty");
  const fs::path out = tmp / "x.dfdata";
  auto bad_format = run_cli({"prepare", "--format", "mocapx", (tmp / "empty").string(), "-o", out.string()});
  EXPECT_EQ(bad_format.exit_code, 1);
  EXPECT_NE(bad_format.err.find("unknown format \"mocapx\""), std::string::npos) << bad_format.err;
  auto no_dir = run_cli({"prepare", "--format", "dwm", (tmp / "nowhere").string(), "-o", out.string()});
  EXPECT_EQ(no_dir.exit_code, 2);
  EXPECT_NE(no_dir.err.find("nowhere: not a directory"), std::string::npos) << no_dir.err;
  auto nothing = run_cli({"prepare", "--format", "bvh", (tmp / "empty").string(), "-o", out.string()});
  EXPECT_EQ(nothing.exit_code, 2);
  EXPECT_NE(nothing.err.find("no pair could be prepared"), std::string::npos) << nothing.err;
  auto no_out = run_cli({"prepare", "--format", "bvh", (tmp / "empty").string()});
  EXPECT_EQ(no_out.exit_code, 1);
  auto bad_split = run_cli({"prepare", "--format", "bvh", (tmp / "empty").string(), "-o", out.string(),
                            "--split", (tmp / "missing_split.json").string()});
  EXPECT_EQ(bad_split.exit_code, 2);
  EXPECT_NE(bad_split.err.find("missing_split.json"), std::string::npos) << bad_split.err;
  EXPECT_FALSE(fs::exists(out));
}

TEST(prepare_cli_test, retarget_only_reports_and_draws_a_real_pair) {
  DF_REQUIRE_SHARED_DATA("dance_with_melody/DANCE_W_24");
  TempDir tmp;
  fs::create_directories(tmp / "src");
  fs::create_directory_symlink(df::test::shared_data_dir() / "dance_with_melody" / "DANCE_W_24", tmp / "src" / "DANCE_W_24");
  const auto r = run_cli({"prepare", "--format", "dwm", (tmp / "src").string(), "--retarget-only",
                          "--preview-dir", (tmp / "png").string(), "--preview-frames", "100,500",
                          "--report", (tmp / "rt.json").string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("DANCE_W_24"), std::string::npos) << r.out;
  const auto rows = nlohmann::json::parse(df::test::read_text(tmp / "rt.json"));
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_LT(rows[0]["mean_bone_angle_deg"].get<double>(), 5.0);
  EXPECT_LT(rows[0]["mean_position_error_mm"].get<double>(), 30.0);
  const std::string png = df::test::read_text(tmp / "png" / "DANCE_W_24.png");
  ASSERT_GT(png.size(), 8u);
  EXPECT_EQ(png.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  if (df::test::have_program("ffprobe")) {
    // An independent decoder reads it: 2 frames -> 2 panels of 260 px wide, 3 rows high.
    const auto probe = df::test::run_program({"ffprobe", "-v", "error", "-show_entries", "stream=width,height",
                                              "-of", "csv=p=0", (tmp / "png" / "DANCE_W_24.png").string()});
    EXPECT_EQ(probe.exit_code, 0) << probe.err;
    EXPECT_NE(probe.out.find("520,780"), std::string::npos) << probe.out;
  }
}
