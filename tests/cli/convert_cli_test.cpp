// danceformer convert, run as a user runs it: every reader to every writer, and bad input
// (an error naming the file and the problem, a non-zero exit code, no output file).
#include <gtest/gtest.h>

#include <cstdlib>
#include <nlohmann/json.hpp>

#include "base/file.h"
#include "io/formats.h"
#include "io/motion_io.h"
#include "data/dwm.h"
#include "motion/skeleton.h"
#include "../io/io_test_helpers.h"
#include "test_util.h"

using df::test::run_cli;
using df::test::TempDir;

namespace {

double max_error(const df::motion::MotionClip& a, const df::motion::MotionClip& b) {
  const auto& sk = df::motion::smpl_skeleton();
  const auto pa = df::motion::joint_positions(sk, a), pb = df::motion::joint_positions(sk, b);
  EXPECT_EQ(pa.size(), pb.size());
  double worst = 0;
  for (size_t t = 0; t < std::min(pa.size(), pb.size()); ++t) {
    for (int j = 0; j < df::motion::kNumJoints; ++j) worst = std::max(worst, df::motion::norm(pa[t][j] - pb[t][j]));
  }
  return worst;
}

std::filesystem::path example() { return df::test::source_dir() / "samples/example_motion.json"; }

// Runs convert on a bad input; checks the exit code, that stderr names the file and the
// problem, and that no output was written.
void expect_rejected(const TempDir& dir, const std::string& input_name, const std::string& problem,
                     int exit_code = 2, std::vector<std::string> extra = {}) {
  const auto in = dir / input_name;
  const auto out = dir / "out.glb";
  std::vector<std::string> args = {"convert", in.string(), out.string()};
  args.insert(args.end(), extra.begin(), extra.end());
  const auto r = run_cli(args);
  EXPECT_EQ(r.exit_code, exit_code) << input_name << ": " << r.err;
  EXPECT_NE(r.err.find(input_name), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(problem), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(out)) << input_name;
  for (const auto& f : dir.files()) EXPECT_EQ(f.find(".tmp"), std::string::npos) << f;
}

}  // namespace

TEST(convert_cli_test, converts_between_every_format) {
  TempDir dir;
  const auto original = df::io::read_motion(example());
  // json -> glb -> bvh -> gltf -> json, each step read back against the original.
  const std::vector<std::string> chain = {"a.glb", "b.bvh", "c.gltf", "d.json"};
  std::filesystem::path prev = example();
  for (const auto& name : chain) {
    const auto r = run_cli({"convert", prev.string(), (dir / name).string()});
    ASSERT_EQ(r.exit_code, 0) << name << ": " << r.err;
    const auto back = df::io::read_motion(dir / name);
    EXPECT_DOUBLE_EQ(back.fps, 30.0) << name;
    EXPECT_LT(max_error(original, back), 1e-4) << name;
    prev = dir / name;
  }
  EXPECT_TRUE(std::filesystem::exists(dir / "c.bin"));
}

