// FBX output through the CLI: generate -o dance.fbx --also dance.glb, the .fbx
// imported by Blender's own FBX importer and compared with our forward kinematics of the same
// dance; convert to .fbx; failed writes leave nothing behind.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "base/file.h"
#include "io/formats.h"
#include "io/motion_io.h"
#include "motion/clip.h"
#include "motion/skeleton.h"
#include "test_util.h"

namespace fs = std::filesystem;
using df::test::run_cli;
using df::test::run_program;
using df::test::TempDir;

namespace {

const fs::path kModel = df::test::source_dir() / "models" / "danceformer-default.dfm";

bool is_fbx_binary(const fs::path& p) {
  const auto b = df::read_file_bytes(p);
  static const char kMagic[] = "Kaydara FBX Binary  \x00\x1a";  // 23 bytes with the \0
  if (b.size() < 27 + 160 || std::string(b.begin(), b.begin() + 23) != std::string(kMagic, 23)) return false;
  const std::uint32_t version = b[23] | b[24] << 8 | b[25] << 16 | static_cast<std::uint32_t>(b[26]) << 24;
  return version == 7400;
}

// Our FK of a motion, as tools/blender/check_import.py takes it.
nlohmann::json expected_json(const df::motion::MotionClip& clip, const std::vector<int>& frames,
                             df::motion::Rig rig = df::motion::Rig::kSmpl) {
  const auto& sk = df::motion::smpl_skeleton();
  const auto pos = df::motion::joint_positions(sk, clip);
  nlohmann::json e;
  e["fps"] = clip.fps;
  e["num_frames"] = clip.num_frames();
  e["parents"] = sk.parents;
  e["frames"] = frames;
  e["joints"] = nlohmann::json::array();
  for (int j = 0; j < df::motion::kNumJoints; ++j) e["joints"].push_back(std::string(df::motion::joint_name(j, rig)));
  e["positions_m"] = nlohmann::json::array();
  for (int f : frames) {
    nlohmann::json fr = nlohmann::json::array();
    for (const auto& q : pos[f]) fr.push_back({q.x, q.y, q.z});
    e["positions_m"].push_back(fr);
  }
  return e;
}

// Runs check_import.py on the files; returns its summary lines; `ok` = the lines saying OK.
std::vector<std::string> blender_check(const fs::path& expected, const std::vector<fs::path>& files, int* ok) {
  std::vector<std::string> argv = {"-b", "--factory-startup", "--python",
                                   (df::test::source_dir() / "tools/blender/check_import.py").string(), "--",
                                   "--expected", expected.string(), "--tol-mm", "1"};
  for (const auto& f : files) argv.push_back(f.string());
  const auto r = df::test::run_blender(argv, 300);
  EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
  std::vector<std::string> lines;
  *ok = 0;
  for (size_t p = r.out.find("blender-check"); p != std::string::npos; p = r.out.find("blender-check", p + 1)) {
    lines.push_back(r.out.substr(p, r.out.find('\n', p) - p));
    std::printf("%s\n", lines.back().c_str());
    *ok += lines.back().find(": OK") != std::string::npos;
  }
  return lines;
}

// generate -o dance.fbx --also dance.glb --bake --fps F: both files hold the same dense dance at
// F fps; Blender's FBX importer must show it exactly (1 mm) with the file's rate and frame range,
// and deform the skinned figure with it (bone-box centres at the joint midpoints, 1 mm).
void generate_and_import(double fps) {
  TempDir d;
  const fs::path song = d / "song.wav";
  df::test::write_click_wav(song, 8.0, 0.5);
  const fs::path fbx = d / "dance.fbx", glb = d / "dance.glb";
  auto r = run_cli({"generate", song.string(), "--model", kModel.string(), "-o", fbx.string(), "--also",
                    glb.string(), "--bake", "--fps", std::to_string(static_cast<int>(fps))});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  ASSERT_TRUE(is_fbx_binary(fbx));
  // The .glb's LINEAR keys at every frame are the dance the .fbx holds (read back at its rate).
  const auto clip = df::io::read_motion(glb);
  ASSERT_NEAR(clip.fps, fps, 1e-9);
  ASSERT_GT(clip.num_frames(), 7 * fps);
  if (!df::test::have_program("blender")) GTEST_SKIP() << "blender is not installed: the FBX import check needs it";
  const int T = clip.num_frames();
  const std::vector<int> frames = {0, 1, T / 7, T / 3, T / 2, (2 * T) / 3, T - 2, T - 1};
  df::test::write_text(d / "expected.json", expected_json(clip, frames).dump());
  int ok = 0;
  const auto lines = blender_check(d / "expected.json", {fbx, glb}, &ok);
  EXPECT_EQ(ok, 2) << "both the .fbx and the .glb within 1 mm of our FK";
  bool fbx_facts = false, mesh_facts = false;
  for (const auto& l : lines) {
    fbx_facts |= l.find("scene fps") != std::string::npos && l.find("24 bones") != std::string::npos;
    mesh_facts |= l.find("mesh 672 vertices, 24 vertex groups") != std::string::npos;
  }
  EXPECT_TRUE(fbx_facts);
  EXPECT_TRUE(mesh_facts) << "the skinned proxy figure";
}

TEST(FbxCli, GenerateFbxImportsInBlenderAt60Fps) { generate_and_import(60); }

// generate --rig mixamo: Blender's FBX (and glTF) importer finds the bones mixamorig:Hips, ...,
// exactly those 24, at our FK's positions (1 mm).
TEST(FbxCli, MixamoRigFbxHasMixamoBonesInBlender) {
  TempDir d;
  const fs::path song = d / "song.wav";
  df::test::write_click_wav(song, 4.0, 0.5);
  const fs::path fbx = d / "x.fbx", glb = d / "x.glb";
  auto r = run_cli({"generate", song.string(), "--model", kModel.string(), "-o", fbx.string(), "--also",
                    glb.string(), "--bake", "--fps", "30", "--rig", "mixamo"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto clip = df::io::read_motion(glb);  // read back onto SMPL from the Mixamo names
  if (!df::test::have_program("blender")) GTEST_SKIP() << "blender is not installed: the FBX import check needs it";
  const int T = clip.num_frames();
  df::test::write_text(d / "expected.json",
                       expected_json(clip, {0, T / 3, T / 2, T - 1}, df::motion::Rig::kMixamo).dump());
  int ok = 0;
  const auto lines = blender_check(d / "expected.json", {fbx, glb}, &ok);
  EXPECT_EQ(ok, 2) << "the .fbx and the .glb: bones mixamorig:Hips, ... within 1 mm of our FK";
  bool bones = false;
  for (const auto& l : lines) bones |= l.find("24 bones") != std::string::npos;
  EXPECT_TRUE(bones);
}
TEST(FbxCli, GenerateFbxImportsInBlenderAt30Fps) { generate_and_import(30); }

// Large and growing angles: the pelvis spins 3.3 turns about y while every joint swings up to
// about 100 degrees about a tilted axis; convert JSON -> .fbx at 25 fps and at 40 fps (a custom
// FBX rate), Blender's import within 1 mm, the scene at the file's rate.
TEST(FbxCli, ConvertedSpinImportsInBlender) {
  TempDir d;
  df::motion::MotionClip clip;
  clip.fps = 25;
  clip.frames.resize(400);
  for (int t = 0; t < clip.num_frames(); ++t) {
    auto& f = clip.frames[t];
    f.root_translation_m = {0.5 * std::sin(0.02 * t), 0.9, 0.01 * t};
    for (int j = 0; j < df::motion::kNumJoints; ++j)
      f.local_rotations[j] = j == 0 ? df::motion::from_axis_angle({0.1, 1, 0.05}, 0.0524 * t)
                                    : df::motion::from_axis_angle(df::motion::Vec3{1.0, 0.6, -0.4} *
                                                                  std::sin(0.07 * t + 0.5 * j));
  }
  df::io::write_json_motion(d / "spin.json", clip);
  auto r = run_cli({"convert", (d / "spin.json").string(), (d / "spin.fbx").string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  if (!df::test::have_program("blender")) GTEST_SKIP() << "blender is not installed: the FBX import check needs it";
  df::test::write_text(d / "expected.json", expected_json(clip, {0, 1, 57, 123, 200, 311, 398, 399}).dump());
  int ok = 0;
  blender_check(d / "expected.json", {d / "spin.fbx"}, &ok);
  EXPECT_EQ(ok, 1);
  // A rate without an FBX TimeMode of its own (40 fps: TimeMode 14, CustomFrameRate 40).
  r = run_cli({"convert", (d / "spin.json").string(), (d / "spin40.fbx").string(), "--fps", "40"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto at40 = clip.resampled(40);
  const int n = at40.num_frames();
  df::test::write_text(d / "expected40.json", expected_json(at40, {0, 1, n / 3, n / 2, n - 1}).dump());
  blender_check(d / "expected40.json", {d / "spin40.fbx"}, &ok);
  EXPECT_EQ(ok, 1);
}

TEST(FbxCli, ConvertWritesFbxAndNamesItInHelp) {
  TempDir d;
  const fs::path in = df::test::source_dir() / "samples" / "example_motion.json";
  auto r = run_cli({"convert", in.string(), (d / "m.fbx").string(), "--fps", "24"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(is_fbx_binary(d / "m.fbx"));
  r = run_cli({"convert", "--help"});
  EXPECT_NE(r.out.find(".fbx"), std::string::npos) << r.out;
  r = run_cli({"generate", "--help"});
  EXPECT_NE(r.out.find(".fbx"), std::string::npos) << r.out;
}

TEST(FbxCli, UnwritableFbxGivesAClearErrorAndLeavesNothing) {
  TempDir d;
  const fs::path in = df::test::source_dir() / "samples" / "example_motion.json";
  // The folder does not exist.
  auto r = run_cli({"convert", in.string(), (d / "notdir" / "m.fbx").string()});
  EXPECT_EQ(r.exit_code, 4) << r.err;
  EXPECT_NE(r.err.find("notdir/m.fbx"), std::string::npos) << r.err;
  // The target is a folder: the file is written, the rename fails, the temporary file goes.
  fs::create_directories(d / "taken.fbx");
  r = run_cli({"convert", in.string(), (d / "taken.fbx").string()});
  EXPECT_EQ(r.exit_code, 4) << r.err;
  EXPECT_NE(r.err.find("taken.fbx"), std::string::npos) << r.err;
  EXPECT_EQ(d.files(), std::vector<std::string>{"taken.fbx"});
  EXPECT_TRUE(fs::is_empty(d / "taken.fbx"));
  // generate: checked before any work, nothing written.
  df::test::write_click_wav(d / "song.wav", 3.0, 0.5);
  r = run_cli({"generate", (d / "song.wav").string(), "--model", kModel.string(), "-o", (d / "dance.glb").string(),
               "--also", (d / "notdir" / "dance.fbx").string()});
  EXPECT_EQ(r.exit_code, 4) << r.err;
  EXPECT_NE(r.err.find("dance.fbx"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(d / "dance.glb"));
}

}  // namespace
