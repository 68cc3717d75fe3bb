// danceformer evaluate --generated DIR --reference DIR, run as a user runs it.
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <numbers>

#include "io/motion_io.h"
#include "test_util.h"

using df::test::run_cli;
using df::test::TempDir;
using df::test::write_click_wav;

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

// ---- The held-out-split mode: --data ----

namespace {


// A prepared set of four BVH + WAV pairs (three in "val"), and two tiny untrained models.
struct PreparedFixture {
  TempDir dir;
  std::filesystem::path data, dm, c2f;
  bool models_made = false;  // generate --make-model (Torch-free) wrote both files
  std::string error;
  PreparedFixture() {
    namespace fs = std::filesystem;
    fs::create_directories(dir / "src");
    std::string val;
    for (int i = 0; i < 4; ++i) {
      const std::string name = "p" + std::to_string(i);
      df::motion::MotionClip c = stopping_dance(30, 5.5, 0.15 + 0.1 * i);
      df::io::write_motion(dir / "src" / (name + ".bvh"), c);
      write_click_wav(dir / "src" / (name + ".wav"), 6.0, 0.5);
      if (i > 0) val += std::string(val.empty() ? "" : ", ") + "\"" + name + "\"";
    }
    df::test::write_text(dir / "split.json", "{\"train\": [\"p0\"], \"val\": [" + val + "]}");
    data = dir / "set.dfdata";
    const auto p = run_cli({"prepare", "--format", "bvh", (dir / "src").string(), "-o", data.string(),
                            "--split", (dir / "split.json").string()});
    if (p.exit_code != 0) {
      error = "prepare failed: " + p.err;
      return;
    }
    dm = dir / "dm.dfm";
    c2f = dir / "c2f.dfm";
    const auto a = run_cli({"generate", "--make-model", dm.string(), "--make-size", "tiny"});
    const auto b = run_cli({"generate", "--make-model", c2f.string(), "--make-size", "tiny", "--make-kind",
                            "curve_to_frames"});
    models_made = a.exit_code == 0 && b.exit_code == 0;
    if (!models_made) error = a.err + b.err;
  }
};

const char* const kMetricKeys[] = {"npss", "pfd", "vfd", "pvar", "bc", "fid_k", "fid_g",
                                   "div_k", "div_g", "bas", "foot_skating", "jerk"};

// Equal numbers (within `rel`, relative) or both null.
::testing::AssertionResult same_value(const nlohmann::json& a, const nlohmann::json& b, double rel = 1e-9) {
  if (a.is_null() || b.is_null()) {
    if (a.is_null() && b.is_null()) return ::testing::AssertionSuccess();
    return ::testing::AssertionFailure() << a.dump() << " vs " << b.dump();
  }
  const double x = a.get<double>(), y = b.get<double>();
  if (std::abs(x - y) <= rel * std::max({1.0, std::abs(x), std::abs(y)})) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << x << " vs " << y;
}

}  // namespace

