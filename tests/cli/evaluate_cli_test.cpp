// danceformer evaluate --generated DIR --reference DIR, run as a user runs it.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <numbers>
#include <string>
#include <vector>

#include "io/motion_io.h"
#include "model/model_file.h"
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

const char* const kMetricKeys[] = {"npss", "pfd", "vfd", "pvar", "bc", "fid_k", "fid_g",
                                   "div_k", "div_g", "bas", "foot_skating", "jerk"};
// The dance-quality and physical measures (eval/dance_measures.h), in every row.
const char* const kDanceKeys[] = {"limb",         "jerk25", "beat_disp",   "path_ratio", "period_per_beat",
                                  "minima_per_s", "bc01",   "bc01_chance", "below",      "air",
                                  "slide",        "hip_max", "knee_hyper"};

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
  for (const auto& each : j["rows"])
    for (const char* key : kDanceKeys) EXPECT_TRUE(each.contains(key)) << key;
  EXPECT_NE(r.out.find("dance quality and physical measures"), std::string::npos) << r.out;
  // The root moves at 1 - cos(4 pi t) m/s: at most 2 m/s.
  EXPECT_NEAR(row["hip_max"].get<double>(), 2.0, 0.01);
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
// The complete lines of a command's output.
std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> lines;
  for (size_t pos = 0, end; (end = text.find('\n', pos)) != std::string::npos; pos = end + 1)
    lines.push_back(text.substr(pos, end - pos));
  return lines;
}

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
      // Clicks at different rates, so that the songs (and an untrained model's dances) differ.
      write_click_wav(dir / "src" / (name + ".wav"), 6.0, 0.4 + 0.05 * i);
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
  for (const auto& row : j["rows"]) {
    for (const char* key : kMetricKeys) {
      ASSERT_TRUE(row.contains(key)) << key;
      EXPECT_TRUE(row[key].is_null() || row[key].is_number()) << key;
    }
    for (const char* key : kDanceKeys) {
      ASSERT_TRUE(row.contains(key)) << key;
      EXPECT_TRUE(row[key].is_null() || row[key].is_number()) << key;
    }
    for (const char* key : {"limb", "jerk25", "minima_per_s", "below", "air", "hip_max", "knee_hyper"})
      EXPECT_TRUE(row[key].is_number()) << row["name"] << " " << key;
  }
  EXPECT_NE(r.out.find("dance quality and physical measures"), std::string::npos) << r.out;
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
  for (const char* key : kDanceKeys) EXPECT_TRUE(same_value(j["rows"][3][key], j["rows"][1][key])) << key;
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
  for (const char* key : kDanceKeys) {
    EXPECT_TRUE(same_value(jd["rows"][1][key], j["rows"][1][key], 1e-6)) << key;
    EXPECT_TRUE(same_value(js["rows"][0][key], gt[key], 1e-6)) << key;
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

// `calibrate` fits the energy calibration on a split's pairs: the printed fit is the least-squares
// line through the printed key speeds (logs), and the written model applies it in `generate`.
TEST(evaluate_cli_test, calibrate_fits_the_key_speeds_of_a_split_and_generate_applies_it) {
  PreparedFixture fx;
  ASSERT_TRUE(fx.models_made) << fx.error;
  const auto cal = fx.dir / "cal.dfm";
  const auto r = run_cli({"calibrate", "--data", fx.data.string(), "--model", fx.dm.string(), "--split", "val", "-o",
                          cal.string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::vector<double> x, y;
  double a = 0, b = 0;
  for (const std::string& line : lines_of(r.err)) {
    char name[32];
    double g = 0, d = 0;
    if (std::sscanf(line.c_str(), "%31s %lf %lf", name, &g, &d) == 3 && name[0] == 'p') {
      x.push_back(std::log(g));
      y.push_back(std::log(d));
    }
    std::sscanf(line.c_str(), "calibrate: log(dancer) = %lf + %lf", &a, &b);
  }
  ASSERT_EQ(x.size(), 3u) << r.err;
  EXPECT_NE(r.err.find("over 3 val pairs"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("within the songs"), std::string::npos) << r.err;
  const double mx = (x[0] + x[1] + x[2]) / 3, my = (y[0] + y[1] + y[2]) / 3;
  double sxy = 0, sxx = 0;
  for (int i = 0; i < 3; ++i) sxy += (x[i] - mx) * (y[i] - my), sxx += (x[i] - mx) * (x[i] - mx);
  // The printed key speeds have 4 decimals: the fit from them agrees to about 1e-2.
  ASSERT_GT(sxx, 1e-4) << "the fixture's songs should give different dances\n" << r.err;
  const double slope = std::clamp(sxy / sxx, 0.0, 4.0);  // held to [0, 4], the line through the means
  EXPECT_NEAR(b, slope, 0.02) << r.err;
  EXPECT_NEAR(a, my - slope * mx, 0.05) << r.err;
  const auto song = fx.dir / "src" / "p1.wav";
  const auto with = run_cli({"generate", song.string(), "--model", cal.string(), "-o", (fx.dir / "a.glb").string()});
  ASSERT_EQ(with.exit_code, 0) << with.err;
  double mean = 0, lo = 0, hi = 0;
  const size_t at = with.err.find(", energy gain ");
  ASSERT_NE(at, std::string::npos) << with.err;
  ASSERT_EQ(std::sscanf(with.err.c_str() + at, ", energy gain %lf (%lf-%lf)", &mean, &lo, &hi), 3) << with.err;
  EXPECT_LE(lo, mean);
  EXPECT_LE(mean, hi);
  EXPECT_GE(lo, 0.5);  // calibrate's default bound: 2
  EXPECT_LE(hi, 2.0);
  const auto without = run_cli({"generate", song.string(), "--model", fx.dm.string(), "-o", (fx.dir / "b.glb").string()});
  ASSERT_EQ(without.exit_code, 0) << without.err;
  EXPECT_EQ(without.err.find("energy gain"), std::string::npos) << without.err;
  // The calibrated dance is another dance.
  EXPECT_NE(df::test::read_text(fx.dir / "a.glb"), df::test::read_text(fx.dir / "b.glb"));
  // Bad input: an error naming the problem and no output.
  const auto out = fx.dir / "bad.dfm";
  auto bad = run_cli({"calibrate", "--data", fx.data.string(), "--model", fx.dm.string(), "-o", out.string()});
  EXPECT_EQ(bad.exit_code, 2) << bad.err;  // the train split has one pair
  EXPECT_NE(bad.err.find("calibrate needs 3"), std::string::npos) << bad.err;
  bad = run_cli({"calibrate", "--data", fx.data.string(), "--model", fx.c2f.string(), "--split", "val", "-o", out.string()});
  EXPECT_EQ(bad.exit_code, 1) << bad.err;
  EXPECT_NE(bad.err.find("not a two-stage model"), std::string::npos) << bad.err;
  bad = run_cli({"calibrate", "--data", (fx.dir / "none.dfdata").string(), "--model", fx.dm.string(), "--split", "val",
                 "-o", out.string()});
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_NE(bad.err.find("none.dfdata"), std::string::npos) << bad.err;
  EXPECT_FALSE(std::filesystem::exists(out));
}

// calibrate's offset gains (docs/MODEL.md "Energy calibration"): the every-beat one by default 1
// and not written, --offset-gain 0 stores the ratio it prints; the coarse grids' one fitted by
// limb-speed rounds on the pairs above --max-key-bpm, 1 where there are none; a given value is
// stored as given and changes only the dances of its grid; out of range, or on a model without
// label statistics, it is refused.
TEST(evaluate_cli_test, calibrate_stores_the_offset_gain_it_is_asked_for) {
  PreparedFixture fx;
  ASSERT_TRUE(fx.models_made) << fx.error;
  // The made model has no target statistics; the offsets' gain is about the labels' mean.
  df::model::ModelFile file = df::model::read_model_file(fx.dm);
  file.config.targets2.mean.assign(df::model::kCurveParamDim, 0.f);
  file.config.targets2.std.assign(df::model::kCurveParamDim, 1.f);
  const auto with_labels = fx.dir / "labels.dfm";
  df::model::write_model_file(with_labels, file);
  auto calibrate = [&](const std::string& out, const std::string& gain, const std::filesystem::path& model,
                       std::vector<std::string> more = {"--limb-rounds", "0", "--coarse-offset-gain", "1",
                                                        "--coarse-pulse-depth", "0"}) {
    std::vector<std::string> args{"calibrate", "--data", fx.data.string(), "--model", model.string(), "--split", "val",
                                  "--offset-gain", gain, "-o", (fx.dir / out).string()};
    args.insert(args.end(), more.begin(), more.end());
    return run_cli(args);
  };
  const auto one = calibrate("one.dfm", "1", with_labels);
  ASSERT_EQ(one.exit_code, 0) << one.err;
  EXPECT_EQ(df::model::read_model_file(fx.dir / "one.dfm").config.energy.offset_gain, 1.0);
  const auto fitted = calibrate("fit.dfm", "0", with_labels);
  ASSERT_EQ(fitted.exit_code, 0) << fitted.err;
  double pred = 0, labels = 0, ratio = 0, gain = 0;
  const size_t at = fitted.err.find("mean |deviation| ");
  ASSERT_NE(at, std::string::npos) << fitted.err;
  ASSERT_EQ(std::sscanf(fitted.err.c_str() + at, "mean |deviation| %lf against the labels' %lf (their std units), ratio %lf; offset gain %lf",
                        &pred, &labels, &ratio, &gain),
            4)
      << fitted.err;
  EXPECT_GT(pred, 0);
  EXPECT_GT(labels, 0);
  EXPECT_NEAR(ratio, labels / pred, 1e-4 * ratio + 1e-5);
  EXPECT_NEAR(gain, std::clamp(ratio, 0.25, 4.0), 1e-6);
  EXPECT_NEAR(df::model::read_model_file(fx.dir / "fit.dfm").config.energy.offset_gain, gain, 1e-6);
  EXPECT_EQ(df::model::read_model_file(fx.dir / "fit.dfm").config.energy.coarse_offset_gain, 1.0);
  // The coarse grids' gain (by default fitted): the limb-speed rounds on the pairs that generate
  // keys on a coarser grid (here every 2nd beat: the clicks are at 109-133 BPM), the round closest
  // to the dancers kept and stored, the every-beat gain left alone.
  const auto coarse = calibrate("coarse.dfm", "1", with_labels, {"--limb-rounds", "3", "--max-key-bpm", "70"});
  ASSERT_EQ(coarse.exit_code, 0) << coarse.err;
  EXPECT_NE(coarse.err.find("calibrate: the val pairs above 70 BPM: p1 (every 2) p2 (every 2) p3 (every 2)"),
            std::string::npos)
      << coarse.err;
  std::vector<std::pair<double, double>> rounds;  // (gain, dancers / dances)
  double kept_gain = 0, kept_ratio = 0;
  for (const std::string& line : lines_of(coarse.err)) {
    int round = 0;
    double g = 0, q = 0;
    if (std::sscanf(line.c_str(), "calibrate: coarse offset gain round %d: gain %lf, dancers / dances = %lf", &round, &g,
                    &q) == 3)
      rounds.emplace_back(g, q);
    std::sscanf(line.c_str(), "calibrate: coarse offset gain %lf, dancers / dances %lf on the 3 pairs", &kept_gain,
                &kept_ratio);
  }
  ASSERT_GE(rounds.size(), 2u) << coarse.err;
  EXPECT_EQ(rounds[0].first, 1.0);
  ASSERT_GT(kept_gain, 0) << coarse.err;
  std::pair<double, double> best = rounds[0];
  for (const auto& [g, q] : rounds) {
    EXPECT_GE(g, 0.25);
    EXPECT_LE(g, 4.0);
    if (std::abs(std::log(q)) < std::abs(std::log(best.second))) best = {g, q};
  }
  EXPECT_NEAR(kept_ratio, best.second, 1e-4) << coarse.err;
  EXPECT_NEAR(kept_gain, best.first, 1e-4) << coarse.err;
  const auto cfile = df::model::read_model_file(fx.dir / "coarse.dfm");
  EXPECT_NEAR(cfile.config.energy.coarse_offset_gain, kept_gain, 5e-5);
  EXPECT_EQ(cfile.config.energy.offset_gain, 1.0);
  // Nothing to fit on: no pair above --max-key-bpm, or no rounds.
  for (const auto& more : {std::vector<std::string>{"--max-key-bpm", "0"}, std::vector<std::string>{"--limb-rounds", "0"}}) {
    const auto none = calibrate("none.dfm", "1", with_labels, more);
    ASSERT_EQ(none.exit_code, 0) << none.err;
    EXPECT_NE(none.err.find("calibrate: coarse offset gain 1 ("), std::string::npos) << none.err;
    EXPECT_EQ(df::model::read_model_file(fx.dir / "none.dfm").config.energy.coarse_offset_gain, 1.0);
  }
  const auto given = calibrate("given.dfm", "1.5", with_labels);
  ASSERT_EQ(given.exit_code, 0) << given.err;
  EXPECT_EQ(df::model::read_model_file(fx.dir / "given.dfm").config.energy.offset_gain, 1.5);
  // The dances: keys on every beat (--max-key-bpm 0) or on a coarser grid (--max-key-bpm 30);
  // the every-beat gain acts on the first only, the coarse grids' gain on the second only.
  const auto song = fx.dir / "src" / "p1.wav";
  auto dance = [&](const char* m, const char* max_bpm) {
    const std::string out = (fx.dir / (std::string(m) + "_" + max_bpm + ".glb")).string();
    const auto g = run_cli({"generate", song.string(), "--model", (fx.dir / (std::string(m) + ".dfm")).string(),
                            "--max-key-bpm", max_bpm, "-o", out});
    EXPECT_EQ(g.exit_code, 0) << g.err;
    return df::test::read_text(out);
  };
  ASSERT_NE(cfile.config.energy.coarse_offset_gain, 1.0);
  EXPECT_TRUE(dance("one", "0") != dance("given", "0"));
  EXPECT_TRUE(dance("one", "30") == dance("given", "30"));
  EXPECT_TRUE(dance("one", "0") == dance("coarse", "0"));
  EXPECT_TRUE(dance("one", "30") != dance("coarse", "30"));
  auto bad = calibrate("bad.dfm", "5", with_labels);
  EXPECT_EQ(bad.exit_code, 1) << bad.err;
  EXPECT_NE(bad.err.find("--offset-gain"), std::string::npos) << bad.err;
  bad = calibrate("bad.dfm", "1", with_labels, {"--max-key-bpm", "-1"});
  EXPECT_EQ(bad.exit_code, 1) << bad.err;
  EXPECT_NE(bad.err.find("--max-key-bpm"), std::string::npos) << bad.err;
  bad = calibrate("bad.dfm", "0", fx.dm);
  EXPECT_EQ(bad.exit_code, 1) << bad.err;
  EXPECT_NE(bad.err.find("dm.dfm has no label statistics (targets2)"), std::string::npos) << bad.err;
  EXPECT_FALSE(std::filesystem::exists(fx.dir / "bad.dfm"));
}

// calibrate's coarse beat pulse (docs/MODEL.md "Coarse beat pulse"): the target is the
// every-beat pairs' BC above chance, the rounds bisect the depth on the pairs keyed coarsely, the
// depth kept is the smallest measured that meets the target, and generate plays the coarse
// grid's dance (only) on it; a given depth is stored as given, a bad one refused.
TEST(evaluate_cli_test, calibrate_fits_the_coarse_beat_pulse) {
  PreparedFixture fx;
  ASSERT_TRUE(fx.models_made) << fx.error;
  // The clicks of p1, p2, p3 are at 133, 120 and 109 BPM: above 115 BPM p1 and p2 are keyed on
  // every 2nd beat, p3 on every beat.
  auto calibrate = [&](const std::string& out, std::vector<std::string> more) {
    std::vector<std::string> args{"calibrate", "--data", fx.data.string(), "--model", fx.dm.string(), "--split", "val",
                                  "--limb-rounds", "0", "--max-key-bpm", "115", "-o", (fx.dir / out).string()};
    args.insert(args.end(), more.begin(), more.end());
    return run_cli(args);
  };
  const auto fit = calibrate("pulse.dfm", {});
  ASSERT_EQ(fit.exit_code, 0) << fit.err;
  std::vector<std::pair<double, double>> rounds;  // (depth, BC - chance)
  double target = NAN, kept = NAN, kept_margin = NAN;
  for (const std::string& line : lines_of(fit.err)) {
    double d = 0, m = 0, t = 0;
    std::size_t n = 0;
    if (std::sscanf(line.c_str(), "calibrate: coarse beat pulse depth %lf: BC - chance %lf on the %zu pairs above 115 BPM (target %lf",
                    &d, &m, &n, &t) == 4) {
      EXPECT_EQ(n, 2u) << line;
      rounds.emplace_back(d, m);
      target = t;
    }
    if (line.find("without a pulse") != std::string::npos) {
      EXPECT_EQ(std::sscanf(line.c_str(), "calibrate: coarse beat pulse depth %lf: BC - chance %lf (", &kept, &kept_margin),
                2)
          << line;
    }
  }
  ASSERT_GE(rounds.size(), 1u) << fit.err;
  ASSERT_FALSE(std::isnan(kept)) << fit.err;
  EXPECT_EQ(rounds[0].first, 0.0);
  double smallest_meeting = NAN;
  for (const auto& [d, m] : rounds) {
    EXPECT_GE(d, 0.0);
    EXPECT_LE(d, 0.9);
    if (m >= target && !(d >= smallest_meeting)) smallest_meeting = d;
  }
  if (rounds[0].second >= target) {
    EXPECT_EQ(rounds.size(), 1u) << fit.err;
    EXPECT_EQ(kept, 0.0);
  } else if (rounds.size() == 2) {  // even the largest depth short of the target: it is kept, and said
    EXPECT_EQ(rounds[1].first, 0.9);
    EXPECT_LT(rounds[1].second, target);
    EXPECT_EQ(kept, 0.9);
    EXPECT_NE(fit.err.find("the target not met at the largest depth, 0.9, kept"), std::string::npos) << fit.err;
  } else {
    EXPECT_NEAR(kept, smallest_meeting, 1e-4) << fit.err;
    // The bisection's last lower bound: within 0.9 / 128 below, short of the target.
    bool bracketed = false;
    for (const auto& [d, m] : rounds) bracketed |= d < kept && d >= kept - 0.9 / 128 - 1e-4 && m < target;
    EXPECT_TRUE(bracketed) << fit.err;
    EXPECT_EQ(rounds.size(), 9u) << fit.err;  // 0, 0.9, then 7 halvings
    EXPECT_GE(kept_margin, target);
  }
  const double stored = df::model::read_model_file(fx.dir / "pulse.dfm").config.energy.coarse_pulse_depth;
  EXPECT_NEAR(stored, kept, 5e-5);
  // Given: stored as given; generate plays the coarse grid's dance on it, the every-beat dance not.
  for (const char* d : {"0", "0.5"}) {
    const auto given = calibrate(std::string("given") + d + ".dfm", {"--coarse-pulse-depth", d});
    ASSERT_EQ(given.exit_code, 0) << given.err;
    EXPECT_EQ(df::model::read_model_file(fx.dir / (std::string("given") + d + ".dfm")).config.energy.coarse_pulse_depth,
              std::stod(d));
  }
  const auto song = fx.dir / "src" / "p1.wav";
  auto dance = [&](const std::string& m, const char* max_bpm) {
    const std::string out = (fx.dir / (m + "_" + max_bpm + ".glb")).string();
    const auto g = run_cli({"generate", song.string(), "--model", (fx.dir / (m + ".dfm")).string(), "--max-key-bpm",
                            max_bpm, "-o", out});
    EXPECT_EQ(g.exit_code, 0) << g.err;
    EXPECT_EQ(g.err.find("beat pulse") != std::string::npos, m == "given0.5" && std::string(max_bpm) == "30") << g.err;
    return df::test::read_text(out);
  };
  EXPECT_TRUE(dance("given0", "0") == dance("given0.5", "0"));
  EXPECT_TRUE(dance("given0", "30") != dance("given0.5", "30"));
  for (const char* bad : {"0.95", "nan"}) {
    const auto b = calibrate("bad.dfm", {"--coarse-pulse-depth", bad});
    EXPECT_NE(b.exit_code, 0) << b.err;
    EXPECT_NE(b.err.find("--coarse-pulse-depth"), std::string::npos) << b.err;
  }
  EXPECT_FALSE(std::filesystem::exists(fx.dir / "bad.dfm"));
}

// calibrate's limb-speed step (docs/MODEL.md "Energy calibration"): the rounds it prints move
// the dances' limb speed towards the dancers', the model keeps the round closest to them, and
// `evaluate` (the same dances, measured by the table's own code) sees the calibrated model's
// limb speed closer to the ground truth's than the key-speed fit alone (--limb-rounds 0).
TEST(evaluate_cli_test, calibrate_limb_step_brings_the_dances_limb_speed_towards_the_dancers) {
  const auto model = df::test::source_dir() / "models" / "danceformer-default.dfm";
  if (!std::filesystem::exists(model)) GTEST_SKIP() << "needs the bundled model " << model;
  PreparedFixture fx;
  ASSERT_TRUE(fx.models_made) << fx.error;
  const auto keys_only = fx.dir / "keys.dfm", limb = fx.dir / "limb.dfm";
  const auto k = run_cli({"calibrate", "--data", fx.data.string(), "--model", model.string(), "--split", "val",
                          "--limb-rounds", "0", "-o", keys_only.string()});
  ASSERT_EQ(k.exit_code, 0) << k.err;
  EXPECT_EQ(k.err.find("limb speed"), std::string::npos) << k.err;
  const auto r = run_cli({"calibrate", "--data", fx.data.string(), "--model", model.string(), "--split", "val", "-o",
                          limb.string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::vector<double> ratios;
  double kept = 0;
  for (const std::string& line : lines_of(r.err)) {
    int round = 0;
    double x = 0, q = 0;
    if (std::sscanf(line.c_str(), "calibrate: limb speed round %d: log_scale %lf, dancers / dances = %lf", &round, &x,
                    &q) == 3)
      ratios.push_back(q);
    std::sscanf(line.c_str(), "calibrate: limb speed: log_scale %*f (the key-speed fit %*f), dancers / dances %lf",
                &kept);
  }
  ASSERT_GE(ratios.size(), 1u) << r.err;
  ASSERT_GT(kept, 0) << r.err;
  double best = ratios[0];
  for (double q : ratios)
    if (std::abs(std::log(q)) < std::abs(std::log(best))) best = q;
  EXPECT_DOUBLE_EQ(kept, best) << r.err;  // the round closest to the dancers is the one kept
  if (std::abs(std::log(ratios[0])) < 0.01) GTEST_SKIP() << "the key-speed fit already meets the dancers' limb speed";
  ASSERT_GE(ratios.size(), 2u) << r.err;
  EXPECT_LT(std::abs(std::log(kept)), std::abs(std::log(ratios[0]))) << r.err;
  const auto table = fx.dir / "t.json";
  const auto e = run_cli({"evaluate", "--data", fx.data.string(), "--split", "val", "--model", limb.string(),
                          "--baselines", "keys_only=" + keys_only.string(), "--json", table.string()});
  ASSERT_EQ(e.exit_code, 0) << e.err;
  const auto j = read_json(table);
  const double gt = j["rows"][0]["limb"].get<double>(), with = j["rows"][1]["limb"].get<double>(),
               without = j["rows"][2]["limb"].get<double>();
  EXPECT_LT(std::abs(std::log(with / gt)), std::abs(std::log(without / gt)))
      << "limb speed: ground truth " << gt << ", with the step " << with << ", key speed only " << without;
  const auto bad = run_cli({"calibrate", "--data", fx.data.string(), "--model", model.string(), "--split", "val",
                            "--limb-rounds", "11", "-o", (fx.dir / "bad.dfm").string()});
  EXPECT_EQ(bad.exit_code, 1) << bad.err;  // a usage error
  EXPECT_NE(bad.err.find("--limb-rounds"), std::string::npos) << bad.err;
  EXPECT_FALSE(std::filesystem::exists(fx.dir / "bad.dfm"));
}

// The dance measures against their independent reference, ../shared/tools/dance_check.py (with
// dance_quality.py): a dance of the bundled model baked to .glb, measured by `evaluate` and by
// the Python tools, which read the .glb as any glTF client and sample it at 60 fps (25 fps for
// jerk25). path_ratio has no column there: the script computes docs/METRICS.md's definition on
// dance_check.py's heading-free positions and beat frames. Agreement measured: docs/METRICS.md.
TEST(evaluate_cli_test, dance_measures_agree_with_dance_check) {
  namespace fs = std::filesystem;
  fs::path tools;
  for (const fs::path& c : {df::test::shared_data_dir().empty() ? fs::path() : df::test::shared_data_dir() / ".." / "tools",
                            df::test::source_dir() / ".." / "shared" / "tools"})
    if (!c.empty() && fs::exists(c / "dance_check.py") && fs::exists(c / "dance_quality.py")) tools = c;
  if (tools.empty()) GTEST_SKIP() << "needs ../shared/tools/dance_check.py and dance_quality.py, which are absent here";
  if (!fs::exists("/usr/bin/python3") ||
      df::test::run_program({"/usr/bin/python3", "-c", "import numpy, scipy.ndimage, scipy.signal"}).exit_code != 0)
    GTEST_SKIP() << "needs /usr/bin/python3 with numpy and scipy to run dance_check.py";
  const fs::path model = df::test::source_dir() / "models" / "danceformer-default.dfm";
  if (!fs::exists(model)) GTEST_SKIP() << "needs the bundled model " << model;

  TempDir dir;
  write_click_wav(dir / "song.wav", 12.0, 0.5);  // clicks every 0.5 s from 0.25 s
  std::string beats = "# the clicks\n";
  for (double t = 0.25; t < 12.0; t += 0.5) beats += std::to_string(t) + "\n";
  df::test::write_text(dir / "beats.txt", beats);
  // Two dances of the bundled model, and a clip written here whose left knee bends backwards
  // (-20 degrees) for its first second, forwards for the next two (knee_hyper 1/3).
  std::vector<std::filesystem::path> glbs;
  for (const std::string seed : {"1", "2"}) {
    glbs.push_back(dir / (std::string("dance") + seed + ".glb"));
    const auto g = run_cli({"generate", (dir / "song.wav").string(), "--model", model.string(), "-o",
                            glbs.back().string(), "--bake", "--seed", seed});
    ASSERT_EQ(g.exit_code, 0) << g.err;
  }
  df::motion::MotionClip knee = stopping_dance(60, 3.0, 0.3);
  for (int k = 0; k < knee.num_frames(); ++k)
    knee.frames[k].local_rotations[4] =
        df::motion::from_axis_angle(df::motion::Vec3{1, 0, 0}, (k < 60 ? -20 : 30) * kPi / 180);
  glbs.push_back(dir / "knee.glb");
  df::io::write_motion(glbs.back(), knee);

  const char* script = R"PY(
import json, sys
import numpy as np
sys.path.insert(0, sys.argv[1])
import dance_check as dc
import dance_quality as dq
glb, bpath = sys.argv[2], sys.argv[3]
beats = np.loadtxt(bpath, comments="#", usecols=0, ndmin=1)
r = dc.measure(glb, beats)
t, P, Q = dq.load_glb(glb, 60.0)
ba = dq.beat_alignment(P, 60, beats)
rel = dq.normalized_pose(P)
kb = beats[(beats > t[0]) & (beats < t[-1])]
idx = np.clip(np.round(kb * 60).astype(int), 0, len(P) - 1)
ratios = []
for a, b in zip(idx[:-1], idx[1:]):
    path = np.linalg.norm(np.diff(rel[a:b + 1], axis=0), axis=-1).sum(0)
    straight = np.linalg.norm(rel[b] - rel[a], axis=-1)
    ratios += list(path[straight >= 0.01] / straight[straight >= 0.01])
row = dict(limb=r["limb"], jerk25=r["jerk25"], beat_disp=r["beat"], path_ratio=np.median(ratios),
           period_per_beat=dq.autocorr_period(P, 60)[2] / np.median(np.diff(beats)),
           minima_per_s=ba["minima_per_s"], bc01=r["bc"], bc01_chance=r["chance"], below=r["below"],
           air=r["air"], slide=r["slide"], hip_max=r["hip"],
           knee_hyper=dq.joint_angles(Q)["knee_hyperext_gt10_frac"])
print(json.dumps({k: None if np.isnan(v) else float(v) for k, v in row.items()}))
)PY";
  // Tolerances from the measured agreement (docs/METRICS.md): relative for the continuous
  // measures, absolute for the fractions and counts (a frame more or less of ~700), and 1e-6 m/s
  // for a locked foot's slide (float32 positions in the .glb: ~1e-6 m/s is rounding).
  struct Tol {
    const char* key;
    double rel, abs;
  };
  const Tol tolerances[] = {
      {"limb", 1e-6, 0},         {"jerk25", 1e-5, 0},          {"beat_disp", 1e-6, 0},
      {"path_ratio", 1e-6, 0},   {"period_per_beat", 0, 0.05}, {"minima_per_s", 0, 0.1},
      {"bc01", 0, 0.01},         {"bc01_chance", 0, 0.01},     {"below", 0, 0.003},
      {"air", 0, 0.003},         {"slide", 1e-6, 1e-6},        {"hip_max", 1e-6, 0},
      {"knee_hyper", 0, 0.003}};
  for (const auto& glb : glbs) {
    SCOPED_TRACE(glb.filename().string());
    Folders f;
    std::filesystem::copy_file(glb, f.gen / glb.filename());
    std::filesystem::copy_file(dir / "beats.txt", f.beats / (glb.stem().string() + ".txt"));
    const auto out = f.dir / "m.json";
    const auto r = run_cli({"evaluate", "--generated", f.gen.string(), "--reference", f.gen.string(), "--beats",
                            f.beats.string(), "--json", out.string()});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const auto ours = read_json(out)["rows"][1];
    const auto py = df::test::run_program({"/usr/bin/python3", "-c", script, tools.string(), glb.string(),
                                           (dir / "beats.txt").string()});
    ASSERT_EQ(py.exit_code, 0) << py.err;
    const auto ref = nlohmann::json::parse(py.out);
    if (glb.stem() == "knee") {
      EXPECT_NEAR(ours["knee_hyper"].get<double>(), 60.0 / 181.0, 1e-12);
    }
    for (const Tol& t : tolerances) {
      ASSERT_TRUE(ref[t.key].is_number()) << t.key << " " << py.out;
      ASSERT_TRUE(ours[t.key].is_number()) << t.key;
      const double a = ours[t.key].get<double>(), b = ref[t.key].get<double>();
      std::printf("dance_check agreement %-10s %-16s C++ %.9g  Python %.9g  diff %.3g\n",
                  glb.filename().string().c_str(), t.key, a, b, a - b);
      EXPECT_LE(std::abs(a - b), t.abs + t.rel * std::abs(b)) << t.key << ": C++ " << a << ", dance_check " << b;
    }
  }
}
