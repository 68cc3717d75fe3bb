// The writers' rig option: the glTF nodes, BVH joints and FBX LimbNodes carry the
// rig's names (motion::joint_name), everything else unchanged; the readers map them back.
#include <gtest/gtest.h>

#include <string>

#include "base/file.h"
#include "io/formats.h"
#include "io/motion_io.h"
#include "io_test_helpers.h"
#include "motion/skeleton.h"

using namespace df;
using motion::Rig;

namespace {

void replace_all(std::string& s, const std::string& from, const std::string& to) {
  for (size_t p = s.find(from); p != std::string::npos; p = s.find(from, p + to.size())) s.replace(p, from.size(), to);
}

}  // namespace

TEST(RigIo, BvhCarriesTheRigNamesAndReadsBack) {
  const auto clip = test::random_clip(40, 30, 3);
  const std::string smpl = io::bvh_text(clip);
  EXPECT_EQ(io::bvh_text(clip, io::BvhOptions{Rig::kSmpl}), smpl);
  for (Rig rig : motion::kRigs) {
    std::string text = io::bvh_text(clip, io::BvhOptions{rig});
    EXPECT_NE(text.find("ROOT " + std::string(motion::joint_name(0, rig)) + "\n"), std::string::npos);
    const auto back = io::parse_bvh(text, "rig.bvh");
    EXPECT_LT(test::max_position_error_m(clip, back), 1e-4) << motion::rig_name(rig);
    // Only the names differ: renamed back, the file is the SMPL one byte for byte.
    for (int j = 0; j < motion::kNumJoints; ++j) {
      for (const char* kw : {"ROOT ", "JOINT "}) {
        replace_all(text, kw + std::string(motion::joint_name(j, rig)) + "\n",
                    kw + std::string(motion::joint_name(j, Rig::kSmpl)) + "\n");
      }
    }
    EXPECT_EQ(text, smpl) << motion::rig_name(rig);
  }
}

TEST(RigIo, MixamoBvhWithoutTheNamespaceReadsBack) {
  const auto clip = test::random_clip(10, 30, 4);
  std::string text = io::bvh_text(clip, io::BvhOptions{Rig::kMixamo});
  replace_all(text, "mixamorig:", "");  // Spine, Spine1, LeftShoulder: Mixamo's, not SMPL's / mint's
  EXPECT_LT(test::max_position_error_m(clip, io::parse_bvh(text, "bare.bvh")), 1e-4);
}

TEST(RigIo, GltfNodesCarryTheRigNamesAndReadBack) {
  test::TempDir dir;
  const auto clip = test::random_clip(20, 30, 5);
  for (Rig rig : motion::kRigs) {
    const auto path = dir / (std::string(motion::rig_name(rig)) + ".glb");
    io::WriteOptions w;
    w.rig = rig;
    io::write_motion(path, clip, w);
    const auto bytes = read_file_bytes(path);
    const std::string s(bytes.begin(), bytes.end());
    for (int j = 0; j < motion::kNumJoints; ++j) {
      EXPECT_NE(s.find("\"name\":\"" + std::string(motion::joint_name(j, rig)) + "\""), std::string::npos)
          << motion::joint_name(j, rig);
    }
    EXPECT_LT(test::max_position_error_m(clip, io::read_motion(path)), 1e-4) << motion::rig_name(rig);
  }
}

TEST(RigIo, FbxLimbNodesCarryTheRigNames) {
  const auto clip = test::random_clip(10, 30, 6);
  const std::string smpl = io::fbx_bytes(clip);
  for (Rig rig : motion::kRigs) {
    io::FbxOptions o;
    o.rig = rig;
    const std::string b = io::fbx_bytes(clip, o);
    if (rig == Rig::kSmpl) {
      EXPECT_EQ(b, smpl);
    }
    for (int j = 0; j < motion::kNumJoints; ++j) {
      const std::string model = std::string(motion::joint_name(j, rig)) + std::string("\x00\x01Model", 7);
      EXPECT_NE(b.find(model), std::string::npos) << motion::joint_name(j, rig);
    }
  }
}