TEST(evaluate_cli_test, data_mode_generates_for_the_val_split_and_writes_the_table) {
  PreparedFixture fx;
  ASSERT_TRUE(fx.models_made) << fx.error;
  const auto out = fx.dir / "table.json";
  const auto dump = fx.dir / "dump";
  const auto r = run_cli({"evaluate", "--data", fx.data.string(), "--split", "val", "--model", fx.dm.string(),
                          "--baselines", "curve_to_frames=" + fx.c2f.string() + ",again=" + fx.dm.string(),
                          "--json", out.string(), "--dump", dump.string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* row : {"ground_truth", "danceformer", "curve_to_frames", "again"})
    EXPECT_NE(r.out.find(row), std::string::npos) << row << "\n" << r.out;
  EXPECT_NE(r.out.find("fps: 60"), std::string::npos) << r.out;
  const auto j = read_json(out);
  EXPECT_EQ(j["fps"].get<double>(), 60.0);
  ASSERT_EQ(j["rows"].size(), 4u);
  const auto& gt = j["rows"][0];
  EXPECT_EQ(gt["name"], "ground_truth");
  EXPECT_EQ(j["rows"][1]["name"], "danceformer");
  EXPECT_EQ(j["rows"][2]["name"], "curve_to_frames");
  for (const auto& row : j["rows"])
    for (const char* key : kMetricKeys) {
      ASSERT_TRUE(row.contains(key)) << key;
      EXPECT_TRUE(row[key].is_null() || row[key].is_number()) << key;
    }
  // The ground truth against itself: NPSS, PFD, VFD, FID_k, FID_g are left undefined; the
  // metrics of the references alone are numbers (three val clips, each with its beats).
  for (const char* key : {"npss", "pfd", "vfd", "fid_k", "fid_g"}) EXPECT_TRUE(gt[key].is_null()) << key;
  for (const char* key : {"pvar", "bc", "div_k", "div_g", "bas", "jerk"}) EXPECT_TRUE(gt[key].is_number()) << key;
  for (const char* key : {"npss", "pfd", "vfd", "pvar", "bc", "fid_k", "div_k", "jerk"}) {
    EXPECT_TRUE(j["rows"][1][key].is_number()) << key;
    EXPECT_TRUE(j["rows"][2][key].is_number()) << key;
  }
  // The same model with the same seed makes the same dances: the same row.
  for (const char* key : kMetricKeys) EXPECT_TRUE(same_value(j["rows"][3][key], j["rows"][1][key])) << key;
  EXPECT_GT(j["rows"][1]["npss"].get<double>(), 0.0);  // an untrained model is not the ground truth

  // The dumped clips reproduce the table in the folder mode, and the ground truth compared with
  // itself gives the zero distances that the ground-truth row leaves out.
  for (const char* sub : {"ground_truth", "danceformer", "curve_to_frames", "beats"})
    ASSERT_TRUE(std::filesystem::exists(dump / sub / (std::string("p1") + (std::string(sub) == "beats" ? ".txt" : ".json"))))
        << sub;
  const auto self_json = fx.dir / "self.json";
  const auto s = run_cli({"evaluate", "--generated", (dump / "ground_truth").string(), "--reference",
                          (dump / "ground_truth").string(), "--beats", (dump / "beats").string(), "--json",
                          self_json.string()});
  ASSERT_EQ(s.exit_code, 0) << s.err;
  const auto js = read_json(self_json);
  const auto& self = js["rows"][1];
  EXPECT_NEAR(self["npss"].get<double>(), 0.0, 1e-12);
  for (const char* key : {"pfd", "vfd", "fid_k", "fid_g"}) EXPECT_NEAR(self[key].get<double>(), 0.0, 1e-9) << key;
  // The motion files round the values a little (measured: jerk, a third difference x fps^3,
  // moves by 3e-8 relative), hence 1e-6.
  for (const char* key : {"pvar", "bc", "div_k", "div_g", "bas", "foot_skating", "jerk"}) {
    EXPECT_TRUE(same_value(self[key], gt[key], 1e-6)) << key;             // the ground truth as a system
    EXPECT_TRUE(same_value(js["rows"][0][key], gt[key], 1e-6)) << key;   // and as the reference row
  }
  const auto dm_json = fx.dir / "dm.json";
  const auto d = run_cli({"evaluate", "--generated", (dump / "danceformer").string(), "--reference",
                          (dump / "ground_truth").string(), "--beats", (dump / "beats").string(), "--json",
                          dm_json.string()});
  ASSERT_EQ(d.exit_code, 0) << d.err;
  const auto jd = read_json(dm_json);
  // FID_k / FID_g: the fixture's still joints have zero spread in the reference features, and the
  // reference code's std + 1e-10 scales the rounding by 1e10 (measured 1e-5 relative).
  for (const char* key : kMetricKeys) {
    const bool fid = std::string(key).rfind("fid_", 0) == 0;
    EXPECT_TRUE(same_value(jd["rows"][1][key], j["rows"][1][key], fid ? 1e-3 : 1e-6)) << key;
  }
}

TEST(evaluate_cli_test, data_mode_refuses_bad_input_with_no_output) {
  PreparedFixture fx;
  ASSERT_TRUE(fx.models_made) << fx.error;
  const auto out = fx.dir / "t.json";
  auto run = [&](std::vector<std::string> extra) {
    std::vector<std::string> a = {"evaluate", "--data", fx.data.string(), "--model", fx.dm.string(), "--json",
                                  out.string()};
    a.insert(a.end(), extra.begin(), extra.end());
    return run_cli(a);
  };
  auto r = run({"--generated", fx.dir.path().string()});
  EXPECT_EQ(r.exit_code, 1) << r.err;
  r = run({"--baselines", "nameless"});
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("NAME=FILE"), std::string::npos) << r.err;
  r = run({"--baselines", "x=" + (fx.dir / "missing.dfm").string()});
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_NE(r.err.find("missing.dfm"), std::string::npos) << r.err;
  r = run({"--split", "test"});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("no pair in the split 'test'"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(out));
}
