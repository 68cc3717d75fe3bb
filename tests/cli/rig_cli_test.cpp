// --rig on generate and convert: the written skeleton's joint names, read back by
// convert onto SMPL; an unknown rig is a usage error that names the choices and writes nothing.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "base/error.h"
#include "base/file.h"
#include "io/formats.h"
#include "io/motion_io.h"
#include "motion/skeleton.h"
#include "test_util.h"
#include "../io/io_test_helpers.h"

namespace fs = std::filesystem;
using df::motion::Rig;
using df::test::run_cli;
using df::test::TempDir;

namespace {

const fs::path kModel = df::test::source_dir() / "models" / "danceformer-default.dfm";

}  // namespace

TEST(RigCli, GenerateMixamoBvhReadsBackAsTheSmplDance) {
  TempDir d;
  const fs::path song = d / "song.wav";
  df::test::write_click_wav(song, 5.0, 0.5);
  auto r = run_cli({"generate", song.string(), "--model", kModel.string(), "-o", (d / "smpl.bvh").string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = run_cli({"generate", song.string(), "--model", kModel.string(), "-o", (d / "x.bvh").string(), "--rig", "mixamo"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string text = df::read_file_text(d / "x.bvh");
  EXPECT_NE(text.find("ROOT mixamorig:Hips\n"), std::string::npos);
  for (int j = 1; j < df::motion::kNumJoints; ++j) {
    const std::string line = "JOINT " + std::string(df::motion::joint_name(j, Rig::kMixamo)) + "\n";
    EXPECT_NE(text.find(line), std::string::npos) << line;
  }
  EXPECT_EQ(text.find("L_Hip"), std::string::npos);
  r = run_cli({"convert", (d / "x.bvh").string(), (d / "y.glb").string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto smpl = df::io::read_motion(d / "smpl.bvh");
  EXPECT_EQ(df::io::read_motion(d / "y.glb").num_frames(), smpl.num_frames());
  EXPECT_LT(df::test::max_position_error_m(smpl, df::io::read_motion(d / "y.glb")), 1e-4);
  EXPECT_LT(df::test::max_position_error_m(smpl, df::io::read_motion(d / "x.bvh")), 1e-4);
}

TEST(RigCli, ConvertWritesEveryRigAndReadsItBack) {
  TempDir d;
  const fs::path example = df::test::source_dir() / "samples/example_motion.json";
  const auto original = df::io::read_motion(example);
  for (Rig rig : df::motion::kRigs) {
    const std::string name(df::motion::rig_name(rig));
    for (const std::string ext : {".bvh", ".glb", ".gltf"}) {
      const fs::path out = d / (name + ext), back = d / (name + ext + ".json");
      auto r = run_cli({"convert", example.string(), out.string(), "--rig", name});
      ASSERT_EQ(r.exit_code, 0) << r.err;
      const std::string hip(df::motion::joint_name(1, rig));
      EXPECT_NE(df::read_file_text(out).find(hip), std::string::npos) << out << " names " << hip;
      r = run_cli({"convert", out.string(), back.string()});
      ASSERT_EQ(r.exit_code, 0) << r.err;
      EXPECT_LT(df::test::max_position_error_m(original, df::io::read_motion(back)), 1e-4) << out;
    }
    const fs::path fbx = d / (name + ".fbx");
    auto r = run_cli({"convert", example.string(), fbx.string(), "--rig", name});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_NE(df::read_file_text(fbx).find(std::string(df::motion::joint_name(1, rig)) + std::string("\x00\x01Model", 7)),
              std::string::npos);
  }
  // The default is smpl: the same bytes.
  auto r = run_cli({"convert", example.string(), (d / "default.bvh").string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(df::read_file_text(d / "default.bvh"), df::read_file_text(d / "smpl.bvh"));
}

TEST(RigCli, BogusRigIsAUsageErrorAndWritesNothing) {
  TempDir d;
  const fs::path song = d / "song.wav";
  df::test::write_click_wav(song, 3.0, 0.5);
  const fs::path example = df::test::source_dir() / "samples/example_motion.json";
  const std::vector<std::vector<std::string>> runs = {
      {"generate", song.string(), "--model", kModel.string(), "-o", (d / "x.bvh").string(), "--rig", "bogus"},
      {"generate", song.string(), "--model", kModel.string(), "-o", (d / "x.glb").string(), "--also",
       (d / "x.fbx").string(), "--rig", "bogus"},
      {"convert", example.string(), (d / "x.bvh").string(), "--rig", "bogus"}};
  for (const auto& args : runs) {
    const auto r = run_cli(args);
    EXPECT_EQ(r.exit_code, static_cast<int>(df::ErrorKind::kUsage)) << r.err;
    EXPECT_NE(r.err.find("bogus"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("smpl, mixamo, unreal, unity"), std::string::npos) << r.err;
    std::vector<std::string> left = d.files();
    std::erase(left, "song.wav");
    EXPECT_TRUE(left.empty()) << args[0] << " left " << (left.empty() ? "" : left[0]);
  }
}

TEST(RigCli, HelpNamesTheRigs) {
  for (const char* cmd : {"generate", "convert"}) {
    const auto r = run_cli({cmd, "--help"});
    EXPECT_EQ(r.exit_code, 0);
    EXPECT_NE(r.out.find("--rig"), std::string::npos) << cmd;
    EXPECT_NE(r.out.find("mixamo"), std::string::npos) << cmd;
    EXPECT_NE(r.out.find("unreal"), std::string::npos) << cmd;
  }
}
