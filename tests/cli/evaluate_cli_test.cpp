// danceformer evaluate --generated DIR --reference DIR, run as a user runs it.
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <numbers>

#include "io/motion_io.h"
#include "test_util.h"

using df::test::run_cli;
using df::test::TempDir;

namespace {

constexpr double kPi = std::numbers::pi;

// The root stops every 0.5 s (speed 1 - cos(2 pi t / 0.5) m/s); the arms swing.
df::motion::MotionClip stopping_dance(double fps, double duration_s, double swing) {
  df::motion::MotionClip c;
  c.fps = fps;
  const int frames = static_cast<int>(std::lround(duration_s * fps)) + 1;
  for (int k = 0; k < frames; ++k) {
    const double t = k / fps;
    df::motion::Pose p;
    p.root_translation_m = {t - std::sin(2 * kPi * t / 0.5) * 0.5 / (2 * kPi), 0.95, 0};
    for (int j : {16, 17, 18, 19}) {
      p.local_rotations[j] =
          df::motion::from_axis_angle(df::motion::Vec3{0, 0, 1}, swing * (1 - std::cos(2 * kPi * t / 0.5)));
    }
    c.frames.push_back(p);
  }
  return c;
}

struct Folders {
  TempDir dir;
  std::filesystem::path gen, ref, beats;
  Folders() {
    gen = dir / "gen";
    ref = dir / "ref";
    beats = dir / "beats";
    std::filesystem::create_directories(gen);
    std::filesystem::create_directories(ref);
    std::filesystem::create_directories(beats);
  }
};

nlohmann::json read_json(const std::filesystem::path& p) {
  return nlohmann::json::parse(df::test::read_text(p));
}

}  // namespace

