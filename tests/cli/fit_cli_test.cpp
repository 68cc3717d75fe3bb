// danceformer fit, run as a user runs it: curves as .json and .glb, the report, and bad input
// (a clear error, a non-zero exit code, no output file).
#include <gtest/gtest.h>

#include <cstdint>
#include <cmath>
#include <nlohmann/json.hpp>

#include "curves/tcb.h"
#include "io/curves_json.h"
#include "io/motion_io.h"
#include "test_util.h"

using df::test::run_cli;
using df::test::TempDir;
using df::test::write_click_wav;

namespace {

// 6 s of smooth motion at 25 fps.
df::motion::MotionClip smooth_motion() {
  df::motion::MotionClip clip;
  clip.fps = 25;
  for (int f = 0; f <= 150; ++f) {
    const double t = f / 25.0;
    df::motion::Pose p;
    p.root_translation_m = {0.2 * std::sin(1.3 * t), 0.9 + 0.03 * std::sin(4.1 * t), 0.1 * t};
    for (int j = 0; j < df::motion::kNumJoints; ++j) {
      p.local_rotations[j] = df::motion::from_axis_angle(df::motion::Vec3{
          0.4 * std::sin(2.0 * t + j), 0.3 * std::sin(2.7 * t + 0.5 * j), 0.2 * std::sin(1.1 * t)});
    }
    clip.frames.push_back(p);
  }
  return clip;
}

std::string beat_lines(const std::vector<double>& beats) {
  std::string s = "# beat times, seconds\n";
  for (double b : beats) s += std::to_string(b) + "\n";
  return s;
}

struct Fixture {
  TempDir dir;
  std::filesystem::path motion = dir / "dance.json";
  std::filesystem::path beats = dir / "beats.txt";
  Fixture() {
    df::io::write_motion(motion, smooth_motion());
    df::test::write_text(beats, beat_lines({0.2, 0.7, 1.2, 1.7, 2.2, 2.7, 3.2, 3.7, 4.2, 4.7, 5.2}));
  }
};

// Runs a fit that must fail: exit code, the message, and no output files.
void expect_rejected(const Fixture& fx, const std::vector<std::string>& args, int exit_code,
                     const std::string& problem) {
  std::vector<std::string> all = {"fit"};
  all.insert(all.end(), args.begin(), args.end());
  all.insert(all.end(), {"-o", (fx.dir / "out.json").string(), "--report",
                         (fx.dir / "report.json").string()});
  const auto r = run_cli(all);
  EXPECT_EQ(r.exit_code, exit_code) << r.err;
  EXPECT_NE(r.err.find(problem), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(fx.dir / "out.json"));
  EXPECT_FALSE(std::filesystem::exists(fx.dir / "report.json"));
  for (const auto& f : fx.dir.files()) EXPECT_EQ(f.find(".tmp"), std::string::npos) << f;
}


}  // namespace