TEST(convert_cli_test, fps_resamples_and_from_overrides_the_extension) {
  TempDir dir;
  auto r = run_cli({"convert", example().string(), (dir / "m60.bvh").string(), "--fps", "60"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto m60 = df::io::read_motion(dir / "m60.bvh");
  const auto original = df::io::read_motion(example());
  EXPECT_DOUBLE_EQ(m60.fps, 60.0);
  EXPECT_EQ(m60.num_frames(), 2 * original.num_frames() - 1);
  // A BVH saved under another extension, read with --from.
  std::filesystem::copy_file(dir / "m60.bvh", dir / "m60.txt");
  r = run_cli({"convert", (dir / "m60.txt").string(), (dir / "back.json").string(), "--from", "bvh"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(df::io::read_motion(dir / "back.json").num_frames(), m60.num_frames());
}

TEST(convert_cli_test, reads_phantomdance_and_aist_inputs) {
  TempDir dir;
  // A tiny PhantomDance file (T-pose, root at Unity (1, 1, 0) -> ours (-1, 1, 0)).
  nlohmann::json pd;
  const auto& sk = df::motion::smpl_skeleton();
  for (int j = 0; j < 24; ++j) pd["bone_name"].push_back(std::string(sk.names[j]));
  pd["root_positions"] = {{1, 1, 0}, {1, 1, 0}};
  nlohmann::json fr = nlohmann::json::array();
  for (int j = 0; j < 24; ++j) fr.push_back({0, 0, 0, 1});
  pd["rotations"] = {fr, fr};
  df::test::write_text(dir / "pd.json", pd.dump());
  auto r = run_cli({"convert", (dir / "pd.json").string(), (dir / "pd.glb").string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto back = df::io::read_motion(dir / "pd.glb");
  EXPECT_DOUBLE_EQ(back.fps, 30.0);
  EXPECT_TRUE(df::test::near(back.frames[0].root_translation_m, {-1, 1, 0}, 1e-6));
  if (std::filesystem::exists("/usr/bin/python3") &&
      df::test::run_program({"/usr/bin/python3", "-c", "import numpy"}).exit_code == 0) {
    const auto fx = df::test::run_program({"/usr/bin/python3",
        (df::test::source_dir() / "tests/fixtures/make_aist_fixture.py").string(), dir.path().string()});
    ASSERT_EQ(fx.exit_code, 0) << fx.err;
    r = run_cli({"convert", (dir / "motion.pkl").string(), (dir / "aist.bvh").string()});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_DOUBLE_EQ(df::io::read_motion(dir / "aist.bvh").fps, 60.0);
  }
}

TEST(convert_cli_test, bad_input_errors_name_the_file_and_write_nothing) {
  TempDir dir;
  const std::string good = df::read_file_text(example());
  expect_rejected(dir, "missing.json", "no such file");
  df::test::write_text(dir / "empty.json", "");
  expect_rejected(dir, "empty.json", "empty");
  df::test::write_text(dir / "truncated.json", good.substr(0, good.size() / 2));
  expect_rejected(dir, "truncated.json", "not valid JSON");
  auto doc = nlohmann::json::parse(good);
  auto bad = doc;
  bad["rotations_xyzw"][3][5] = {0, 0, 1};
  df::test::write_text(dir / "shape.json", bad.dump());
  expect_rejected(dir, "shape.json", "frame 3 joint R_Knee must have 4 elements");
  bad = doc;
  bad["root_translation_m"].erase(bad["root_translation_m"].begin());
  df::test::write_text(dir / "frames.json", bad.dump());
  expect_rejected(dir, "frames.json", "one entry per frame");
  // NaN: JSON has no NaN, so writers emit the bare token or null; both are refused.
  std::string nan_text = good;
  nan_text.replace(nan_text.find("\"root_translation_m\":[[") + 23, 1, "NaN,");
  df::test::write_text(dir / "nan.json", nan_text);
  expect_rejected(dir, "nan.json", "not valid JSON");
  bad = doc;
  bad["root_translation_m"][2][1] = nullptr;
  df::test::write_text(dir / "null.json", bad.dump());
  expect_rejected(dir, "null.json", "frame 2 root translation is not a number");
  bad = doc;
  bad["skeleton"]["joints"][7] = "Tail";
  df::test::write_text(dir / "joint.json", bad.dump());
  expect_rejected(dir, "joint.json", "unknown joint name \"Tail\"");
  bad = doc;
  bad["version"] = 99;
  df::test::write_text(dir / "version.json", bad.dump());
  expect_rejected(dir, "version.json", "unsupported \"version\" 99");
  // BVH with a broken hierarchy (a missing brace) and with an unknown joint.
  std::string bvh = df::io::bvh_text(df::io::read_motion(example()));
  std::string broken = bvh;
  broken.erase(broken.rfind("}\nMOTION"), 1);
  df::test::write_text(dir / "broken.bvh", broken);
  expect_rejected(dir, "broken.bvh", "broken hierarchy");
  std::string unknown = bvh;
  unknown.replace(unknown.find("JOINT Neck"), 10, "JOINT Tail");
  df::test::write_text(dir / "unknown.bvh", unknown);
  expect_rejected(dir, "unknown.bvh", "unknown joint name \"Tail\"");
  df::test::write_text(dir / "junk.pkl", "this is not a pickle");
  expect_rejected(dir, "junk.pkl", "not a Python pickle");
  df::test::write_text(dir / "junk.glb", "glTF junk");
  expect_rejected(dir, "junk.glb", "not a readable glTF");
}

TEST(convert_cli_test, usage_errors) {
  TempDir dir;
  auto r = run_cli({"convert", example().string(), (dir / "out.abc").string()});
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("out.abc"), std::string::npos) << r.err;
  r = run_cli({"convert", example().string(), (dir / "out.glb").string(), "--from", "xyz"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("unknown motion format"), std::string::npos) << r.err;
  // A folder is read as a Dance with Melody pair: an empty one names the missing file.
  r = run_cli({"convert", dir.path().string(), (dir / "out.glb").string()});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("skeletons.json"), std::string::npos) << r.err;
  r = run_cli({"convert", example().string(), (dir / "out.glb").string(), "--from", "dwm"});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("pair folder"), std::string::npos) << r.err;
  r = run_cli({"convert", example().string(), (dir / "out.glb").string(), "--fps", "-3"});
  EXPECT_EQ(r.exit_code, 1);
  r = run_cli({"convert", example().string()});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(dir.files().empty());
}

// convert --from dwm: a retargeted Dance with Melody pair to every format, the same motion as
// the data stage's reader (data/dwm.h read_dwm_motion) gives.
TEST(convert_cli_test, dance_with_melody_pair_to_every_format) {
  DF_REQUIRE_SHARED_DATA("dance_with_melody/DANCE_C_7");
  const std::filesystem::path pair = df::test::shared_data_dir() / "dance_with_melody/DANCE_C_7";
  TempDir dir;
  const auto want = df::data::read_dwm_motion(pair);
  const auto& sk = df::motion::smpl_skeleton();
  for (const char* name : {"c7.glb", "c7.bvh", "c7.json"}) {
    SCOPED_TRACE(name);
    const auto r = run_cli({"convert", "--from", "dwm", pair.string(), (dir / name).string()});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const auto got = df::io::read_motion(dir / name);
    // (The glTF reader resamples a long clip whose float key times are not uniform within its
    // tolerance: compared by time.)
    EXPECT_NEAR(got.duration_s(), want.duration_s(), 0.05);
    for (int f : {0, want.num_frames() / 3, want.num_frames() - 1}) {
      const auto a = df::motion::forward_kinematics(sk, got.sample(f / 25.0)).positions_m;
      const auto b = df::motion::forward_kinematics(sk, want.frames[f]).positions_m;
      for (int j = 0; j < df::motion::kNumJoints; ++j) EXPECT_TRUE(df::test::near(a[j], b[j], 5e-3)) << f << " " << j;
    }
  }
  // Without --from, the folder is recognised as a pair as well.
  const auto r = run_cli({"convert", pair.string(), (dir / "auto.bvh").string(), "--fps", "50"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NEAR(df::io::read_motion(dir / "auto.bvh").fps, 50, 1e-6);
}