TEST(evaluate_cli_test, scores_generated_against_reference_folders) {
  Folders f;
  for (int i = 0; i < 3; ++i) {
    const std::string stem = "song" + std::to_string(i);
    df::io::write_motion(f.ref / (stem + ".json"), stopping_dance(60, 2.0, 0.2 + 0.1 * i));
    // The generated set: the same dances (one as BVH), so the distances are 0.
    df::io::write_motion(f.gen / (stem + (i == 1 ? ".bvh" : ".json")),
                         stopping_dance(60, 2.0, 0.2 + 0.1 * i));
    df::test::write_text(f.beats / (stem + ".txt"), "# beats\n0.5\n1.0\n1.5\n");
  }
  const auto out = f.dir / "metrics.json";
  const auto r = run_cli({"evaluate", "--generated", f.gen.string(), "--reference", f.ref.string(),
                          "--beats", f.beats.string(), "--json", out.string(), "--name", "mine"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("ground_truth"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("mine"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("fps: 60"), std::string::npos) << r.out;
  const auto j = read_json(out);
  EXPECT_EQ(j["fps"].get<double>(), 60.0);
  ASSERT_TRUE(j["units"].is_object());
  EXPECT_TRUE(j["units"].contains("bc"));
  ASSERT_EQ(j["rows"].size(), 2u);
  EXPECT_EQ(j["rows"][0]["name"], "ground_truth");
  EXPECT_TRUE(j["rows"][0]["npss"].is_null());
  const auto& row = j["rows"][1];
  EXPECT_EQ(row["name"], "mine");
  for (const char* key : {"npss", "pfd", "vfd", "pvar", "bc", "fid_k", "fid_g", "div_k", "div_g",
                          "bas", "foot_skating", "jerk"}) {
    EXPECT_TRUE(row.contains(key)) << key;
  }
  // Every music beat has a kinematic beat on it (the root stops on the beats): BC = 1.
  EXPECT_NEAR(row["bc"].get<double>(), 1.0, 1e-6);
  EXPECT_NEAR(j["rows"][0]["bc"].get<double>(), 1.0, 1e-6);
  // The BVH copy is a lossy round trip; the JSON copies are exact.
  EXPECT_LT(row["npss"].get<double>(), 1e-3);
  EXPECT_LT(row["pfd"].get<double>(), 1e-4);
  EXPECT_GT(row["pvar"].get<double>(), 0.0);
}

TEST(evaluate_cli_test, states_the_fps_it_used) {
  Folders f;
  for (int i = 0; i < 2; ++i) {
    const std::string stem = "s" + std::to_string(i);
    df::io::write_motion(f.ref / (stem + ".json"), stopping_dance(60, 1.5, 0.3 * i));
    df::io::write_motion(f.gen / (stem + ".json"), stopping_dance(60, 1.5, 0.1 + 0.3 * i));
  }
  const auto out = f.dir / "m.json";
  const auto r = run_cli({"evaluate", "--generated", f.gen.string(), "--reference", f.ref.string(),
                          "--fps", "30", "--json", out.string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("fps: 30"), std::string::npos) << r.out;
  const auto j = read_json(out);
  EXPECT_EQ(j["fps"].get<double>(), 30.0);
  EXPECT_EQ(j["rows"][1]["name"], "gen");       // the folder's name
  EXPECT_TRUE(j["rows"][1]["bc"].is_null());    // no beats given
  EXPECT_GT(j["rows"][1]["npss"].get<double>(), 0.0);
}

TEST(evaluate_cli_test, a_missing_reference_is_an_input_error_with_no_output) {
  Folders f;
  df::io::write_motion(f.gen / "a.json", stopping_dance(30, 1.0, 0.2));
  df::io::write_motion(f.gen / "b.json", stopping_dance(30, 1.0, 0.3));
  df::io::write_motion(f.ref / "a.json", stopping_dance(30, 1.0, 0.2));
  const auto out = f.dir / "m.json";
  const auto r = run_cli({"evaluate", "--generated", f.gen.string(), "--reference", f.ref.string(),
                          "--json", out.string()});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("b.json"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("no reference"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(out));
}

TEST(evaluate_cli_test, a_corrupt_motion_names_the_file) {
  Folders f;
  df::io::write_motion(f.ref / "a.json", stopping_dance(30, 1.0, 0.2));
  df::test::write_text(f.gen / "a.json", "{ not a motion");
  const auto out = f.dir / "m.json";
  const auto r = run_cli({"evaluate", "--generated", f.gen.string(), "--reference", f.ref.string(),
                          "--json", out.string()});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("a.json"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(out));
}

TEST(evaluate_cli_test, bad_command_lines_are_usage_errors) {
  Folders f;
  EXPECT_EQ(run_cli({"evaluate", "--generated", f.gen.string()}).exit_code, 1);
  EXPECT_EQ(run_cli({"evaluate", "--generated", f.gen.string(), "--reference", f.ref.string(),
                     "--music", f.beats.string(), "--beats", f.beats.string()})
                .exit_code,
            1);
  const auto r = run_cli({"evaluate", "--generated", (f.dir / "nope").string(), "--reference",
                          f.ref.string()});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("nope"), std::string::npos) << r.err;
  // A missing beat file for a stem.
  df::io::write_motion(f.gen / "a.json", stopping_dance(30, 1.0, 0.2));
  df::io::write_motion(f.ref / "a.json", stopping_dance(30, 1.0, 0.2));
  const auto m = run_cli({"evaluate", "--generated", f.gen.string(), "--reference", f.ref.string(),
                          "--beats", f.beats.string()});
  EXPECT_EQ(m.exit_code, 2);
  EXPECT_NE(m.err.find("no beat file for 'a'"), std::string::npos) << m.err;
  // Two generated files with one stem: the pairing would be ambiguous.
  df::io::write_motion(f.gen / "a.bvh", stopping_dance(30, 1.0, 0.2));
  const auto a = run_cli({"evaluate", "--generated", f.gen.string(), "--reference", f.ref.string()});
  EXPECT_EQ(a.exit_code, 2);
  EXPECT_NE(a.err.find("two files with the stem 'a'"), std::string::npos) << a.err;
}