TEST(fit_cli_test, writes_curves_json_and_report) {
  Fixture fx;
  const auto out = fx.dir / "curves.json", report = fx.dir / "report.json";
  const auto r = run_cli({"fit", fx.motion.string(), "--beats", fx.beats.string(), "-o", out.string(),
                          "--report", report.string(), "--baselines"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("FK joint position error"), std::string::npos) << r.err;
  const df::curves::RawCurves raw = df::io::read_curves_json(out);
  EXPECT_EQ(raw.num_keys(), 11);
  EXPECT_EQ(raw.num_segments(), 10);
  EXPECT_DOUBLE_EQ(raw.beat_times_s[3], 1.7);
  const auto j = nlohmann::json::parse(df::test::read_text(report));
  EXPECT_EQ(j["format"], "danceformer.fit_report");
  EXPECT_EQ(j["num_beats"], 11);
  EXPECT_GT(j["fit"]["time_s"].get<double>(), 0.0);
  const auto& e = j["errors"];
  for (const char* model : {"tcb", "catmull_rom", "linear"}) {
    for (const char* field : {"root_position_mm", "joint_rotation_deg", "fk_joint_position_mm"}) {
      ASSERT_TRUE(e[model][field].contains("mean")) << model << " " << field;
      ASSERT_TRUE(e[model][field].contains("max")) << model << " " << field;
    }
  }
  EXPECT_EQ(e["tcb"]["frames"], 126);  // frames 5 .. 130 lie between the first and last beat
  EXPECT_LT(e["tcb"]["fk_joint_position_mm"]["mean"].get<double>(),
            e["catmull_rom"]["fk_joint_position_mm"]["mean"].get<double>());
  EXPECT_LT(e["catmull_rom"]["fk_joint_position_mm"]["mean"].get<double>(),
            e["linear"]["fk_joint_position_mm"]["mean"].get<double>());
  EXPECT_LT(e["tcb"]["fk_joint_position_mm"]["mean"].get<double>(), 10.0);
}

TEST(fit_cli_test, writes_glb_with_cubicspline_keys) {
  Fixture fx;
  const auto out = fx.dir / "curves.glb";
  const auto r = run_cli({"fit", fx.motion.string(), "--beats", fx.beats.string(), "-o", out.string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string bytes = df::test::read_text(out);
  ASSERT_GT(bytes.size(), 12u);
  EXPECT_EQ(bytes.substr(0, 4), "glTF");
  EXPECT_NE(bytes.find("CUBICSPLINE"), std::string::npos);
  EXPECT_FALSE(std::filesystem::exists(fx.dir / "report.json"));
}

TEST(fit_cli_test, bad_input_is_rejected_without_output) {
  Fixture fx;
  const std::string m = fx.motion.string();
  auto beats_file = [&](const std::string& name, const std::vector<double>& b) {
    df::test::write_text(fx.dir / name, beat_lines(b));
    return (fx.dir / name).string();
  };
  // Beats outside the motion's time span (0 .. 6 s).
  expect_rejected(fx, {m, "--beats", beats_file("late.txt", {1.0, 2.0, 7.5})}, 2,
                  "outside the motion's time span");
  // Fewer than two beats.
  expect_rejected(fx, {m, "--beats", beats_file("one.txt", {1.0})}, 2, "at least 2 beats");
  // Non-increasing beat times (the beat file reader or the fitter refuses them).
  {
    df::test::write_text(fx.dir / "back.txt", "1.0\n2.0\n1.5\n");
    std::vector<std::string> all = {"fit", m, "--beats", (fx.dir / "back.txt").string(), "-o",
                                    (fx.dir / "out.json").string()};
    const auto r = run_cli(all);
    EXPECT_EQ(r.exit_code, 2) << r.err;
    EXPECT_NE(r.err.find("back.txt"), std::string::npos) << r.err;
    EXPECT_FALSE(std::filesystem::exists(fx.dir / "out.json"));
  }
  // NaN in the motion: an error naming the motion file (here the BVH reader's; fit_test
  // checks the fitter's own check on a clip holding NaN).
  {
    const auto bvh = fx.dir / "nan.bvh";
    df::io::write_motion(bvh, smooth_motion());
    std::string text = df::test::read_text(bvh);
    const auto motion_at = text.find("Frame Time:");
    ASSERT_NE(motion_at, std::string::npos);
    const auto line = text.find('\n', motion_at) + 1;
    const auto space = text.find(' ', line);
    text.replace(line, space - line, "nan");
    df::test::write_text(bvh, text);
    expect_rejected(fx, {bvh.string(), "--beats", fx.beats.string()}, 2, "nan.bvh");
  }
  // Usage errors: no key times, a bad output extension, both --music and --beats.
  expect_rejected(fx, {m}, 1, "--music SONG or --beats FILE");
  {
    const auto r = run_cli({"fit", m, "--beats", fx.beats.string(), "-o", (fx.dir / "x.txt").string()});
    EXPECT_EQ(r.exit_code, 1) << r.err;
    EXPECT_NE(r.err.find(".json, .glb or .gltf"), std::string::npos) << r.err;
    EXPECT_FALSE(std::filesystem::exists(fx.dir / "x.txt"));
  }
  expect_rejected(fx, {m, "--beats", fx.beats.string(), "--music", "song.wav"}, 1, "excludes");
  // A missing motion file.
  expect_rejected(fx, {(fx.dir / "missing.json").string(), "--beats", fx.beats.string()}, 2,
                  "missing.json");
}

// A pair of a prepared training set (`danceformer prepare`): its dense motion and its beats.
TEST(fit_cli_test, fits_a_pair_of_a_prepared_training_set) {
  Fixture fx;
  const auto src = fx.dir / "src";
  std::filesystem::create_directories(src);
  df::io::write_motion(src / "one.bvh", smooth_motion());
  write_click_wav(src / "one.wav", 7, 0.5);
  const auto set = fx.dir / "set.dfdata";
  const auto prep = run_cli({"prepare", "--format", "bvh", src.string(), "-o", set.string()});
  ASSERT_EQ(prep.exit_code, 0) << prep.err;

  const auto out = fx.dir / "one.json", report = fx.dir / "one.report.json";
  const auto r = run_cli({"fit", set.string(), "--pair", "one", "-o", out.string(), "--report",
                          report.string(), "--baselines"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(df::test::read_text(report));
  EXPECT_NE(j["motion"].get<std::string>().find("pair one"), std::string::npos) << j["motion"];
  EXPECT_NE(j["beats"].get<std::string>().find("prepared beats"), std::string::npos) << j["beats"];
  const df::curves::RawCurves raw = df::io::read_curves_json(out);
  EXPECT_GE(raw.num_keys(), 8);  // a click every 0.5 s over the 6 s motion
  EXPECT_EQ(j["num_beats"], raw.num_keys());
  const auto& e = j["errors"];
  EXPECT_LT(e["tcb"]["fk_joint_position_mm"]["mean"].get<double>(),
            e["linear"]["fk_joint_position_mm"]["mean"].get<double>());
  for (const char* f : {"p95", "p99", "max_joint", "max_time_s"})
    EXPECT_TRUE(e["tcb"]["fk_joint_position_mm"].contains(f)) << f;

  // --pair and .dfdata go together; an unknown pair is named.
  expect_rejected(fx, {set.string()}, 1, "needs --pair");
  expect_rejected(fx, {fx.motion.string(), "--beats", fx.beats.string(), "--pair", "one"}, 1,
                  "--pair needs a prepared training set");
  expect_rejected(fx, {set.string(), "--pair", "nope"}, 2, "no pair named nope");
  // A corrupt training set: an error naming the file.
  df::test::write_text(fx.dir / "bad.dfdata", "DFDATA\r\nnot really");
  expect_rejected(fx, {(fx.dir / "bad.dfdata").string(), "--pair", "one"}, 2, "bad.dfdata");
}
